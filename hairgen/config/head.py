"""The `head` section (SPEC §11): the character's head the shell is fitted to. Only its keys are
checked here; the file itself is read and checked by `hairgen.head` when a build or `hairgen
validate` reads it, relative to the config file's folder."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator
from pydantic_core import PydanticCustomError

Axis = Literal["+x", "-x", "+y", "-y", "+z", "-z"]
# What `head.mesh` may name: the formats trimesh and pxr read (SPEC §11)
HEAD_SUFFIXES = (".obj", ".ply", ".stl", ".gltf", ".glb", ".usd", ".usda", ".usdc", ".usdz")


class Head(BaseModel):
    """SPEC §11: the head file, its units and axes, and how the fitted shell keeps off it."""

    # the config models' own rules (models._Model): unknown keys refused, numbers strict
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

    mesh: str = Field(min_length=1, description=(
        "the character's head: OBJ, PLY, STL, glTF/GLB or USD, relative to the config file"))
    units: Literal["m", "cm", "mm", "auto"] = Field("auto", description=(
        "the length of one unit of the file; auto: glTF's metres, USD's metersPerUnit, else "
        "inferred from the skull's width"))
    up: Axis | None = Field(None, description="the file's up axis; null: USD's upAxis, else +y")
    forward: Axis | None = Field(None, description=(
        "the way the face looks; null: +z, or -y where up is along z"))
    clearance: float = Field(0.005, ge=0, le=1, description=(
        "the least gap between the displaced shell and the head, metres"))
    rim: float = Field(0.0, ge=-1, le=1, description=(
        "the rim's height above the skull's widest section, metres"))

    @field_validator("mesh")
    @classmethod
    def _readable_format(cls, mesh: str) -> str:
        if not mesh.lower().endswith(HEAD_SUFFIXES):
            raise PydanticCustomError("hairgen", "expected {expected}", {
                "expected": "a head file ending " + ", ".join(HEAD_SUFFIXES)})
        return mesh

    @field_validator("forward")
    @classmethod
    def _across_up(cls, forward: str | None, info: ValidationInfo) -> str | None:
        up = info.data.get("up")
        if forward is not None and up is not None and forward[1] == up[1]:
            raise PydanticCustomError("hairgen", "expected {expected}", {
                "expected": f"an axis across head.up ({up})", "found": forward})
        return forward

