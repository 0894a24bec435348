"""hairgen/head/fit.py and the package's fit_head: the cap's half-ellipsoid fitted to a head's
scalp, the rim at the skull's widest section (SPEC §11). Distances are measured with libigl's
closest points, apart from the fit's own algebra."""

from __future__ import annotations

import igl
import numpy as np
import pytest
import trimesh

from hairgen.config import Config, Head
from hairgen.errors import ConfigError
from hairgen.head import fit_cap, fit_head, fitted_shape, read_head
from tests.helpers import ROOT
from tests.helpers.heads import bust, write_head

HEAD_A = ROOT / "configs/heads/head-a.obj"


@pytest.fixture(scope="module")
def head_a():
    return read_head(HEAD_A)


def _cap_points(centre, axes, n=60):
    """Points of the half-ellipsoid above its rim (SPEC §1's cap(u, v), v in (0, 1])."""
    u, v = np.meshgrid(np.linspace(0, 1, 2 * n, endpoint=False), np.linspace(0.02, 1, n))
    s = np.sin(np.pi * v / 2)
    p = np.stack([axes[0] * s * np.cos(2 * np.pi * u), axes[1] * s * np.sin(2 * np.pi * u),
                  axes[2] * np.cos(np.pi * v / 2)], axis=-1).reshape(-1, 3)
    return p + centre


def _widths(vertices, top, bottom, step=0.005):
    """(band tops, x extents) of the head's horizontal bands `step` high from top to bottom."""
    tops = np.arange(top, bottom, -step)
    out = []
    for z in tops:
        band = vertices[(vertices[:, 2] <= z) & (vertices[:, 2] > z - step), 0]
        out.append(np.ptp(band) if len(band) else 0.0)
    return tops, np.array(out)


def test_head_a_gets_a_human_skull(head_a):
    cap = fit_cap(head_a)
    A, B, C = cap.axes
    assert 0.13 < 2 * A < 0.18 and 0.17 < 2 * B < 0.24 and 0.07 < C < 0.12
    assert 0.07 < cap.radius < 0.12
    assert cap.width == pytest.approx(A / cap.radius) and cap.radius ** 3 == pytest.approx(
        A * B * C)
    assert abs(cap.centre[0]) < 0.005  # head-a is symmetric about x = 0


def test_the_fitted_cap_lies_on_head_a_s_scalp(head_a):
    cap = fit_cap(head_a)
    gap = np.sqrt(igl.point_mesh_squared_distance(_cap_points(cap.centre, cap.axes),
                                                  head_a.vertices, head_a.faces)[0])
    assert np.median(gap) < 0.002 and np.percentile(gap, 90) < 0.004 and gap.max() < 0.01


def test_head_a_s_rim_is_at_its_widest_section_above_it(head_a):
    cap = fit_cap(head_a)
    crown = head_a.vertices[:, 2].max()
    assert cap.widest == cap.centre[2]
    tops, widths = _widths(head_a.vertices, crown, cap.widest - 0.0025)
    # no band of the skull above the rim is wider than the band the rim passes through
    assert widths[-1] >= 0.98 * widths.max()
    assert 0.06 < crown - cap.widest < 0.11


@pytest.mark.parametrize("kw", [{}, {"ears": 0.02}, {"axes": (0.2, 0.12, 0.12)}],
                         ids=["bust", "ears", "wide"])
def test_a_made_skull_is_found_where_it_is(tmp_path, kw):
    made = bust(**kw)
    head = read_head(write_head(tmp_path / "bust.obj", made))
    cap = fit_cap(head)
    # a ring of the made bust is a polygon inscribed in its ellipse: within 0.3% of it
    assert cap.axes == pytest.approx(made.axes, rel=3e-3)
    assert cap.centre == pytest.approx(made.centre, abs=1e-3)
    assert cap.widest == pytest.approx(made.centre[2], abs=1e-3)


def test_rim_moves_the_cap_s_centre_up_and_refits_above_it(head_a):
    low, high = fit_cap(head_a), fit_cap(head_a, rim=0.02)
    assert high.widest == low.widest
    assert high.centre[2] == pytest.approx(low.widest + 0.02)
    assert high.axes[2] < low.axes[2] and high.scalp < low.scalp


def test_a_rim_above_the_crown_is_refused(head_a):
    with pytest.raises(ConfigError, match=r"^head\.rim: expected a rim below the crown, found "
                                          r"it \+0\.\d+ m from it$"):
        fit_cap(head_a, rim=0.2)


def test_fit_head_gives_the_design_frame_and_the_way_back_to_the_file():
    fit = fit_head(Head(mesh="head-a.obj"), HEAD_A.parent)
    raw = trimesh.load(HEAD_A, force="mesh", process=False).vertices
    back = np.c_[fit.vertices, np.ones(len(fit.vertices))] @ fit.to_file.T
    assert back[:, 3] == pytest.approx(1.0)
    assert np.abs(np.sort(back[:, :3], axis=0) - np.sort(raw, axis=0)).max() < 1e-9
    # the cap's centre is the design frame's origin; its top the crown, up the file's +y
    assert fit.vertices[:, 2].max() == pytest.approx(fit.cap.axes[2], abs=0.01)
    assert fit.to_file[:3, :3] @ [0, 0, 1] == pytest.approx([0, 100, 0])
    assert fit.to_file[:3, :3] @ [0, -1, 0] == pytest.approx([0, 0, 100])  # the face: +z


def test_fitted_shape_replaces_r_and_the_cap_only(head_a):
    fit = fit_head(Head(mesh="head-a.obj"), HEAD_A.parent)
    shape = fitted_shape(Config().shape, fit)
    assert shape.radius == fit.cap.radius and shape.height == Config().shape.height
    assert (shape.cap.width, shape.cap.depth, shape.cap.height) == (
        fit.cap.width, fit.cap.depth, fit.cap.height)
    assert shape.back == Config().shape.back


def test_a_head_whose_top_is_no_dome_is_refused(tmp_path):
    # a saddle, z = (x² - y²)/2 over [-1, 1]², high enough to pass for a crown but no ellipsoid
    x, y = (g.ravel() for g in np.meshgrid(np.linspace(-1, 1, 21), np.linspace(-1, 1, 21)))
    faces = [(i * 21 + j, i * 21 + j + 1, i * 21 + j + 21) for i in range(20) for j in range(20)]
    saddle = trimesh.Trimesh(np.c_[x * 0.1, y * 0.1, (x ** 2 - y ** 2) * 0.05], faces,
                             process=False)
    saddle.export(tmp_path / "saddle.ply")
    with pytest.raises(ConfigError) as caught:
        fit_cap(read_head(tmp_path / "saddle.ply", up="+z"))
    assert str(caught.value) == ("head.mesh: expected a head whose top is a dome (its crown "
                                 "along up), found no ellipsoid fits it")
