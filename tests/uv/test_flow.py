"""hairgen/uv/flow.py against SPEC §5: flow UVs, strand tangents and the report, on the paper's
shapes, decimated shells and the widened shapes (xatlas: test_atlas.py; packed: test_layout.py).

Meshes are built by the real stages (surfaces.sample -> displace.displace -> weld.weld) at a few
hundred to a few thousand faces. The checks are independent of the code under test: chart counts
by a union-find written here, overlap by point sampling the UV triangles, gaps by brute force.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hairgen import decimate, displace, surfaces, uv, weld
from hairgen.config import UV, load_config
from hairgen.errors import BuildError
from hairgen.mesh import CAP, is_disk, topology
from hairgen.pipeline import stage_rng
from hairgen.uv import atlas, flow_extent
from tests.helpers import CONFIGS
from tests.helpers.charts import (ELLIPTIC, SMALL, WAVY, assert_one_clean_chart, bad_transfer,
                                  build, chart_of_face, column, corners_off_the_layout,
                                  folded_in_parameters, max_coverage, outline_vertices,
                                  signed_areas, strand, winding_faces)


@pytest.fixture(scope="module")
def smooth():
    """No displacement at all (alpha 0): the mesh is the sampled base shell."""
    cfg, mesh = build(displacement={"alpha": 0.0})
    out, report = uv.unwrap(mesh, cfg.uv, cfg.shape)
    return cfg, mesh, out, report


# --- independent helpers --------------------------------------------------------------------


def vertex_uv(out):
    """One uv per vertex (the first corner that uses it) — exact off the seams."""
    table = np.full((len(out.vertices), 2), np.nan)
    table[out.faces.ravel()[::-1]] = out.uv[out.uv_faces.ravel()[::-1]]
    return table


# --- flow -----------------------------------------------------------------------------------


def test_flow_keeps_the_welded_mesh(wavy):
    _, mesh, out, _ = wavy
    for name in ("vertices", "faces", "normals", "part", "u", "v"):
        assert np.array_equal(getattr(out, name), getattr(mesh, name)), name
    assert out.uv_faces.shape == mesh.faces.shape
    assert out.uv_faces.min() == 0 and out.uv_faces.max() == len(out.uv) - 1
    assert len(np.unique(out.uv_faces)) == len(out.uv)  # no unused UV vertices
    assert is_disk(topology(out))


def test_flow_in_range_with_padding(wavy):
    cfg, _, out, report = wavy
    margin = cfg.uv.padding / cfg.uv.resolution
    assert out.uv.min() >= margin - 1e-12 and out.uv.max() <= 1 - margin + 1e-12
    assert report["uv_in_range"] is True
    assert report["padding_texels_min"] >= cfg.uv.padding - 1e-9


def test_flow_is_one_chart(wavy):
    _, _, out, report = wavy
    assert chart_of_face(out.uv_faces, len(out.uv)).max() == 0
    assert report["charts"] == 1


def test_flow_no_flips_no_overlap(wavy):
    _, _, out, report = wavy
    area = signed_areas(out.uv, out.uv_faces)
    assert np.all(area > 0)  # every UV triangle counter-clockwise, as its face from outside
    assert report["flipped_faces"] == 0
    deepest, covered = max_coverage(out.uv, out.uv_faces)
    assert deepest == 1
    # the lattice points covered add up to the summed triangle areas: nothing counted twice
    assert covered / 384**2 == pytest.approx(area.sum(), rel=0.03)
    assert report["uv_utilization"] == pytest.approx(area.sum(), abs=1e-6)


def test_flow_v_runs_root_to_tip(wavy):
    """Along every strand edge (same u, one ring apart) V falls as the strand coordinate grows:
    the roots sit at the top of the image (OBJ/USD convention, V up)."""
    cfg, mesh, out, report = wavy
    s = strand(mesh, cfg)
    pole = (mesh.part == CAP) & (mesh.v == 0)
    corners_v = out.uv[out.uv_faces][:, :, 1]
    checked = 0
    for i, j in ((0, 1), (1, 2), (2, 0)):
        a, b = mesh.faces[:, i], mesh.faces[:, j]
        along = (mesh.u[a] == mesh.u[b]) & ~pole[a] & ~pole[b] & (s[a] != s[b])
        rise = np.sign(s[b] - s[a])[along]
        fall = np.sign(corners_v[along, i] - corners_v[along, j])
        assert np.array_equal(rise, fall)
        checked += int(along.sum())
    assert checked > len(mesh.faces) // 2
    # the pole corners are the top row
    assert corners_v[np.isin(mesh.faces, np.flatnonzero(pole))] == pytest.approx(
        report["layout"]["root_v"], abs=1e-12)
    assert out.uv[:, 1].min() == pytest.approx(report["layout"]["tip_v"], abs=1e-12)


def test_flow_u_runs_across_the_strands(wavy):
    """Along every ring edge U grows with the azimuth u, taken the short way round."""
    _, mesh, out, _ = wavy
    corners_u = out.uv[out.uv_faces][:, :, 0]
    checked = 0
    for i, j in ((0, 1), (1, 2), (2, 0)):
        a, b = mesh.faces[:, i], mesh.faces[:, j]
        ring = (mesh.v[a] == mesh.v[b]) & (mesh.part[a] == mesh.part[b]) & (mesh.v[a] > 0)
        du = (mesh.u[b] - mesh.u[a] + 0.5) % 1.0 - 0.5
        assert np.array_equal(np.sign(du[ring]),
                              np.sign(corners_u[ring, j] - corners_u[ring, i]))
        checked += int(ring.sum())
    assert checked > len(mesh.faces) // 2


def test_flow_meridian_faces_are_unwrapped(wavy):
    """Faces across u = 0 take U = 1 on their far side: no face spans the chart."""
    cfg, mesh, out, report = wavy
    corners_u = out.uv[out.uv_faces][:, :, 0]
    span = corners_u.max(axis=1) - corners_u.min(axis=1)
    lay = report["layout"]
    column = (lay["u_max"] - lay["u_min"]) / cfg.sampling.segments
    assert span.max() <= column * (1 + 1e-9)
    fu, fv = mesh.u[mesh.faces], mesh.v[mesh.faces]
    seam = np.any((fu == 0) & (fv > 0), axis=1) & np.any(fu > 0.9, axis=1)
    assert seam.sum() == 2 * cfg.sampling.cap_rings - 1  # the fan face and two per quad row
    far = corners_u[seam][(fu[seam] == 0) & (fv[seam] > 0)]
    assert far == pytest.approx(lay["u_max"], abs=1e-12)


def test_flow_pole_gets_one_uv_per_fan_triangle(wavy):
    cfg, mesh, out, _ = wavy
    fan = np.flatnonzero(np.any(mesh.faces == 0, axis=1))
    assert len(fan) == cfg.sampling.segments
    corner = np.argmax(mesh.faces[fan] == 0, axis=1)
    pole_uv = out.uv_faces[fan, corner]
    assert len(np.unique(pole_uv)) == len(fan)
    others = out.uv[out.uv_faces[fan]]
    mean_u = (others[:, :, 0].sum(axis=1) - out.uv[pole_uv, 0]) / 2
    assert out.uv[pole_uv, 0] == pytest.approx(mean_u, abs=1e-12)


def test_flow_layout_is_hand_computable(smooth):
    """Default shape R = 0.1, H = 0.3: W = 2πR is the longer side; one scale k for U and V."""
    cfg, mesh, out, report = smooth
    r, h, res, pad = cfg.shape.radius, cfg.shape.height, cfg.uv.resolution, cfg.uv.padding
    width, length = 2 * np.pi * r, np.pi * r / 2 + h
    k = (1 - 2 * pad / res) / width
    lay = report["layout"]
    assert lay["u_min"] == pytest.approx(pad / res) and lay["u_max"] == pytest.approx(1 - pad / res)
    assert lay["root_v"] - lay["tip_v"] == pytest.approx(k * length)
    assert lay["root_v"] + lay["tip_v"] == pytest.approx(1.0)  # centred
    table = vertex_uv(out)
    off = mesh.u > 0  # off the cut, every corner of a vertex has the same uv
    expect_u = lay["u_min"] + k * width * mesh.u
    expect_v = lay["tip_v"] + k * length * (1 - strand(mesh, cfg))
    assert table[off, 0] == pytest.approx(expect_u[off], abs=1e-12)
    assert table[off, 1] == pytest.approx(expect_v[off], abs=1e-12)


def test_flow_texel_density_even_along_strands(smooth):
    """On the base shell the V step between rings is proportional to the arc length between
    them (πR/(2C) on the cap, H/B on the back): even texels per metre along every strand."""
    cfg, mesh, out, report = smooth
    r, h = cfg.shape.radius, cfg.shape.height
    c, b = cfg.sampling.cap_rings, cfg.sampling.back_rings
    table = vertex_uv(out)
    column = np.flatnonzero((mesh.u == 0.25) | ((mesh.part == CAP) & (mesh.v == 0)))
    column = column[np.argsort(strand(mesh, cfg)[column])]
    steps = -np.diff(table[column, 1])  # V falls root -> tip
    arcs = np.r_[np.full(c, np.pi * r / (2 * c)), np.full(b, h / b)]
    assert len(steps) == c + b
    density = steps / arcs
    assert density == pytest.approx(np.full_like(density, density[0]), rel=1e-9)
    # the report's along-strand density on the faces (flat faces on the curved cap: within 1 %)
    along = report["texel_density_along_strands"]
    assert along["spread"] < 1.01
    assert along["max"] == pytest.approx(density[0] * cfg.uv.resolution, rel=1e-2)


def test_flow_square_texels_on_the_back(smooth):
    """The back is a developable cylinder: texels there are square (same density across and
    along the strands) — the point of scaling U and V alike."""
    cfg, mesh, out, _ = smooth
    table = vertex_uv(out)
    back = np.flatnonzero(mesh.part == 1)
    rows = back[mesh.v[back] == mesh.v[back].min()]
    rows = rows[np.argsort(mesh.u[rows])]
    across = np.diff(table[rows, 0]) / (2 * np.pi * cfg.shape.radius / cfg.sampling.segments)
    col = back[mesh.u[back] == 0.25]
    col = col[np.argsort(mesh.v[col])]
    along = -np.diff(table[col, 1]) / (cfg.shape.height / cfg.sampling.back_rings)
    assert across == pytest.approx(np.full_like(across, along[0]), rel=1e-9)
    assert along == pytest.approx(np.full_like(along, along[0]), rel=1e-9)


def test_tangents_unit_orthogonal_and_root_to_tip(wavy):
    cfg, mesh, out, _ = wavy
    t, n = out.tangents, out.normals
    assert np.all(np.isfinite(t))
    assert np.linalg.norm(t, axis=1) == pytest.approx(np.ones(len(t)), abs=1e-12)
    assert np.abs(np.sum(t * n, axis=1)).max() < 1e-12
    # along +v: the next vertex down the same strand lies ahead
    s = strand(mesh, cfg)
    key = {(round(u, 12), round(x, 12)): i for i, (u, x) in enumerate(zip(mesh.u, s))}
    levels = np.unique(s)
    ahead = 0
    for i in range(1, len(mesh.vertices)):
        nxt = np.searchsorted(levels, s[i]) + 1
        if nxt < len(levels):
            j = key.get((round(mesh.u[i], 12), round(levels[nxt], 12)))
            if j is not None:
                assert np.dot(t[i], mesh.vertices[j] - mesh.vertices[i]) > 0
                ahead += 1
    assert ahead > len(mesh.vertices) * 0.8
    # the pole, where every direction is a strand: the u = 0 meridian's, +x off its normal
    x = np.array([1.0, 0.0, 0.0]) - n[0, 0] * n[0]
    assert t[0] == pytest.approx(x / np.linalg.norm(x), abs=1e-12)


def test_tangents_follow_the_base_strands_and_the_pole_convention(smooth):
    cfg, mesh, out, _ = smooth
    t = out.tangents
    base = np.where((mesh.part == CAP)[:, None],
                    surfaces.cap(mesh.u, mesh.v, cfg.shape.radius).dPdv,
                    surfaces.back(mesh.u, mesh.v, cfg.shape.radius, cfg.shape.height).dPdv)
    base /= np.linalg.norm(base, axis=1, keepdims=True)
    cos = np.sum(t * base, axis=1)
    assert cos.min() > np.cos(np.radians(8))  # faceted normals tilt them a little
    # the pole: along the u = 0 meridian's strand, +x, orthogonal to its (+z) normal
    assert t[0] == pytest.approx([1.0, 0.0, 0.0], abs=1e-9)


def test_report_numbers(wavy):
    cfg, mesh, out, report = wavy
    q = mesh.vertices[mesh.faces]
    a3 = 0.5 * np.linalg.norm(np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]), axis=1)
    auv = signed_areas(out.uv, out.uv_faces)
    res = cfg.uv.resolution
    assert report["method"] == "flow"
    assert report["texel_density"] == pytest.approx(np.sqrt(auv.sum() * res**2 / a3.sum()),
                                                    rel=1e-6)
    share = np.abs(auv / auv.sum() - a3 / a3.sum()).sum() / 2
    assert report["uv_area_stretch"]["area_distortion"] == pytest.approx(share, abs=1e-6)
    assert report["uv_area_stretch"]["l2"] >= 1.0
    ratio = (auv / a3) / (auv.sum() / a3.sum())
    assert report["uv_area_stretch"]["area_ratio_max"] == pytest.approx(ratio.max(), rel=1e-5)
    assert report["uv_vertices"] == len(out.uv)
    assert json.loads(json.dumps(report)) == report  # plain JSON values for the manifest


def test_l2_stretch_is_one_for_an_isometry():
    """A flat strip mapped by a similarity has Sander's normalised L2 stretch 1 exactly."""
    from hairgen.mesh import Mesh

    xs, ys = np.meshgrid(np.linspace(0, 2, 5), np.linspace(0, 1, 3), indexing="ij")
    verts = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    i = np.arange(4)[:, None] * 3 + np.arange(2)[None, :]
    faces = np.concatenate([np.stack([i, i + 3, i + 1], -1).reshape(-1, 3),
                            np.stack([i + 3, i + 4, i + 1], -1).reshape(-1, 3)])
    mesh = Mesh(vertices=verts, faces=faces, uv=0.1 + 0.4 * verts[:, :2], uv_faces=faces)
    report = uv.uv_report(mesh, 1024, "test")
    assert report["uv_area_stretch"]["l2"] == pytest.approx(1.0, abs=1e-12)
    assert report["uv_area_stretch"]["area_distortion"] == pytest.approx(0.0, abs=1e-12)
    assert report["texel_density"] == pytest.approx(0.4 * 1024)
    assert report["padding_texels_min"] == pytest.approx(0.1 * 1024)


