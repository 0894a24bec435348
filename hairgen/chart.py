"""Charts of the shell's (u, v) and their folds (SPEC §5: charts do not overlap).

The flow chart's plane, before packing, is x = W·U, y = −L·s (`FlowPlane`, W x L =
`flow_extent`) with U round the rim and s along the strand (`flow_coordinates`, and back to
(part, u, v): `flow_parameters`). `flow_corners` lays a mesh's per-vertex (U, s) out per face
corner as the flow chart does: cut along the u = 0 meridian, the pole split into one corner per
face. Both the decimation, which hands on (u, v) that do not fold in that plane
(`decimate.transfer`), and the flow chart (`uv.flow`), which asserts it, read the plane through
these, so that the two stages see one plane on every shape.

`repair_chart` unfolds a chart: it moves the chart's vertices -- never the outline: the mesh
boundary, or a chart's outline in an atlas, stays where it is -- by the least motion that
unfolds every triangle (`_project`), falling back to re-deriving a growing region from its ring
by Tutte's barycentric map (`_Tutte`). Its counts go to the stage's report: how many triangles
came folded, how many vertices moved and how far at most. The chart itself is the caller's
(`decimate.transfer.unfold`: the transferred (u, v) in the flow chart's plane;
`uv.atlas.repair_uv`: xatlas's output), given as a `Chart`; the caller's final check stays
the judge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgen.mesh import CAP, edges_with_counts, faces_round
from hairgen.surfaces import (mean_strand_length, rim_coordinate, rim_length, rim_parameter,
                              strand_coordinate, strand_parameter)

# A chart triangle whose doubled area is at most this times its longest edge squared (the sine
# of its smallest angle, about) counts as degenerate: rounding in the packing could turn it.
_DEGENERATE = 1e-12
# Rounds of `repair_chart`'s re-derivation, each a ring wider than the last; iterations without
# progress after which `_project` gives up.
_RELAX_ROUNDS = 12
_PROJECT_PATIENCE = 30


def flow_extent(shape) -> tuple[float, float]:
    """(W, L) metres: the flow chart's natural width (the rim's perimeter, 2πR on the paper's
    hemisphere) and height (the strands' mean length over U, πR/2 + H on the paper's shapes),
    the aspect the packing keeps."""
    return rim_length(shape), mean_strand_length(shape)


@dataclass(frozen=True)
class FlowPlane:
    """The flow chart's plane before packing, metres: x = W·U round the rim (periodic, of period
    W: the cut is no edge of the plane), y = −L·s along the strand (UV's orientation: every valid
    triangle counter-clockwise). width W, length L: `flow_extent`."""

    width: float
    length: float

    @classmethod
    def of(cls, shape) -> FlowPlane:
        return cls(*flow_extent(shape))

    def xy(self, U: np.ndarray, s: np.ndarray) -> np.ndarray:
        """(..., 2) points of the plane at chart coordinates U, s (...)."""
        return np.stack([self.width * U, -self.length * s], axis=-1)

    def coordinates(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """U, s (...) of points xy (..., 2) of the plane: `xy` inverted."""
        return xy[..., 0] / self.width, -xy[..., 1] / self.length


def flow_coordinates(part: np.ndarray, u: np.ndarray, v: np.ndarray, shape
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The flow chart's coordinates (SPEC §5) of surface points (part, u, v) (n,): U (n,) the
    rim's arc-length fraction at azimuth u (`surfaces.rim_coordinate`: u on a round rim) and
    s (n,) the strand's (`surfaces.strand_coordinate`)."""
    return rim_coordinate(u, shape), strand_coordinate(part, u, v, shape)


def flow_parameters(U: np.ndarray, s: np.ndarray, shape, near=None):
    """part (n,) int8, u (n,), v (n,) at flow chart coordinates U, s (n,): `flow_coordinates`
    inverted (`surfaces.rim_parameter`, `surfaces.strand_parameter`), the cap's u in [0, 1).
    flow_coordinates of the result is (U, s) to rounding (s to within two ulps on the paper's
    shapes).

    near: (part, u, v) (n,) kept wherever they already read as (U, s) exactly -- u where its
    rim coordinate is U, (part, v) where the strand coordinate at the new u is s -- so that a
    point moved only across the strands keeps its v on the paper's shapes, and one that did
    not move keeps all three.
    """
    U, s = np.asarray(U, float), np.asarray(s, float)
    if near is None:
        u = np.array(rim_parameter(U, shape))  # (a copy: on a round rim it is U)
        part, v = strand_parameter(u, s, shape)
    else:
        part, u, v = (np.array(a) for a in near)
        moved = rim_coordinate(u, shape) != U
        u[moved] = rim_parameter(U[moved], shape)
        stale = strand_coordinate(part, u, v, shape) != s
        part[stale], v[stale] = strand_parameter(u[stale], s[stale], shape)
    on_cap = part == CAP
    u[on_cap] = np.mod(u[on_cap], 1.0)
    return part, u, v


