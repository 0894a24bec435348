"""A card per clump (SPEC §13): a strip along the clump's centre curve, two vertices across.

    centre   the mean of the clump's strands point by point (they are evenly spaced by arc
             length, so point i is the same arc fraction on each), carried to the members'
             mean depth under the shell along the shell's normal at its closest point: the
             root row at the roots' depth (the scalp), the rest at the hair's depth where the
             clump is, so the mean of a curved clump does not sink into the head
    rows     the centre's samples resampled by arc length and bending (`BEND`: more rows where
             it turns), a card's share of the level's vertex budget by its length and turning
    facing   across = T × N (T the centre's tangent, N the shell's normal smoothed along the
             card, so the card twists only as slowly as the shell turns), the card's normal
             across × T: out of the hair; `per_clump: 3` adds the card turned ±60° about T,
             `crossed` is two turned ±45°
    width    half the members' widest spread across at each row, plus half the strands'
             spacing where the clump is (wider where the hair is sparse, so no scalp shows)
    in the hair  every vertex against the welded shell as `strands.checks` measures it: a row
             poking out beyond `checks.OUTSIDE` of thickness is lowered along its normal,
             a turned card narrowed; on a fitted head a row inside the head is narrowed
"""

from __future__ import annotations

import numpy as np

from hairgen.cards.clumps import clump_levels, descriptions, flyaway_strands
from hairgen.cardset import CardLevel
from hairgen.config.cards import cards_per_clump
from hairgen.strands.checks import OUTSIDE, grid_vertex

# A segment's weight for rows: its share of the card's length plus BEND times its turning in
# radians over π
BEND = 2.0
# Turned cards of `per_clump` (radians about the centre line; 0 is the card facing out)
TURNS = {1: (0.0,), 3: (0.0, np.pi / 3, -np.pi / 3), "crossed": (np.pi / 4, -np.pi / 4)}
# Flyaway cards: at most this many rows, this many strand widths wide
FLY_ROWS, FLY_WIDTHS = 8, 4.0
# Rounds of the in-the-hair fit; a row is lowered at most LOWEST of the thickness, then
# narrowed by NARROW a round
FITS, LOWEST, NARROW = 8, 0.5, 0.7