def test_flow_is_deterministic(wavy):
    cfg, mesh, out, report = wavy
    again, report2 = uv.unwrap(mesh, cfg.uv, cfg.shape)
    assert np.array_equal(again.uv, out.uv) and np.array_equal(again.uv_faces, out.uv_faces)
    assert np.array_equal(again.tangents, out.tangents)
    assert report2 == report


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(segments=st.integers(4, 24).map(lambda n: 2 * n), cap_rings=st.integers(2, 10),
       back_rings=st.integers(1, 10), radius=st.floats(0.02, 2.0), height=st.floats(0.01, 5.0),
       resolution=st.sampled_from([64, 512, 4096]), padding=st.integers(0, 12))
def test_flow_properties_over_configs(segments, cap_rings, back_rings, radius, height,
                                      resolution, padding):
    cfg, mesh = build(segments, cap_rings, back_rings, displacement={"waves": WAVY["waves"]},
                      shape={"radius": radius, "height": height})
    settings_ = UV(resolution=resolution, padding=padding)
    out, report = uv.unwrap(mesh, settings_, cfg.shape)
    assert report["charts"] == 1 and report["flipped_faces"] == 0
    assert np.all(signed_areas(out.uv, out.uv_faces) > 0)
    margin = padding / resolution
    assert out.uv.min() >= margin - 1e-12 and out.uv.max() <= 1 - margin + 1e-12
    assert report["padding_texels_min"] >= padding - 1e-6
    # the chart fills the texture's width or height, whichever its aspect W : L reaches
    extent = np.ptp(out.uv, axis=0)
    assert max(extent) == pytest.approx(1 - 2 * margin, abs=1e-9)
    assert np.all(np.isfinite(out.tangents))
    assert np.abs(np.sum(out.tangents * out.normals, axis=1)).max() < 1e-9


