"""SPEC §13: a level's cards as a mesh on the atlas: two vertices a row, the atlas UV with V
along the strands, faces inner to outer."""

from __future__ import annotations

import numpy as np

from hairgen.cards.assemble import card_depths, card_mesh
from hairgen.cardset import CardLevel
from tests.helpers.cards import straight_level


def lifted(level, z):
    """The level with card c moved z[c] along +z (its normal) and its across reversed on odd
    cards (a left-handed frame, which the winding must follow)."""
    centre, across = level.centre.copy(), level.across.copy()
    for c in range(level.cards):
        a, b = level.row_start[c], level.row_start[c + 1]
        centre[a:b, 2] += z[c]
        if c % 2:
            across[a:b] *= -1.0
    return CardLevel(centre=centre, across=across, normal=level.normal.copy(),
                     half_width=level.half_width.copy(), along=level.along.copy(),
                     row_start=level.row_start.copy(), members=level.members.copy(),
                     member_start=level.member_start.copy(), clump=level.clump.copy(),
                     root_st=np.arange(2 * level.cards, dtype=float).reshape(-1, 2))


def build():
    level = lifted(straight_level([0.2, 0.1, 0.15], [0.005, 0.01, 0.007], rows=4),
                   [0.02, -0.01, 0.0])
    rects = np.array([[0.1, 0.2, 0.3, 0.6], [0.5, 0.1, 0.6, 0.3]])
    texture = np.array([0, 1, 1])
    return level, rects, texture, card_mesh(level, texture, rects)


def test_two_vertices_a_row_and_two_triangles_a_row_pair():
    level, _, _, cm = build()
    assert len(cm.mesh.vertices) == 2 * len(level.centre)
    assert len(cm.mesh.faces) == 2 * (len(level.centre) - level.cards)
    assert np.array_equal(cm.mesh.uv_faces, cm.mesh.faces)
    np.testing.assert_allclose(cm.mesh.normals, np.repeat(level.normal, 2, axis=0))
    np.testing.assert_allclose(cm.mesh.tangents, np.repeat(level.across, 2, axis=0))
    np.testing.assert_allclose(cm.root_st, level.root_st[cm.card])


def test_faces_face_the_cards_normal():
    _, _, _, cm = build()
    p, f = cm.mesh.vertices, cm.mesh.faces
    n = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    assert np.all(np.einsum("ij,ij->i", n, cm.mesh.normals[f[:, 0]]) > 0)


def test_uvs_lie_in_their_cards_rectangle_root_at_v0():
    level, rects, texture, cm = build()
    uv = cm.mesh.uv
    for c in range(level.cards):
        u0, v0, u1, v1 = rects[texture[c]]
        mine = np.flatnonzero(cm.card == c)
        assert np.all((uv[mine, 0] >= u0) & (uv[mine, 0] <= u1))
        assert np.all((uv[mine, 1] >= v0) & (uv[mine, 1] <= v1))
        rows = uv[mine[0::2], 1]
        assert rows[0] == v0 and rows[-1] == v1 and np.all(np.diff(rows) > 0)
        # U runs along across: the edge at +across has u1
        right = cm.mesh.vertices[mine[1::2]] - level.centre[level.row_start[c]:
                                                            level.row_start[c + 1]]
        assert np.all(np.einsum("ij,ij->i", right, level.across[level.row_start[c]:
                                                                level.row_start[c + 1]]) > 0)
        assert np.all(uv[mine[1::2], 0] == u1) and np.all(uv[mine[0::2], 0] == u0)


def test_faces_run_from_the_inner_cards_to_the_outer():
    level, rects, texture, cm = build()
    face_card = cm.card[cm.mesh.faces[:, 0]]
    order = [int(c) for i, c in enumerate(face_card) if i == 0 or c != face_card[i - 1]]
    assert order == [1, 2, 0]  # z = -0.01, 0, 0.02 along the normal
    depth = card_depths(level)
    assert np.all(np.diff(depth[face_card]) >= 0)
    # a depth given by the caller is followed
    given = card_mesh(level, texture, rects, depth=np.array([0.0, 2.0, 1.0]))
    face_card = given.card[given.mesh.faces[:, 0]]
    assert face_card[0] == 0 and face_card[-1] == 1