def _unit(a: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    return a / np.where(n > 0, n, 1.0)


def _per_clump_sum(values: np.ndarray, order: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """(C, ...) the sum of values (S, ...) over each clump's strands (order: strands by clump,
    starts: each clump's first place in it)."""
    return np.add.reduceat(values[order], starts, axis=0)


def _along_tangents(centre: np.ndarray, start: np.ndarray) -> np.ndarray:
    """(R, 3) unit tangents of polylines (rows centre (R, 3), card c's from start[c]):
    central differences, one-sided at the ends."""
    r = len(centre)
    nxt = np.minimum(np.arange(r) + 1, r - 1)
    prv = np.maximum(np.arange(r) - 1, 0)
    last = np.repeat(start[1:] - 1, np.diff(start))
    first = np.repeat(start[:-1], np.diff(start))
    nxt = np.minimum(nxt, last)
    prv = np.maximum(prv, first)
    return _unit(centre[nxt] - centre[prv])


class Shell:
    """The welded full-resolution shell (design frame, with normals) cards are fitted in."""

    def __init__(self, mesh, grown, sampling):
        from hairgen.closest import Surface

        self.mesh = mesh
        self.surface = Surface(mesh.vertices, mesh.faces)
        self.start = grid_vertex(grown.part, grown.u, grown.v, sampling)  # (P,)
        x, n = mesh.vertices[self.start], mesh.normals[self.start]
        # each strand point's depth under the shell at its grid vertex
        self.depth = np.einsum("pd,pd->p", x - grown.strands.points, n)

    def project(self, points: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(closest points (n, 3), unit normals (n, 3)) on the shell of points (n, 3)."""
        from hairgen.closest import closest

        found = closest(self.surface, points, start, rounds=64)
        corners = self.mesh.faces[found.face]
        b = found.bary[:, :, None]
        x = np.sum(self.mesh.vertices[corners] * b, axis=1)
        return x, _unit(np.sum(self.mesh.normals[corners] * b, axis=1))

    def side(self, points: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(signed distance (n,) metres, positive beyond the shell along its closest face's
        outward normal, as `strands.checks.signed_distance`; the closest face's nearest
        corner (n,), to start the next search from) of points (n, 3)."""
        from hairgen.closest import closest

        found = closest(self.surface, points, start, rounds=64)
        corners = self.mesh.faces[found.face]
        x = self.mesh.vertices[corners]
        on = np.sum(x * found.bary[:, :, None], axis=1)
        outward = _unit(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]))
        near = corners[np.arange(len(points)), np.argmax(found.bary, axis=1)]
        return np.einsum("nd,nd->n", points - on, outward), near


def _centres(shell, strands, labels, clumps, k):
    """Each clump's centre samples (C, k, 3), smoothed shell normals (C, k, 3), the members'
    order and starts, the representative strand (C,) and the search starts (C, k)."""
    order = np.argsort(labels, kind="stable")
    count = np.bincount(labels, minlength=clumps)
    starts = np.concatenate([[0], np.cumsum(count)[:-1]])
    points = np.asarray(strands.points).reshape(-1, k, 3)
    mean = _per_clump_sum(points, order, starts) / count[:, None, None]
    depth = _per_clump_sum(shell.depth.reshape(-1, k), order, starts) / count[:, None]
    # the member described most like the clump's mean: where searches on the shell start
    x = descriptions(strands)
    centre_x = _per_clump_sum(x, order, starts) / count[:, None]
    gap = np.sum((x - centre_x[labels]) ** 2, axis=1)
    rank = np.lexsort((gap, labels))
    rep = rank[starts]
    start = shell.start.reshape(-1, k)[rep]
    on, normal = shell.project(mean.reshape(-1, 3), start.ravel())
    on, normal = on.reshape(mean.shape), normal.reshape(mean.shape)
    centre = on - depth[..., None] * normal
    smooth = normal.copy()
    if k > 2:
        smooth[:, 1:-1] = normal[:, :-2] + normal[:, 1:-1] + normal[:, 2:]
    return centre, _unit(smooth), order, starts, count, rep, start


def _rows_per_card(length, turning, k, cards, budget):
    """(C,) rows of each clump's cards within `budget` vertices for `cards` cards a clump: 2
    plus a share of the rest by each card's length (over the mean) and turning."""
    need = length / max(float(np.mean(length)), 1e-12) + BEND * turning / np.pi
    lo, hi = 0.0, float(k)
    rows = np.full(len(length), 2)
    for _ in range(40):
        a = 0.5 * (lo + hi)
        trial = np.clip(np.rint(2 + a * need), 2, k).astype(np.int64)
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
    d = _unit(seg)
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


def _frames(centre, normal, row_start):
    """(across, card normal) (R, 3) of rows: across = T × N, the card's normal across × T."""
    tangent = _along_tangents(centre, row_start)
    across = _unit(np.cross(tangent, normal))
    return across, _unit(np.cross(across, tangent))


def _fit(shell, centre, normal_in, half, start, row_start, tol, head):
    """The rows lowered along their normals (at most LOWEST of the thickness, `tol` / OUTSIDE)
    until no vertex lies beyond the shell by more than `tol`, and narrowed where that is not
    deep enough (and, on a head, where a vertex is inside it)."""
    centre, half = centre.copy(), half.copy()
    room = np.full(len(centre), LOWEST * tol / OUTSIDE)
    starts = [start] * 3
    for _ in range(FITS):
        across, normal = _frames(centre, normal_in, row_start)
        found = [shell.side(centre + s * half[:, None] * across, at)
                 for s, at in zip((-1.0, 0.0, 1.0), starts)]
        starts = [f[1] for f in found]
        side = np.max([f[0] for f in found], axis=0)
        out = np.flatnonzero(side > -tol)
        if not len(out):
            break
        want = side[out] + 2.0 * tol
        down = np.minimum(want, room[out])
        centre[out] -= down[:, None] * normal[out]
        room[out] -= down
        half[out] = np.where(want > down, NARROW * half[out], half[out])
    if head is not None:
        half = _narrowed(head, centre, across, half)
    across, normal = _frames(centre, normal_in, row_start)
    return centre, across, normal, half


def _narrowed(head, centre, across, half):
    """half (R,) halved (up to FITS times) where a row's edge lies inside the head."""
    import igl

    hv, hf = (np.ascontiguousarray(a, dtype=t) for a, t in zip(head, (np.float64, np.int64)))
    for _ in range(FITS):
        edges = np.concatenate([centre - half[:, None] * across, centre + half[:, None] * across])
        inside = (igl.fast_winding_number(hv, hf, np.ascontiguousarray(edges)) >= 0.5)
        inside = inside[:len(centre)] | inside[len(centre):]
        if not inside.any():
            break
        half = np.where(inside, 0.5 * half, half)
    return half


def _turned(shell, centre, across, normal, half, angle, start, tol):
    """(across, normal, half) of the card turned by `angle` about the centre line, narrowed
    until both its edges are in the hair."""
    c, s = np.cos(angle), np.sin(angle)
    a, n = c * across + s * normal, -s * across + c * normal
    if s == 0.0:
        return a, n, half
    half = half.copy()
    starts = [start] * 2
    for _ in range(FITS):
        found = [shell.side(centre + e * half[:, None] * a, at)
                 for e, at in zip((-1.0, 1.0), starts)]
        starts = [f[1] for f in found]
        out = np.maximum(found[0][0], found[1][0]) > -tol
        if not out.any():
            break
        half[out] *= NARROW
    return a, n, half


def _strips(shell, strands, labels, clumps, per, budget, spacing, tol, head):
    """One level's strips along its clumps: a dict of row arrays and card tables, the clumps'
    cards `per_clump` each, within `budget` vertices."""
    k = int(strands.counts[0])
    centre_s, normal_s, order, starts, count, rep, start_s = _centres(
        shell, strands, labels, clumps, k)
    tangent_s = _unit(np.gradient(centre_s, axis=1))
    across_s = _unit(np.cross(tangent_s, normal_s))
    points = np.asarray(strands.points).reshape(-1, k, 3)
    off = np.abs(np.einsum("skd,skd->sk", points - centre_s[labels], across_s[labels]))
    widths = np.asarray(strands.widths).reshape(-1, k)
    spread = np.maximum.reduceat((off + 0.5 * widths)[order], starts, axis=0)
    local = _per_clump_sum(spacing, order, starts) / count
    half_s = spread + 0.5 * local[:, None]
    seg = np.diff(centre_s, axis=1)
    length = np.linalg.norm(seg, axis=-1).sum(axis=1)
    d = _unit(seg)
    turning = np.arccos(np.clip(np.einsum("cjd,cjd->cj", d[:, 1:], d[:, :-1]), -1, 1)).sum(1)
    turns = TURNS[per]
    rows = _rows_per_card(length, turning, k, len(turns), budget)
    index, card, row_start = _resample(centre_s, normal_s, rows, k)
    centre = _interp(centre_s, card, index)
    normal = _unit(_interp(normal_s, card, index))
    half = _interp(half_s, card, index)
    start = start_s[card, np.rint(index).astype(np.int64)]
    centre, across, normal, half = _fit(shell, centre, normal, half, start, row_start, tol, head)
    n = len(turns)
    local_row = np.arange(len(card)) - row_start[card]
    out = {key: np.empty((len(card) * n,) + shape) for key, shape in (
        ("centre", (3,)), ("across", (3,)), ("normal", (3,)), ("half_width", ()))}
    for j, angle in enumerate(turns):
        a, nj, hj = _turned(shell, centre, across, normal, half, angle, start, tol)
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
    centre, across, normal, half = _fit(shell, centre, normal, half, start, row_start, tol, head)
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


def card_levels(cfg, grown, mesh, seed: int, head=None) -> tuple[list[CardLevel], list[dict]]:
    """Each level's cards of `cfg.cards` (the whole config: its cards, strands and sampling)
    from `grown` (`strands.Grown`) in `mesh`, the welded full-resolution shell (design frame,
    with normals), from `seed`; head: the fitted head's (vertices (V, 3), faces (F, 3)) in the
    same frame, or None. Returns the levels, LOD0 first, and each level's manifest figures
    {cards, vertices, triangles, budget}."""
    from scipy.spatial import cKDTree

    section = cfg.cards
    strands = grown.strands
    k = int(strands.counts[0])
    shell = Shell(mesh, grown, cfg.sampling)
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
        if fly:
            room = budget - 4 * clumps * cards_per_clump(per)
            rows = int(min(FLY_ROWS, k, room // (2 * fly)))
            parts.append(_flyaways(shell, strands, flyaway_strands(fly, len(roots), seed),
                                   clumps, rows, tol, head))
            budget_left = budget - 2 * rows * fly
        else:
            budget_left = budget
        parts.insert(0, _strips(shell, strands, labels, clumps, per, budget_left, spacing,
                                tol, head))
        cards = _level(parts)
        rows = np.diff(cards.row_start)
        levels.append(cards)
        reports.append({"cards": cards.cards, "vertices": int(2 * rows.sum()),
                        "triangles": int(2 * (rows - 1).sum()), "budget": int(budget)})
    return levels, reports
