"""A character's head file read into the design frame (SPEC §11): trimesh for OBJ, PLY, STL and
glTF/GLB, pxr for USD (`head.usd`); the file's axes turned to the design frame's (`frame`) and
its units to metres, given or inferred. A file that is no usable head is refused in one line
naming `head.mesh` (or `head.units`) and what is wrong."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hairgen.errors import ConfigError
from hairgen.head.frame import SANE_WIDTH, UNITS, design_rotation, infer_units, skull_width

GLTF_SUFFIXES = (".gltf", ".glb")
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")
# The crown is the top along up: a head whose height along up is under this share of its
# breadth has none (a plane, a decal, a head given with the wrong up)
FLAT = 0.25


@dataclass(frozen=True, eq=False)
class HeadMesh:
    """A head in the design frame's axes (z up, the face looking down −y), metres, about the
    file's own origin.

    vertices         (V, 3) float64, metres
    faces            (F, 3) int64, as the file orders their corners
    rotation         (3, 3) float64: p_design = rotation @ p_file · metres_per_unit
    metres_per_unit  the length of one unit of the file
    units            "m", "cm" or "mm", or "metersPerUnit" (a USD stage's own)
    inferred         whether the units were inferred from the skull's width
    up, forward      the file's axes, e.g. "+y", "+z"
    """

    vertices: np.ndarray
    faces: np.ndarray
    rotation: np.ndarray
    metres_per_unit: float
    units: str
    inferred: bool
    up: str
    forward: str

    def __post_init__(self):
        for name in ("vertices", "faces", "rotation"):
            getattr(self, name).setflags(write=False)


def read_head(path: Path, units: str = "auto", up: str | None = None,
              forward: str | None = None) -> HeadMesh:
    """The head in the file at `path` (OBJ, PLY, STL, glTF/GLB or USD by its suffix).

    units: "m", "cm", "mm" or "auto" (glTF's metres, a USD stage's metersPerUnit, else
    inferred from the skull's width). up, forward: the file's axes ("+y", "-z", ...); None: a
    USD stage's upAxis, else +y, and +z forward, or −y where up is along z. ConfigError in one
    line naming head.mesh or head.units where the file is no usable head."""
    if not path.exists():
        raise ConfigError(f"head.mesh: expected a head mesh file, found no such file {path}")
    if path.is_dir():
        raise ConfigError(f"head.mesh: expected a head mesh file, found a directory {path}")
    suffix = path.suffix.lower()
    file_up, file_metres = None, None
    if suffix in USD_SUFFIXES:
        from hairgen.head.usd import read_usd

        stage = read_usd(path)
        points, faces, file_up, file_metres = (stage.points, stage.faces, stage.up,
                                               stage.metres_per_unit)
    else:
        points, faces = _read_trimesh(path)
        file_metres = 1.0 if suffix in GLTF_SUFFIXES else None
    points, faces = _used(points, faces)
    up = up or file_up or "+y"
    forward = forward or ("-y" if up[1] == "z" else "+z")
    rotation = design_rotation(up, forward)
    turned = points @ rotation.T
    extent = np.ptp(turned, axis=0)
    if extent[2] < FLAT * max(extent[0], extent[1]) or extent[2] == 0:
        raise ConfigError(f"head.mesh: expected a head with a crown along up ({up}), found a "
                          f"mesh {extent[2]:.3g} high and {max(extent[:2]):.3g} across")
    width = skull_width(turned)
    if units != "auto":
        name, metres, inferred = units, UNITS[units], False
    elif file_metres is not None:
        name, metres, inferred = ("m" if suffix in GLTF_SUFFIXES else "metersPerUnit",
                                  file_metres, False)
    else:
        name, inferred = infer_units(width), True
        if name is None:
            raise ConfigError(f"head.units: expected a head 0.05-1 m wide in m, cm or mm, found "
                              f"one {width:.3g} units wide (set head.units)")
        metres = UNITS[name]
    if not SANE_WIDTH[0] <= width * metres <= SANE_WIDTH[1]:
        raise ConfigError(f"head.units: expected a head 0.05-1 m wide, found one "
                          f"{width * metres:.3g} m wide at {metres:g} m per unit")
    return HeadMesh(vertices=turned * metres, faces=faces, rotation=rotation,
                    metres_per_unit=float(metres), units=name, inferred=inferred, up=up,
                    forward=forward)


def _read_trimesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(points (V, 3) float64, faces (F, 3) int64) of a file trimesh reads: every mesh of its
    scene in the scene's frame (its nodes' transforms applied), concatenated."""
    import trimesh

    try:
        scene = trimesh.load_scene(path, process=False, skip_materials=True)
    except Exception as exc:  # trimesh's loaders raise whatever their parsers do
        problem = " ".join(f"{type(exc).__name__}: {exc}".split())[:120]
        raise ConfigError(f"head.mesh: expected a mesh file trimesh can read, found an error "
                          f"({problem})") from None
    kinds = {type(g).__name__ for g in scene.geometry.values()}
    if "Trimesh" not in kinds:
        found = "a point cloud" if "PointCloud" in kinds else "no mesh"
        raise ConfigError(f"head.mesh: expected a mesh with faces, found {found}")
    mesh = scene.to_mesh()
    return (np.asarray(mesh.vertices, dtype=np.float64),
            np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3))


def _used(points: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices the faces use, renumbered in order, refused where there are no faces or a
    used vertex is not finite."""
    if len(faces) == 0:
        raise ConfigError("head.mesh: expected a mesh with faces, found none")
    faces = faces.reshape(-1, 3)
    counts = np.bincount(faces.ravel()) if faces.min() >= 0 else np.zeros(0)
    # every vertex used once at least (the usual head): the renumbering is the identity
    if not (len(counts) == len(points) and counts.all()):
        used, faces = np.unique(faces, return_inverse=True)
        points = points[used]
    bad = int((~np.isfinite(points).all(axis=1)).sum())
    if bad:
        raise ConfigError(f"head.mesh: expected finite coordinates, found {bad} vertices "
                          "with NaN or infinity")
    return points, faces.reshape(-1, 3).astype(np.int64)