def test_flow_cut_between_vertex_columns(smooth):
    """A decimated mesh has no vertex column on u = 0: faces straddle the cut. Shifting every u
    by 0.3 of a column makes the grid such a mesh; the chart widens past U = 1 to hold them
    and stays one chart, in range, unflipped and unoverlapped."""
    cfg, mesh, _, _ = smooth
    shift = 0.3 / cfg.sampling.segments
    moved = mesh.replace(u=np.where(mesh.part == CAP, (mesh.u + shift) % 1.0, mesh.u + shift))
    out, report = uv.unwrap(moved, cfg.uv, cfg.shape)
    margin = cfg.uv.padding / cfg.uv.resolution
    assert out.uv.min() >= margin - 1e-12 and out.uv.max() <= 1 - margin + 1e-12
    assert report["charts"] == 1 and report["flipped_faces"] == 0
    assert report["repair"]["folded_faces"] == 0 and report["repair"]["vertices_moved"] == 0
    assert np.all(signed_areas(out.uv, out.uv_faces) > 0)
    assert max_coverage(out.uv, out.uv_faces)[0] == 1
    lay = report["layout"]
    column = (lay["u_max"] - lay["u_min"]) / cfg.sampling.segments
    assert out.uv[:, 0].max() == pytest.approx(lay["u_max"] + 0.3 * column, rel=1e-9)


