"""A card per clump (SPEC §13): a strip along the clump's centre curve, two vertices across.

    centre   the mean of the clump's strands point by point (they are evenly spaced by arc
             length, so point i is the same arc fraction on each), carried along the shell's
             normal at its closest point to its outermost member's depth under the shell less
             the strands' shallowest, plus `SHALLOW` (so the mean of a curved clump does not
             sink into the head, and the cards' silhouette reaches the shell's), deeper where
             the card is wide and the shell curves away from its edges; the root row the roots' mean on the scalp's tangent
             plane at the member root nearest it, moved back along the card to its hindmost
             roots (so the crown's scalp is covered)
    rows     the centre's samples resampled by arc length and bending (`BEND`: more rows where
             it turns), a card's share of the level's vertex budget by its length and turning
    facing   across = T × N (T the centre's tangent, N the shell's normal smoothed along the
             card, so the card twists only as slowly as the shell turns), the card's normal
             across × T: out of the hair; `per_clump: 3` adds the card turned ±60° about T,
             `crossed` is two turned ±45°
    width    half the members' widest spread across at each row, plus half the strands'
             spacing where the clump is (wider where the hair is sparse, so no scalp shows)
    chord    each row (but the roots') fitted to the chord between the points at its depth
             under the shell below its edges (`cards.fit.chorded`), so that a wide card on the
             curved hair has both edges just under the shell and its silhouette reaches the shell's
    in the hair  every vertex and row centre against the welded shell (`cards.fit`): a row
             poking out is lowered along its normal, or narrowed where an edge is out
"""

from __future__ import annotations

import numpy as np

from hairgen.cards.clumps import clump_levels, flyaway_strands
from hairgen.cardset import CardLevel
from hairgen.config.cards import cards_per_clump
from hairgen.cards.fit import Shell, chorded, fit_rows, frames, turned, unit
from hairgen.strands.checks import OUTSIDE
from hairgen.strands.grow import DEPTH as STRAND_DEPTH
from hairgen.strands.grow import base_normals

# A segment's weight for rows: its share of the card's length plus BEND times its turning in
# radians over π
BEND = 2.0
# Rows are at least this share of the thickness apart: closer, the centre's jitter in depth
# would turn its tangent
ROW_STEP = 1.0
# A card lies this share of the thickness under the shell where its outermost member is as
# shallow as strands go (so that its silhouette reaches the shell's), deeper as that member is
SHALLOW = 0.05
# A root row is moved back where the card's first segment is within this cosine of the scalp's
# tangent plane, and keeps its next segment within this cosine of its new first
STRAIGHT = 0.7
# Turned cards of `per_clump` (radians about the centre line; 0 is the card facing out)
TURNS = {1: (0.0,), 3: (0.0, np.pi / 3, -np.pi / 3), "crossed": (np.pi / 4, -np.pi / 4)}
# Flyaway cards: at most this many rows, this many strand widths wide
FLY_ROWS, FLY_WIDTHS = 8, 4.0


