"""A USD head (usda, usdc, usdz) read with pxr (SPEC §11): every Mesh prim under the stage's
default prim (the whole stage where it names none), in world space by its transforms, its
polygons split into triangles, and the stage's own up axis and metres per unit."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hairgen.errors import ConfigError


@dataclass(frozen=True, eq=False)
class StageMesh:
    """points (V, 3) float64 in the stage's world space and units; faces (F, 3) int64,
    counter-clockwise seen from outside; up "+y" or "+z" where the stage authors upAxis, else
    None; metres_per_unit where it authors metersPerUnit, else None."""

    points: np.ndarray
    faces: np.ndarray
    up: str | None
    metres_per_unit: float | None


def read_usd(path: Path) -> StageMesh:
    """The head in the USD file at `path`; ConfigError naming head.mesh where pxr cannot open
    it or no Mesh prim with faces stands under its default prim."""
    from pxr import Tf, Usd, UsdGeom

    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as exc:
        # pxr's text names its C++ sources; only a syntax error's line helps the user
        line = re.search(r":(\d+):\d+: parse error", str(exc))
        where = f" (a syntax error on line {line.group(1)})" if line else ""
        raise ConfigError(f"head.mesh: expected a USD stage, found a file pxr cannot open"
                          f"{where}") from None
    root = stage.GetDefaultPrim() or stage.GetPseudoRoot()
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    points, faces, count = [], [], 0
    for prim in Usd.PrimRange(root):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        mesh = UsdGeom.Mesh(prim)
        local = np.asarray(mesh.GetPointsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
        counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
        indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
        tris = fan_triangles(counts, indices)
        if len(local) == 0 or len(tris) == 0 or int(tris.max()) >= len(local):
            continue
        if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
            tris = tris[:, ::-1]
        # Gf matrices act on row vectors: p_world = [p, 1] @ M
        world = np.array(cache.GetLocalToWorldTransform(prim), dtype=np.float64)
        points.append(local @ world[:3, :3] + world[3, :3])
        faces.append(tris + count)
        count += len(local)
    if not faces:
        raise ConfigError("head.mesh: expected a USD stage with a Mesh under its default prim, "
                          "found none with faces")
    up = None
    if stage.HasAuthoredMetadata(UsdGeom.Tokens.upAxis):
        up = "+z" if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else "+y"
    metres = (float(UsdGeom.GetStageMetersPerUnit(stage))
              if UsdGeom.StageHasAuthoredMetersPerUnit(stage) else None)
    return StageMesh(np.concatenate(points), np.concatenate(faces), up, metres)


def fan_triangles(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """(F, 3) int64 triangles of polygons given as USD's faceVertexCounts (P,) and
    faceVertexIndices (sum of counts,), each polygon a fan from its first corner (USD's own
    triangulation of a convex polygon); polygons of fewer than 3 corners, and corners past the
    indices' end, give none."""
    if len(counts) == 0 or counts.sum() != len(indices):
        return np.empty((0, 3), dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    fans = np.maximum(counts - 2, 0)
    first = np.repeat(starts, fans)
    step = np.arange(fans.sum()) - np.repeat(np.cumsum(fans) - fans, fans) + 1
    return np.stack([indices[first], indices[first + step], indices[first + step + 1]], axis=1)