def flow_corners(faces: np.ndarray, u: np.ndarray, s: np.ndarray, pole: int):
    """Per-vertex chart (u (V,) azimuth, s (V,) strand coordinate) -> per-corner U, s (F, 3),
    wrapped (F, 3) bool and around (F,) bool: the cut along u = 0 and the split pole of SPEC §5.

    A face across the meridian has corners near u = 1 and near u = 0: those near 0 belong at
    U = 1 in this face (wrapped). The pole is a point of the surface but a whole edge (s = 0,
    U in [0, 1]) of the chart: each fan triangle gets its own pole corner, at the mean U of its
    other corners. A face whose corners still spread over more than half a turn goes round the
    crown (around): no straight-edged chart triangle holds it.
    """
    is_pole = faces == pole
    # Pole corners have no azimuth: NaN keeps them out of the span (fmax/fmin skip NaN, and a
    # comparison with NaN is False).
    fu = np.where(is_pole, np.nan, u[faces])
    c0, c1, c2 = fu[:, 0], fu[:, 1], fu[:, 2]  # (elementwise: reductions over 3 are slow)
    span = np.fmax(np.fmax(c0, c1), c2) - np.fmin(np.fmin(c0, c1), c2)
    wrapped = (span > 0.5)[:, None] & (fu < 0.5)
    U = fu + wrapped
    rows = np.flatnonzero(is_pole[:, 0] | is_pole[:, 1] | is_pole[:, 2])
    if len(rows):
        sub = U[rows]
        mean = np.nanmean(np.where(np.isnan(sub).all(axis=1, keepdims=True), 0.5, sub), axis=1)
        U[rows] = np.where(np.isnan(sub), mean[:, None], sub)
    c0, c1, c2 = U[:, 0], U[:, 1], U[:, 2]
    around = np.maximum(np.maximum(c0, c1), c2) - np.minimum(np.minimum(c0, c1), c2) > 0.5
    return U, s[faces], wrapped, around


