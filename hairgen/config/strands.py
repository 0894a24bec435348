"""The `strands` section (SPEC §12): curves grown through the hair the shell encloses, and the
radius that bounds `thickness` (the scalp they grow from, the cap moved inward by it, folds
past it: `limits.check_thickness`)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, field_validator
from pydantic_core import PydanticCustomError


MAX_COUNT = 2_000_000


class Width(BaseModel):
    """SPEC §12: a strand's width at its root and at its tip, metres (root >= tip)."""

    # the config models' own rules (models._Model): unknown keys refused, numbers strict
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

    root: float = Field(0.0002, gt=0, le=1, description="width at the root, metres")
    tip: float = Field(0.00005, gt=0, le=1, description="width at the tip, metres (<= root)")

    @field_validator("tip")
    @classmethod
    def _tapers(cls, tip: float, info) -> float:
        root = info.data.get("root")
        if root is not None and tip > root:
            raise PydanticCustomError("hairgen", "expected {expected}", {
                "expected": f"a number <= width.root ({root})", "found": tip})
        return tip


class Strands(BaseModel):
    """SPEC §12: how many strands, how finely sampled, how deep the hair is and how they taper,
    gather into locks and vary in length. count 0 (the default): none."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

    count: int = Field(0, ge=0, le=MAX_COUNT, description="strands to grow; 0: none")
    points: int = Field(16, ge=4, le=64, description="points per strand, evenly spaced")
    thickness: float = Field(0.01, gt=0, le=100, description=(
        "the hair's depth under the shell, metres: the roots lie this far inside the cap"))
    width: Width = Width()
    clump: float = Field(0.0, ge=0, le=1, description=(
        "how far strands gather toward the ridges between the locks' grooves"))
    length_jitter: float = Field(0.0, ge=0, le=1, description=(
        "the largest fraction a strand is shortened by"))


def smallest_radius_of_curvature(shape) -> float:
    """The cap's smallest radius of curvature, metres: a²/b over its semi-axes (A, B, C) = (width,
    depth, height)·R, the least of them squared over the greatest (at the end of the longest
    axis, every one of which lies on the cap)."""
    c = shape.cap
    axes = [c.width * shape.radius, c.depth * shape.radius, c.height * shape.radius]
    return min(axes) ** 2 / max(axes)


def strand_vertices(cfg) -> int:
    """The strands' points (SPEC §12), which `limits.max_vertices` counts with the mesh's."""
    return cfg.strands.count * cfg.strands.points