@pytest.mark.parametrize("kind", ["swapped", "past its neighbour", "rings down"])
def test_flow_refuses_parameters_that_fold(wavy, kind):
    """The flow chart is the mesh's (u, v) as they are: a mesh whose (u, v) fold the chart's
    triangles (two neighbours' (u, v) swapped, a vertex carried past its neighbour or rings
    down) is refused, never an overlapping UV; decimation unfolds what its transfer folds
    (test_decimate.py: test_the_unfold_repairs_a_bad_transfer)."""
    cfg, mesh, _, _ = wavy
    u, v, _ = bad_transfer(mesh, kind)
    spoilt = mesh.replace(u=u, v=v)
    folded = folded_in_parameters(spoilt, cfg)
    assert folded >= 1  # the case is honest: the parameters do fold
    with pytest.raises(BuildError, match=f"uv: {folded} triangles of the flow chart fold"):
        uv.unwrap(spoilt, cfg.uv, cfg.shape)


def without_pole(mesh, lid, nearest=0):
    """The mesh with its pole vertex dropped and the crown's hole closed by `lid` (k, 3),
    triangles over ring-1 positions 0..S-1; ring vertex `nearest` is made the closest to the
    crown (least v), as decimation leaves the vertex that replaced the pole."""
    from hairgen.mesh import Mesh

    keep = mesh.faces[~np.any(mesh.faces == 0, axis=1)] - 1
    v = mesh.v[1:].copy()
    v[nearest] *= 0.999
    return Mesh(vertices=mesh.vertices[1:], faces=np.concatenate([np.asarray(lid), keep]),
                normals=mesh.normals[1:], part=mesh.part[1:], u=mesh.u[1:], v=v)


