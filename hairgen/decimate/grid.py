"""Nearest vertices by a uniform grid of cells: where a coarse level of a LOD chain is measured
against the full-resolution surface, the searches start from the nearest full vertex
(deviation.py), which gathering every original vertex merged into a big face's corners would
find at many times the cost (scipy.spatial's import alone takes longer than the searches).

`VertexGrid.nearest` is a compiled kernel, one query after another, beside its plain numpy
reference `nearest_reference` (all queries at once, ring by ring), which it answers the same.
"""

from __future__ import annotations

import math

import numpy as np

from hairgen.jit import Kernel, read_only

# Give up widening the search around a query after this many rings of cells: the rest are
# found by brute force (a query far off the surface; none are).
_MAX_RINGS = 8


class VertexGrid:
    """The vertices X (V, 3) sorted into cubic cells of side `cell` metres."""

    def __init__(self, X: np.ndarray, cell: float):
        self.X, self.cell = X, float(cell)
        self.lo = np.array([X[:, k].min() for k in range(3)]) - self.cell
        ijk = self._cells(X)
        self.dims = ijk.max(axis=0) + 2  # one empty layer of cells on every side
        ids = self._ids(ijk)
        self.order = np.argsort(ids, kind="stable")
        # the runs of equal ids in sorted order (np.unique would sort them again)
        ordered = ids[self.order]
        self.start = np.flatnonzero(np.concatenate([[True], ordered[1:] != ordered[:-1]]))
        self.keys = ordered[self.start]
        self.end = np.append(self.start[1:], len(ordered))

    def _cells(self, P: np.ndarray) -> np.ndarray:
        return np.floor((P - self.lo) / self.cell).astype(np.int64)

    def _ids(self, ijk: np.ndarray) -> np.ndarray:
        return (ijk[..., 0] * self.dims[1] + ijk[..., 1]) * self.dims[2] + ijk[..., 2]

    def nearest(self, pts: np.ndarray) -> np.ndarray:
        """(q,) the index of the vertex nearest each of pts (q, 3) (the lowest index where
        several are as near): `nearest_reference`, compiled."""
        pts = read_only(np.ascontiguousarray(pts, np.float64))
        arg = np.empty(len(pts), np.int64)
        _nearest(read_only(np.ascontiguousarray(self.X, np.float64)), self.order, self.keys,
                 self.start, self.end, self.lo, self.cell, self.dims, _MAX_RINGS, pts, arg)
        return arg

    def nearest_reference(self, pts: np.ndarray) -> np.ndarray:
        """(q,) the index of the vertex nearest each of pts (q, 3) (the lowest index where
        several are as near): exact, as the cells searched around a query, r rings of them,
        hold every vertex within r·cell of it, and the search widens until the nearest found
        is that near."""
        q = len(pts)
        best = np.full(q, np.inf)
        arg = np.full(q, -1, np.int64)
        home = self._cells(pts)
        todo = np.arange(q)
        for r in range(1, _MAX_RINGS + 1):
            if not len(todo):
                break
            step = np.arange(-r, r + 1)
            offsets = np.stack(np.meshgrid(step, step, step, indexing="ij"), -1).reshape(-1, 3)
            cells = home[todo][:, None, :] + offsets[None]
            inside = np.all((cells >= 0) & (cells < self.dims), axis=2)
            ids = np.where(inside, self._ids(cells), -1)
            at = np.clip(np.searchsorted(self.keys, ids), 0, len(self.keys) - 1)
            found = inside & (self.keys[at] == ids)
            count = np.where(found, self.end[at] - self.start[at], 0).ravel()
            first = np.where(found, self.start[at], 0).ravel()
            total = int(count.sum())
            row = np.repeat(np.repeat(todo, offsets.shape[0]), count)
            within = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
            vertex = self.order[np.repeat(first, count) + within]
            diff = self.X[vertex] - pts[row]
            d2 = np.einsum("ij,ij->i", diff, diff)
            # per query (their candidates are contiguous runs) the nearest, the lowest index
            # among equals
            per = count.reshape(len(todo), -1).sum(axis=1)
            some = per > 0
            runs = (np.cumsum(per) - per)[some]
            near = np.minimum.reduceat(d2, runs) if total else np.zeros(0)
            tie = np.where(d2 == np.repeat(near, per[some]), vertex, np.iinfo(np.int64).max)
            best[todo[some]] = near
            arg[todo[some]] = np.minimum.reduceat(tie, runs) if total else arg[todo[some]]
            todo = todo[~(best[todo] <= (r * self.cell) ** 2)]
        for i in todo:  # far from every vertex: by brute force
            d2 = np.einsum("ij,ij->i", self.X - pts[i], self.X - pts[i])
            arg[i] = int(np.argmin(d2))
        return arg


def _nearest_kernel(X, order, keys, start, end, lo, cell, dims, max_rings, pts, arg):
    """arg[i] = `VertexGrid.nearest_reference` of pts[i]: the cube of r rings of cells around
    its cell, r = 1, 2, ..., until the nearest vertex found is within r·cell (each ring adds
    its shell of cells to those searched), else all of X."""
    for i in range(pts.shape[0]):
        p0, p1, p2 = pts[i, 0], pts[i, 1], pts[i, 2]
        h0 = int(math.floor((p0 - lo[0]) / cell))
        h1 = int(math.floor((p1 - lo[1]) / cell))
        h2 = int(math.floor((p2 - lo[2]) / cell))
        best, found = math.inf, -1
        done = False
        for r in range(1, max_rings + 1):
            for a in range(-r, r + 1):
                for b in range(-r, r + 1):
                    for c in range(-r, r + 1):
                        if max(abs(a), abs(b), abs(c)) != r and r > 1:
                            continue  # searched in an earlier ring
                        c0, c1, c2 = h0 + a, h1 + b, h2 + c
                        if c0 < 0 or c1 < 0 or c2 < 0 or c0 >= dims[0] or c1 >= dims[1] \
                                or c2 >= dims[2]:
                            continue
                        cid = (c0 * dims[1] + c1) * dims[2] + c2
                        k = np.searchsorted(keys, cid)
                        if k >= keys.shape[0] or keys[k] != cid:
                            continue
                        for t in range(start[k], end[k]):
                            v = order[t]
                            d0, d1, d2 = X[v, 0] - p0, X[v, 1] - p1, X[v, 2] - p2
                            d = d0 * d0 + d1 * d1 + d2 * d2
                            if d < best or (d == best and v < found):
                                best, found = d, v
            if best <= (r * cell) ** 2:
                done = True
                break
        if not done:  # far from every vertex: by brute force
            best, found = math.inf, -1
            for v in range(X.shape[0]):
                d0, d1, d2 = X[v, 0] - p0, X[v, 1] - p1, X[v, 2] - p2
                d = d0 * d0 + d1 * d1 + d2 * d2
                if d < best:
                    best, found = d, v
        arg[i] = found


_nearest = Kernel(_nearest_kernel, nogil=True)
