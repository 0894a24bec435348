"""SPEC §13: a card per clump along its centre curve, two vertices across, on a small look (2000
strands of 16 points, five levels). "In the hair" is measured independently of the fit, by
libigl's signed distance to the welded shell, as the strands' tests measure the strands."""

from __future__ import annotations

import functools

import igl
import numpy as np
import pytest
from scipy.spatial import cKDTree

from hairgen.cards.strips import card_levels
from tests.helpers.cards_look import look

MODES = {"one": ("cards.flyaways=40",), "three": ("cards.per_clump=3",),
         "crossed": ("cards.per_clump=crossed",)}


@functools.cache
def cards(mode="one"):
    cfg, grown, mesh = look(*MODES[mode])
    levels, reports = card_levels(cfg, grown, mesh, cfg.seed)
    return cfg, grown, mesh, levels, reports


def vertices(level):
    """(2R, 3): each row's two vertices, left then right."""
    w = level.half_width[:, None] * level.across
    return np.concatenate([level.centre - w, level.centre + w])


def tangents(level):
    """(R, 3) unit tangents of each card's centre line, by finite differences of its rows."""
    t = np.empty_like(level.centre)
    rs = level.row_start
    for c in range(level.cards):
        t[rs[c]:rs[c + 1]] = np.gradient(level.centre[rs[c]:rs[c + 1]], axis=0)
    return t / np.linalg.norm(t, axis=1, keepdims=True)


def shell_normals(mesh, points):
    return mesh.normals[cKDTree(mesh.vertices).query(points)[1]]