def test_flow_refuses_a_mesh_without_one_vertex_at_the_crown(wavy, smooth):
    """The pole is one vertex at v = 0 exactly (SPEC §1): the weld makes it and decimation
    keeps it (test_decimate.py: test_the_pole_stays_a_vertex). A mesh with the pole a hair off
    the crown (v = 0.0003, u = 0.2), with the pole dropped and the crown inside one face, or
    with two vertices at v = 0 is refused, whatever the method (the tangents use the chart)."""
    cfg, mesh, _, _ = wavy
    u, v = mesh.u.copy(), mesh.v.copy()
    u[0], v[0] = 0.2, 3e-4
    moved = mesh.replace(u=u, v=v)
    cfg_s, round_mesh, _, _ = smooth
    s = cfg_s.sampling.segments
    a, b = s // 3, 2 * s // 3
    lid = ([(0, j, j + 1) for j in range(1, a)] + [(a, j, j + 1) for j in range(a + 1, b)]
           + [(b, j, (j + 1) % s) for j in range(b + 1, s)] + [(0, a, b)])
    crownless = without_pole(round_mesh, lid, nearest=1)
    v = mesh.v.copy()
    v[1] = 0.0
    two = mesh.replace(v=v)
    for bad, found in ((moved, 0), (crownless, 0), (two, 2)):
        for method in ("flow", "xatlas"):
            with pytest.raises(BuildError, match=f"one vertex at the crown .* the mesh has "
                                                 f"{found}"):
                uv.unwrap(bad, UV(method=method), cfg.shape)


