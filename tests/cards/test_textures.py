"""SPEC §13: the card textures rasterised from the strands in card space, on straight cards
with strands laid along them (analytic expectations) and on real strands."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from hairgen.bake.texset import Strands as TexsetStrands
from hairgen import noise
from hairgen.bake.texset.color import SRGB_GUESS, SRGB_STEPS, streak, texel_color
from hairgen.cards import raster, reference
from hairgen.cards.atlas import atlas_files, layout_atlas
from hairgen.cards.textures import Palette, card_textures, coverage_mips, gather, mip_drift
from hairgen.chart import flow_coordinates
from hairgen.config import parse_config
from hairgen.strands import grow_strands
from tests.helpers import ROOT
from tests.helpers.cards import clumped_level, straight_level, strands_along, with_members

WIDTH = 1e-4  # the strands' width, metres


def look(*overrides):
    return parse_config((ROOT / "configs" / "default.yaml").read_text(), "default.yaml",
                        ["sampling.segments=256", "sampling.cap_rings=64",
                         "sampling.back_rings=128", *overrides])


def palette(cfg, strands, azimuth=None):
    count = len(strands.counts)
    azimuth = np.linspace(0.0, 0.9, count) if azimuth is None else azimuth
    return Palette(cfg.material, cfg.displacement.locks, cfg.seed, azimuth,
                   np.zeros(len(strands.points)))


def one_card(offsets, n=128, cfg=None, reach=(0.0, 1.0)):
    """A straight card 0.1 m long and 1 cm wide with strands (across, depth) along it."""
    level = straight_level([0.1], [0.005], rows=6)
    strands, members = strands_along(level, [offsets], points=9, width=WIDTH, reach=reach)
    level = with_members(level, members)
    layout = layout_atlas([level], n, 1, 0.0)
    cfg = cfg or look()
    atlas = card_textures(layout, [level], strands, palette(cfg, strands), 0.5, fill=0.0)
    return atlas, layout, strands, cfg


def columns_of(layout, across, half_width=0.005):
    """The texel columns a strand at `across` overlaps, by its width."""
    x0, _, x1, _ = layout.boxes[0]
    w = x1 - x0
    xc = x0 + (0.5 + 0.5 * across / half_width) * w
    half = 0.5 * WIDTH * w / (2 * half_width)
    return [c for c in range(x0, x1) if min(c + 1, xc + half) - max(c, xc - half) > 0]


def test_coverage_lies_exactly_where_the_strands_do():
    offsets = [(-0.003, 0.0), (0.0, 0.0), (0.0021, 0.0)]
    atlas, layout, _, _ = one_card(offsets)
    alpha = atlas.images["color"][:, :, 3]
    x0, y0, x1, y1 = layout.boxes[0]
    expected = np.zeros_like(alpha, bool)
    for a, _ in offsets:
        expected[y0:y1, columns_of(layout, a)] = True
    assert np.array_equal(alpha > 0, expected)  # never dilated, nothing off the strands


def test_root_runs_from_0_to_1_along_v_and_id_is_the_strands():
    offsets = [(-0.003, 0.0), (0.0, 0.0), (0.003, 0.0)]
    atlas, layout, _, _ = one_card(offsets)
    x0, y0, x1, y1 = layout.boxes[0]
    root, ids = atlas.images["root"], atlas.images["id"]
    seen = []
    for a, _ in offsets:
        c = columns_of(layout, a)[0]
        up = root[y0:y1, c][::-1].astype(int)  # from the root's row (the rectangle's bottom)
        assert np.all(np.diff(up) >= 0) and up[0] <= 255 / (y1 - y0) and up[-1] >= 255 - 255 / (
            y1 - y0)
        column = ids[y0:y1, c]
        assert np.all(column == column[0])
        seen.append(int(column[0]))
    assert len(set(seen)) == len(seen)


def test_depth_is_the_front_strands_within_the_range():
    # two strands on one column, 2 mm apart in depth, and one alone behind the card
    offsets = [(0.0, -0.001), (0.0, 0.001), (0.003, -0.002)]
    atlas, layout, strands, _ = one_card(offsets)
    lo, hi = atlas.depth_range
    assert (lo, hi) == pytest.approx((-0.002, 0.001))
    x0, y0, x1, y1 = layout.boxes[0]
    depth = atlas.images["depth"].astype(float) / 255 * (hi - lo) + lo
    ids = atlas.images["id"]
    pal_ids = palette(look(), strands).ids
    for (a, d), strand in ((offsets[1], 1), (offsets[2], 2)):
        c = columns_of(layout, a)
        assert np.all(np.abs(depth[y0:y1, c] - d) <= (hi - lo) / 255)
        assert np.all(ids[y0:y1, c] == pal_ids[strand])  # the front strand's


def test_colour_is_the_texture_sets_for_the_strand():
    cfg = look("material.root_color=[0.1, 0.05, 0.02]", "material.tip_color=[0.6, 0.5, 0.3]",
               "material.variation.hue=0.2", "material.variation.value=0")
    offsets = [(-0.003, 0.0), (0.003, 0.0)]
    atlas, layout, strands, _ = one_card(offsets, cfg=cfg)
    x0, y0, x1, y1 = layout.boxes[0]
    azimuth = np.linspace(0.0, 0.9, 2)
    _, colors, m, _ = TexsetStrands(cfg.material, cfg.displacement.locks, cfg.seed).columns(
        azimuth)
    rgb, root = atlas.images["color"][:, :, :3], atlas.images["root"]
    for k, (a, _) in enumerate(offsets):
        c = columns_of(layout, a)[0]
        for r in range(y0, y1):
            want = np.zeros((1, 3), np.uint8)
            texel_color(root[r, c] / 255.0, 0.0, colors, k, m, 0.0, SRGB_STEPS, SRGB_GUESS,
                        want, 0)
            assert np.all(np.abs(rgb[r, c].astype(int) - want[0]) <= 2)
    assert not np.array_equal(rgb[y0, columns_of(layout, offsets[0][0])[0]],
                              rgb[y0, columns_of(layout, offsets[1][0])[0]])


def test_colour_streaks_follow_the_strands_chart_coordinate():
    cfg = look("material.variation.hue=0", "material.variation.value=0.4")
    level = straight_level([0.1], [0.005], rows=6)
    offsets = [(-0.002, 0.0), (0.002, 0.0)]
    strands, members = strands_along(level, [offsets], points=9, width=WIDTH)
    level = with_members(level, members)
    layout = layout_atlas([level], 128, 1, 0.0)
    s = np.tile(np.linspace(0.2, 0.9, 9), 2)  # each point's strand coordinate
    azimuth = np.array([0.1, 0.6])
    pal = Palette(cfg.material, cfg.displacement.locks, cfg.seed, azimuth, s)
    atlas = card_textures(layout, [level], strands, pal, 0.5, fill=0.0)
    x0, y0, x1, y1 = layout.boxes[0]
    rgb, root = atlas.images["color"][:, :, :3].astype(int), atlas.images["root"]
    for k, (a, _) in enumerate(offsets):
        c = columns_of(layout, a)[0]
        column = []
        for r in range(y0, y1):
            t = root[r, c] / 255.0
            xi = streak(pal.sx[k], pal.sy[k], 0.2 + 0.7 * t, pal.offset_z, noise.TABLE,
                        noise.GX, noise.GY, noise.GZ, noise.HALF_OVER_BOUND)
            want = np.zeros((1, 3), np.uint8)
            texel_color(t, xi, pal.colors, k, pal.m, 0.4, SRGB_STEPS, SRGB_GUESS, want, 0)
            assert np.all(np.abs(rgb[r, c] - want[0]) <= 2)
            column.append(rgb[r, c].sum())
        assert np.ptp(column) > 3  # the streaks vary along the strand


def test_every_map_but_coverage_is_dilated_over_the_cell():
    atlas, layout, strands, _ = one_card([(-0.002, 0.0), (0.002, 0.0)])
    x0, y0, x1, y1 = layout.boxes[0]
    pad = layout.pad
    ids = atlas.images["id"]
    cell = ids[max(y0 - pad, 0):y1 + pad, max(x0 - pad, 0):x1 + pad]
    assert set(np.unique(cell)) == set(palette(look(), strands).ids.tolist())
    outside = np.ones_like(ids, bool)
    outside[max(y0 - pad, 0):y1 + pad, max(x0 - pad, 0):x1 + pad] = False
    assert not ids[outside].any()
    alpha = atlas.images["color"][:, :, 3]
    assert np.count_nonzero(alpha) < np.count_nonzero(atlas.images["root"] + 1)


def real(count=300, cards=(24, 8), n=256):
    cfg = look(f"strands.count={count}", "strands.points=12", "strands.clump=0.5")
    grown = grow_strands(cfg, cfg.shape, cfg.seed)
    strands = grown.strands
    pal = Palette.of_grown(cfg, grown, cfg.shape)
    s = flow_coordinates(grown.part, grown.u, grown.v, cfg.shape)[1]
    np.testing.assert_array_equal(pal.s, s)
    by_hand = Palette(cfg.material, cfg.displacement.locks, cfg.seed,
                      grown.u.reshape(count, -1)[:, 0], s)
    np.testing.assert_array_equal(pal.colors, by_hand.colors)
    levels = [clumped_level(strands, c) for c in cards]
    layout = layout_atlas(levels, n, 8, 0.25)
    return levels, layout, strands, pal


@pytest.fixture(scope="module")
def grown_cards():
    levels, layout, strands, pal = real()
    return levels, layout, strands, pal, card_textures(layout, levels, strands, pal, 0.5)


def test_real_strands_textures(grown_cards):
    levels, layout, strands, pal, atlas = grown_cards
    n = layout.resolution
    alpha = atlas.images["color"][:, :, 3]
    inside = np.zeros((n, n), bool)
    for x0, y0, x1, y1 in layout.boxes:
        inside[y0:y1, x0:x1] = True
    assert alpha.any() and not alpha[~inside].any()
    # the strands run along V: the tangent's V component dominates where they lie
    t = atlas.images["tangent"].astype(float) / 127.5 - 1.0
    lit = alpha > 0
    assert np.median(np.abs(t[lit, 1])) > 0.9
    assert np.median(atlas.images["root"][lit]) > 0
    report = atlas.report
    assert report["depth_range_m"] == list(atlas.depth_range)
    assert set(atlas.images) == {"color", "depth", "root", "id", "tangent"}


def test_the_alpha_tested_coverage_holds_through_the_scaled_mips(grown_cards):
    atlas = grown_cards[-1]
    alpha = atlas.images["color"][:, :, 3]
    mips = mip_drift(alpha, 0.5)
    base = np.mean(alpha >= 128)
    for m, ratio in enumerate(mips["scaled"]):
        texels = (alpha.shape[0] >> m) ** 2
        # within 2 %, or the one texel of a small level that a share rounds to
        assert abs(ratio - 1.0) <= max(0.02, 1.0 / (base * texels))
    assert mips["plain"][0] == 1.0 and all(k > 0 for k in mips["scale"])
    # the chain itself: each level half the one above, box-filtered and scaled
    chain, scales = coverage_mips(alpha, 0.5)
    assert np.array_equal(chain[0], alpha)
    a1 = alpha.astype(float) / 255
    a1 = 0.25 * (a1[0::2, 0::2] + a1[1::2, 0::2] + a1[0::2, 1::2] + a1[1::2, 1::2])
    want = np.floor(255 * np.minimum(scales[1] * a1, 1) + 0.5)
    assert chain[1].shape == (alpha.shape[0] // 2,) * 2
    assert np.max(np.abs(chain[1] - want)) <= 1


def test_the_kernels_equal_their_numpy_twins(grown_cards):
    levels, layout, strands, pal, _ = grown_cards
    stack, rows, length, tex_members, q_member, q_point, q_strand = gather(
        layout, levels, strands)
    points = np.ascontiguousarray(strands.points)
    got = raster.project(points, rows, tex_members, q_member, q_point, stack)
    want = reference.project_reference(points, rows, tex_members, q_member, q_point, stack)
    for g, w in zip(got, want):
        np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-12)
    widths = np.ascontiguousarray(strands.widths)[q_point]
    args = (layout.boxes, length, tex_members, q_member, *got[:4], widths, layout.resolution)
    sums, front, best_q, best_f = raster.splat(*args)
    sums_r, front_r, best_q_r, best_f_r = reference.splat_reference(*args)
    np.testing.assert_allclose(sums, sums_r, rtol=1e-5, atol=1e-7)
    assert np.array_equal(best_q, best_q_r) and np.array_equal(front, front_r)
    np.testing.assert_allclose(best_f, best_f_r, rtol=1e-6)


def test_the_same_inputs_give_the_same_png_bytes(grown_cards):
    levels, layout, strands, pal, atlas = grown_cards
    again = card_textures(layout, levels, strands, pal, 0.5)
    files = atlas_files(atlas, "look")
    assert files == atlas_files(again, "look")
    assert sorted(files) == sorted(f"look_cards_{m}.png"
                                   for m in ("color", "depth", "root", "id", "tangent"))
    for m in ("color", "tangent", "depth"):  # an independent reader reads the texels back
        read = np.asarray(Image.open(io.BytesIO(files[f"look_cards_{m}.png"])))
        assert np.array_equal(read, atlas.images[m])


def test_the_same_bytes_on_one_thread_as_on_every_thread(grown_cards):
    """The textures are dealt to lanes, one a thread (`raster.lanes`): their boxes are
    disjoint, so the bytes do not depend on how many threads draw them."""
    from hairgen.jit import numba

    levels, layout, strands, pal, atlas = grown_cards
    nb = numba()
    threads = nb.get_num_threads()
    nb.set_num_threads(1)
    try:
        alone = card_textures(layout, levels, strands, pal, 0.5)
    finally:
        nb.set_num_threads(threads)
    assert atlas_files(alone, "look") == atlas_files(atlas, "look")


def test_lanes_deal_every_job_once_greatest_first():
    order, start = raster.lanes(np.array([5.0, 1.0, 1.0, 3.0, 2.0]))
    assert sorted(order.tolist()) == list(range(5)) and start[0] == 0 and start[-1] == 5
    for a, b in zip(start[:-1], start[1:]):
        assert list(order[a:b]) == sorted(order[a:b])  # a lane's jobs in ascending order


def test_children_fill_the_card_between_its_strands_and_stay_on_it():
    # three strands 0.2 mm wide on a card 1 cm wide cover a few per cent of it; their children
    # (widths summing to FILL card widths) cover most of it, never past its edges
    from hairgen.cards.textures import EDGE, FILL

    offsets = [(-0.003, 0.0), (0.0, 0.0), (0.0021, 0.0)]
    level = straight_level([0.1], [0.005], rows=6)
    strands, members = strands_along(level, [offsets], points=9, width=WIDTH)
    level = with_members(level, members)
    layout = layout_atlas([level], 128, 1, 0.0)
    cfg = look()
    alone = card_textures(layout, [level], strands, palette(cfg, strands), 0.5, fill=0.0)
    filled = card_textures(layout, [level], strands, palette(cfg, strands), 0.5, fill=FILL)
    x0, y0, x1, y1 = layout.boxes[0]
    a0 = alone.images["color"][y0:y1, x0:x1, 3] >= 128
    a1 = filled.images["color"][y0:y1, x0:x1, 3] >= 128
    assert a0.mean() < 0.2 and a1.mean() > 0.6
    assert np.all(a1[a0])  # the strands themselves still drawn
    # no child beyond EDGE of the half width: the outermost columns stay clear
    width = x1 - x0
    margin = int(np.floor(0.5 * (1.0 - EDGE) * width))
    if margin:
        assert not (filled.images["color"][y0:y1, x0:x0 + margin, 3] > 0).any()
    again = card_textures(layout, [level], strands, palette(cfg, strands), 0.5, fill=FILL)
    assert np.array_equal(again.images["color"], filled.images["color"])
