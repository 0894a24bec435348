"""hairgen/uv/atlas.py against SPEC §5: xatlas UVs on a noisy mesh (few charts, in range, not
overlapping, padded), strand tangents, determinism, the isolation of its worker (a crash or a
hang is a build error) and the undisplaced shell it sees on the widened shapes."""

from __future__ import annotations

import numpy as np
import pytest

from hairgen import surfaces, uv
from hairgen.config import UV, Config
from hairgen.errors import BuildError
from hairgen.mesh import CAP, is_disk, topology
from hairgen.uv import atlas
from tests.helpers.charts import ELLIPTIC, WAVY, build, chart_of_face, max_coverage, signed_areas

pytestmark = pytest.mark.subprocess  # xatlas runs in a child process of its own


@pytest.fixture(scope="module")
def noisy_xatlas():
    cfg, mesh = build(64, 16, 32, displacement={**WAVY, "noise": {"amp": 0.5, "freq": 8.0}})
    out, report = uv.unwrap(mesh, UV(method="xatlas"), cfg.shape)
    return cfg, mesh, out, report


def segment_distance(p, a, b):
    """Distances from points p (n, 2) to segments a-b (m, 2) each: (n, m)."""
    d = b - a
    t = np.clip(np.einsum("nmk,mk->nm", p[:, None] - a[None], d) / np.sum(d * d, axis=1), 0, 1)
    closest = a[None] + t[..., None] * d[None]
    return np.linalg.norm(p[:, None] - closest, axis=2)


def test_xatlas_few_charts_on_a_noisy_mesh(noisy_xatlas):
    _, mesh, out, report = noisy_xatlas
    labels = chart_of_face(out.uv_faces, len(out.uv))
    assert report["charts"] == labels.max() + 1
    assert 1 <= report["charts"] <= 20
    for name in ("vertices", "faces", "part", "u", "v"):
        assert np.array_equal(getattr(out, name), getattr(mesh, name)), name
    assert is_disk(topology(out))


def test_xatlas_in_range_not_overlapping(noisy_xatlas):
    _, _, out, report = noisy_xatlas
    assert report["uv_in_range"] and out.uv.min() >= 0 and out.uv.max() <= 1
    labels = chart_of_face(out.uv_faces, len(out.uv))
    area = signed_areas(out.uv, out.uv_faces)
    for chart in range(labels.max() + 1):
        assert np.all(area[labels == chart] > 0)  # every chart unflipped (and not mirrored)
    assert max_coverage(out.uv, out.uv_faces)[0] == 1  # nor overlapping another chart


def test_xatlas_padding(noisy_xatlas):
    """Brute force: every chart stays `padding` texels from the border and from every other
    chart (vertex-to-boundary-edge distances, both ways)."""
    cfg, _, out, report = noisy_xatlas
    res, pad = cfg.uv.resolution, cfg.uv.padding
    assert out.uv.min() * res >= pad - 1e-6 and (1 - out.uv.max()) * res >= pad - 1e-6
    labels = chart_of_face(out.uv_faces, len(out.uv))
    edges = np.sort(np.concatenate([out.uv_faces[:, [0, 1]], out.uv_faces[:, [1, 2]],
                                    out.uv_faces[:, [2, 0]]]), axis=1)
    edge_chart = np.repeat(labels[None], 3, axis=0).ravel()
    unique, first, counts = np.unique(edges, axis=0, return_index=True, return_counts=True)
    boundary, boundary_chart = unique[counts == 1], edge_chart[first[counts == 1]]
    gap = np.inf
    for chart in range(labels.max() + 1):
        mine = np.unique(boundary[boundary_chart == chart])
        theirs = boundary[boundary_chart != chart]
        if len(theirs):
            d = segment_distance(out.uv[mine], out.uv[theirs[:, 0]], out.uv[theirs[:, 1]])
            gap = min(gap, d.min() * res)
    assert gap >= pad - 1e-6
    assert report["padding_texels_min"] == pytest.approx(
        min(gap, out.uv.min() * res, (1 - out.uv.max()) * res), abs=1e-3)


def test_the_padding_is_the_same_by_every_pair_and_by_k_d_trees(noisy_xatlas, monkeypatch):
    """The gap between charts is taken over every (boundary vertex, boundary edge) pair where
    they are few (the flow layout's), else searched by k-d trees: both give the same value."""
    from hairgen.uv import stats

    cfg, _, out, _ = noisy_xatlas
    labels, charts = stats.uv_charts(out.uv_faces, len(out.uv))
    assert charts > 1
    uv_ = 0.25 + 0.5 * out.uv  # a quarter of the square from the border: the gap is the charts'
    every = stats.padding_texels(uv_, out.uv_faces, labels, charts, 1024)
    monkeypatch.setattr(stats, "BRUTE_FORCE_PAIRS", 0)
    searched = stats.padding_texels(uv_, out.uv_faces, labels, charts, 1024)
    assert every == searched < 0.25 * 1024


