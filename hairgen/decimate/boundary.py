"""The boundary loop after the library (SPEC §4: it keeps its place): checked, thinned, reported.

Both libraries keep every full-resolution boundary vertex, so `coarsen_boundary` thins the loop
itself with half-edge collapses onto neighbouring boundary vertices: the boundary vertices that
remain are original ones, on the original polyline.
"""

from __future__ import annotations

import numpy as np

from hairgen.decimate.meshes import Decimated, Full, boundary_loop
from hairgen.decimate.orientation import INWARD_COS, cosines, outward
from hairgen.errors import BuildError
from hairgen.mesh import face_normals

# Removing a boundary vertex may cut the loop by at most this fraction of the new edge's length
# (0.05: an arc turning 23° per edge). Where that keeps the boundary from giving up its share,
# another library pass takes it from the interior.
CHORD_TOLERANCE = 0.05
# A boundary collapse must not turn any triangle by more than this, nor make one worse than
# _MIN_QUALITY (1 is equilateral) unless it already was.
_MAX_TURN_COS = np.cos(np.radians(40.0))
_MIN_QUALITY = 0.1
# Boundary vertices whose original polyline turns more than this are corners and stay.
_CORNER_COS = np.cos(np.radians(50.0))


def require_boundary_kept(dec: Decimated, X: np.ndarray, loop: np.ndarray, method: str):
    """Both methods are run so as never to move or drop a boundary vertex; check that they did
    not: dec's boundary loop is `loop` (vertex ids of the input, X (V, 3)) in the same order,
    at the same places."""
    mine = boundary_loop(dec.faces, len(dec.points))
    was = dec.orig[mine]
    at = np.flatnonzero(loop == was[0])
    if (len(mine) != len(loop) or len(at) != 1
            or not np.array_equal(np.roll(loop, -int(at[0])), was)
            or not np.array_equal(dec.points[mine], X[was])):
        raise BuildError(f"decimate: {method} moved the boundary, the hair's edge (SPEC §4: it "
                         f"keeps its place)")


def coarsen_boundary(dec: Decimated, full: Full, budget: int,
                     rng: np.random.Generator) -> int:
    """Remove up to `budget` boundary vertices by half-edge collapses onto a boundary neighbour,
    in place (dec.faces rows rewritten, merged points left unused). Returns how many.

    Each collapse removes the boundary triangle on the collapsed edge, so one face. Shortest new
    boundary edge first; refused at corners (the original polyline turning by over 50°), where
    the new edge would cut the original polyline by more than CHORD_TOLERANCE of its length,
    where the two vertices share a neighbour besides the triangle's apex (link condition), or
    where a re-attached triangle would turn over or become a sliver. Rounds of independent
    collapses: no removed vertex is in the closed neighbourhood of another collapse's two
    vertices, so the checks made before a round hold after it.
    """
    if budget <= 0:
        return 0
    P, G = dec.points, dec.faces
    n = len(P)
    loop = boundary_loop(G, n)
    on = np.zeros(n, bool)
    on[loop] = True
    nxt = np.full(n, -1, np.int64)
    prv = np.full(n, -1, np.int64)
    nxt[loop] = np.roll(loop, -1)
    prv[loop] = np.roll(loop, 1)
    t = full.loop_pos[dec.orig]  # place along the original loop of each boundary point
    L = len(full.loop)
    O = full.X[full.loop]
    e_in, e_out = O - np.roll(O, 1, axis=0), np.roll(O, -1, axis=0) - O
    corner = np.einsum("ij,ij->i", e_in, e_out) < _CORNER_COS * np.maximum(
        np.linalg.norm(e_in, axis=1) * np.linalg.norm(e_out, axis=1), 1e-300)
    sub = np.flatnonzero(on[G[:, 0]] | on[G[:, 1]] | on[G[:, 2]])  # all faces that can change
    dead = np.zeros(len(G), bool)
    removed = 0
    merged = np.arange(n)
    while removed < budget:
        live = sub[~dead[sub]]
        f = G[live]
        cand = loop[on[loop]]
        p, q = prv[cand], nxt[cand]
        ok = (p != q) & (nxt[q] != p) & ~corner[t[cand]]  # corners stay; so does a triangle
        cand, p, q = cand[ok], p[ok], q[ok]
        err = _chord_error(full, t[p], t[q], P[p], P[q], L)
        length = np.linalg.norm(P[q] - P[p], axis=1)
        ok = err <= CHORD_TOLERANCE * length
        cand, p, q, length = cand[ok], p[ok], q[ok], length[ok]
        if not len(cand):
            break
        keep_p = _collapse_checks(P, f, cand, p, full.part is not None)
        keep_q = _collapse_checks(P, f, cand, q, full.part is not None)
        # Prefer the direction whose worst re-attached triangle is better.
        into = np.where(keep_p >= keep_q, p, q)
        ok = np.maximum(keep_p, keep_q) > -np.inf
        cand, into, length = cand[ok], into[ok], length[ok]
        if not len(cand):
            break
        order = np.lexsort((rng.random(len(cand)), length))
        key = np.empty(len(cand), np.int64)
        key[order] = np.arange(len(cand))
        win = _independent(f, n, cand, into, key)
        win = win[np.argsort(key[win])][: budget - removed]
        b, a = cand[win], into[win]
        if not len(b):
            break
        # Apply: the face on edge (a, b) goes, b's other faces take a instead.
        rows = live[np.isin(f, b).any(axis=1)]
        gb = G[rows]
        target = np.full(n, -1, np.int64)
        target[b] = a
        has_a = (gb[:, :, None] == a[None, None, :]).any(axis=1)  # (rows, winners)
        has_b = (gb[:, :, None] == b[None, None, :]).any(axis=1)
        dead[rows[(has_a & has_b).any(axis=1)]] = True
        hit = target[gb]
        G[rows] = np.where(hit >= 0, hit, gb)
        pb, nb = prv[b], nxt[b]
        nxt[pb] = nb
        prv[nb] = pb
        on[b] = False
        merged[b] = a
        removed += len(b)
    dec.faces = G[~dead]
    # An original vertex owned by a removed point now belongs to the point it merged into.
    while True:
        nxt_m = merged[merged]
        if np.array_equal(nxt_m, merged):
            break
        merged = nxt_m
    dec.owner = merged[dec.owner]
    return removed