def test_flow_refuses_azimuths_winding_round_the_crown(smooth):
    """A face off the pole whose corners' azimuths wind round the crown is no chart triangle:
    the mesh is refused, never an overlapping UV (decimation re-derives such azimuths where it
    can: test_decimate.py: test_the_unfold_rederives_azimuths_winding_round_the_crown)."""
    cfg, mesh, _, _ = smooth
    for face in winding_faces(mesh, cfg):
        for spread in ([0.1, 0.43, 0.76], [0.76, 0.43, 0.1]):
            u = mesh.u.copy()
            u[mesh.faces[face]] = spread
            with pytest.raises(BuildError, match=r"fold \([1-9]\d* of them round the crown\)"):
                uv.unwrap(mesh.replace(u=u), cfg.uv, cfg.shape)


# SPEC §1's widened shapes, as config overrides
WIDENED = {
    "flared": ["shape.cap.width=0.85", "shape.cap.depth=1.1", "shape.cap.height=1.15",
               "shape.back.tip_scale=1.4"],
    "narrowed": ["shape.cap.width=1.2", "shape.cap.depth=0.8", "shape.cap.height=0.7",
                 "shape.back.tip_scale=0.6"],
}


@pytest.mark.slow
@pytest.mark.parametrize("look,seed,shape", [("default", 3, None), ("default", 5, None),
                                             ("paper-figure3", 1, None),
                                             ("paper-figure3", 4, None), ("tight-curls", 3, None),
                                             ("tight-curls", 4, None), ("default", 0, "flared"),
                                             ("paper-figure3", 0, "narrowed")])
def test_flow_on_decimated_shells(look, seed, shape):
    """Every decimated disk gets one chart, every triangle counter-clockwise, no point covered
    twice, in range with the padding; at every vertex but the crown's, U and V are the rim
    coordinate and 1 − strand coordinate exactly: the chart repairs nothing, decimation
    unfolded what its transfer folded (by a few texels), on the paper's shapes and the
    widened ones."""
    cfg = load_config(CONFIGS / f"{look}.yaml", [f"seed={seed}", *SMALL,
                                                 *WIDENED.get(shape, [])])
    grid = surfaces.sample(cfg.shape, cfg.sampling)
    field = displace.displace(grid, cfg.displacement, stage_rng(seed, "displace"))
    mesh, _ = weld.weld(grid, field, cfg.seam)
    mesh, decimated = decimate.decimate(mesh, cfg.decimate, cfg.shape,
                                        stage_rng(seed, "decimate"))
    out, report = uv.unwrap(mesh, cfg.uv, cfg.shape)
    assert_one_clean_chart(out, report, cfg)
    assert report["padding_texels_min"] >= cfg.uv.padding - 1e-9
    repair, unfolded = report["repair"], decimated["unfold"]
    assert repair == {"folded_faces": 0, "vertices_moved": 0, "max_move_texels": 0.0,
                      "relax_rounds": 0, "unresolved": 0}
    assert unfolded["unresolved"] == 0
    assert not corners_off_the_layout(mesh, out, report, cfg).any()
    lay = report["layout"]
    texels_per_m = (lay["u_max"] - lay["u_min"]) / flow_extent(cfg.shape)[0] * cfg.uv.resolution
    assert unfolded["max_move_m"] * texels_per_m < 10  # a few texels, where the chart folded