class Chart:
    """A 2-D chart to repair: xy (n, 2) positions of its n vertices (UV-oriented: every valid
    triangle is counter-clockwise), faces (F, 3) into them, free (n,) the vertices that may
    move, points (n, 3) the vertices in space (metres, for the weights); corners(xy, rows) ->
    ((k, 3, 2) corner positions of faces[rows], (k,) bool faces no straight triangle holds);
    period > 0: x is an azimuth of that period; pole >= 0: the vertex standing for the line
    y = 0 (the crown), never moved."""

    def __init__(self, xy, faces, free, points, corners, period=0.0, pole=-1):
        self.xy, self.faces, self.free, self.points = xy, faces, free, points
        self.corners, self.period, self.pole = corners, period, pole
        self.round = None  # the faces round each vertex (`mesh.faces_round`), when needed

    def bad(self, xy: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """(k,) bool: faces[rows] (all faces if None) flipped, degenerate or not chartable."""
        if rows is None:
            rows = np.arange(len(self.faces))
        return folded_triangles(*self.corners(xy, rows))


def folded_triangles(p: np.ndarray, invalid: np.ndarray) -> np.ndarray:
    """(k,) bool: triangles p (k, 3, 2) clockwise or degenerate, or `invalid` (k,) (no straight
    triangle holds them)."""
    a2, big = _area2_and_span(p)
    # degenerate: the sine of its smallest angle is at rounding level (a packing's scale and
    # offset could turn it over)
    return invalid | (a2 <= _DEGENERATE * big)


def _area2_and_span(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Twice the signed area (k,) of triangles p (k, 3, 2) and their longest edge squared."""
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    a2 = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    d3 = d2 - d1
    big = np.maximum(np.maximum(np.einsum("ij,ij->i", d1, d1), np.einsum("ij,ij->i", d2, d2)),
                     np.einsum("ij,ij->i", d3, d3))
    return a2, big


def repair_chart(chart: Chart, bad: np.ndarray) -> tuple[np.ndarray, dict]:
    """Unfold what is folded in a chart, moving as little as it can; (xy repaired, counts).

    First the least motion (`_project`): the free vertices of the folded triangles, and of any
    triangle that moving them folds, are pushed apart until every triangle is positive again
    with a small margin. That is what a thin triangle round the crown needs, where the straight
    edges of the (azimuth, strand) chart are far from the surface's (a shift of a texel or two
    along the strand), and what a vertex the transfer put a little past its neighbours needs.
    Where that does not settle (a vertex carried several faces away, a wider tangle), a region
    round what is still folded is re-derived from its ring (`_Tutte`) and projected again; the
    region grows by a ring each round until the result is whole. The caller's final check
    stays the judge. bad (F,): the faces `chart.bad` finds folded.
    """
    xy = chart.xy
    report = {"folded_faces": int(np.count_nonzero(bad)), "vertices_moved": 0,
              "max_move": 0.0, "relax_rounds": 0, "unresolved": 0}
    if not bad.any():
        return xy, report
    out, settled = _project(chart, xy, bad)
    tutte = None
    region = np.zeros(len(xy), bool)
    rounds = 0
    while not settled and rounds < _RELAX_ROUNDS:
        rounds += 1
        if tutte is None:
            tutte = _Tutte(chart)
        grow = region.copy()
        grow[chart.faces[bad | chart.bad(out)].ravel()] = True
        if rounds > 1:
            grow = tutte.ring(grow)
        grow &= chart.free
        if not (grow & ~region).any():
            break  # nothing more can move
        region = grow
        relaxed = tutte.solve(region)
        bad = chart.bad(relaxed)
        out, settled = _project(chart, relaxed, bad) if bad.any() else (relaxed, True)
    d = out - xy
    if chart.period > 0:
        d[:, 0] -= chart.period * np.rint(d[:, 0] / chart.period)
    step = np.hypot(d[:, 0], d[:, 1])
    report.update(vertices_moved=int(np.count_nonzero(step > 0)), max_move=float(step.max()),
                  relax_rounds=rounds, unresolved=0 if settled else int(chart.bad(out).sum()))
    return out, report


def _faces_round_some(round_: tuple[np.ndarray, np.ndarray], verts: np.ndarray) -> np.ndarray:
    """The sorted distinct faces round the vertices `verts` (k,), from `mesh.faces_round`."""
    start, face = round_
    lo, count = start[verts], start[verts + 1] - start[verts]
    total = int(count.sum())
    at = np.arange(total) - np.repeat(np.cumsum(count) - count - lo, count)
    return np.unique(face[at])


def _project(chart: Chart, xy: np.ndarray, bad: np.ndarray, margin: float = 1e-3,
             iterations: int = 300, most: int = 4000) -> tuple[np.ndarray, bool]:
    """Least-motion unfolding: (xy, settled).

    Every triangle round a vertex that may move must keep twice its area at least c: margin x
    its longest edge squared (as given) for a folded one, for the others that or what it had,
    whichever is less (nothing gets worse than it was, down to the margin). Each iteration
    moves the corners of every triangle below its bound along the gradient of its area, by the
    step a linear model says reaches 1.5 c, averaged per vertex over its triangles (Jacobi,
    as in position-based dynamics); the vertices of a triangle below its bound become movable,
    so the moving set grows only where it must. Fixed vertices and the pole do not move. It
    stops when the summed shortfall (1 − area/bound over the triangles below their bound) has
    not fallen by 1 % in `_PROJECT_PATIENCE` iterations.
    """
    faces = chart.faces
    n = len(xy)
    if chart.round is None:
        chart.round = faces_round(faces, n)
    out = xy.copy()
    start = np.flatnonzero(bad)
    movable = np.zeros(n, bool)
    movable[faces[bad].ravel()] = True
    movable &= chart.free
    bound = np.full(len(faces), np.nan)
    best, since = np.inf, 0
    for _ in range(iterations):
        rows = _faces_round_some(chart.round, np.flatnonzero(movable))
        fresh = rows[np.isnan(bound[rows])]
        if len(fresh):
            p0, invalid0 = chart.corners(xy, fresh)
            a0, big0 = _area2_and_span(p0)
            want = margin * big0
            folded = invalid0 | (a0 <= _DEGENERATE * big0)
            bound[fresh] = np.where(folded, want, np.minimum(want, a0))
        p, invalid = chart.corners(out, rows)
        a2, _ = _area2_and_span(p)
        low = invalid | (a2 < bound[rows])
        if not low.any():
            # (a folded face with no free corner is not round any movable vertex)
            return out, not chart.bad(out, start).any()
        hit = rows[low]
        # stalled (a tangle the linear steps only shuffle round): leave it to `_Tutte`
        short = float(np.sum(np.where(invalid[low], 1.0,
                                      1.0 - a2[low] / np.maximum(bound[hit], 1e-300))))
        best, since = (short, 0) if short < 0.99 * best else (best, since + 1)
        if since > _PROJECT_PATIENCE:
            break
        movable[faces[hit].ravel()] = True
        movable &= chart.free
        if np.count_nonzero(movable) > most:
            break
        q = p[low]
        x, y = q[:, :, 0], q[:, :, 1]
        # d(2A)/d corner k = perp of the opposite edge: (y_{k+1} − y_{k+2}, x_{k+2} − x_{k+1})
        g = np.stack([np.roll(y, -1, axis=1) - np.roll(y, -2, axis=1),
                      np.roll(x, -2, axis=1) - np.roll(x, -1, axis=1)], axis=2)
        w = chart.free[faces[hit]].astype(float)
        denom = np.einsum("fk,fkc,fkc->f", w, g, g)
        lam = np.where(denom > 0, (1.5 * bound[hit] - a2[low]) / np.maximum(denom, 1e-300), 0.0)
        lam[invalid[low]] = 0.0  # no area to follow: its corners move with their neighbours
        step = (w * lam[:, None])[:, :, None] * g
        idx = faces[hit].ravel()
        count = np.bincount(idx, weights=w.ravel(), minlength=n)
        for c in (0, 1):
            acc = np.bincount(idx, weights=step[:, :, c].ravel(), minlength=n)
            out[:, c] += np.divide(acc, count, out=np.zeros(n), where=count > 0)
    return out, False


class _Tutte:
    """Re-derive a region of a chart from its ring: `solve(region)` puts every region vertex
    at the convex combination of its neighbours with Floater's mean-value weights (tan(θ/2) of
    the corner angles in space over the edge length: positive, and nearly reproducing any chart
    that is smooth on the surface), the ring held at the chart's original positions, so the
    result depends on the region alone. That is Tutte's barycentric map of the region, an
    embedding when its ring is convex; a decimated shell's ring is only roughly so, hence the
    projection after it and the re-check of every face. The pole pulls its neighbours toward
    its line y = 0, not sideways (it is the whole line above them). With a period, each edge
    spans the short way round, as the chart has it."""

    def __init__(self, chart: Chart):
        faces, points = chart.faces, chart.points
        self.chart = chart
        hi, hj, hw = [], [], []
        for c in range(3):  # half-edges i -> j, j' of corner i; tan(θ/2) = |e×e'|/(|e||e'|+e·e')
            i, j, k = faces[:, c], faces[:, (c + 1) % 3], faces[:, (c + 2) % 3]
            e, e2 = points[j] - points[i], points[k] - points[i]
            le, le2 = np.linalg.norm(e, axis=1), np.linalg.norm(e2, axis=1)
            half = (np.linalg.norm(np.cross(e, e2), axis=1)
                    / np.maximum(le * le2 + np.einsum("ij,ij->i", e, e2), 1e-300))
            hi += [i, i]
            hj += [j, k]
            hw += [half / np.maximum(le, 1e-300), half / np.maximum(le2, 1e-300)]
        self.hi, self.hj, self.hw = np.concatenate(hi), np.concatenate(hj), np.concatenate(hw)
        xy = chart.xy
        self.shift = np.zeros(len(self.hi))
        if chart.period > 0:  # x offset of j's copy nearest i
            p = chart.period
            self.shift = -p * np.rint((xy[self.hj, 0] - xy[self.hi, 0]) / p)

    def ring(self, region: np.ndarray) -> np.ndarray:
        """region (n,) bool and its neighbours."""
        out = region.copy()
        out[self.hj[region[self.hi]]] = True
        return out

    def solve(self, region: np.ndarray) -> np.ndarray:
        from scipy.sparse import coo_matrix
        from scipy.sparse.linalg import spsolve

        xy, pole = self.chart.xy, self.chart.pole
        out = xy.copy()
        rows = np.flatnonzero(region)
        index = np.full(len(xy), -1)
        index[rows] = np.arange(len(rows))
        take = region[self.hi]
        i, j, w, off = index[self.hi[take]], self.hj[take], self.hw[take], self.shift[take]
        inside = index[j] >= 0
        k = len(rows)
        sx = j != pole
        ax = coo_matrix((np.concatenate([w[sx], -w[sx & inside]]),
                         (np.concatenate([i[sx], i[sx & inside]]),
                          np.concatenate([i[sx], index[j[sx & inside]]]))), shape=(k, k))
        bx = np.bincount(i[sx], weights=w[sx] * off[sx], minlength=k)
        out_x = sx & ~inside
        bx += np.bincount(i[out_x], weights=w[out_x] * xy[j[out_x], 0], minlength=k)
        ay = coo_matrix((np.concatenate([w, -w[inside]]),
                         (np.concatenate([i, i[inside]]),
                          np.concatenate([i, index[j[inside]]]))), shape=(k, k))
        by = np.bincount(i[~inside], weights=w[~inside] * xy[j[~inside], 1], minlength=k)
        out[rows, 0] = spsolve(ax.tocsc(), bx)
        out[rows, 1] = spsolve(ay.tocsc(), by)
        return out


def interior_vertices(faces: np.ndarray, n: int) -> np.ndarray:
    """(n,) bool: the vertices of faces (F, 3) off their boundary (edges used once)."""
    out = np.ones(n, bool)
    edges, counts = edges_with_counts(faces)
    out[edges[counts == 1].ravel()] = False
    return out