def test_xatlas_tangents_are_the_strands(noisy_xatlas):
    _, mesh, out, _ = noisy_xatlas
    assert np.all(np.isfinite(out.tangents))
    assert np.abs(np.sum(out.tangents * out.normals, axis=1)).max() < 1e-12
    flow, _ = uv.unwrap(mesh, UV(), Config().shape)
    assert np.array_equal(flow.tangents, out.tangents)  # the same strands whatever the UVs


def test_xatlas_is_deterministic(noisy_xatlas):
    cfg, mesh, out, _ = noisy_xatlas
    again, _ = uv.unwrap(mesh, UV(method="xatlas"), cfg.shape)
    assert np.array_equal(again.uv, out.uv) and np.array_equal(again.uv_faces, out.uv_faces)


def test_xatlas_crash_is_a_build_error(wavy, monkeypatch):
    """The worker really dies of SIGSEGV (the documented test hook); this interpreter lives on."""
    cfg, mesh, _, _ = wavy
    monkeypatch.setenv(atlas.XATLAS_FAULT_ENV, "segv")
    with pytest.raises(BuildError, match=r"uv: xatlas crashed \(signal 11, SIGSEGV\)"):
        uv.unwrap(mesh, UV(method="xatlas"), cfg.shape)
    monkeypatch.delenv(atlas.XATLAS_FAULT_ENV)
    # (reaching here is the "lives on": the same interpreter then runs xatlas normally)
    out, report = uv.unwrap(mesh, UV(method="xatlas"), cfg.shape)
    assert report["uv_in_range"]


def test_xatlas_hang_is_a_build_error(wavy, monkeypatch):
    cfg, mesh, _, _ = wavy
    monkeypatch.setenv(atlas.XATLAS_FAULT_ENV, "hang")
    with pytest.raises(BuildError, match=r"uv: xatlas timed out after 1.5 s"):
        uv.unwrap(mesh, UV(method="xatlas"), cfg.shape, timeout_s=1.5)


@pytest.mark.parametrize("name", ELLIPTIC)
def test_xatlas_base_shape_is_the_widened_shell(name):
    """xatlas sees the undisplaced shell of SPEC §1's widened shapes: its points stay where
    they are, a displaced mesh's land on the ellipsoid (x/A)² + (y/B)² + (z/C)² = 1 and on the
    back's ellipse of their height, at the closest point, and the atlas has few charts,
    unflipped and not overlapping (the rays from the centre and the axis are off the normal
    there: projected along them, the narrowed shell's atlas overlapped)."""
    cfg, flat = build(64, 16, 32, displacement={"alpha": 0.0}, shape=ELLIPTIC[name])
    np.testing.assert_allclose(atlas.base_positions(flat, cfg.shape), flat.vertices, atol=1e-15)
    cfg, mesh = build(64, 16, 32, displacement={**WAVY, "noise": {"amp": 0.5, "freq": 8.0}},
                      shape=ELLIPTIC[name])
    base = atlas.base_positions(mesh, cfg.shape)
    s = cfg.shape
    a, b, c = (np.array([s.cap.width, s.cap.depth, s.cap.height]) * s.radius)
    on_cap = mesh.part == CAP
    np.testing.assert_allclose(np.sum((base[on_cap] / [a, b, c]) ** 2, axis=1), 1, atol=1e-12)
    z = np.clip(-base[~on_cap, 2] / s.height, 0, 1)
    r = 1 + (s.back.tip_scale - 1) * (3 * z**2 - 2 * z**3)
    np.testing.assert_allclose(np.hypot(base[~on_cap, 0] / (a * r), base[~on_cap, 1] / (b * r)),
                               1, atol=1e-12)
    # the closest points: the displacement left is along the shell's normal there
    u = np.arctan2(base[:, 1] / b, base[:, 0] / a) / (2 * np.pi)
    height = np.arccos(np.clip(base[:, 2] / c, -1, 1)) * 2 / np.pi  # the cap's v
    normal = np.where(on_cap[:, None], surfaces.cap_of(s, u, height).N,
                      surfaces.back_of(s, u, np.clip(-base[:, 2] / s.height, 0, 1)).N)
    off = mesh.vertices - base
    assert np.abs(np.cross(off, normal)).max() < 1e-8 * s.radius
    assert np.abs(off).max() > 1e-3  # the mesh was displaced
    out, report = uv.unwrap(mesh, UV(method="xatlas"), cfg.shape)
    assert 1 <= report["charts"] <= 20 and report["flipped_faces"] == 0
    assert max_coverage(out.uv, out.uv_faces)[0] == 1
