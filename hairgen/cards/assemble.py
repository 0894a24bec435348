"""A level's cards as a triangle mesh on the atlas (SPEC §13, `cardset.CardMesh`).

- Vertices: two per row, the left edge centre − half_width·across (U = 0 of its texture) and
  the right edge centre + half_width·across (U = 1); uv = the texture's rectangle [u0, v0, u1,
  v1] at (U, along / length): V along the strands, the root at v0.
- Faces: two triangles per pair of rows, wound so that their normal is the card's; the cards
  in order of depth, inner first (`blend` draws them in face order, as engines do not sort
  within a mesh). A card's depth is its rows' mean offset along their normals from the
  centroid of every row, (centre − o)·normal: how far out it lies in the hair, unless the
  caller gives one (e.g. the depth under the shell).
- normals the card's normal, tangents its across (+U); root_st and card per vertex.
"""

from __future__ import annotations

import numpy as np

from hairgen.cardset import CardLevel, CardMesh
from hairgen.mesh import Mesh

__all__ = ["card_depths", "card_mesh"]


def card_depths(level: CardLevel) -> np.ndarray:
    """(C,) float64 metres: each card's mean over its rows of (centre − o)·normal, o the
    centroid of the level's rows."""
    o = level.centre.mean(axis=0)
    offset = np.einsum("ij,ij->i", level.centre - o, level.normal)
    rows = np.diff(level.row_start)
    return np.add.reduceat(offset, level.row_start[:-1]) / rows


def card_mesh(level: CardLevel, texture: np.ndarray, rects: np.ndarray,
              depth: np.ndarray | None = None) -> CardMesh:
    """The level's cards as a mesh: card c on rectangle rects[texture[c]] (rects (T, 4) atlas
    UV, `atlas.AtlasLayout.rects`, texture (C,) its `texture` for this level), inner cards'
    faces first by depth (C,) (default `card_depths`)."""
    depth = card_depths(level) if depth is None else np.asarray(depth, float)
    start = level.row_start
    rows = np.diff(start)
    card_of_row = np.repeat(np.arange(level.cards), rows)
    hw = level.half_width[:, None]
    vertices = np.empty((2 * len(level.centre), 3))
    vertices[0::2] = level.centre - hw * level.across
    vertices[1::2] = level.centre + hw * level.across
    rect = np.asarray(rects, float)[np.asarray(texture, np.int64)][card_of_row]  # (R, 4)
    base = level.along[start[:-1]][card_of_row]
    length = (level.along[start[1:] - 1] - level.along[start[:-1]])[card_of_row]
    v = rect[:, 1] + (level.along - base) / np.where(length > 0.0, length, 1.0) * (
        rect[:, 3] - rect[:, 1])
    uv = np.empty((len(vertices), 2))
    uv[0::2, 0], uv[1::2, 0] = rect[:, 0], rect[:, 2]
    uv[0::2, 1] = uv[1::2, 1] = v
    # row i and i + 1 make a quad where both are its card's; the quads by card in depth order
    seg = np.flatnonzero(np.arange(len(level.centre)) + 1 < start[1:][card_of_row])
    rank = np.empty(level.cards, np.int64)
    rank[np.lexsort((np.arange(level.cards), depth))] = np.arange(level.cards)
    i = seg[np.argsort(rank[card_of_row[seg]], kind="stable")]
    left, right = 2 * i, 2 * i + 1
    quad = np.stack([left, right, right + 2, left, right + 2, left + 2], axis=1)
    p = vertices
    n = np.cross(p[quad[:, 1]] - p[quad[:, 0]], p[quad[:, 2]] - p[quad[:, 0]])
    flip = np.einsum("ij,ij->i", n, level.normal[i] + level.normal[i + 1]) < 0.0
    quad[flip] = quad[flip][:, [0, 2, 1, 3, 5, 4]]
    faces = quad.reshape(-1, 3)
    normals = np.repeat(level.normal, 2, axis=0)
    tangents = np.repeat(level.across, 2, axis=0)
    mesh = Mesh(vertices=vertices, faces=faces.astype(np.int64), normals=normals,
                tangents=tangents, uv=uv, uv_faces=faces.astype(np.int64))
    return CardMesh(mesh=mesh, root_st=np.repeat(level.root_st[card_of_row], 2, axis=0),
                    card=np.repeat(card_of_row, 2).astype(np.int32))
