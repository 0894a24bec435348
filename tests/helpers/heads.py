"""Heads of our own for the head tests (SPEC §11), made in code, with what head-a does not
cover: a closed bust with a neck and shoulders, ears that stand out, a stylised head much wider
than a human's; written as OBJ, PLY, STL, GLB and USD in metres or millimetres, Z up or Y up,
facing +Z or −Z.

A bust is a stack of rings around the vertical: each ring the ellipse of its height (the head's
ellipsoid above the neck, then the neck, then the shoulders), closed by a vertex at the crown
and one at the bottom, so it is one closed, oriented surface whose skull is known exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

AROUND = 96  # vertices per ring


@dataclass(frozen=True)
class Bust:
    """A made head in the design frame (metres, z up, the face looking down −y).

    vertices (V, 3) float64, faces (F, 3) int64 counter-clockwise seen from outside;
    centre (3,), axes (3,): the skull's ellipsoid, whose equator (z = centre z) is the widest
    section above the ears."""

    vertices: np.ndarray
    faces: np.ndarray
    centre: np.ndarray
    axes: np.ndarray


def bust(axes=(0.075, 0.095, 0.105), ears: float = 0.0, shoulders: float = 0.2) -> Bust:
    """A closed bust: the skull the ellipsoid of semi-axes `axes` centred at (0, 0.01, 0) down
    to 0.7 of its height below the equator, a neck, shoulders `shoulders` m half-wide; ears
    standing `ears` m out of the sides at 0.35 of the height below the equator."""
    A, B, C = axes
    cy = 0.01
    phi = np.linspace(0.0, np.arccos(-0.7), 40)[1:]  # down from the crown
    head = [(C * np.cos(p), A * np.sin(p), B * np.sin(p), cy) for p in phi]
    neck_a, top = head[-1][1], head[-1][0]
    lower = [(top - 0.02, neck_a * 0.95, neck_a * 0.95, cy * 0.5),
             (top - 0.07, neck_a * 0.9, neck_a * 0.9, 0.0),
             (top - 0.10, shoulders * 0.7, 0.09, 0.0),
             (top - 0.13, shoulders, 0.11, 0.0),
             (top - 0.30, shoulders, 0.11, 0.0)]
    rings = np.array(head + lower)
    theta = np.linspace(0.0, 2 * np.pi, AROUND, endpoint=False)
    z, a, b, y0 = (rings[:, k, None] for k in range(4))
    x = a * np.cos(theta)
    y = y0 + b * np.sin(theta)
    if ears:
        ear_z = -0.35 * C
        side = np.exp(-(np.sin(theta) / 0.18) ** 2)  # at θ = 0 and π: the sides, ±x
        x = x + np.sign(np.cos(theta)) * ears * side * np.exp(-((z - ear_z) / 0.018) ** 2)
    ring_points = np.stack([x, y, np.broadcast_to(z, x.shape)], axis=-1).reshape(-1, 3)
    crown = [0.0, cy, C]
    bottom = [0.0, 0.0, float(rings[-1, 0])]
    vertices = np.concatenate([[crown], ring_points, [bottom]])
    n, m = len(rings), AROUND
    idx = 1 + np.arange(n * m).reshape(n, m)
    nxt = np.roll(idx, -1, axis=1)
    faces = [np.stack([np.zeros(m, int), idx[0], nxt[0]], axis=1)]
    quads_a = np.stack([idx[:-1], nxt[:-1], nxt[1:]], axis=-1).reshape(-1, 3)
    quads_b = np.stack([idx[:-1], nxt[1:], idx[1:]], axis=-1).reshape(-1, 3)
    last = len(vertices) - 1
    faces += [quads_a[:, ::-1], quads_b[:, ::-1],
              np.stack([np.full(m, last), nxt[-1], idx[-1]], axis=1)]
    faces = np.concatenate(faces).astype(np.int64)
    if _signed_volume(vertices, faces) < 0:
        faces = faces[:, ::-1].copy()
    return Bust(vertices=vertices, faces=faces, centre=np.array([0.0, cy, 0.0]),
                axes=np.array(axes, dtype=float))


def _signed_volume(vertices, faces) -> float:
    t = vertices[faces]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


# The design frame's point (x, y, z) in a file with these (up, forward) axes, written out by
# hand (z up facing −y is Blender's frame; +y up facing +z glTF's)
FILE_AXES = {
    ("+z", "-y"): lambda p: np.stack([p[:, 0], p[:, 1], p[:, 2]], axis=1),
    ("+y", "+z"): lambda p: np.stack([p[:, 0], p[:, 2], -p[:, 1]], axis=1),
    ("+y", "-z"): lambda p: np.stack([-p[:, 0], p[:, 2], p[:, 1]], axis=1),
}


def write_head(path: Path, head: Bust, up: str = "+y", forward: str = "+z",
               metres_per_unit: float = 1.0, usd_metres: bool = True) -> Path:
    """Write `head` to `path` (its suffix the format) in the frame (up, forward) and units;
    USD with its upAxis, and metersPerUnit unless `usd_metres` is False, the head split
    over two Mesh prims under a moved Xform (default prim)."""
    points = FILE_AXES[(up, forward)](head.vertices) / metres_per_unit
    if path.suffix in (".usda", ".usdc", ".usd"):
        _write_usd(path, points, head.faces, up, metres_per_unit if usd_metres else None)
    else:
        import trimesh

        trimesh.Trimesh(points, head.faces, process=False).export(path)
    return path


def _write_usd(path: Path, points, faces, up: str, metres_per_unit: float | None) -> None:
    from pxr import Gf, Usd, UsdGeom, Vt

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if up[1] == "z" else UsdGeom.Tokens.y)
    if metres_per_unit is not None:
        UsdGeom.SetStageMetersPerUnit(stage, metres_per_unit)
    root = UsdGeom.Xform.Define(stage, "/Character")
    stage.SetDefaultPrim(root.GetPrim())
    shift = np.array([0.3, -0.2, 0.5]) / (metres_per_unit or 1.0)
    root.AddTranslateOp().Set(Gf.Vec3d(*shift))
    half = len(faces) // 2
    for name, part in (("Scalp", faces[:half]), ("Face", faces[half:])):
        mesh = UsdGeom.Mesh.Define(stage, f"/Character/{name}")
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy((points - shift).astype(np.float32)))
        mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray([3] * len(part)))
        mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray(part.reshape(-1).tolist()))
    UsdGeom.Xform.Define(stage, "/Character/Empty")
    stage.GetRootLayer().Save()


def bad_head(tmp_path: Path, name: str, text: str | bytes | None) -> Path:
    """The bad head file `name` with `text` in `tmp_path` (None: no file), as BAD lists them."""
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    elif text is not None:
        path.write_text(text)
    return path


def flat_head():
    """A flat grid of triangles (a trimesh.Trimesh), 0.2 m across, with no crown along +y."""
    import trimesh

    grid = np.stack(np.meshgrid(np.linspace(0, 0.2, 5), np.linspace(0, 0.2, 5)), -1)
    v = np.c_[grid.reshape(-1, 2)[:, 0], np.zeros(25), grid.reshape(-1, 2)[:, 1]]
    f = [(i * 5 + j, i * 5 + j + 1, i * 5 + j + 5) for i in range(4) for j in range(4)]
    return trimesh.Trimesh(v, f, process=False)  # in the x-z plane: flat along +y


# (failure, file name, contents (None: no file), the exact message after "head.")
BAD = [
    ("missing", "none.obj", None,
     "mesh: expected a head mesh file, found no such file {dir}/none.obj"),
    ("no_faces", "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n",
     "mesh: expected a mesh with faces, found a point cloud"),
    ("not_a_mesh", "words.obj", "hello\nthis is not a mesh\n",
     "mesh: expected a mesh with faces, found no mesh"),
    ("not_a_glb", "bad.glb", b"not a glb",
     "mesh: expected a mesh file trimesh can read, found an error (ValueError: buffer size must "
     "be a multiple of element size)"),
    ("non_finite", "nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n",
     "mesh: expected finite coordinates, found 1 vertices with NaN or infinity"),
    ("bad_usd", "bad.usda", "#usda 1.0\ngarbage {\n",
     "mesh: expected a USD stage, found a file pxr cannot open (a syntax error on line 2)"),
    ("usd_without_mesh", "empty.usda",
     '#usda 1.0\n(\n    defaultPrim = "Root"\n)\ndef Xform "Root"\n{\n    def Cube "Box"\n'
     "    {\n    }\n}\n",
     "mesh: expected a USD stage with a Mesh under its default prim, found none with faces"),
]
