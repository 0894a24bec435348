"""Closest points on a triangle mesh, by a local search from a nearby vertex.

Each query starts at a vertex the caller knows to be near it (decimation: an original vertex
merged into a decimated point, or the point an original vertex merged into) and walks from face
to face while the distance falls, to a local minimum: a few faces per query, no tree over the
whole mesh. It finds the global closest point when the start is near enough.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgen.jit import Kernel, prange, read_only
from hairgen.mesh import faces_round

# Queries a thread of the search takes at a time
CHUNK = 256


def _closest_on_triangle(px, py, pz, X, a, b, c):
    """Barycentric coordinates (wa, wb, wc) of the point of triangle X[a], X[b], X[c] closest
    to (px, py, pz): the Voronoi-region walk of Ericson, Real-Time Collision Detection §5.1.5.
    A coordinate is exactly 0 when the point lies on the opposite edge; a degenerate triangle's
    0/0 gives 1/3 (compiled: a helper of _search_kernel)."""
    ax, ay, az = X[a, 0], X[a, 1], X[a, 2]
    abx, aby, abz = X[b, 0] - ax, X[b, 1] - ay, X[b, 2] - az
    acx, acy, acz = X[c, 0] - ax, X[c, 1] - ay, X[c, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return 1.0, 0.0, 0.0
    bpx, bpy, bpz = px - X[b, 0], py - X[b, 1], pz - X[b, 2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return 0.0, 1.0, 0.0
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        t = d1 / (d1 - d3) if d1 != d3 else 1.0 / 3.0
        return 1.0 - t, t, 0.0
    cpx, cpy, cpz = px - X[c, 0], py - X[c, 1], pz - X[c, 2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return 0.0, 0.0, 1.0
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        t = d2 / (d2 - d6) if d2 != d6 else 1.0 / 3.0
        return 1.0 - t, 0.0, t
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        den = (d4 - d3) + (d5 - d6)
        t = (d4 - d3) / den if den != 0.0 else 1.0 / 3.0
        return 0.0, 1.0 - t, t
    den = va + vb + vc
    if den == 0.0:
        return 1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0
    v, w = vb / den, vc / den
    return 1.0 - v - w, v, w


def _seen(a, b, c, search, s, done, previous) -> bool:
    """Whether a corner a, b or c of a face is search[:s] or done[:previous], vertices whose
    faces have all been measured (compiled: a helper of _search_kernel)."""
    for k in range(s):
        if a == search[k] or b == search[k] or c == search[k]:
            return True
    for k in range(previous):
        if a == done[k] or b == done[k] or c == done[k]:
            return True
    return False


def _search_kernel(X, F, start, faces_of, queries, seeds, order, rounds, face, bary, dist2):
    """The local search of `closest`, one query at a time in `order` (n,), CHUNK of them to a
    thread: face (n,), bary (n, 3) and dist2 (n,) are filled in (left as given where the
    search found no face)."""
    n = queries.shape[0]
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        search = np.empty(3, np.int64)
        done = np.empty(3, np.int64)
        for i in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
            _search_one(X, F, start, faces_of, queries, seeds, rounds, face, bary, dist2,
                        order[i], search, done)


def _search_one(X, F, start, faces_of, queries, seeds, rounds, face, bary, dist2, q, search,
                done):
    """Query q of `_search_kernel`, with its scratch search (3,) and done (3,) (compiled: a
    helper of _search_kernel)."""
    px, py, pz = queries[q, 0], queries[q, 1], queries[q, 2]
    search[0] = seeds[q]
    searched, previous = 1, 0
    for _ in range(rounds):
        best, found = np.inf, -1
        b0 = b1 = b2 = 0.0
        for s in range(searched):
            v = search[s]
            for j in range(start[v], start[v + 1]):
                f = faces_of[j]
                a, b, c = F[f, 0], F[f, 1], F[f, 2]
                # A face round an earlier vertex of this round was seen first there; one
                # round the last round's vertices is no nearer than the distance that
                # round found, so it cannot be this round's best: skipping either leaves
                # the result as it was.
                if _seen(a, b, c, search, s, done, previous):
                    continue
                w0, w1, w2 = _closest_on_triangle(px, py, pz, X, a, b, c)
                dx = w0 * X[a, 0] + w1 * X[b, 0] + w2 * X[c, 0] - px
                dy = w0 * X[a, 1] + w1 * X[b, 1] + w2 * X[c, 1] - py
                dz = w0 * X[a, 2] + w1 * X[b, 2] + w2 * X[c, 2] - pz
                d = dx * dx + dy * dy + dz * dz
                if d < best:  # ties: the first face seen
                    best, found, b0, b1, b2 = d, f, w0, w1, w2
        if found < 0 or not best < dist2[q]:
            break
        dist2[q], face[q] = best, found
        bary[q, 0], bary[q, 1], bary[q, 2] = b0, b1, b2
        # Done where the point has weight at a search vertex (inside the face, or on an
        # edge or vertex whose faces were all seen: a local minimum); else go round the
        # best face's corners.
        weight = 0.0
        for k, w in ((0, b0), (1, b1), (2, b2)):
            for s in range(searched):
                if F[found, k] == search[s] and w > weight:
                    weight = w
        if weight > 0.0:
            break
        for k in range(searched):
            done[k] = search[k]
        previous = searched
        for k in range(3):
            search[k] = F[found, k]
        searched = 3


_search = Kernel(_search_kernel, helpers=(_search_one, _closest_on_triangle, _seen),
                 inline=(_seen,), parallel=True)


@dataclass
class Projection:
    """Closest points of queries (n, 3) on a reference mesh: face (n,), bary (n, 3), dist (n,) m."""

    face: np.ndarray
    bary: np.ndarray
    dist: np.ndarray


class Surface:
    """A mesh closest points are searched on: X (V, 3) m, F (F, 3), and the faces round each
    vertex (CSR, made on first use)."""

    def __init__(self, X: np.ndarray, F: np.ndarray):
        # read-only views: one signature of the search, whatever arrays it is made of
        self.X = read_only(np.ascontiguousarray(X, np.float64))
        self.F = read_only(np.ascontiguousarray(F, np.int64))
        self._round = None

    def faces_round(self) -> tuple[np.ndarray, np.ndarray]:
        """`mesh.faces_round` of this surface, made once."""
        if self._round is None:
            self._round = faces_round(self.F, len(self.X))
        return self._round


def closest(surface: Surface, queries: np.ndarray, start: np.ndarray,
            rounds: int = 8) -> Projection:
    """Closest points of `queries` (n, 3) on the surface, searched locally from `start` (n,)
    vertex ids: the best face around the search vertices; done if the closest point on it has
    a non-zero coordinate at one of them (it is then inside the face, or on an edge or vertex
    all of whose faces were seen: a local minimum of the distance); else search again around
    the best face's corners. At most `rounds` rounds (a few queries at a million-face mesh's
    needle-thin crown need them), and only while the distance falls."""
    n = len(queries)
    face = np.zeros(n, np.int64)
    bary = np.zeros((n, 3))
    dist2 = np.full(n, np.inf)
    first, faces = surface.faces_round()
    start = np.ascontiguousarray(start, np.int64)
    # by start vertex, so that queries searched one after another read nearby faces
    order = np.argsort(start, kind="stable")
    _search(surface.X, surface.F, first, faces,
            read_only(np.ascontiguousarray(queries, np.float64)), start, order, int(rounds),
            face, bary, dist2)
    return Projection(face, bary, np.sqrt(dist2))