def test_atlas_repair_keeps_outlines(wavy):
    """The atlas path (xatlas's charts): a flipped triangle inside a chart is unfolded by
    moving interior UV vertices only; every chart's outline stays where it was packed."""
    from hairgen.mesh import Mesh

    cfg, mesh, out, _ = wavy
    col = column(mesh, 1, 0.25)
    table = vertex_uv(out)
    ring = table[col[6], 1] - table[col[7], 1]  # V from one back ring to the next
    uvs = out.uv.copy()
    victim = out.uv_faces.ravel()[np.flatnonzero(out.faces.ravel() == col[6])[0]]
    uvs[victim, 1] -= 2.5 * ring  # carried two and a half rings down, past its neighbours
    before = signed_areas(uvs, out.uv_faces)
    assert (before <= 0).any()
    spoilt = Mesh(vertices=mesh.vertices, faces=mesh.faces, uv=uvs, uv_faces=out.uv_faces)
    fixed, repair = atlas.repair_uv(spoilt.uv, spoilt.uv_faces, spoilt, cfg.uv.resolution)
    assert np.all(signed_areas(fixed, out.uv_faces) > 0)
    assert max_coverage(fixed, out.uv_faces)[0] == 1
    assert repair["folded_faces"] == int((before <= 0).sum()) and repair["unresolved"] == 0
    outline = outline_vertices(out.uv_faces)
    assert np.array_equal(fixed[outline], uvs[outline])
    moved = np.linalg.norm(fixed - uvs, axis=1)
    assert (moved > 0).sum() == repair["vertices_moved"]
    assert moved.max() * cfg.uv.resolution == pytest.approx(repair["max_move_texels"], abs=1e-3)


def test_needs_surface_parameters(wavy):
    cfg, mesh, _, _ = wavy
    with pytest.raises(BuildError, match="part/u/v"):
        uv.unwrap(mesh.replace(u=None), cfg.uv, cfg.shape)


# --- SPEC §1's widened shapes: the flow chart on an ellipsoid over a flared or narrowed back ---


@pytest.fixture(scope="module", params=list(ELLIPTIC))
def elliptic(request):
    """The undisplaced widened shell (alpha 0) and its flow chart."""
    cfg, mesh = build(32, 12, 16, displacement={"alpha": 0.0}, shape=ELLIPTIC[request.param])
    out, report = uv.unwrap(mesh, cfg.uv, cfg.shape)
    return cfg, mesh, out, report


def _speed(cfg, part, u, v, key):
    at = surfaces.cap_of if part == CAP else surfaces.back_of
    return float(np.linalg.norm(getattr(at(cfg.shape, u, v), key)))


def _strand_arc(cfg, part, u, v0, v1):
    """Metres along the strand at azimuth u between v0 and v1 of one part, by adaptive quad."""
    from scipy.integrate import quad

    return quad(lambda t: _speed(cfg, part, u, t, "dPdv"), v0, v1, epsabs=1e-15,
                epsrel=1e-13)[0]


def _columns(cfg, mesh):
    """{u: vertex ids root -> tip} for every grid column (the pole first; the back below the
    cap's rim for u <= 1/2)."""
    out = {}
    for u in np.unique(mesh.u[mesh.part == CAP]):
        ids = np.flatnonzero(mesh.u == u)
        ids = ids[np.lexsort((mesh.v[ids], mesh.part[ids]))]
        out[float(u)] = np.r_[0, ids[(ids != 0)]]
    return out


