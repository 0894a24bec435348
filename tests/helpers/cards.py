"""Card levels for the cards' tests and measurements, built without the cards' own geometry:
straight strips in a plane with strands laid on them (for analytic expectations), and strips
along the mean curve of real strands grouped by their roots."""

from __future__ import annotations

import numpy as np

from hairgen.cardset import CardLevel
from hairgen.strands import Strands


def straight_level(lengths, half_widths, rows: int = 5, spacing: float = 1.0,
                   bends=None) -> CardLevel:
    """Cards c = 0.. in the plane z = 0, card c's centre line from (c·spacing, 0, 0) up +y over
    lengths[c] (bent about z by bends[c] radians in all, if given), across +x (turned with the
    bend), normal +z; rows evenly spaced; half_widths[c] metres."""
    lengths, half_widths = np.asarray(lengths, float), np.asarray(half_widths, float)
    cards = len(lengths)
    bends = np.zeros(cards) if bends is None else np.asarray(bends, float)
    centre, across, along, hw = [], [], [], []
    for c in range(cards):
        s = np.linspace(0.0, lengths[c], rows)
        angle = bends[c] * s / lengths[c]  # the tangent turns evenly along the card
        step = np.stack([-np.sin(angle), np.cos(angle), np.zeros(rows)], axis=1)
        ds = lengths[c] / (rows - 1)
        p = np.concatenate([[[0.0, 0.0, 0.0]], np.cumsum(step[:-1] * ds, axis=0)])
        centre.append(p + [c * spacing, 0.0, 0.0])
        across.append(np.stack([np.cos(angle), np.sin(angle), np.zeros(rows)], axis=1))
        along.append(np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0),
                                                                     axis=1))]))
        hw.append(np.full(rows, half_widths[c]))
    r = cards * rows
    return CardLevel(centre=np.concatenate(centre), across=np.concatenate(across),
                     normal=np.tile([0.0, 0.0, 1.0], (r, 1)), half_width=np.concatenate(hw),
                     along=np.concatenate(along),
                     row_start=np.arange(0, r + 1, rows, dtype=np.int64),
                     members=np.arange(0, dtype=np.int64),
                     member_start=np.zeros(cards + 1, np.int64), clump=np.arange(cards),
                     root_st=np.zeros((cards, 2)))


def with_members(level: CardLevel, members: list) -> CardLevel:
    """The level with card c drawing the strands members[c]."""
    start = np.concatenate([[0], np.cumsum([len(m) for m in members])]).astype(np.int64)
    flat = np.concatenate([np.asarray(m, np.int64) for m in members])
    return CardLevel(centre=level.centre.copy(), across=level.across.copy(),
                     normal=level.normal.copy(), half_width=level.half_width.copy(),
                     along=level.along.copy(), row_start=level.row_start.copy(),
                     members=flat, member_start=start, clump=level.clump.copy(),
                     root_st=level.root_st.copy())


def strands_along(level: CardLevel, offsets, points: int = 8, width: float = 1e-4,
                  reach=(0.0, 1.0)):
    """(Strands, members): on each straight card c of `level`, a strand per (across, depth) in
    offsets[c], parallel to its centre line from reach[0] to reach[1] of its length, `points`
    evenly spaced, `width` wide; members[c] the strands on card c."""
    pts, members = [], []
    for c in range(level.cards):
        a, b = int(level.row_start[c]), int(level.row_start[c + 1])
        root, tip = level.centre[a], level.centre[b - 1]
        mine = []
        for x, d in offsets[c]:
            t = np.linspace(reach[0], reach[1], points)[:, None]
            pts.append(root + t * (tip - root) + x * level.across[a] + d * level.normal[a])
            mine.append(len(pts) - 1)
        members.append(mine)
    s = len(pts)
    strands = Strands(counts=np.full(s, points, np.int32), points=np.concatenate(pts),
                      widths=np.full(s * points, width), root_st=np.zeros((s, 2)),
                      clump=np.zeros(s, np.int64))
    return strands, members


def clumped_level(strands: Strands, cards: int, margin: float = 1.5) -> CardLevel:
    """A card per group of strands (Lloyd's k-means on the roots, started from evenly spaced
    strands): a strip along the group's mean curve, across it the side perpendicular to the
    direction out from the strands' centroid, as wide as the group's spread × margin."""
    k = int(strands.counts[0])
    p = strands.points.reshape(-1, k, 3)
    roots = p[:, 0]
    centres = roots[np.linspace(0, len(roots) - 1, cards).astype(np.int64)]
    for _ in range(8):
        label = np.argmin(((roots[:, None] - centres[None]) ** 2).sum(axis=2), axis=1)
        for j in range(cards):
            if np.any(label == j):
                centres[j] = roots[label == j].mean(axis=0)
    middle = strands.points.mean(axis=0)
    centre, across, normal, hw, along, members, row_start = [], [], [], [], [], [], [0]
    kept = [j for j in range(cards) if np.any(label == j)]
    for j in kept:
        group = np.flatnonzero(label == j)
        curve = p[group].mean(axis=0)
        tangent = np.gradient(curve, axis=0)
        tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
        out = curve - middle
        side = np.cross(tangent, out)
        side /= np.linalg.norm(side, axis=1, keepdims=True)
        facing = np.cross(side, tangent)
        spread = np.abs(np.einsum("gkc,kc->gk", p[group] - curve, side)).max(axis=0)
        centre.append(curve)
        across.append(side)
        normal.append(facing)
        hw.append(np.maximum(spread * margin, 2e-3))
        along.append(np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0),
                                                                     axis=1))]))
        members.append(group)
        row_start.append(row_start[-1] + k)
    start = np.concatenate([[0], np.cumsum([len(m) for m in members])]).astype(np.int64)
    return CardLevel(centre=np.concatenate(centre), across=np.concatenate(across),
                     normal=np.concatenate(normal), half_width=np.concatenate(hw),
                     along=np.concatenate(along), row_start=np.array(row_start, np.int64),
                     members=np.concatenate(members).astype(np.int64), member_start=start,
                     clump=np.arange(len(kept), dtype=np.int64),
                     root_st=np.zeros((len(kept), 2)))