def test_the_same_seed_gives_the_same_cards():
    cfg, grown, mesh, levels, reports = cards()
    again, again_reports = card_levels(cfg, grown, mesh, cfg.seed)
    assert reports == again_reports
    for a, b in zip(levels, again):
        for name in ("centre", "across", "normal", "half_width", "along", "row_start",
                     "members", "member_start", "clump", "root_st"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.mark.parametrize("mode", MODES)
def test_vertices_and_triangles_within_the_budgets(mode):
    cfg, _, _, levels, reports = cards(mode)
    assert [r["budget"] for r in reports] == [30000, 15000, 10000, 3000, 1500]
    for level, report in zip(levels, reports):
        rows = np.diff(level.row_start)
        assert np.all(rows >= 2)
        assert report["vertices"] == 2 * rows.sum() == 2 * len(level.centre)
        assert report["triangles"] == 2 * (rows - 1).sum()
        assert report["cards"] == level.cards and report["vertices"] <= report["budget"]


def test_cards_per_clump_and_flyaways():
    cfg, _, _, one, _ = cards("one")
    # LOD0: a card per clump and the 40 one-strand flyaways; later levels no flyaways
    assert one[0].cards == cfg.cards.lods[0] + 40
    fly = np.diff(one[0].member_start)[-40:]
    assert np.all(fly == 1)
    assert [lv.cards for lv in one[1:]] == list(cfg.cards.lods[1:])
    for mode, per in (("three", 3), ("crossed", 2)):
        cfg, _, _, levels, _ = cards(mode)
        for level, clumps in zip(levels, cfg.cards.lods):
            assert np.array_equal(np.bincount(level.clump), np.full(clumps, per))


@pytest.mark.parametrize("mode", MODES)
def test_every_card_point_is_in_the_hair(mode):
    cfg, _, mesh, levels, _ = cards(mode)
    for level in levels:
        v = np.ascontiguousarray(vertices(level))
        signed = igl.signed_distance(v, mesh.vertices, mesh.faces,
                                     igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)[0]
        assert np.max(signed) <= 0.01 * cfg.strands.thickness
        assert np.all(np.isfinite(v))


def test_root_rows_are_on_the_scalp_where_the_roots_are():
    """The roots lie on the scalp (the cap, a sphere here, moved in by thickness), moved along
    it by the shell's displacement; each card's root row is as far from the centre as its
    strands' roots are, within a tenth of the thickness."""
    cfg, grown, _, levels, _ = cards()
    k, t = cfg.strands.points, cfg.strands.thickness
    radius = np.linalg.norm(grown.strands.points.reshape(-1, k, 3)[:, 0], axis=1)
    for level in levels:
        root = level.centre[level.row_start[:-1]]
        r = np.linalg.norm(root, axis=1)
        for c in range(level.cards):
            m = radius[level.members[level.member_start[c]:level.member_start[c + 1]]]
            assert m.min() - 0.1 * t <= r[c] <= m.max() + 0.1 * t
        assert np.all(level.along[level.row_start[:-1]] == 0.0)


@pytest.mark.parametrize("mode", MODES)
def test_across_is_perpendicular_to_the_centre_line_and_the_normal(mode):
    _, _, mesh, levels, _ = cards(mode)
    for level in levels:
        t = tangents(level)
        assert np.max(np.abs(np.einsum("rd,rd->r", level.across, t))) < 1e-9
        assert np.max(np.abs(np.einsum("rd,rd->r", level.across, level.normal))) < 1e-9
        assert np.allclose(np.linalg.norm(level.across, axis=1), 1.0)
        assert np.allclose(np.linalg.norm(level.normal, axis=1), 1.0)


def test_cards_face_out_along_the_shells_normal_across_it():
    _, _, mesh, levels, _ = cards()
    for level in levels:
        n = shell_normals(mesh, level.centre)
        facing = np.einsum("rd,rd->r", level.normal, n)
        assert np.median(facing) > 0.95 and np.percentile(facing, 5) > 0.5
        assert np.percentile(np.abs(np.einsum("rd,rd->r", level.across, n)), 95) < 0.25


def test_the_twist_is_small():
    """The across direction carried from row to row (parallel transport: projected off the next
    tangent) turns about the centre line by less than 12° a row at 95 % of rows, and never
    flips (< 60°)."""
    _, _, _, levels, _ = cards()
    for level in levels:
        t, a = tangents(level), level.across
        same = np.ones(len(a) - 1, bool)
        same[level.row_start[1:-1] - 1] = False
        moved = a[:-1] - np.einsum("rd,rd->r", a[:-1], t[1:])[:, None] * t[1:]
        moved /= np.linalg.norm(moved, axis=1, keepdims=True)
        turn = np.degrees(np.arccos(np.clip(np.einsum("rd,rd->r", moved, a[1:]), -1, 1)))[same]
        assert np.percentile(turn, 95) < 12 and turn.max() < 60


def test_crossed_strips_are_at_45_degrees_either_side_of_facing_out():
    _, _, mesh, levels, _ = cards("crossed")
    for level in levels:
        first = level.row_start[:-1:2]
        rows = np.diff(level.row_start)
        assert np.array_equal(rows[::2], rows[1::2])
        a = np.concatenate([np.arange(s, s + n) for s, n in zip(first, rows[::2])])
        b = a + np.repeat(rows[::2], rows[::2])
        assert np.allclose(level.centre[a], level.centre[b])
        # the two strips are at right angles, each 45° off their bisector
        assert np.max(np.abs(np.einsum("rd,rd->r", level.normal[a], level.normal[b]))) < 1e-9
        flat = level.normal[a] + level.normal[b]
        flat /= np.linalg.norm(flat, axis=1, keepdims=True)
        assert np.allclose(np.einsum("rd,rd->r", flat, level.normal[a]), np.sqrt(0.5))
        assert np.median(np.einsum("rd,rd->r", flat, shell_normals(mesh, level.centre[a]))) > 0.95


def test_three_cards_round_each_clump_at_60_degrees():
    _, _, _, levels, _ = cards("three")
    for level in levels:
        rows = np.diff(level.row_start)
        n = level.normal
        first = level.row_start[:-1:3]
        for s, r in zip(first, rows[::3]):
            flat, plus, minus = n[s:s + r], n[s + r:s + 2 * r], n[s + 2 * r:s + 3 * r]
            for other in (plus, minus):
                assert np.allclose(np.einsum("rd,rd->r", flat, other), 0.5)


def test_wide_cards_keep_both_edges_just_under_the_shell():
    """SPEC §13 (the cards' silhouette reaching the shell's, no scalp showing): a wide flat card
    on the curved hair lies on the chord under its edges, not tangent at its centre line with
    one edge sunk, so that at every level, the lowest's widest cards among them, half of the
    edges but the root rows' lie within a fifth of the thickness under the shell."""
    cfg, _, mesh, levels, _ = cards()
    for k, level in enumerate(levels):
        free = np.ones(len(level.centre), bool)
        free[level.row_start[:-1]] = False
        w = level.half_width[free, None] * level.across[free]
        edges = np.concatenate([level.centre[free] - w, level.centre[free] + w])
        under = -igl.signed_distance(np.ascontiguousarray(edges), mesh.vertices, mesh.faces,
                                     igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)[0]
        assert np.median(under) <= 0.2 * cfg.strands.thickness, (k, float(np.median(under)))


def test_widths_cover_the_clumps_strands():
    """At each card's root and tip rows (the strands' first and last points), the members lie
    within the card's half width across it (all of them but where a wide card was narrowed to
    stay in the hair); and each card is wider than its strands' spread, by half their spacing
    (but where it was narrowed: cards lie just under the shell, and a tip row
    near the shell is narrowed more often)."""
    cfg, grown, _, levels, _ = cards()
    k = cfg.strands.points
    p = grown.strands.points.reshape(-1, k, 3)
    for level in levels[:3]:
        covered, wider = [], []
        for c in range(level.cards - (40 if level is levels[0] else 0)):
            m = level.members[level.member_start[c]:level.member_start[c + 1]]
            for row, i in ((level.row_start[c], 0), (level.row_start[c + 1] - 1, k - 1)):
                off = np.abs((p[m, i] - level.centre[row]) @ level.across[row])
                covered.append(np.mean(off <= level.half_width[row]))
                wider.append(level.half_width[row] > off.max())
        assert np.mean(covered) > 0.97 and np.mean(wider) > 0.8


def test_on_a_fitted_head_no_card_point_is_inside_it():
    """SPEC §12's test on a fitted head (SPEC §11): no vertex inside the head (libigl's fast
    winding number), none outside the conformed shell."""
    from hairgen import displace, surfaces, weld
    from hairgen.config import parse_config
    from hairgen.head import fitted_shape
    from hairgen.head.conform import conformed_grid
    from hairgen.pipeline import fit, stage_rng
    from hairgen.strands import grow_strands
    from tests.helpers import ROOT
    from tests.helpers.cards_look import SMALL

    path = ROOT / "configs" / "fitted.yaml"
    cfg = parse_config(path.read_text(), str(path), [
        *SMALL, "strands.count=600", "cards={lods: [120, 40, 12], per_clump: 3}"])
    character = fit(cfg, path.parent, str(path))
    shape = fitted_shape(cfg.shape, character.fit)
    head = (character.fit.vertices, character.fit.head.faces)
    grid = conformed_grid(surfaces.sample(shape, cfg.sampling), character.lift)
    field = displace.displace(grid, cfg.displacement, stage_rng(cfg.seed, "displace"))
    mesh = weld.weld(grid, field, cfg.seam)[0]
    grown = grow_strands(cfg, shape, cfg.seed, character.lift, head)
    levels, _ = card_levels(cfg, grown, mesh, cfg.seed, head=head, shape=shape)
    hv, hf = np.ascontiguousarray(head[0]), np.ascontiguousarray(head[1], np.int64)
    for level in levels:
        v = np.ascontiguousarray(vertices(level))
        assert np.count_nonzero(igl.fast_winding_number(hv, hf, v) >= 0.5) == 0
        signed = igl.signed_distance(v, mesh.vertices, mesh.faces,
                                     igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)[0]
        assert np.max(signed) <= 0.01 * cfg.strands.thickness


def test_the_cards_hide_the_scalp():
    """SPEC §13: cards wide where the hair is sparse, just under the shell and
    starting behind their roots, so that little scalp shows through the alpha-tested cards over
    the 13 views (the strands' scalp, §12), and the silhouette matches the shell's."""
    from hairgen import preview
    from hairgen.cards import make_cards
    from hairgen.mesh import Mesh
    from hairgen.preview.cards import measure_cards
    from hairgen.strands.roots import scalp_mesh

    cfg, grown, mesh = look()
    made = make_cards(cfg, grown, mesh, cfg.shape, cfg.seed)
    scalp = Mesh(*scalp_mesh(cfg.shape, cfg.strands.thickness))
    try:
        measured = measure_cards(made.meshes[:1], made.atlas.images["color"],
                                 cfg.cards.alpha.cutoff, mesh, scalp)
    except preview.PreviewUnavailable as exc:
        pytest.skip(f"no GL here: {exc}")
    if measured is None:
        pytest.skip("no GL here")
    assert measured[0]["scalp_exposed"] < 0.045 and measured[0]["iou"] > 0.9
