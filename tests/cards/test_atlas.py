"""SPEC §13: the atlas every card level shares: similar cards on one texture, rectangles by
physical size under one scale, padded, a reserve kept for later levels."""

from __future__ import annotations

import numpy as np
import pytest

from hairgen.cards.atlas import card_shapes, layout_atlas
from hairgen.errors import ConfigError
from tests.helpers.cards import straight_level


def levels():
    rng = np.random.default_rng(3)
    lod0 = straight_level(rng.uniform(0.1, 0.3, 40), rng.uniform(0.004, 0.008, 40),
                          bends=rng.uniform(0.0, 0.8, 40))
    # the later level's cards: fewer and three times as wide, which no LOD0 texture fits
    lod1 = straight_level(rng.uniform(0.1, 0.3, 10), rng.uniform(0.015, 0.024, 10))
    return [lod0, lod1]


def cells(layout):
    return np.concatenate([layout.boxes[:, :2] - layout.pad, layout.boxes[:, 2:] + layout.pad],
                          axis=1)


def assert_apart(layout):
    """Every texture's cell (its rectangle and padding) in the atlas and no two overlapping."""
    n, c = layout.resolution, cells(layout)
    assert np.all(c[:, :2] >= 0) and np.all(c[:, 2:] <= n)
    for i in range(len(c)):
        for j in range(i + 1, len(c)):
            apart = (c[i, 2] <= c[j, 0] or c[j, 2] <= c[i, 0] or c[i, 3] <= c[j, 1]
                     or c[j, 3] <= c[i, 1])
            assert apart, (i, j)


def test_rectangles_keep_their_padding_and_do_not_overlap():
    layout = layout_atlas(levels(), 512, 12, 0.25)
    assert_apart(layout)
    n = layout.resolution
    b = layout.boxes
    np.testing.assert_allclose(layout.rects, np.stack(
        [b[:, 0] / n, 1 - b[:, 3] / n, b[:, 2] / n, 1 - b[:, 1] / n], axis=1))


def test_lod0_textures_lie_outside_the_reserve_and_the_wider_ones_inside():
    lv = levels()
    layout = layout_atlas(lv, 512, 12, 0.25)
    band = layout.resolution - layout.report["reserve_columns"]
    c = cells(layout)
    assert layout.reserved.any() and not layout.reserved[np.unique(layout.texture[0])].any()
    assert np.all(c[~layout.reserved, 2] <= band)
    # a reserve texture lies in the band, or (where the band is full) below LOD0's shelves
    outside = layout.reserved & (c[:, 0] < band)
    assert np.all(c[outside, 1] >= c[~layout.reserved, 3].max())
    # every wide card of the later level is on a reserve texture
    assert layout.reserved[layout.texture[1]].all()


def test_one_texel_density_for_every_texture():
    lv = levels()
    layout = layout_atlas(lv, 512, 12, 0.25)
    k = layout.scale
    shapes = [card_shapes(level) for level in lv]
    size = layout.boxes[:, 2:] - layout.boxes[:, :2]
    for t, (li, c) in enumerate(layout.source):
        length, width = shapes[li][c, :2]
        assert abs(size[t, 0] - k * width) <= 0.5 and abs(size[t, 1] - k * length) <= 0.5
    report = layout.report
    assert report["texels_per_m"] == k and 0 < report["occupancy"] <= 1
    assert report["texel_density"]["spread"] >= 0


def test_similar_cards_share_a_texture():
    level = straight_level([0.2, 0.2, 0.1, 0.1], [0.005, 0.005, 0.01, 0.01])
    layout = layout_atlas([level], 256, 2, 0.0)
    t = layout.texture[0]
    assert t[0] == t[1] and t[2] == t[3] and t[0] != t[2]
    shapes = card_shapes(level)
    np.testing.assert_allclose(shapes[:, :2], [[0.2, 0.01], [0.2, 0.01], [0.1, 0.02],
                                               [0.1, 0.02]])


def test_the_bend_is_the_centre_lines_turning():
    level = straight_level([0.2, 0.2], [0.005, 0.005], rows=9, bends=[0.0, 0.6])
    shapes = card_shapes(level)
    assert shapes[0, 2] == pytest.approx(0.0, abs=1e-9)
    assert shapes[1, 2] == pytest.approx(0.6 * 7 / 8)  # 7 turns between 8 segments


def test_reserve_textures_the_band_cannot_hold_go_below_lod0s():
    rng = np.random.default_rng(5)
    lod0 = straight_level(rng.uniform(0.05, 0.08, 20), np.full(20, 0.004))
    lod1 = straight_level(rng.uniform(0.2, 0.3, 8), rng.uniform(0.03, 0.05, 8))
    layout = layout_atlas([lod0, lod1], 256, 12, 0.1)
    band = layout.resolution - layout.report["reserve_columns"]
    c = cells(layout)
    outside = layout.reserved & (c[:, 0] < band)
    assert_apart(layout)
    assert outside.any() and np.all(c[~layout.reserved, 2] <= band)
    assert np.all(c[outside, 1] >= c[~layout.reserved, 3].max())


def test_an_atlas_too_small_for_its_padding_is_a_config_error():
    with pytest.raises(ConfigError, match="cards.atlas.resolution"):
        layout_atlas(levels(), 32, 12, 0.25, pad=4)
