"""SPEC §13's hair cap (`hairgen.cards.cap`) on the cards' small look (tests/helpers/cards_look):
in the hair and over the scalp (libigl's signed distance, as tests/cards/test_strips.py), within
each level's vertex budget, drawn from one opaque square of the atlas that no card texture's
padded cell touches, its faces the first (innermost) of the level."""

from __future__ import annotations

import igl
import numpy as np
import pytest

from hairgen.cards import make_cards
from hairgen.cards.cap import cap_size, cap_square, cap_vertices
from hairgen.cards.strips import card_levels
from hairgen.strands.roots import scalp_mesh
from tests.helpers.cards_look import look


@pytest.fixture(scope="module")
def made():
    cfg, grown, mesh = look()
    return cfg, mesh, make_cards(cfg, grown, mesh, cfg.shape, cfg.seed)


def over_scalp(points, vertices, faces):
    """(n,) the distance of points to the scalp mesh, negative nearer the head's centre than
    their closest point (the scalp is round the design frame's origin; its pole's needle faces
    give libigl's signed distance no normal to take a side by)."""
    d2, _, closest = igl.point_mesh_squared_distance(np.ascontiguousarray(points), vertices,
                                                     faces)
    side = np.einsum("nd,nd->n", points - closest, closest)
    return np.where(side < 0.0, -1.0, 1.0) * np.sqrt(d2)


def cap_part(cards):
    """(vertices, faces) of a level's cap: its vertices are those of card -1."""
    mine = np.flatnonzero(cards.card == -1)
    faces = cards.mesh.faces
    inner = np.all(np.isin(faces, mine), axis=1)
    return mine, faces[inner], inner


def test_every_level_of_the_look_has_a_cap_of_its_budgets_size(made):
    cfg, _, cards = made
    for k, (cm, figure, budget) in enumerate(zip(cards.meshes, cards.figures,
                                                 cfg.cards.level_budgets())):
        mine, faces, _ = cap_part(cm)
        assert len(mine) == cap_vertices(budget) > 0, k
        rings, columns = cap_size(budget)
        assert len(faces) == columns * (2 * rings - 1) + 2 * rings * 2 * rings, k


def test_the_cap_keeps_each_level_within_its_budget(made):
    """The cap's vertices are taken from the cards' rows: vertices and triangles in the
    figures are the mesh's, within the budget."""
    cfg, _, cards = made
    for k, (cm, figure) in enumerate(zip(cards.meshes, cards.figures)):
        assert figure["vertices"] == len(cm.mesh.vertices) <= figure["budget"], k
        assert figure["triangles"] == len(cm.mesh.faces), k


def test_the_cards_rows_give_up_the_caps_vertices():
    cfg, grown, mesh = look()
    budgets = cfg.cards.level_budgets()
    plain, _ = card_levels(cfg, grown, mesh, cfg.seed)
    held = [cap_vertices(b) for b in budgets]
    fewer, figures = card_levels(cfg, grown, mesh, cfg.seed, held=held)
    for k, (a, b, figure) in enumerate(zip(plain, fewer, figures)):
        assert figure["vertices"] + held[k] <= budgets[k], k
        assert len(b.centre) <= len(a.centre), k


def columns_of(cfg, k):
    return cap_size(cfg.cards.level_budgets()[k])[1]


def test_the_cap_is_in_the_hair_and_over_the_scalp(made):
    """Every cap vertex under the shell (as every card vertex, test_build's bound), and every
    vertex and face middle of its part over the scalp outside the scalp, so that it hides it."""
    cfg, mesh, cards = made
    sv, sf = scalp_mesh(cfg.shape, cfg.strands.thickness)
    for k, cm in enumerate(cards.meshes):
        mine, faces, _ = cap_part(cm)
        v = cm.mesh.vertices
        under = igl.signed_distance(np.ascontiguousarray(v[mine]), mesh.vertices, mesh.faces,
                                    igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)[0]
        assert np.max(under) <= 0.01 * cfg.strands.thickness, (k, float(np.max(under)))
        top = faces[:columns_of(cfg, k) * (2 * cap_size(cfg.cards.level_budgets()[k])[0] - 1)]
        points = np.concatenate([v[np.unique(top)], v[top].mean(axis=1)])
        over = over_scalp(points, sv, sf)
        assert np.min(over) > 0.0, (k, float(np.min(over)))


def test_the_cap_samples_one_opaque_square_of_the_atlas(made):
    """Every cap UV inside the square the atlas report names, whose texels are all opaque (alpha
    255) in the root colour, the square's padded cell clear of every card texture's."""
    cfg, _, cards = made
    atlas = cards.atlas
    n = atlas.resolution
    u0, v0, u1, v1 = atlas.report["cap_rect"]
    x0, x1 = round(u0 * n), round(u1 * n)
    y0, y1 = round((1.0 - v1) * n), round((1.0 - v0) * n)
    rgba = atlas.images["color"]
    assert x1 > x0 and y1 > y0
    assert np.all(rgba[y0:y1, x0:x1, 3] == 255)
    assert len(np.unique(rgba[y0:y1, x0:x1].reshape(-1, 4), axis=0)) == 1
    boxes = np.round(np.stack([atlas.rects[:, 0] * n, (1.0 - atlas.rects[:, 3]) * n,
                               atlas.rects[:, 2] * n, (1.0 - atlas.rects[:, 1]) * n],
                              axis=1)).astype(np.int64)
    from hairgen.config.cards import PAD

    assert not np.any((boxes[:, 0] - PAD < x1 + PAD) & (boxes[:, 2] + PAD > x0 - PAD)
                      & (boxes[:, 1] - PAD < y1 + PAD) & (boxes[:, 3] + PAD > y0 - PAD))
    for k, cm in enumerate(cards.meshes):
        mine, _, _ = cap_part(cm)
        uv = cm.mesh.uv[mine]
        assert np.all((uv[:, 0] > u0) & (uv[:, 0] < u1) & (uv[:, 1] > v0) & (uv[:, 1] < v1)), k


def test_the_cap_is_the_innermost_layer(made):
    """The cap's faces come first, so that `blend` draws it before the cards."""
    _, _, cards = made
    for k, cm in enumerate(cards.meshes):
        _, faces, inner = cap_part(cm)
        assert np.all(inner[:len(faces)]) and not np.any(inner[len(faces):]), k


def test_a_free_square_avoids_every_padded_cell():
    boxes = np.array([[0, 0, 30, 64], [34, 0, 64, 20]])
    x, y, side = cap_square(boxes, 64, 2)
    # the free place is 32 columns by 42 rows once both cells are padded: the 32-texel
    # square's cell (36) does not fit it, the 16-texel one's does, at its top left
    assert side == 16 and (x, y) == (32 + 2, 22 + 2)
    assert cap_square(np.array([[0, 0, 64, 64]]), 64, 2) is None
