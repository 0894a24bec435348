"""The `cards` section (SPEC §13): hair cards from the strands, every level on one atlas; absent
(null, the default): none. The rules that need the strands (no more cards than strands) are
`limits.check_cards`'s."""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator
from pydantic_core import PydanticCustomError

# Texels of padding round each card texture in the atlas (SPEC §13: "padded"): box-filtered
# mips keep the textures apart down to level log2(PAD)
PAD = 4
# The least side of a card texture's content, texels: its square cell is this plus 2·PAD
LEAST_SIDE = 16
# MetaHuman's card vertices per level, LOD0 first: the default budgets (SPEC §13)
METAHUMAN = (30000, 15000, 10000, 3000, 1500)
# A card has two vertices across and at least two rows (its root and its tip)
LEAST_VERTICES = 4
RESOLUTIONS = (256, 8192)

_MODEL = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


def _invalid(expected: str, **ctx) -> PydanticCustomError:
    return PydanticCustomError("hairgen", "expected {expected}", {"expected": expected, **ctx})


def cards_per_clump(per_clump) -> int:
    """Cards drawn per clump: 1, 3, or 2 for `crossed`."""
    return 2 if per_clump == "crossed" else int(per_clump)


def texture_side(resolution: int, textures: int, reserve: float) -> int:
    """Texels a side of each card texture's square cell (its content and its padding) when
    `textures` share the atlas less its reserve."""
    return math.isqrt(int(resolution * resolution * (1.0 - reserve) / textures))


class Atlas(BaseModel):
    """SPEC §13: the one square atlas every level's cards share."""

    model_config = _MODEL

    resolution: int = Field(2048, ge=RESOLUTIONS[0], le=RESOLUTIONS[1], description=(
        "texels along a side: a power of two"))
    textures: int = Field(32, ge=1, le=4096, description=(
        "unique card textures: similar cards share one"))
    reserve: float = Field(0.25, ge=0, lt=0.9, description=(
        "the share of the atlas kept for the later levels' textures"))

    @field_validator("resolution")
    @classmethod
    def _power_of_two(cls, resolution: int) -> int:
        if resolution & (resolution - 1):
            raise _invalid(f"a power of two from {RESOLUTIONS[0]} to {RESOLUTIONS[1]}",
                           found=str(resolution))
        return resolution


class Alpha(BaseModel):
    """SPEC §13: how the cards' coverage cuts them out."""

    model_config = _MODEL

    mode: Literal["mask", "blend"] = Field("mask", description=(
        "mask: alpha-tested at the cutoff; blend: faces ordered inner to outer"))
    cutoff: float = Field(0.5, gt=0, lt=1, description="the coverage below which a texel is cut")


Level = Annotated[int, Field(ge=1)]
Budget = Annotated[int, Field(ge=LEAST_VERTICES)]


class Cards(BaseModel):
    """SPEC §13: the cards of each level (clumps of strands, fewer and wider at each level),
    how many cards a clump gets, the one-strand flyaways, the atlas and the alpha."""

    model_config = _MODEL

    lods: tuple[Level, ...] = Field(
        (1000, 500, 300, 100, 50), strict=False, min_length=1, max_length=8, description=(
            "clumps per level, LOD0 first, strictly descending; a clump is per_clump cards"))
    per_clump: Literal[1, 3, "crossed"] = Field(1, description=(
        "cards per clump: 1, 3 round the clump, or crossed (two strips at +-45 degrees)"))
    flyaways: int = Field(0, ge=0, le=100_000, description="one-strand cards, at LOD0 only")
    budgets: tuple[Budget, ...] | None = Field(
        None, strict=False, validate_default=True, description=(
            "card vertices per level, one per lods entry; null: MetaHuman's 30000, 15000, "
            "10000, 3000, 1500 (the last beyond)"))
    atlas: Atlas = Atlas()
    alpha: Alpha = Alpha()

    @field_validator("lods")
    @classmethod
    def _descending(cls, lods: tuple[int, ...]) -> tuple[int, ...]:
        if any(a <= b for a, b in zip(lods, lods[1:])):
            raise _invalid("clumps per level in strictly descending order, LOD0 first",
                           found=str(list(lods)))
        return lods

    @field_validator("budgets")
    @classmethod
    def _room(cls, budgets: tuple[int, ...] | None, info: ValidationInfo
              ) -> tuple[int, ...] | None:
        lods, per, fly = (info.data.get(k) for k in ("lods", "per_clump", "flyaways"))
        if lods is None or per is None or fly is None:
            return budgets
        if budgets is not None and len(budgets) != len(lods):
            raise _invalid(f"one budget per level ({len(lods)} in cards.lods)",
                           found=f"{len(budgets)}: {list(budgets)}")
        given = budgets if budgets is not None else default_budgets(len(lods))
        for level, (clumps, budget) in enumerate(zip(lods, given)):
            cards = clumps * cards_per_clump(per) + (fly if level == 0 else 0)
            if cards * LEAST_VERTICES > budget:
                which = "" if budgets is not None else " (MetaHuman's, the default)"
                raise _invalid(
                    f"at least {LEAST_VERTICES} vertices a card (2 rows of 2): LOD{level}'s "
                    f"{cards} cards need {cards * LEAST_VERTICES}",
                    found=f"a budget of {budget}{which}")
        return budgets

    @field_validator("atlas")
    @classmethod
    def _padded(cls, atlas: Atlas) -> Atlas:
        side = texture_side(atlas.resolution, atlas.textures, atlas.reserve)
        if side < LEAST_SIDE + 2 * PAD:
            raise _invalid(
                f"textures of at least {LEAST_SIDE + 2 * PAD} texels a side ({LEAST_SIDE} and "
                f"{PAD} of padding round them)",
                found=f"{side} for {atlas.textures} textures at resolution {atlas.resolution} with "
                      f"reserve {atlas.reserve}")
        return atlas

    def level_budgets(self) -> tuple[int, ...]:
        """The vertex budget of each level, LOD0 first."""
        return self.budgets if self.budgets is not None else default_budgets(len(self.lods))


def default_budgets(levels: int) -> tuple[int, ...]:
    """MetaHuman's card vertices for `levels` levels, its last beyond its fifth."""
    return tuple(METAHUMAN[min(i, len(METAHUMAN) - 1)] for i in range(levels))
