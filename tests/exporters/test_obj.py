"""SPEC §6 OBJ + MTL: welded positions, vt split only at UV seams, the plastic material."""

import re

import numpy as np
import trimesh

from hairgen.config import Material
from hairgen.exporters import obj
from hairgen.material import plastic
from hairgen.mesh import Mesh, to_export_frame
from tests.helpers.meshes import welded


def _with_seam_uv(mesh: Mesh) -> Mesh:
    """Face-varying UVs from (u, v) with the meridian cut: corners past the seam get U + 1."""
    u = mesh.u[mesh.faces]
    u = np.where(u.max(axis=1, keepdims=True) - u > 0.5, u + 1, u) * 0.999
    v = np.where(mesh.part == 0, 0.4 * mesh.v, 0.4 + 0.6 * mesh.v)[mesh.faces]
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    keys, inverse = np.unique(np.round(uv, 9), axis=0, return_inverse=True)
    return mesh.replace(uv=keys, uv_faces=inverse.reshape(-1, 3))


def _encoded(cfg, name="test-hair"):
    mesh, *_ = welded(cfg)
    mesh = to_export_frame(_with_seam_uv(mesh))
    return mesh, obj.encode(mesh, plastic(cfg.material), name)


def test_obj_structure_and_counts(wavy_config):
    mesh, files = _encoded(wavy_config)
    assert set(files) == {"test-hair.obj", "test-hair.mtl"}
    text = files["test-hair.obj"].decode()
    lines = text.splitlines()
    assert "o test-hair" in lines and "mtllib test-hair.mtl" in lines
    assert sum(line.startswith("v ") for line in lines) == len(mesh.vertices)
    assert sum(line.startswith("vn ") for line in lines) == len(mesh.vertices)
    assert sum(line.startswith("vt ") for line in lines) == len(mesh.uv)
    faces = [line for line in lines if line.startswith("f ")]
    assert len(faces) == len(mesh.faces)
    assert all(re.fullmatch(r"f( \d+/\d+/\d+){3}", f) for f in faces)
    assert len(mesh.uv) > len(mesh.vertices)  # vt splits at the seam, v does not


def test_round_trip_through_trimesh(wavy_config, tmp_path):
    mesh, files = _encoded(wavy_config)
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    loaded = trimesh.load(tmp_path / "test-hair.obj", process=False)
    # trimesh splits vertices by (v, vt) pair, so compare the geometry it describes
    np.testing.assert_allclose(loaded.bounds, [mesh.vertices.min(0), mesh.vertices.max(0)],
                               atol=1e-6)
    assert len(loaded.faces) == len(mesh.faces)
    corners = loaded.vertices[loaded.faces]
    np.testing.assert_allclose(corners, mesh.vertices[mesh.faces], atol=1e-6)
    np.testing.assert_allclose(loaded.visual.uv[loaded.faces], mesh.uv[mesh.uv_faces], atol=1e-6)
    n = np.asarray(loaded.vertex_normals)[loaded.faces]
    np.testing.assert_allclose(n, mesh.normals[mesh.faces], atol=1e-5)


def test_mtl_carries_the_plastic():
    p = plastic(Material(color=(0.4, 0.2, 0.1), roughness=0.1, specular=0.5, diffuse=0.5,
                         ambient=1.0))
    text = obj.mtl(p, "x")
    assert "newmtl x" in text
    assert "Ka 0.400000 0.200000 0.100000" in text  # Ka·Cs with Ka = 1
    assert "Kd 0.200000 0.100000 0.050000" in text  # Kd·Cs with Kd = 0.5
    assert "Ks 0.500000 0.500000 0.500000" in text  # Ks·white
    assert "Ns 10.000000" in text  # 1/roughness


def test_obj_is_byte_identical_and_has_no_paths_or_times(wavy_config):
    _, a = _encoded(wavy_config)
    _, b = _encoded(wavy_config)
    assert a == b
    text = a["test-hair.obj"].decode()
    assert "/work" not in text and "/tmp" not in text
    assert not re.search(r"\d{4}-\d{2}-\d{2}|\d\d:\d\d", text)


def test_fixed_point_text_is_what_python_formats(rng):
    values = np.concatenate([rng.normal(size=(3000, 3)) * [0.3, 3.0, 300.0],
                             [[0.0, -0.0, -4e-7], [1e-6, -1e-6, 999.9999996]]])
    text = obj._text("v", values).decode()
    expected = ("v %.6f %.6f %.6f\n" * len(values)) % tuple(values.ravel().tolist())
    ours, theirs = text.splitlines(), expected.splitlines()
    assert len(ours) == len(values)
    differ = [(a, b) for a, b in zip(ours, theirs) if a != b]
    # only a signed zero differs (Python writes -0.000000; we write no sign on a zero)
    assert differ == [("v 0.000000 0.000000 0.000000", "v 0.000000 -0.000000 -0.000000")]
    parsed = np.array([[float(x) for x in line.split()[1:]] for line in ours])
    assert np.all(np.abs(parsed - values) <= 5e-7 + 1e-12 * np.abs(values))
