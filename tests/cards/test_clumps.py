"""SPEC §13: the strands grouped into each level's clumps, seeded, a later level's clumps unions
of the earlier's, on a small look (2000 strands of 16 points)."""

from __future__ import annotations

import numpy as np

from hairgen.cards.clumps import clump_levels, flyaway_strands
from tests.helpers.cards_look import look


def roots(grown, cfg):
    return grown.strands.points.reshape(-1, cfg.strands.points, 3)[:, 0]


def spread(labels, points):
    """The mean distance of points from their clump's mean."""
    count = np.bincount(labels)
    mean = np.stack([np.bincount(labels, weights=points[:, j]) / count for j in range(3)], 1)
    return float(np.mean(np.linalg.norm(points - mean[labels], axis=1)))


def test_the_same_seed_gives_the_same_clumps_and_another_seed_others():
    cfg, grown, _ = look()
    a = clump_levels(grown.strands, cfg.cards.lods, 7)
    b = clump_levels(grown.strands, cfg.cards.lods, 7)
    c = clump_levels(grown.strands, cfg.cards.lods, 8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], c[0])


def test_each_level_has_its_clumps_every_one_used():
    cfg, grown, _ = look()
    for labels, clumps in zip(clump_levels(grown.strands, cfg.cards.lods, 7), cfg.cards.lods):
        assert labels.shape == (cfg.strands.count,)
        assert np.array_equal(np.unique(labels), np.arange(clumps))


def test_a_later_levels_clumps_are_unions_of_the_earlier_ones():
    cfg, grown, _ = look()
    levels = clump_levels(grown.strands, cfg.cards.lods, 7)
    for early, late in zip(levels, levels[1:]):
        # each earlier clump lies within one later clump
        pairs = np.unique(np.stack([early, late], axis=1), axis=0)
        assert len(pairs) == early.max() + 1


def test_clumps_gather_strands_that_start_together_and_get_wider_level_by_level():
    cfg, grown, _ = look()
    r = roots(grown, cfg)
    levels = clump_levels(grown.strands, cfg.cards.lods, 7)
    spreads = [spread(labels, r) for labels in levels]
    assert all(a < b for a, b in zip(spreads, spreads[1:]))
    # far tighter than the same number of groups drawn at random
    shuffled = np.random.default_rng(0).permutation(levels[0])
    assert spreads[0] < 0.2 * spread(shuffled, r)
    # and along the strands too: the tips of a clump lie together
    tips = grown.strands.points.reshape(-1, cfg.strands.points, 3)[:, -1]
    assert spread(levels[0], tips) < 0.2 * spread(shuffled, tips)


def test_flyaways_are_distinct_strands_from_the_seed():
    a, b = flyaway_strands(50, 2000, 7), flyaway_strands(50, 2000, 8)
    assert len(np.unique(a)) == 50 and np.all(np.diff(a) > 0) and a.max() < 2000
    assert np.array_equal(a, flyaway_strands(50, 2000, 7)) and not np.array_equal(a, b)