def test_flow_on_an_ellipsoid_is_one_clean_chart(elliptic):
    cfg, mesh, out, report = elliptic
    assert report["charts"] == 1 and report["flipped_faces"] == 0
    assert np.all(signed_areas(out.uv, out.uv_faces) > 0)
    margin = cfg.uv.padding / cfg.uv.resolution
    assert out.uv.min() >= margin - 1e-12 and out.uv.max() <= 1 - margin + 1e-12
    assert max_coverage(out.uv, out.uv_faces)[0] == 1
    # the strands' roots and tips on one V each, U = 0 and 1 on the cut (SPEC §5 layout)
    table, lay = vertex_uv(out), report["layout"]
    tips = np.flatnonzero((mesh.part == 1) & (mesh.v == 1))
    assert table[tips, 1] == pytest.approx(np.full(len(tips), lay["tip_v"]), abs=1e-12)
    assert out.uv[out.uv_faces[mesh.faces == 0], 1] == pytest.approx(lay["root_v"], abs=1e-12)


def test_flow_density_even_along_every_strand_on_an_ellipsoid(elliptic):
    """V falls by k·L̄·(arc / L(u)) between neighbours along the strand at azimuth u (L(u) its
    length, L̄ the chart's, k its scale): even along every strand to rounding; across strands it
    follows their lengths, which an elliptic cap spreads (measured: 4.4 % flared, 8.7 %
    narrowed)."""
    cfg, mesh, out, report = elliptic
    table, lay = vertex_uv(out), report["layout"]
    k_len = lay["root_v"] - lay["tip_v"]  # k·L̄
    spread = []
    for u, ids in _columns(cfg, mesh).items():
        arcs = np.array([_strand_arc(cfg, mesh.part[b], u, mesh.v[a] if mesh.part[a] ==
                                     mesh.part[b] else 0.0, mesh.v[b])
                         for a, b in zip(ids[:-1], ids[1:])])
        u_back = u if u <= 0.5 else u - 0.5  # a front strand ends at the rim: of u − ½'s length
        length = _strand_arc(cfg, CAP, u_back, 0, 1) + _strand_arc(cfg, 1, u_back, 0, 1)
        density = -np.diff(table[ids, 1]) / arcs
        assert density == pytest.approx(np.full_like(density, k_len / length), rel=1e-9)
        spread.append(density[0])
    assert 1.0 < max(spread) / min(spread) < 1.1


def test_flow_texels_square_at_the_joint_on_average(elliptic):
    """U is the rim's arc-length fraction and the chart W = its perimeter wide: across the
    strands the joint row has k texel units per metre at every azimuth; along them k·L̄/L(u).
    Their ratio averages 1 over the chart's width (L̄ is the strands' mean length over U)."""
    from scipy.integrate import quad

    cfg, mesh, out, report = elliptic
    table, lay = vertex_uv(out), report["layout"]
    perimeter = quad(lambda t: _speed(cfg, CAP, t, 1.0, "dPdu"), 0, 1, epsabs=1e-15,
                     epsrel=1e-13, limit=200)[0]
    k = (lay["u_max"] - lay["u_min"]) / perimeter
    joint = np.flatnonzero((mesh.part == CAP) & (mesh.v == 1) & (mesh.u <= 0.5))
    joint = joint[np.argsort(mesh.u[joint])]
    rim = np.array([quad(lambda t: _speed(cfg, CAP, t, 1.0, "dPdu"), a, b, epsabs=1e-15,
                         epsrel=1e-13)[0] for a, b in zip(mesh.u[joint][:-1], mesh.u[joint][1:])])
    across = np.diff(table[joint, 0]) / rim
    assert across == pytest.approx(np.full_like(across, k), rel=1e-9)
    middle = 0.5 * (mesh.u[joint][:-1] + mesh.u[joint][1:])
    lengths = np.array([_strand_arc(cfg, CAP, u, 0, 1) + _strand_arc(cfg, 1, u, 0, 1)
                        for u in middle])
    along = (lay["root_v"] - lay["tip_v"]) / lengths
    # the midpoint rule over the rim's arc, U's measure: the mean of across / along is 1
    # (measured 1 + 9e-6 and 1 + 3e-5 with 16 columns); each strand's texels are as far from
    # square as its length is from the mean (measured up to 2.2 % flared, 4.3 % narrowed)
    assert np.sum(rim * across / along) / np.sum(rim) == pytest.approx(1.0, rel=1e-4)
    assert np.abs(across / along - 1).max() < 0.05
