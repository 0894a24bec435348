"""The meshes decimation works with, as plain records: the full-resolution reference and its
boundary loop (`Full`), a library's input (`Prepared`), and the decimated mesh in the making
(`Decimated`), which knows for every original vertex the point it merged into."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from hairgen.closest import Surface
from hairgen.errors import BuildError
from hairgen.jit import Kernel
from hairgen.mesh import Mesh, face_normals, scatter_sum, vertex_normals

if TYPE_CHECKING:
    from hairgen.decimate.crown import Crown


def rows_where(a: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """a[mask] for a 2-D a: np.compress copies the rows at less cost than boolean indexing."""
    return np.compress(mask, a, axis=0)


def extent(X: np.ndarray) -> np.ndarray:
    """(3,) size of the bounding box of X (n, 3), column by column (an axis-0 reduction over
    a million rows is an order of magnitude slower)."""
    return np.array([X[:, k].max() - X[:, k].min() for k in range(X.shape[1])])


def sampled_area2(X: np.ndarray, F: np.ndarray, rows: np.ndarray | None = None) -> float:
    """Twice the area (m²) of the faces F (F, 3) selected by `rows` (F,) bool (all if None),
    estimated from every k-th face, about 20,000 of them."""
    k = max(1, len(F) // 20000)
    f = F[::k] if rows is None else F[::k][rows[::k]]
    return float(np.linalg.norm(face_normals(X, f), axis=1).sum()) * len(F) / len(F[::k])


@dataclass
class Full:
    """The full-resolution reference: X (V, 3) m, F (F, 3), normals (V, 3), part/u/v or None,
    loop (L,) its boundary vertices in order, loop_pos (V,) each vertex's place in loop (-1 off
    the boundary), surface for closest points, cols F's three columns, contiguous
    (per-corner lookups over a million faces are faster on them)."""

    X: np.ndarray
    F: np.ndarray
    normals: np.ndarray
    part: np.ndarray | None
    u: np.ndarray | None
    v: np.ndarray | None
    loop: np.ndarray
    loop_pos: np.ndarray
    surface: Surface
    cols: list[np.ndarray]
    _grid: object = field(default=None, repr=False)

    @staticmethod
    def of(mesh: Mesh) -> Full:
        X, F = mesh.vertices, mesh.faces
        normals = mesh.normals if mesh.normals is not None else vertex_normals(X, F)
        has_uv = mesh.part is not None and mesh.u is not None and mesh.v is not None
        loop = boundary_loop(F, len(X))
        pos = np.full(len(X), -1, np.int64)
        pos[loop] = np.arange(len(loop))
        surface = Surface(X, F)
        cols = [np.ascontiguousarray(surface.F[:, k]) for k in range(3)]
        return Full(X, F, normals, mesh.part if has_uv else None, mesh.u if has_uv else None,
                    mesh.v if has_uv else None, loop, pos, surface, cols)

    @property
    def reference_normals(self) -> np.ndarray | None:
        """What `inverted` checks winding against: None (SPEC §1's N) for the shell."""
        return None if self.part is not None else self.normals

    @property
    def diagonal(self) -> float:
        return float(np.linalg.norm(extent(self.X)))

    def nearest_vertex(self, pts: np.ndarray) -> np.ndarray:
        """(q,) the vertex of X nearest each of pts (q, 3), by `vertex_grid`."""
        return self.vertex_grid().nearest(pts)

    def vertex_grid(self):
        """The `grid.VertexGrid` of X, cells twice the mean vertex spacing, made once (the
        levels of a LOD chain share it)."""
        if self._grid is None:
            from hairgen.decimate.grid import VertexGrid

            spacing = np.sqrt(0.5 * sampled_area2(self.X, self.F) / len(self.X))
            self._grid = VertexGrid(self.X, 2.0 * spacing)
        return self._grid


def boundary_loop(F: np.ndarray, n: int) -> np.ndarray:
    """The boundary vertices of a consistently wound manifold disk, in loop order (L,).

    Around an interior vertex every neighbour follows it in one face and precedes it in another;
    around a boundary vertex one neighbour only follows and another only precedes. So the sum
    of (next - previous) over a vertex's corners is zero exactly on the interior -- one pass of
    bincount, where counting edges would sort 3F keys.
    """
    a, b, c = F[:, 0], F[:, 1], F[:, 2]
    s = np.bincount(a, weights=(b - c).astype(float), minlength=n)
    s += np.bincount(b, weights=(c - a).astype(float), minlength=n)
    s += np.bincount(c, weights=(a - b).astype(float), minlength=n)
    on = s != 0
    if not on.any():
        raise BuildError("decimate: the mesh has no boundary (SPEC §1: a disk has one loop)")
    near = rows_where(F, on[a] | on[b] | on[c])
    d = np.concatenate([near[:, [0, 1]], near[:, [1, 2]], near[:, [2, 0]]])
    d = d[on[d[:, 0]] & on[d[:, 1]]]
    fwd = d[:, 0] * n + d[:, 1]
    boundary = d[~np.isin(fwd, d[:, 1] * n + d[:, 0])]  # directed edges with no twin
    succ = np.full(n, -1, np.int64)
    succ[boundary[:, 0]] = boundary[:, 1]
    if len(boundary) != int(on.sum()) or np.any(succ[boundary[:, 1]] < 0):
        raise BuildError("decimate: the boundary is not one simple loop (SPEC §1)")
    loop = np.empty(len(boundary), np.int64)
    x = int(boundary[0, 0])
    for i in range(len(loop)):
        loop[i] = x
        x = int(succ[x])
    if x != loop[0] or len(np.unique(loop)) != len(loop):
        raise BuildError("decimate: the mesh has more than one boundary loop (SPEC §1)")
    return loop


@dataclass
class Prepared:
    """The mesh handed to a library: X (V0, 3) and normals (V0, 3) of its vertices, faces
    (F0, 3) in its own numbering, keep (V0,) the ids its vertices have in the mesh it was made
    from, to_prep for every vertex of that mesh the prepared vertex that stands for it (a
    part's: its own vertices), shell: the hair shell (outward is SPEC §1's N)."""

    X: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    keep: np.ndarray
    to_prep: np.ndarray
    shell: bool

    @property
    def reference_normals(self) -> np.ndarray | None:
        return None if self.shell else self.normals


def prepare(full: Full, crown: Crown | None, rest: np.ndarray | None = None,
            whole: bool = True) -> Prepared:
    """The library's input: the full mesh's faces selected by `rest` (F,) (all if None) that
    the crown does not replace, and the crown's new faces, over the vertices they use. whole:
    the whole mesh (to_prep maps every original vertex, through the crown's stand-ins); else a
    part (to_prep is the identity of its own vertices)."""
    F = full.F
    if crown is None and rest is None:
        ids = np.arange(len(full.X))
        return Prepared(full.X, full.normals, F, ids, ids, full.part is not None)
    keep_rows = np.ones(len(F), bool) if rest is None else rest.copy()
    added = np.zeros((0, 3), np.int64)
    if crown is not None:
        keep_rows &= ~crown.touch
        added = crown.new
    f = np.concatenate([rows_where(F, keep_rows), added])
    used = np.zeros(len(full.X), bool)
    used[f.ravel()] = True
    keep = np.flatnonzero(used)
    index = np.cumsum(used) - 1
    if whole:
        stand_in = crown.stand_in if crown is not None else np.arange(len(full.X))
        to_prep = index[stand_in]
    else:
        to_prep = np.arange(len(keep))
    return Prepared(full.X[keep], full.normals[keep], index[f], keep, to_prep,
                    full.part is not None)


@dataclass
class Decimated:
    """A decimated mesh in the making: points (n, 3) m, faces (m, 3), orig (n,) the original
    vertex each point was (its survivor; exact for boundary vertices), owner (V,) for every
    original vertex the point it merged into (pymeshlab does not say: there the nearest point),
    undone collapses."""

    points: np.ndarray
    faces: np.ndarray
    orig: np.ndarray
    owner: np.ndarray
    undone: int = 0

    @staticmethod
    def identity(prep: Prepared) -> Decimated:
        """The prepared mesh itself, undecimated."""
        return Decimated(prep.X.copy(), prep.faces.copy(), prep.keep.copy(), prep.to_prep.copy())

    def compact(self) -> Decimated:
        """Drop unused points (boundary vertices merged away), renumbering faces and owners."""
        used = np.zeros(len(self.points), bool)
        used[self.faces.ravel()] = True
        index = np.cumsum(used) - 1
        return Decimated(self.points[used], index[self.faces], self.orig[used],
                         index[self.owner], self.undone)

    def prepared(self, normals: np.ndarray, shell: bool) -> Prepared:
        """This mesh as the input of another library pass (its own numbering); normals (V, 3)
        of the vertices `owner` maps."""
        n = len(self.points)
        normals = scatter_sum(self.owner, normals, n)
        normals /= np.maximum(np.linalg.norm(normals, axis=1), 1e-300)[:, None]
        ids = np.arange(n)
        return Prepared(self.points, normals, self.faces, ids, ids, shell)

    def then(self, later: Decimated) -> Decimated:
        """`later`, a decimation of this mesh, in terms of the original vertices."""
        return Decimated(later.points, later.faces, self.orig[later.orig],
                         later.owner[self.owner], self.undone + later.undone)

    def _members(self, X: np.ndarray):
        """The original vertices grouped by the point they merged into: (order (V,), their
        positions in that order (V, 3), start (n + 1,) of each point's run). Candidate runs are
        then contiguous: a random gather from a million vertices is the slow part."""
        order, start = self._runs()
        return order, X[order], start

    def nearest_original(self, X: np.ndarray) -> np.ndarray:
        """(n,) for each point the nearest original vertex (of X) among those merged into it
        (the last in `_members`' order among equals): `nearest_original_reference`, compiled."""
        order, start = self._runs()
        guess = np.empty(len(self.points), np.int64)
        _nearest_in_runs(np.ascontiguousarray(X, np.float64), order, start,
                         np.ascontiguousarray(self.points, np.float64),
                         np.arange(len(self.points)).reshape(-1, 1), guess)
        return _nearest_where_none(guess, X, self.points)

    def nearest_member(self, X: np.ndarray, pts: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(q,) for each of pts (q, 3) the nearest original vertex (of X) among those merged
        into any of its decimated points (q, k) (the last, corner after corner, among equals):
        `nearest_member_reference`, compiled."""
        order, start = self._runs()
        guess = np.empty(len(pts), np.int64)
        _nearest_in_runs(np.ascontiguousarray(X, np.float64), order, start,
                         np.ascontiguousarray(pts, np.float64),
                         np.ascontiguousarray(points, np.int64), guess)
        return _nearest_where_none(guess, X, pts)

    def _runs(self) -> tuple[np.ndarray, np.ndarray]:
        """(order (V,), start (n + 1,)): the original vertices grouped by the point they merged
        into, point p's being order[start[p]:start[p + 1]]."""
        n = len(self.points)
        order = np.argsort(self.owner.astype(np.uint16 if n < 65536 else np.int64), kind="stable")
        start = np.concatenate([[0], np.cumsum(np.bincount(self.owner, minlength=n))])
        return order, start

    def nearest_original_reference(self, X: np.ndarray) -> np.ndarray:
        """`nearest_original` in numpy: every point's run of candidates at once."""
        order, grouped, start = self._members(X)
        n = len(self.points)
        diff = grouped - np.repeat(self.points, np.diff(start), axis=0)
        d = np.einsum("ij,ij->i", diff, diff)
        counts = np.diff(start)
        best = np.full(n, np.inf)
        # Runs are non-empty but where pymeshlab's nearest-point owners passed a point by.
        best[counts > 0] = np.minimum.reduceat(d, start[:-1][counts > 0])
        hit = np.flatnonzero(d == np.repeat(best, counts))
        guess = np.full(n, -1, np.int64)
        guess[np.searchsorted(start, hit, side="right") - 1] = order[hit]
        return _nearest_where_none(guess, X, self.points)

    def nearest_member_reference(self, X: np.ndarray, pts: np.ndarray, points: np.ndarray
                                 ) -> np.ndarray:
        """`nearest_member` in numpy: every query's candidates at once."""
        order, grouped, start = self._members(X)
        count = (start[points + 1] - start[points]).ravel()
        q = np.repeat(np.repeat(np.arange(len(pts)), points.shape[1]), count)
        at = np.arange(int(count.sum())) + np.repeat(start[points].ravel() - np.cumsum(count)
                                                      + count, count)
        diff = grouped[at] - pts[q]
        d = np.einsum("ij,ij->i", diff, diff)
        best = np.full(len(pts), np.inf)
        np.minimum.at(best, q, d)
        guess = np.full(len(pts), -1, np.int64)
        hit = d == best[q]
        guess[q[hit]] = order[at[hit]]
        return _nearest_where_none(guess, X, pts)


def _nearest_in_runs_kernel(X, order, start, pts, points, guess):
    """guess[i] = the vertex of X nearest pts[i] among the runs order[start[p]:start[p + 1]]
    of the points p = points[i, :], the last among equals (−1: the runs are empty); squared
    distances summed x, y, z as the references' einsum does."""
    for i in range(pts.shape[0]):
        best, arg = np.inf, -1
        for c in range(points.shape[1]):
            p = points[i, c]
            for k in range(start[p], start[p + 1]):
                v = order[k]
                dx, dy, dz = X[v, 0] - pts[i, 0], X[v, 1] - pts[i, 1], X[v, 2] - pts[i, 2]
                d = dx * dx + dy * dy + dz * dz
                if d <= best:
                    best, arg = d, v
        guess[i] = arg


_nearest_in_runs = Kernel(_nearest_in_runs_kernel, nogil=True)


def _nearest_where_none(guess: np.ndarray, X: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """guess (q,) original vertex ids, with the nearest vertex of X (V, 3) to pts (q, 3) where
    guess is -1: a decimated point no original vertex merged into (pymeshlab's owners are
    nearest points, which can pass a point by) still needs a search start inside X."""
    none = guess < 0
    if none.any():
        from scipy.spatial import cKDTree

        guess[none] = cKDTree(X).query(pts[none])[1]
    return guess