def _chord_error(full: Full, tp, tq, Pp, Pq, L) -> np.ndarray:
    """(c,) largest distance of the original boundary vertices from place tp to place tq (along
    the original loop) to the segment Pp-Pq."""
    span = (tq - tp) % L  # points strictly inside: tp+1 .. tq-1
    count = np.maximum(span - 1, 0)
    err = np.zeros(len(tp))
    total = int(count.sum())
    if total == 0:
        return err
    owner = np.repeat(np.arange(len(tp)), count)
    offset = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
    pts = full.X[full.loop[(tp[owner] + 1 + offset) % L]]
    np.maximum.at(err, owner, _point_segment(pts, Pp[owner], Pq[owner]))
    return err


def _quality(P: np.ndarray, faces: np.ndarray, fn: np.ndarray) -> np.ndarray:
    """(m,) shape 4√3·area / Σ edge² of faces (m, 3) over points P (n, 3), 1 for equilateral,
    0 for degenerate; fn (m, 3) their face_normals (already at hand: not computed again)."""
    A, B, C = P[faces[:, 0]], P[faces[:, 1]], P[faces[:, 2]]
    n = np.linalg.norm(fn, axis=-1)
    e = (np.einsum("...i,...i->...", B - C, B - C) + np.einsum("...i,...i->...", C - A, C - A)
         + np.einsum("...i,...i->...", A - B, A - B))
    return 2.0 * np.sqrt(3.0) * n / np.maximum(e, 1e-300)


def _collapse_checks(P, f, b, a, shell: bool) -> np.ndarray:
    """For half-edge collapses b -> a (boundary edge), the worst quality of the re-attached
    triangles, or -inf where the collapse is refused (link condition, a triangle turning more
    than 40° or, on the shell, inward, a new sliver, or not exactly one triangle on the edge)."""
    c = len(b)
    score = np.full(c, np.inf)
    ci, fi = _incident_pairs(f, b)
    rows = f[fi]
    has_a = (rows == a[ci, None]).any(axis=1)
    on_edge = np.bincount(ci[has_a], minlength=c)
    score[on_edge != 1] = -np.inf
    moved = ~has_a
    ci_m, r = ci[moved], rows[moved]
    new = np.where(r == b[ci_m, None], a[ci_m, None], r)
    n_old = face_normals(P, r)
    n_new = face_normals(P, new)
    cos = cosines(n_old, n_new)
    q_old = _quality(P, r, n_old)
    q_new = _quality(P, new, n_new)
    bad = (cos < _MAX_TURN_COS) | (q_new < np.minimum(_MIN_QUALITY, q_old))
    if shell:
        bad |= cosines(n_new, outward(P[new].mean(axis=1))) < INWARD_COS
    score[np.unique(ci_m[bad])] = -np.inf
    np.minimum.at(score, ci_m, q_new)
    # Link condition: the neighbours b and a share are exactly the apex of their triangle.
    nb = _neighbour_keys(f, ci, fi, b)
    ai, af = _incident_pairs(f, a)
    na = _neighbour_keys(f, ai, af, a)
    common = np.intersect1d(nb, na, assume_unique=True) // (int(f.max()) + 1)
    score[np.bincount(common, minlength=c) != 1] = -np.inf
    return score


