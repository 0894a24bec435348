"""SPEC §11's guarantees on head-a and on heads of our own (millimetres and metres, Z up, facing
−Z, a closed bust with shoulders, ears that stand out, a stylised head much wider than a human's,
a head given as GLB and as USD), at the default look and three gallery looks, each measured in
the written OBJ against the head file with other code than hairgen.head.measure: trimesh's
`contains` and igl's winding numbers for hair inside, embree's rays along every edge for faces
crossing, igl's closest points for the least gap, and the OBJ's top on the head file's crown."""

from __future__ import annotations

from pathlib import Path

import igl
import numpy as np
import pytest
import trimesh

import hairgen
from hairgen.config import load_config
from tests.helpers import CONFIGS
from tests.helpers.heads import FILE_AXES, bust, write_head

pytestmark = pytest.mark.slow

LOOKS = ["default", "wavy-bob", "gentle-wave", "a-line"]
SMALL = ["sampling.segments=128", "sampling.cap_rings=32", "sampling.back_rings=64",
         "preview.enabled=false", "export.formats=[obj]"]
CLEARANCE = 0.005  # head.clearance's default, metres

# name -> (the head file, its head: section, one metre in the file's units, its up axis index);
# made by `_own_heads` in a module folder
HEADS = {
    "head-a": ("head-a.obj", "{units: auto}", 100.0, 1),
    "bust-mm-z-up": ("bust.obj", "{units: auto, up: +z, forward: -y}", 1000.0, 2),
    "wide-m-facing-minus-z": ("wide.ply", "{units: auto, up: +y, forward: -z}", 1.0, 1),
    "ears-glb": ("ears.glb", "{}", 1.0, 1),
    "ears-usd-cm": ("ears.usda", "{}", 100.0, 2),
}


@pytest.fixture(scope="module")
def heads(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("heads")
    (folder / "head-a.obj").write_bytes((CONFIGS / "heads" / "head-a.obj").read_bytes())
    shoulders = bust(ears=0.0, shoulders=0.2)
    ears = bust(ears=0.015, shoulders=0.16)
    wide = bust(axes=(0.14, 0.10, 0.11), shoulders=0.22)  # twice a human skull's width
    write_head(folder / "bust.obj", shoulders, "+z", "-y", 0.001)
    write_head(folder / "wide.ply", wide, "+y", "-z", 1.0)
    write_head(folder / "ears.glb", ears, "+y", "+z", 1.0)
    write_head(folder / "ears.usda", ears, "+z", "-y", 0.01)
    return folder


def _head_in_file(folder: Path, name: str) -> trimesh.Trimesh:
    """The head as its file holds it (a USD's points moved by its prims' transforms, in its
    own units and axes), read without hairgen."""
    path = folder / HEADS[name][0]
    if path.suffix == ".usda":
        from pxr import Usd, UsdGeom

        stage = Usd.Stage.Open(str(path))
        cache = UsdGeom.XformCache()
        parts, faces, base = [], [], 0
        for prim in stage.Traverse():
            if prim.IsA(UsdGeom.Mesh):
                mesh = UsdGeom.Mesh(prim)
                m = np.array(cache.GetLocalToWorldTransform(prim))  # row vectors
                p = np.asarray(mesh.GetPointsAttr().Get(), np.float64)
                parts.append(p @ m[:3, :3] + m[3, :3])
                faces.append(np.asarray(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
                             + base)
                base += len(p)
        return trimesh.Trimesh(np.concatenate(parts), np.concatenate(faces), process=True)
    return trimesh.load_scene(path, process=False).to_mesh()


def _crossings(a: trimesh.Trimesh, b: trimesh.Trimesh) -> int:
    """Edges of `a` that pass through a face of `b`: rays along each edge, hit before its end."""
    edges = a.edges_unique
    start, end = a.vertices[edges[:, 0]], a.vertices[edges[:, 1]]
    length = np.linalg.norm(end - start, axis=1)
    where, ray, _ = b.ray.intersects_location(start, (end - start) / length[:, None],
                                              multiple_hits=False)
    hit = np.linalg.norm(where - start[ray], axis=1) < length[ray] * (1 - 1e-9)
    return int(hit.sum())


@pytest.mark.parametrize("look", LOOKS)
@pytest.mark.parametrize("name", HEADS)
def test_every_guarantee_holds_measured_independently(heads, tmp_path, name, look):
    file, section, metre, up = HEADS[name]
    head_key = section.replace("{", f"{{mesh: {heads / file}, ", 1).replace(", }", "}")
    cfg = load_config(CONFIGS / f"{look}.yaml", [*SMALL, f"name={look}", f"head={head_key}"])
    result = hairgen.build(cfg, tmp_path / "out", preview=False)
    hair = trimesh.load(result.folder / f"{look}.obj", process=False, force="mesh")
    head = _head_in_file(heads, name)
    hv, hf = np.asarray(head.vertices, np.float64), np.asarray(head.faces, np.int64)
    points = np.asarray(hair.vertices, np.float64)
    # hair vertices inside: 0 (a closed head by rays, and any head by its winding number)
    winding = igl.winding_number(hv, hf, points)
    assert int((winding >= 0.5).sum()) == 0
    if head.is_watertight:
        assert int(head.contains(points).sum()) == 0
    # hair faces crossing head faces: 0, from either side
    assert _crossings(hair, head) == 0
    assert _crossings(head, hair) == 0
    # the least gap at least the clearance, vertex to face both ways
    to_head = np.sqrt(igl.point_mesh_squared_distance(points, hv, hf)[0])
    to_hair = np.sqrt(igl.point_mesh_squared_distance(hv, points, np.asarray(hair.faces))[0])
    assert min(to_head.min(), to_hair.min()) >= CLEARANCE * metre * (1 - 1e-6)
    # the frame: the OBJ in the head file's axes and units, its top off the crown by the gap
    crown = hv[np.argmax(hv[:, up])]
    assert 0.005 * metre < points[:, up].max() - crown[up] < 0.05 * metre
    across = [k for k in range(3) if k != up]
    assert np.all(points.min(axis=0)[across] < crown[across])
    assert np.all(crown[across] < points.max(axis=0)[across])
