"""The config's keys (SPEC §8): frozen pydantic models, one per section, read top to bottom as
the list of keys with their types, ranges and defaults.

The models are the contract: every key SPEC §8 names keeps its name and meaning. Their defaults
are the values of configs/default.yaml (SPEC §8: "defaults in configs/default.yaml"), which spells
every key out, so a config that leaves a key out gets default.yaml's value. Unknown keys are
refused, numbers are strict (a bool is not a number, the string "0.1" is not a float), and every
string option is a `Literal`.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationInfo, field_validator
from pydantic_core import PydanticCustomError

from hairgen.config.bake import Bake
from hairgen.config.cards import Cards
from hairgen.config.head import Head
from hairgen.config.material import Material
from hairgen.config.strands import Strands

NAME_PATTERN = r"^[A-Za-z0-9._-]{1,64}$"
NAME_WORDS = "a name of 1 to 64 letters, digits, '-', '_' or '.' (not only dots)"
# Every integer below 2^53 is a float64 exactly, so a seed survives JSON readers that hold
# numbers as doubles (jq, JavaScript) and a config read back from batch.json rebuilds its asset.
SEED_LIMIT = 2**53


def _each_once(items: tuple[str, ...], names: str) -> tuple[str, ...]:
    """`items` (a list key's values), refused where one comes twice; names: the allowed ones."""
    if len(set(items)) != len(items):
        raise _invalid(f"a list of {names}, each at most once")
    return items


def _invalid(expected: str, **ctx: Any) -> PydanticCustomError:
    """A validation error in our own words: the formatter prints ctx['expected'] as is."""
    return PydanticCustomError("hairgen", "expected {expected}", {"expected": expected, **ctx})


class _Model(BaseModel):
    # strict: a bool is not a number and the string "0.1" is not a float; the tuple fields below
    # relax only the container (a YAML list is fine), never their items.
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


Finite = Annotated[float, Field(allow_inf_nan=False)]
_List = Field(strict=False)  # a YAML list (or a tuple) where the model holds a tuple


class Cap(_Model):
    """SPEC §1: the cap is the half-ellipsoid with semi-axes width·R, depth·R, height·R."""

    width: float = Field(1.0, gt=0, le=10, description="semi-axis side to side (x), in R")
    depth: float = Field(1.0, gt=0, le=10, description="semi-axis toward the back (y), in R")
    height: float = Field(1.0, gt=0, le=10, description="semi-axis up to the crown (z), in R")


class Back(_Model):
    """SPEC §1: the back follows the rim's ellipse, scaled by r(v) = 1 + (tip_scale − 1)·(3v² −
    2v³) from the joint (1) to the tips (tip_scale)."""

    tip_scale: float = Field(1.0, gt=0, le=10, description=(
        "width at the tips relative to the rim: > 1 widens, < 1 narrows"))


class Shape(_Model):
    """SPEC §1: one radius R = Rs = Rc and one height H = Hc, metres; the cap's and the back's
    shape factors (all 1: the paper's hemisphere and half-cylinder)."""

    radius: float = Field(0.1, gt=0, le=100, description="R: radius of the cap and the back, m")
    height: float = Field(0.3, gt=0, le=1000, description="H: length of the back, metres")
    cap: Cap = Cap()
    back: Back = Back()


class Sampling(_Model):
    """SPEC §1: intervals of the uniform (u, v) grid. No upper bounds here: the size check
    (SPEC §8, `limits`) is what refuses a grid too big."""

    segments: int = Field(1024, ge=8, multiple_of=2, description=(
        "intervals around a full turn of the cap; even, the back gets segments/2"))
    cap_rings: int = Field(256, ge=2, description="intervals in v on the cap, crown to rim")
    back_rings: int = Field(512, ge=1, description="intervals in v on the back, joint to tips")


# The largest |freq| of a sine term: beyond it float64 keeps too little of the phase
# 2π·freq·t (its rounding, 2π·freq·2^-53, passes 1e-9 rad); 2π·freq overflows at 2.9e307.
FREQ_MAX = 1e6


class Term(_Model):
    """One sine term of V_w: sin(2π·freq·t)·amp (waves: a_i, b_i; sway: e_k, f_k)."""

    freq: Finite = Field(ge=-FREQ_MAX, le=FREQ_MAX,
                         description="cycles over v = 0..1 (a_i or e_k)")
    amp: Finite = Field(description=(
        "b_i of α·N (waves) or f_k of α·dPdu (sway); bounded by the displacement budget"))


class Lock(_Model):
    """A lock groove N·sin(2πu·c_j)·d_j: freq is whole so the grooves close at u = 0 = 1."""

    freq: Finite = Field(multiple_of=1, ge=-FREQ_MAX, le=FREQ_MAX,
                         description="c_j: grooves around a full turn, whole")
    amp: Finite = Field(description="d_j: depth of the grooves, of α·N; bounded by the budget")


class Noise(_Model):
    """SPEC §2: noise_1/f = amp · Σ_o noise(freq·2^o·P/R + offset_o) / 2^o."""

    amp: Finite = Field(0.1, description="amplitude of the 1/f noise; bounded by the budget")
    freq: float = Field(2.0, gt=0, le=1e4, description="base frequency, cycles per R")
    octaves: int = Field(5, ge=1, le=16, description="number of octaves o")
    signed: bool = Field(True, description="use 2·noise − 1 (zero mean) instead of noise")
    turbulence: bool = Field(False, description="use |2·noise − 1| (RenderMan's dented look)")


class Displacement(_Model):
    """SPEC §2: P_v = P + α·(dPdv + V_w + N·noise_1/f(P)). The displacement budget (docs/budget.md)
    bounds α and the amplitudes together against the shape, the seam and the sampling, so
    that the shell cannot fold: hairgen validate and build refuse a config outside it, naming
    the key and the largest value that builds. A JSON Schema cannot bound one key by others,
    so it is not expressed here."""

    alpha: Finite = Field(0.02, description=(
        "α: scale of the whole displacement (bounded with the amplitudes by the budget)"))
    flow: bool = Field(True, description="keep the α·dPdv term of the paper")
    waves: tuple[Term, ...] = Field((Term(freq=2.75, amp=-0.25),), strict=False, description=(
        "a_i, b_i: N·sin(2πv·a_i)·b_i, crests across the strands"))
    locks: tuple[Lock, ...] = Field(
        (Lock(freq=7.0, amp=0.1), Lock(freq=20.0, amp=0.035), Lock(freq=64.0, amp=0.01)),
        strict=False, description="c_j, d_j: N·sin(2πu·c_j)·d_j, grooves along the strands")
    sway: tuple[Term, ...] = Field((Term(freq=1.0, amp=1.3),), strict=False, description=(
        "e_k, f_k: dPdu·sin(2πv·e_k)·f_k, strands swung sideways"))
    noise: Noise = Noise()


class Seam(_Model):
    """SPEC §3: width of the C¹ blend band on each side of the joint, as a fraction of v."""

    blend: float = Field(0.15, ge=0, le=0.5, description="0 gives a plain C0 weld")


def _both(a: str, b: str) -> dict:
    """JSON Schema: keys a and b both given, neither null."""
    kinds = {"target_faces": "integer", "ratio": "number", "lods": "array"}
    return {"required": [a, b], "properties": {a: {"type": kinds[a]}, b: {"type": kinds[b]}}}


class Decimate(_Model):
    """SPEC §4: target_faces or ratio (of the welded mesh's faces), not both; or lods, a LOD
    chain's budgets, instead of either."""

    model_config = ConfigDict(json_schema_extra={"not": {"anyOf": [
        _both("target_faces", "ratio"), _both("lods", "target_faces"), _both("lods", "ratio")]}})

    method: Literal["fast-simplification", "pymeshlab", "none"] = Field(
        "fast-simplification", description="the library that decimates; none keeps every face")
    target_faces: Annotated[int, Field(ge=100)] | None = Field(
        None, description="faces to keep (null and no ratio: 50000)")
    ratio: Annotated[float, Field(gt=0, le=1)] | None = Field(
        None, description="fraction of the welded mesh's faces to keep")

    lods: Annotated[tuple[Annotated[int, Field(ge=100)], ...], _List, Field(min_length=1)] | None \
        = Field(None, description=(
            "LOD chain (SPEC §4): face budgets, descending, LOD0 first; null: one mesh"))

    @field_validator("ratio")
    @classmethod
    def _one_target(cls, ratio: float | None, info: ValidationInfo) -> float | None:
        # On ratio rather than the model, so that the message cites ratio's line.
        if ratio is not None and info.data.get("target_faces") is not None:
            raise _invalid("target_faces or ratio, not both", found="both")
        return ratio

    @field_validator("lods")
    @classmethod
    def _one_chain(cls, lods: tuple[int, ...] | None, info: ValidationInfo
                   ) -> tuple[int, ...] | None:
        # lods are the budgets themselves: with target_faces or ratio one of them would be
        # ignored, so both are refused, as target_faces with ratio are.
        if lods is None:
            return lods
        if info.data.get("target_faces") is not None or info.data.get("ratio") is not None:
            raise _invalid("lods or target_faces/ratio, not both", found="both")
        if info.data.get("method") == "none":
            raise _invalid("no lods with method none (nothing is decimated)",
                           found=f"lods {list(lods)}")
        if any(a <= b for a, b in zip(lods, lods[1:])):
            raise _invalid("face budgets in descending order, LOD0 first",
                           found=str(list(lods)))
        return lods

    def faces_for(self, full_faces: int) -> int:
        """The face count to decimate to, from a full-resolution face count (LOD0's with
        lods)."""
        if self.lods is not None:
            return self.lods[0]
        if self.ratio is not None:
            return max(100, round(full_faces * self.ratio))
        return self.target_faces if self.target_faces is not None else 50_000


class UV(_Model):
    """SPEC §5. The padding must leave the charts room: at most (resolution − 2)/2 texels for
    flow's one chart, resolution/8 for xatlas's charts (about five on the shell, packed with
    the padding between them). A schema cannot bound one key by another: the config check
    does."""

    method: Literal["flow", "xatlas", "none"] = Field("flow", description=(
        "flow: one strand-aligned chart from (u, v); xatlas: its own charts; none: no UVs"))
    resolution: int = Field(2048, ge=64, le=16384, description="texels along a side")
    padding: int = Field(4, ge=0, le=64, description=(
        "texels between charts; at most (resolution - 2)/2 for flow, resolution/8 for xatlas"))
    layout: Literal["l-shape", "packed"] = Field("l-shape", description=(
        "flow chart's placement: l-shape (one chart, the cap above half a turn of back) or "
        "packed (the cap's last quarter turn a second chart below the cap, beside the back)"))

    @field_validator("padding")
    @classmethod
    def _room(cls, padding: int, info: ValidationInfo) -> int:
        resolution, method = info.data.get("resolution"), info.data.get("method")
        if resolution is None or method in (None, "none"):
            return padding
        most = resolution // 8 if method == "xatlas" else (resolution - 2) // 2
        if padding > most:
            room = ("xatlas's charts room between them" if method == "xatlas"
                    else "the chart a texel or two")
            raise _invalid(f"an integer <= {most} at resolution {resolution}, to leave {room}",
                           found=str(padding))
        return padding


class Export(_Model):
    """SPEC §6."""

    formats: tuple[Literal["obj", "glb", "usd", "abc"], ...] = Field(
        ("obj", "glb", "usd"), strict=False, json_schema_extra={"uniqueItems": True},
        description="abc: the strands as Alembic for Unreal (SPEC §12; the alembic extra)")
    usd_format: Literal["usda", "usdc", "usdz"] = Field("usda", description=(
        "the USD interface's format; usdz packs every layer and map in one file"))

    _unique = field_validator("formats")(lambda formats: _each_once(formats, "obj, glb, usd, abc"))


class Preview(_Model):
    """SPEC §7."""

    enabled: bool = Field(True, description="render preview.png (false: no preview)")
    width: int = Field(1024, ge=16, le=8192, description="pixels")
    height: int = Field(1024, ge=16, le=8192, description="pixels")
    view: Literal["three-quarter-back", "back", "side", "front"] = Field("side", description=(
        "where the preview's camera looks from"))
    head: bool = Field(True, description=(
        "a neutral mannequin head and neck inside the shell, in the preview only"))


class Limits(_Model):
    """SPEC §8: refuse configs whose estimated size exceeds the machine, up front."""

    max_vertices: int = Field(40_000_000, ge=1, description=(
        "refuse a config whose full-resolution mesh would have more vertices"))


def _variant_key(key: str, info: ValidationInfo) -> str:
    """A variants key names a config value by the --set syntax (SPEC §9). The key-path walk
    reads the JSON Schema of this module's models, so the validation is given it as its context
    ({"key_paths": (split_path, walk_path)}, as `config` validates every config); without
    it the key is taken as written."""
    if not info.context or "key_paths" not in info.context:
        return key
    split_path, walk_path = info.context["key_paths"]
    parts = split_path(key)
    if parts is None:
        raise _invalid("a dotted key path like sampling.segments")
    if parts[0] == "variants":
        raise _invalid("a config key path outside variants")
    problem = walk_path(parts, full=True)[1]
    if problem is not None:
        raise PydanticCustomError("hairgen_path", "unknown key path", {"problem": problem[1]})
    return key


def _one_draw(draw: dict[str, tuple]) -> dict[str, tuple]:
    """{uniform: [lo, hi]} (finite numbers, lo <= hi) or {choice: [value, ...]} (SPEC §9)."""
    (kind, values), = draw.items() if len(draw) == 1 else [(None, ())]
    if kind == "choice" and values:
        return draw
    if kind == "uniform" and len(values) == 2 and values[0] <= values[1] and all(
            type(x) in (int, float) and math.isfinite(x) for x in values):
        return draw
    raise _invalid("{uniform: [lo, hi]} with lo <= hi, or {choice: [value, ...]}")


VariantKey = Annotated[str, AfterValidator(_variant_key)]
Draw = Annotated[dict[Literal["uniform", "choice"], Annotated[tuple, _List]],
                 AfterValidator(_one_draw),
                 Field(json_schema_extra={"minProperties": 1, "maxProperties": 1})]


class Variants(_Model):
    """SPEC §9 (batch only): a grid and/or random draws over dotted config keys."""

    grid: dict[VariantKey, Annotated[tuple, _List, Field(min_length=1)]] = Field(
        {}, description="dotted.key: [values]; every combination is a variant")
    count: int = Field(0, ge=0, description="number of random draws")
    random: dict[VariantKey, Draw] = Field(
        {}, description="dotted.key: {uniform: [lo, hi]} or {choice: [values]}")


def _name(name: str) -> str:
    if name.strip(".") == "":
        raise _invalid(NAME_WORDS)  # "." and ".." would name the output folder's parents
    return name


class Config(_Model):
    """A hairgen config (SPEC §8): one wave-hair asset, the paper's displaced hemisphere and
    half-cylinder. Keys left out take the defaults shown here, the values of
    configs/default.yaml."""

    name: Annotated[str, AfterValidator(_name)] = Field(
        "wavy-hair", pattern=NAME_PATTERN, json_schema_extra={"not": {"pattern": r"^\.+$"}},
        description="asset name, also the output folder and file names")
    seed: int = Field(7, ge=0, lt=SEED_LIMIT, description="seed of every random draw")
    shape: Shape = Shape()
    sampling: Sampling = Sampling()
    displacement: Displacement = Displacement()
    seam: Seam = Seam()
    decimate: Decimate = Decimate()
    uv: UV = UV()
    material: Material = Material()
    bake: Bake = Bake()
    export: Export = Export()
    preview: Preview = Preview()
    head: Head | None = Field(None, description="the character's head to fit (SPEC §11)")
    strands: Strands = Strands()
    cards: Cards | None = Field(None, description="hair cards from the strands (SPEC §13)")
    limits: Limits = Limits()
    variants: Variants | None = Field(None, description="batch only (SPEC §9)")

    @field_validator("bake")
    @classmethod
    def _baked_on_the_flow_chart(cls, bake: Bake, info: ValidationInfo) -> Bake:
        # SPEC §10: the maps are baked on the flow chart, so they need its UVs
        uv = info.data.get("uv")
        if bake.maps and uv is not None and uv.method != "flow":
            raise _invalid("no maps unless uv.method is flow (maps are baked on the flow chart)",
                           found=f"uv.method {uv.method}")
        decimate, given = info.data.get("decimate"), bake.levels_given()
        levels = 1 if decimate is None or decimate.lods is None else len(decimate.lods)
        if given is not None and decimate is not None and given != levels:
            chain = f"{levels} in decimate.lods" if levels > 1 else "1 without decimate.lods"
            raise _invalid(f"one bake.resolution per level ({chain})",
                           found=f"{given}: {list(bake.resolution)}")
        return bake

    @field_validator("uv")
    @classmethod
    def _one_layout_for_every_level(cls, uv: UV, info: ValidationInfo) -> UV:
        # SPEC §4: every level of a LOD chain shares one texture layout; xatlas would chart
        # each level anew.
        decimate = info.data.get("decimate")
        if uv.method == "xatlas" and decimate is not None and decimate.lods is not None:
            raise _invalid("uv.method flow or none with decimate.lods (every level shares one "
                           "flow layout; xatlas charts each level anew)", found="xatlas")
        return uv
