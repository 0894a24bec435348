"""hairgen/head/read.py and usd.py: a head file in any format, frame and unit reads to the same
head in the design frame (SPEC §11), and every bad head is refused in its one line."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from hairgen.errors import ConfigError
from hairgen.head import read_head
from tests.helpers import ROOT
from tests.helpers.heads import BAD, bad_head, bust, flat_head, write_head

HEAD_A = ROOT / "configs/heads/head-a.obj"

# (file, up, forward, metres per unit): the config's axes are given where the file says none
FILES = [
    ("bust.obj", "+y", "+z", 1.0),
    ("bust-mm.obj", "+y", "+z", 0.001),
    ("bust-z-up.ply", "+z", "-y", 0.001),
    ("bust-facing-minus-z.stl", "+y", "-z", 1.0),
    ("bust.glb", "+y", "+z", 1.0),
    ("bust-z-up.usda", "+z", "-y", 0.001),
    ("bust.usdc", "+y", "+z", 0.01),
]


@pytest.fixture(scope="module")
def made():
    return bust(ears=0.02)


def _same_points(a: np.ndarray, b: np.ndarray) -> float:
    """The largest distance from a point of either set to the nearest of the other."""
    return max(cKDTree(b).query(a)[0].max(), cKDTree(a).query(b)[0].max())


@pytest.mark.parametrize("name, up, forward, metres", FILES, ids=[f[0] for f in FILES])
def test_every_format_and_frame_reads_to_the_same_design_frame_head(tmp_path, made, name, up,
                                                                    forward, metres):
    path = write_head(tmp_path / name, made, up, forward, metres)
    usd = path.suffix.startswith(".usd")
    # USD says its own up axis; a Z-up head faces -y unless told otherwise
    head = read_head(path, up=None if usd else up, forward=None if up == "+z" else forward)
    assert (head.up, head.forward) == (up, forward)
    assert head.metres_per_unit == pytest.approx(metres)
    assert _same_points(head.vertices, made.vertices) < 1e-6
    assert len(head.faces) == len(made.faces)
    tri = trimesh.Trimesh(head.vertices, head.faces)
    assert tri.volume == pytest.approx(trimesh.Trimesh(made.vertices, made.faces).volume,
                                       rel=1e-4)


@pytest.mark.parametrize("name, metres, units", [("bust.obj", 1.0, "m"),
                                                 ("bust-mm.ply", 0.001, "mm"),
                                                 ("bust-cm.stl", 0.01, "cm")])
def test_units_are_inferred_from_the_skull_s_width(tmp_path, made, name, metres, units):
    head = read_head(write_head(tmp_path / name, made, metres_per_unit=metres))
    assert (head.units, head.inferred, head.metres_per_unit) == (units, True, metres)


def test_head_a_is_in_centimetres_with_y_up_and_the_face_toward_plus_z():
    head = read_head(HEAD_A)
    assert (head.units, head.inferred, head.up, head.forward) == ("cm", True, "+y", "+z")
    raw = trimesh.load(HEAD_A, force="mesh", process=False)
    # design frame: z up (the file's y), the face down -y (the file's +z), metres
    assert head.vertices[:, 2].max() == pytest.approx(raw.vertices[:, 1].max() / 100)
    assert head.vertices[:, 1].min() == pytest.approx(-raw.vertices[:, 2].max() / 100)
    assert _same_points(head.vertices, raw.vertices[:, [0, 2, 1]] * [0.01, -0.01, 0.01]) < 1e-9


def test_given_units_win_over_the_inferred_and_the_file_s_own(tmp_path, made):
    usd = write_head(tmp_path / "b.usda", made, "+z", "-y", 0.001)
    head = read_head(usd, units="mm")
    assert (head.units, head.inferred) == ("mm", False)
    glb = read_head(write_head(tmp_path / "b.glb", made))
    assert (glb.units, glb.inferred, glb.metres_per_unit) == ("m", False, 1.0)


def test_a_usd_stage_without_metres_per_unit_has_them_inferred(tmp_path, made):
    path = write_head(tmp_path / "b.usda", made, "+y", "+z", 0.001, usd_metres=False)
    head = read_head(path)
    assert (head.units, head.inferred) == ("mm", True)


@pytest.mark.parametrize("name, text, message", [pytest.param(n, t, m, id=i)
                                                 for i, n, t, m in BAD])
def test_a_bad_head_is_refused_in_one_line(tmp_path, name, text, message):
    with pytest.raises(ConfigError) as caught:
        read_head(bad_head(tmp_path, name, text))
    assert str(caught.value) == "head." + message.format(dir=tmp_path)


def test_a_directory_is_no_head(tmp_path):
    with pytest.raises(ConfigError, match=r"^head\.mesh: expected a head mesh file, found a "
                                          r"directory "):
        read_head(tmp_path)


def test_a_point_cloud_is_no_head(tmp_path):
    trimesh.PointCloud(np.random.default_rng(1).random((50, 3))).export(tmp_path / "cloud.ply")
    with pytest.raises(ConfigError) as caught:
        read_head(tmp_path / "cloud.ply")
    assert str(caught.value) == "head.mesh: expected a mesh with faces, found a point cloud"


def test_a_flat_mesh_has_no_crown(tmp_path):
    flat_head().export(tmp_path / "flat.stl")
    with pytest.raises(ConfigError) as caught:
        read_head(tmp_path / "flat.stl")
    assert str(caught.value) == ("head.mesh: expected a head with a crown along up (+y), found "
                                 "a mesh 0 high and 0.2 across")


@pytest.mark.parametrize("metres, units, message", [
    (1e-5, "auto", "head.units: expected a head 0.05-1 m wide in m, cm or mm, found one 1.41e+04 "
                   "units wide (set head.units)"),
    (1.0, "mm", "head.units: expected a head 0.05-1 m wide, found one 0.000141 m wide at 0.001 m "
                "per unit"),
    (0.01, "m", "head.units: expected a head 0.05-1 m wide, found one 14.1 m wide at 1 m per "
                "unit"),
])
def test_an_absurd_size_is_refused_naming_the_units(tmp_path, made, metres, units, message):
    path = write_head(tmp_path / "b.obj", made, metres_per_unit=metres)
    with pytest.raises(ConfigError) as caught:
        read_head(path, units=units)
    assert str(caught.value) == message


def test_the_file_s_up_must_lie_across_the_given_forward(tmp_path, made):
    path = write_head(tmp_path / "b.usda", made, "+z", "-y", 0.001)
    with pytest.raises(ConfigError) as caught:
        read_head(path, forward="-z")
    assert str(caught.value) == ("head.forward: expected an axis across the file's up (+z), "
                                 "found -z")