def _incident_pairs(f: np.ndarray, verts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(candidate index, face row) pairs for the faces of `f` that contain verts[candidate]."""
    order = np.argsort(verts, kind="stable")
    sv = verts[order]
    corner = f.ravel()
    lo = np.searchsorted(sv, corner, side="left")
    hi = np.searchsorted(sv, corner, side="right")
    count = hi - lo
    rows = np.repeat(np.arange(len(corner)) // 3, count)
    start = np.repeat(lo, count)
    offs = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    return order[start + offs], rows


def _neighbour_keys(f, ci, fi, centre) -> np.ndarray:
    """Unique keys cand * N + w for each neighbour w != centre[cand] through faces (ci, fi)."""
    big = int(f.max()) + 1
    w = f[fi]
    keys = ci[:, None] * big + w
    keys = keys[w != centre[ci, None]]
    return np.unique(keys)


def _independent(f: np.ndarray, n: int, b: np.ndarray, a: np.ndarray,
                 key: np.ndarray) -> np.ndarray:
    """Indices of collapses b -> a (priority `key`, lower first) no two of which interfere: no
    removed vertex lies in the closed neighbourhood of another collapse's a or b. Luby-style:
    take the local winners, drop what they block, repeat."""
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])

    def spread(m):  # min over the closed neighbourhood
        out = m.copy()
        np.minimum.at(out, e[:, 0], m[e[:, 1]])
        return out

    def dilate(mask):
        out = mask.copy()
        out[e[mask[e[:, 1]], 0]] = True
        return out

    big = np.iinfo(np.int64).max
    chosen = []
    alive = np.ones(len(b), bool)
    for _ in range(4):
        idx = np.flatnonzero(alive)
        if not len(idx):
            break
        rem = np.full(n, big, np.int64)
        keep = np.full(n, big, np.int64)
        np.minimum.at(rem, b[idx], key[idx])
        np.minimum.at(keep, a[idx], key[idx])
        m_rem, m_any = spread(rem), spread(np.minimum(rem, keep))
        k = key[idx]
        win = idx[(k <= m_rem[a[idx]]) & (k <= m_rem[b[idx]]) & (k <= m_any[b[idx]])]
        chosen.append(win)
        alive[win] = False
        touched = np.zeros(n, bool)
        touched[a[win]] = True
        touched[b[win]] = True
        gone = np.zeros(n, bool)
        gone[b[win]] = True
        blocked_here, blocked_by = dilate(touched), dilate(gone)
        alive &= ~blocked_here[b] & ~blocked_by[a] & ~blocked_by[b]
    return np.concatenate(chosen) if chosen else np.zeros(0, np.int64)


def boundary_report(full: Full, dec: Decimated) -> dict:
    """boundary_drift_m: farthest decimated boundary vertex from the original boundary polyline;
    boundary_chord_m: farthest original boundary vertex from the decimated boundary polyline.

    Each is measured against the stretch of the other polyline the vertex belongs to (the two
    original segments at the original vertex a decimated one was, the decimated edge spanning
    an original vertex), so it is an upper bound of the distance to the whole polyline.
    """
    loop = boundary_loop(dec.faces, len(dec.points))
    L = len(full.loop)
    t = full.loop_pos[dec.orig[loop]]
    Q = dec.points[loop]
    O = full.X[full.loop]
    drift = np.minimum(_point_segment(Q, O[(t - 1) % L], O[t]),
                       _point_segment(Q, O[t], O[(t + 1) % L]))
    order = np.argsort(t)
    ts, Qs = t[order], Q[order]
    k = np.searchsorted(ts, np.arange(L), side="right") - 1  # kept place at or before each
    chord = _point_segment(O, Qs[k % len(ts)], Qs[(k + 1) % len(ts)])
    return {"boundary_vertices": len(loop), "boundary_drift_m": float(drift.max()),
            "boundary_chord_m": float(chord.max())}


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) distance from points p to segments a-b, all (n, 3)."""
    ab = b - a
    s = np.clip(np.einsum("ij,ij->i", p - a, ab)
                / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)