def _per_clump_sum(values: np.ndarray, order: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """(C, ...) the sum of values (S, ...) over each clump's strands (order: strands by clump,
    starts: each clump's first place in it)."""
    return np.add.reduceat(values[order], starts, axis=0)


def _member_at(values, labels, order, starts, reduce) -> np.ndarray:
    """(C, k) the strand of each clump whose value (S, k) is its clump's `reduce` (np.minimum
    or np.maximum) at each sample."""
    best = reduce.reduceat(values[order], starts, axis=0)
    s, i = np.nonzero(values == best[labels])
    out = np.zeros(best.shape, np.int64)
    out[labels[s], i] = s
    return out


def _centres(shell, strands, labels, clumps, k, least, floor=0.0):
    """Each clump's centre samples (C, k, 3) at `least` (metres) plus its outermost member's
    depth beyond `floor` (None: the members' mean depth), smoothed shell normals (C, k, 3), the
    members' order and starts, the member counts (C,), the member whose root is nearest the
    roots' mean (C,), whose root UV the card takes, the shell's normals (C, k, 3) the centre
    was carried along, its depth (C, k) and how much deeper it may go (C, k), metres."""
    order = np.argsort(labels, kind="stable")
    count = np.bincount(labels, minlength=clumps)
    starts = np.concatenate([[0], np.cumsum(count)[:-1]])
    points = np.asarray(strands.points).reshape(-1, k, 3)
    mean = _per_clump_sum(points, order, starts) / count[:, None, None]
    depths = shell.depth.reshape(-1, k)
    mean_depth = _per_clump_sum(depths, order, starts) / count[:, None]
    # on a fitted head, the members' mean depth (which keeps off the head: the fit does not
    # lower rows there)
    # (off a head: the outermost member's depth less the strands' shallowest, `least` below the
    # shell, since no strand lies in the layer above that and the cards' silhouette must reach
    # the shell's)
    depth = mean_depth if least is None else least + np.maximum(
        np.minimum.reduceat(depths[order], starts, axis=0) - floor, 0.0)
    # how much deeper it may go for its edges' sake: down to the members' mean depth
    room = np.maximum(mean_depth - depth, 0.0)
    near_mean = _member_at(np.sum((points - mean[labels]) ** 2, axis=-1), labels, order, starts,
                           np.minimum)
    start = shell.start.reshape(-1, k)[near_mean, np.arange(k)[None, :]]
    on, normal = shell.project(mean.reshape(-1, 3), start.ravel())
    on, normal = on.reshape(mean.shape), normal.reshape(mean.shape)
    centre = on - depth[..., None] * normal
    # the root row: the roots' mean on the scalp's tangent plane at the member root nearest it
    # (its normal the undisplaced cap's, which the scalp is moved in along)
    roots = points[:, 0]
    gap = np.sum((roots - mean[labels, 0]) ** 2, axis=1)
    near = np.lexsort((gap, labels))[starts]
    at = near * k
    up = base_normals(shell.constants, shell.part[at], shell.u[at], shell.v[at])
    lift = np.einsum("cd,cd->c", roots[near] - mean[:, 0], up)
    centre[:, 0] = mean[:, 0] + lift[:, None] * up
    # the root row moved back as far as a hindmost member root near the card's line, so the scalp
    # behind the roots' mean (at the crown, where nothing grows over it from behind) is covered
    first = unit(centre[:, 1] - centre[:, 0])
    first -= np.einsum("cd,cd->c", first, up)[:, None] * up
    # (only where the card leaves the scalp along it, not straight out of it)
    along_scalp = np.linalg.norm(first, axis=1) > STRAIGHT
    first = unit(first)
    gap = roots - centre[labels, 0]
    ahead = np.einsum("sd,sd->s", gap, first[labels])
    side = np.linalg.norm(np.cross(gap, first[labels]), axis=1)
    hind = _member_at((ahead + 3.0 * side)[:, None], labels, order, starts, np.minimum)[:, 0]
    # on the line, at that root's height off the plane (where the scalp curves away from it)
    moved = centre[:, 0] + ahead[hind, None] * first + np.einsum(
        "cd,cd->c", gap[hind], up)[:, None] * up
    # (not where the card would turn sharply after its new first segment)
    straight = np.einsum("cd,cd->c", unit(centre[:, 1] - moved),
                         unit(centre[:, min(2, k - 1)] - centre[:, 1])) > STRAIGHT
    back = (ahead[hind] < 0.0) & along_scalp & (straight | (k < 3))
    centre[back, 0] = moved[back]
    smooth = normal.copy()
    if k > 2:
        smooth[:, 1:-1] = normal[:, :-2] + normal[:, 1:-1] + normal[:, 2:]
    return centre, unit(smooth), order, starts, count, near, normal, depth, room


def _rows_per_card(length, turning, k, cards, budget, step):
    """(C,) rows of each clump's cards within `budget` vertices for `cards` cards a clump: 2
    plus a share of the rest by each card's length (over the mean) and turning, rows at least
    `step` apart and no more than the k samples."""
    need = length / max(float(np.mean(length)), 1e-12) + BEND * turning / np.pi
    most = np.clip(1 + np.ceil(length / step), 2, k)
    lo, hi = 0.0, float(k)
    rows = np.full(len(length), 2)
    for _ in range(40):
        a = 0.5 * (lo + hi)
        trial = np.clip(np.rint(2 + a * need), 2, most).astype(np.int64)
        if 2 * cards * int(trial.sum()) <= budget:
            lo, rows = a, trial
        else:
            hi = a
    return rows


def _resample(centre, normal, rows, k):
    """(fractional sample index (R,), card of each row (R,), card starts (C + 1,)) of `rows`
    (C,) rows per card, spaced evenly in length plus BEND·turning."""
    seg = np.diff(centre, axis=1)
    length = np.linalg.norm(seg, axis=-1)  # (C, k - 1)
    total = np.maximum(length.sum(axis=1), 1e-12)
    d = unit(seg)
    turn = np.zeros_like(length)
    if k > 2:
        bend = np.arccos(np.clip(np.einsum("cjd,cjd->cj", d[:, 1:], d[:, :-1]), -1.0, 1.0))
        turn[:, 1:] += 0.5 * bend
        turn[:, :-1] += 0.5 * bend
    weight = length / total[:, None] + BEND * turn / np.pi
    g = np.concatenate([np.zeros((len(centre), 1)), np.cumsum(weight, axis=1)], axis=1)
    g = g / np.maximum(g[:, -1:], 1e-12)
    card = np.repeat(np.arange(len(rows)), rows)
    row_start = np.concatenate([[0], np.cumsum(rows)])
    r = np.arange(len(card)) - row_start[card]
    want = r / (rows[card] - 1.0)
    flat = (g + 2.0 * np.arange(len(g))[:, None]).ravel()
    at = np.searchsorted(flat, want + 2.0 * card, side="right") - 1
    at = np.clip(at, card * k, card * k + k - 2)
    lo, hi = flat[at], flat[at + 1]
    t = np.where(hi > lo, (want + 2.0 * card - lo) / np.where(hi > lo, hi - lo, 1.0), 0.0)
    return at - card * k + np.clip(t, 0.0, 1.0), card, row_start


def _interp(samples: np.ndarray, card: np.ndarray, index: np.ndarray) -> np.ndarray:
    """samples (C, k, ...) at fractional indices (R,) of cards (R,)."""
    i = np.minimum(np.floor(index).astype(np.int64), samples.shape[1] - 2)
    t = (index - i).reshape((-1,) + (1,) * (samples.ndim - 2))
    return (1.0 - t) * samples[card, i] + t * samples[card, i + 1]


def _strips(shell, strands, labels, clumps, per, budget, spacing, tol, head):
    """One level's strips along its clumps: a dict of row arrays and card tables, the clumps'
    cards `per_clump` each, within `budget` vertices."""
    k = int(strands.counts[0])
    least = SHALLOW * tol / OUTSIDE
    centre_s, normal_s, order, starts, count, rep, raw, depth, room = _centres(
        shell, strands, labels, clumps, k, least if head is None else None,
        STRAND_DEPTH[0] * tol / OUTSIDE)
    tangent_s = unit(np.gradient(centre_s, axis=1))
    across_s = unit(np.cross(tangent_s, normal_s))
    points = np.asarray(strands.points).reshape(-1, k, 3)
    signed = np.einsum("skd,skd->sk", points - centre_s[labels], across_s[labels])
    off = np.abs(signed)
    # searches for an edge start at the member out farthest on its side, for the centre at
    # the member nearest it
    sides = [_member_at(signed, labels, order, starts, reduce)
             for reduce in (np.minimum, np.maximum)]
    sides.append(_member_at(off, labels, order, starts, np.minimum))
    widths = np.asarray(strands.widths).reshape(-1, k)
    spread = np.maximum.reduceat((off + 0.5 * widths)[order], starts, axis=0)
    local = _per_clump_sum(spacing, order, starts) / count
    half_s = spread + 0.5 * local[:, None]
    # a wide card goes deeper (within room), so that its edges, where the shell curves away
    # from it, stay `least` deep
    sag = half_s ** 2 / (2.0 * shell.radius)
    extra = np.clip(least + sag - depth, 0.0, room)
    extra[:, 0] = 0.0
    centre_s = centre_s - extra[..., None] * raw
    seg = np.diff(centre_s, axis=1)
    length = np.linalg.norm(seg, axis=-1).sum(axis=1)
    d = unit(seg)
    turning = np.arccos(np.clip(np.einsum("cjd,cjd->cj", d[:, 1:], d[:, :-1]), -1, 1)).sum(1)
    turns = TURNS[per]
    rows = _rows_per_card(length, turning, k, len(turns), budget, ROW_STEP * tol / OUTSIDE)
    index, card, row_start = _resample(centre_s, normal_s, rows, k)
    centre = _interp(centre_s, card, index)
    normal = unit(_interp(normal_s, card, index))
    half = _interp(half_s, card, index)
    nearest = np.rint(index).astype(np.int64)
    start = [shell.along(a[card, nearest], index) for a in sides]
    # a root row's edges are searched from their nearest vertices: they lie farther out than
    # any member's root, round the crown's needle-thin faces where a walk can stop short
    roots = row_start[:-1]
    across = frames(centre, normal, row_start)[0][roots]
    for e, at in zip((-1.0, 1.0), start):
        at[roots] = shell.nearest(centre[roots] + e * half[roots, None] * across)
    if head is None:
        centre, normal, half = chorded(shell, centre, normal, half, row_start,
                                       _interp(depth, card, index), start, tol / OUTSIDE)
    centre, across, normal, half = fit_rows(shell, centre, normal, half, row_start, tol, head,
                                        start)
    n = len(turns)
    local_row = np.arange(len(card)) - row_start[card]
    out = {key: np.empty((len(card) * n,) + shape) for key, shape in (
        ("centre", (3,)), ("across", (3,)), ("normal", (3,)), ("half_width", ()))}
    for j, angle in enumerate(turns):
        a, nj, hj = turned(shell, centre, across, normal, half, angle, tol, head)
        at = n * row_start[card] + j * rows[card] + local_row
        out["centre"][at], out["across"][at], out["normal"][at] = centre, a, nj
        out["half_width"][at] = hj
    card_clump = np.repeat(np.arange(clumps), n)
    card_rows = rows[card_clump]
    card_members = count[card_clump]
    member_start = np.concatenate([[0], np.cumsum(card_members)])
    owner = np.repeat(np.arange(len(card_clump)), card_members)
    members = order[starts[card_clump][owner] + np.arange(member_start[-1])
                    - member_start[owner]]
    out.update(rows=card_rows, members=members, member_start=member_start, clump=card_clump,
               root_st=np.asarray(strands.root_st)[rep][card_clump])
    return out


def _flyaways(shell, strands, chosen, first_clump, rows, tol, head):
    """The one-strand cards of strands `chosen` (F,), `rows` rows each, along the strands
    themselves, FLY_WIDTHS strand widths wide; their clumps numbered from `first_clump`."""
    k = int(strands.counts[0])
    at = np.rint(np.linspace(0, k - 1, rows)).astype(np.int64)
    pick = (chosen[:, None] * k + at[None, :]).ravel()
    centre = np.asarray(strands.points)[pick]
    start = shell.start[pick]
    normal = shell.mesh.normals[start]
    half = 0.5 * FLY_WIDTHS * np.asarray(strands.widths)[pick]
    row_start = np.arange(len(chosen) + 1) * rows
    centre, across, normal, half = fit_rows(shell, centre, normal, half, row_start, tol, head,
                                        [start] * 3)
    f = len(chosen)
    return dict(centre=centre, across=across, normal=normal, half_width=half,
                rows=np.full(f, rows), members=chosen.astype(np.int64),
                member_start=np.arange(f + 1), clump=first_clump + np.arange(f),
                root_st=np.asarray(strands.root_st)[chosen])


def _level(parts: list[dict]) -> CardLevel:
    """A CardLevel of strips' dicts (`_strips`, `_flyaways`), cards in their order."""
    joined = {key: np.concatenate([p[key] for p in parts]) for key in (
        "centre", "across", "normal", "half_width", "rows", "clump", "root_st")}
    members, member_start, base = [], [np.zeros(1, np.int64)], 0
    for p in parts:
        members.append(p["members"])
        member_start.append(p["member_start"][1:] + base)
        base += len(p["members"])
    row_start = np.concatenate([[0], np.cumsum(joined["rows"])]).astype(np.int64)
    centre = joined["centre"]
    step = np.linalg.norm(np.diff(centre, axis=0), axis=1)
    step[row_start[1:-1] - 1] = 0.0  # no step from one card's tip to the next card's root
    cum = np.concatenate([[0.0], np.cumsum(step)])
    along = cum - np.repeat(cum[row_start[:-1]], joined["rows"])
    return CardLevel(centre=centre, across=joined["across"], normal=joined["normal"],
                     half_width=joined["half_width"], along=along, row_start=row_start,
                     members=np.concatenate(members).astype(np.int64),
                     member_start=np.concatenate(member_start).astype(np.int64),
                     clump=joined["clump"].astype(np.int64), root_st=joined["root_st"])


def card_levels(cfg, grown, mesh, seed: int, head=None, shape=None, held=None
                ) -> tuple[list[CardLevel], list[dict]]:
    """Each level's cards of `cfg.cards` (the whole config: its cards, strands and sampling)
    from `grown` (`strands.Grown`) in `mesh`, the welded full-resolution shell (design frame,
    with normals), from `seed`; head: the fitted head's (vertices (V, 3), faces (F, 3)) in the
    same frame, or None; shape: the one the strands grew on (a fitted head's), else the
    config's; held: per level, the vertices of its budget kept for something else (the cap),
    or None. Returns the levels, LOD0 first, and each level's manifest figures
    {cards, vertices, triangles, budget} (the strips' vertices and triangles)."""
    from scipy.spatial import cKDTree

    section = cfg.cards
    strands = grown.strands
    k = int(strands.counts[0])
    shell = Shell(mesh, grown, cfg.sampling, cfg.shape if shape is None else shape)
    tol = OUTSIDE * cfg.strands.thickness
    roots = np.asarray(strands.points).reshape(-1, k, 3)[:, 0]
    spacing = cKDTree(roots).query(roots, k=2)[0][:, 1] if len(roots) > 1 else np.zeros(1)
    per = section.per_clump
    levels, reports = [], []
    for level, (labels, budget) in enumerate(zip(clump_levels(strands, section.lods, seed),
                                                 section.level_budgets())):
        clumps = int(section.lods[level])
        parts = []
        fly = section.flyaways if level == 0 else 0
        kept = budget - (0 if held is None else int(held[level]))
        if fly:
            room = kept - 4 * clumps * cards_per_clump(per)
            rows = int(min(FLY_ROWS, k, room // (2 * fly)))
            parts.append(_flyaways(shell, strands, flyaway_strands(fly, len(roots), seed),
                                   clumps, rows, tol, head))
            budget_left = kept - 2 * rows * fly
        else:
            budget_left = kept
        parts.insert(0, _strips(shell, strands, labels, clumps, per, budget_left, spacing,
                                tol, head))
        cards = _level(parts)
        rows = np.diff(cards.row_start)
        levels.append(cards)
        reports.append({"cards": cards.cards, "vertices": int(2 * rows.sum()),
                        "triangles": int(2 * (rows - 1).sum()), "budget": int(budget)})
    return levels, reports
