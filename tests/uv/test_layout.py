"""hairgen/uv/layout.py against SPEC §5: the packed layout, two charts that use more of the
square, on the base shell and on decimated shells of the shipped looks."""

from __future__ import annotations

import numpy as np
import pytest

from hairgen import decimate, displace, surfaces, uv, weld
from hairgen.config import UV, load_config
from hairgen.mesh import CAP
from hairgen.pipeline import stage_rng
from tests.helpers import CONFIGS
from tests.helpers.charts import SMALL, build, chart_of_face, max_coverage, signed_areas, strand


PACKED = UV(layout="packed")


def chart_place(lay, U, s, second):
    """uv of chart points by the manifest's layout report: the first chart's mapping, the
    second chart's offset where `second`."""
    x = lay["u_min"] + (lay["u_max"] - lay["u_min"]) * U
    y = lay["tip_v"] + (lay["root_v"] - lay["tip_v"]) * (1.0 - s)
    uv = np.stack([x, y], axis=1)
    uv[second] += lay["second_chart"]["offset"]
    return uv


@pytest.fixture(scope="module")
def packed_grid():
    """The default shape's undecimated shell, packed."""
    cfg, mesh = build(96, 24, 32)
    out, report = uv.unwrap(mesh, PACKED, cfg.shape)
    return cfg, mesh, out, report


def test_packed_is_two_charts_in_range_apart_and_not_overlapping(packed_grid):
    cfg, mesh, out, report = packed_grid
    assert report["charts"] == 2 and chart_of_face(out.uv_faces, len(out.uv)).max() == 1
    assert np.all(signed_areas(out.uv, out.uv_faces) > 0)
    assert max_coverage(out.uv, out.uv_faces)[0] == 1
    margin = PACKED.padding / PACKED.resolution
    assert out.uv.min() >= margin - 1e-12 and out.uv.max() <= 1 - margin + 1e-12
    assert report["padding_texels_min"] >= PACKED.padding - 1e-6
    assert report["layout"]["kind"] == "packed"


def test_packed_uses_most_of_the_square_with_the_strands_vertical_and_texels_square(
        packed_grid):
    """One scale for U and V and both charts (square texels), x a function of the azimuth
    alone (vertical strands), and on the default shape at least 80 % of the square (the
    l-shape: under 50 %): every corner where the layout report says its (u, s) goes."""
    cfg, mesh, out, report = packed_grid
    assert report["uv_utilization"] >= 0.8
    assert uv.unwrap(mesh, cfg.uv, cfg.shape)[1]["uv_utilization"] < 0.5
    lay = report["layout"]
    k = (lay["u_max"] - lay["u_min"]) / surfaces.rim_length(cfg.shape)
    assert (lay["root_v"] - lay["tip_v"]) / surfaces.mean_strand_length(cfg.shape) == \
        pytest.approx(k, rel=1e-12)
    U = surfaces.rim_coordinate(mesh.u, cfg.shape)[out.faces]
    s = strand(mesh, cfg)[out.faces]
    got = out.uv[out.uv_faces]
    pole = (mesh.part == CAP)[out.faces] & (mesh.v[out.faces] == 0)
    best = np.full(pole.shape, np.inf)
    for turn in (-1.0, 0.0, 1.0):
        for second in (False, True):
            want = chart_place(lay, (U + turn).ravel(), s.ravel(),
                               np.full(U.size, second)).reshape(got.shape)
            best = np.minimum(best, np.abs(got - want).max(axis=2))
    assert best[~pole].max() < 1e-12


def test_packed_locate_inverts_place():
    """A baker's inverse (FlowLayout.locate) of the placement, both charts."""
    from hairgen.uv.layout import FlowLayout

    lay = FlowLayout("packed", 1.9, 0.35, 0.05, 0.6, 0.45, "left", (0.5, 0.75), (True, False),
                     -0.4, -0.33, (0.48, 0.76, 0.0, 0.35))
    rng = np.random.default_rng(2)
    U1, s1 = rng.uniform(-0.2, 0.5, 50), rng.uniform(0.0, 0.3, 50)
    U2, s2 = rng.uniform(0.5, 0.75, 50), rng.uniform(0.0, 0.34, 50)
    U, s = np.r_[U1, U2], np.r_[s1, s2]
    second = np.r_[np.zeros(50, bool), np.ones(50, bool)]
    back_U, back_s, back_second = lay.locate(lay.place(U, s, second))
    assert np.array_equal(back_second, second)
    assert back_U == pytest.approx(U, abs=1e-12) and back_s == pytest.approx(s, abs=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("look,seed", [("default", 3), ("paper-figure3", 1),
                                       ("tight-curls", 4)])
def test_packed_on_decimated_shells(look, seed):
    """Decimated shells (the crown's wide fan triangles across the cuts): two charts, no
    triangle flipped, no point covered twice, the padding kept, more of the square than the
    l-shape."""
    cfg = load_config(CONFIGS / f"{look}.yaml", [f"seed={seed}", *SMALL])
    grid = surfaces.sample(cfg.shape, cfg.sampling)
    field = displace.displace(grid, cfg.displacement, stage_rng(seed, "displace"))
    mesh, _ = weld.weld(grid, field, cfg.seam)
    mesh, _ = decimate.decimate(mesh, cfg.decimate, cfg.shape, stage_rng(seed, "decimate"))
    out, report = uv.unwrap(mesh, PACKED, cfg.shape)
    assert report["charts"] == 2 and report["flipped_faces"] == 0
    assert np.all(signed_areas(out.uv, out.uv_faces) > 0)
    assert max_coverage(out.uv, out.uv_faces)[0] == 1
    assert report["padding_texels_min"] >= PACKED.padding - 1e-6
    l_shape = uv.unwrap(mesh, cfg.uv, cfg.shape)[1]
    assert report["uv_utilization"] > 1.3 * l_shape["uv_utilization"]
