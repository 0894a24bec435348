"""Texture coordinates and strand tangents (SPEC §5): `flow` and `xatlas`.

Conventions (both methods):

- `Mesh.uv` is in the OBJ / USD / Blender convention: origin at the image's lower-left corner,
  V up. (glTF's TEXCOORD_0 has its origin top-left; its writer stores 1 − V.)
- UV seams split only the face-varying `uv` / `uv_faces`; vertices, faces, normals, part, u, v
  are returned untouched.
- Every UV triangle winds counter-clockwise, like its face seen from outside (SPEC §1), so the
  tangent frame has one handedness over the whole asset.
- `tangents` (V, 3) are unit, orthogonal to `normals`, and point along the strands root -> tip:
  the direction of increasing strand coordinate at constant azimuth u, measured on the displaced
  mesh itself (so sway and waves tilt them as they tilt the strands). At the pole every
  direction is a strand; its tangent is taken along the u = 0 meridian's strand (+x in the
  design frame, orthogonalised against the pole's normal).

`flow` layout (one chart, cut along the u = 0 meridian):

- U = x across the strands = the azimuth u (cap u in [0, 1], back u in [0, 1/2]).
- V = y along the strands = 1 − s, s = `surfaces.strand_coordinate` (arc length from the crown
  as a fraction of the strand): the **roots are at the top of the image** and the tips at the
  bottom, as hair hangs, and texel density is even along the strands.
- The natural chart is W = 2πR wide (the rim's and the back's circumference per unit u) and
  L = πR/2 + H tall (a strand's length), in metres. It is scaled uniformly (square texels where
  the surface is developable: the whole back) to fit [p, 1 − p]², p = padding/resolution, and
  centred (`flow_layout`). On a grid mesh the layout depends only on the shape (R, H): the same
  texel maps to the same (u, s) for every sampling and resolution, so one painted strand
  texture fits every variant of a shape; a decimated mesh, whose cut zig-zags between vertices
  near u = 0, widens the box by the straddling faces (3.7 % at the 50k-face default, whose
  decimated crown has wide faces).
- SPEC §5 says the flow chart is "packed by xatlas". It is placed by this affine map instead:
  one chart, an L-shaped rectangle (the back spans half the azimuth), has one sensible
  placement; xatlas's packer takes 0.5 s for it at 50k faces (ten times this whole stage,
  issue 5) and rescales it by its own texel estimate. This is O(n).
- The pole is one vertex but a whole edge of the chart (s = 0, U in [0, 1]): each fan triangle
  gets its own UV corner there, at the mean U of its other two corners. A decimated mesh may
  have no vertex at the crown: then the corner nearest the crown of the face round it stands in
  (`_pole_vertex`), with s = 0.

Repair (SPEC §5: charts do not overlap). A decimated vertex's (u, v) come from closest-point
projection onto the full-resolution displaced mesh: where the displacement is steep a thin
triangle can come out folded in (u, v), and round the crown a thin triangle spanning a wide
angle of azimuth folds in the (U, s) chart although it does not on the surface (the 50k-face
builds of the shipped looks fold 0-6 triangles, nearly all within 1 % of the strand of the
crown). `_repair` moves the chart's vertices -- never the outline: the mesh boundary, and the
cut and the pole's row only as they follow their vertices -- by the least motion that unfolds
every triangle, falling back to re-deriving a growing region from its ring by Tutte's
barycentric map; the report's `repair` counts what came folded, how many vertices moved and
by how many texels at most. Everything else keeps U = azimuth, V = 1 − s exactly. The final
flip check stays: what the repair could not unfold is a BuildError.

`xatlas` charts: xatlas segments and parameterizes the **undisplaced** base shape (each vertex
projected onto its part's sphere or cylinder, same faces), so charts follow the smooth shell, not
the noise; its face-varying result is used for our welded vertices. xatlas runs in a child
process (it can crash or hang on some inputs); a crash or a hang is a BuildError, never a dead
interpreter.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile

import numpy as np

from hairgen.errors import BuildError
from hairgen.jit import Kernel
from hairgen.mesh import (CAP, Mesh, _find, edges_with_counts, face_normals, faces_round,
                          scatter_sum, vertex_normals)
from hairgen.surfaces import back as back_surface
from hairgen.surfaces import cap as cap_surface
from hairgen.surfaces import strand_coordinate

# A vertex of the cap with v at or below this is the pole: its azimuth u means nothing.
POLE_V = 1e-9
# A chart triangle whose doubled area is at most this times its longest edge squared (the sine
# of its smallest angle, about) counts as degenerate: rounding in the packing could turn it.
_DEGENERATE = 1e-12
# Rounds of `_repair`'s re-derivation, each a ring wider than the last; iterations without
# progress after which `_project` gives up.
_RELAX_ROUNDS = 12
_PROJECT_PATIENCE = 30

# Test hook (tests/test_uv.py only): when this environment variable is "segv" the xatlas worker
# kills itself with SIGSEGV, when "hang" it sleeps past any timeout, before doing any work. It
# exists so the crash isolation can be tested against a real dying process; nothing else sets it.
XATLAS_FAULT_ENV = "HAIRGEN_UV_XATLAS_FAULT"

# xatlas's time grows faster than linearly (15-25 s for the default 50k-face decimated shell on a
# 2-core machine); the limit only has to tell a hang from slow work.
XATLAS_TIMEOUT_BASE_S = 120.0
XATLAS_TIMEOUT_PER_FACE_S = 2e-3


def unwrap(mesh: Mesh, cfg, shape, rng: np.random.Generator, *,
           timeout_s: float | None = None) -> tuple[Mesh, dict]:
    """UVs and strand tangents for a disk mesh in the design frame (SPEC §5).

    mesh: vertices (V, 3) metres, faces (F, 3), part/u/v (V,) (SPEC §1; the output of the weld
    or of decimation, whose vertices carry interpolated part/u/v); normals (V, 3) (computed if
    None). cfg: `config.UV`; shape: `config.Shape`. rng is unused: both methods are
    deterministic. timeout_s bounds the xatlas worker (default: XATLAS_TIMEOUT_BASE_S +
    XATLAS_TIMEOUT_PER_FACE_S per face).

    Returns the mesh with uv (T, 2) in [0, 1]², uv_faces (F, 3) and tangents (V, 3), and the
    report (see `uv_report`).
    """
    del rng
    if mesh.part is None or mesh.u is None or mesh.v is None:
        raise BuildError("uv: the mesh carries no part/u/v surface parameters (SPEC §1)")
    if cfg.method not in ("flow", "xatlas"):
        raise BuildError(f"uv: unknown method {cfg.method!r}")
    normals = mesh.normals if mesh.normals is not None else vertex_normals(mesh.vertices,
                                                                          mesh.faces)
    flow = _flow_chart(mesh, shape)
    if cfg.method == "flow":
        if flow.repair["faces_round_the_crown"]:
            # several faces enclose the crown (a fold there): one pole vertex cannot be in all
            raise BuildError(f"uv: flow needs one vertex at the crown (part CAP, v = 0, or a "
                             f"corner of the face round it): "
                             f"{flow.repair['faces_round_the_crown']} faces wrap around it")
        uv, uv_faces, layout = _pack_flow(flow, shape, cfg)
        repair = dict(flow.repair)
        # metres of chart -> texels: the layout's one scale (UV units per metre)
        repair["max_move_texels"] = round(repair.pop("max_move_m") * layout[0] * cfg.resolution,
                                          4)
        repair["crown_vertex_v"] = float(mesh.v[flow.pole]) if flow.pole >= 0 else None
    else:
        if timeout_s is None:
            timeout_s = XATLAS_TIMEOUT_BASE_S + XATLAS_TIMEOUT_PER_FACE_S * len(mesh.faces)
        uv, uv_faces = _xatlas_uv(_base_positions(mesh, shape), mesh.faces, cfg, timeout_s)
        uv, repair = _repair_uv(uv, uv_faces, mesh, cfg.resolution)
    geo = _Faces(mesh.vertices, mesh.faces)
    tangents = _strand_tangents(mesh, normals, flow, geo, shape)
    out = mesh.replace(normals=normals, uv=uv, uv_faces=uv_faces, tangents=tangents)
    strand = flow.s.mean(axis=1) if cfg.method == "flow" else None
    report = uv_report(out, cfg.resolution, cfg.method, strand=strand, geo=geo)
    report["repair"] = repair
    if cfg.method == "flow":
        k, x0, y0 = layout
        width, length = flow_extent(shape)
        # where the strands start and end in V, and U = 0 and 1, for shader authors
        report["layout"] = {"root_v": y0 + k * length, "tip_v": y0,
                            "u_min": x0, "u_max": x0 + k * width}
    if not report["uv_in_range"]:
        raise BuildError("uv: texture coordinates left [0, 1]² (SPEC §5)")
    if report["flipped_faces"]:
        raise BuildError(f"uv: {report['flipped_faces']} UV triangles are flipped or degenerate "
                         f"(SPEC §5: charts do not overlap; {repair['folded_faces']} came "
                         f"folded, the repair left {repair['unresolved']})")
    return out, report


# --------------------------------------------------------------------------------------------
# flow


class _FlowChart:
    """The flow chart, per face corner: U (F, 3) the unwrapped azimuth (in [0, 1] on a grid
    mesh; up to a face's width past 1 where faces straddle the cut), s (F, 3) the strand
    coordinate in [0, 1], key (F, 3) int64 the UV vertex's identity (vertex·2 + wrapped for
    ordinary corners, one of its own per face at the pole); pole the crown's vertex index;
    repair the `_repair_flow` counts for the report."""

    def __init__(self, U, s, key, pole, repair):
        self.U, self.s, self.key, self.pole, self.repair = U, s, key, pole, repair


def _pole_vertex(mesh: Mesh) -> int:
    """The vertex that stands for the crown (the pole of SPEC §1), whose azimuth u means nothing.

    The weld's pole has v = 0. Decimation may remove or move it (the 50k-face decimations of the
    shipped looks leave none: the nearest vertex sits at v = 0.001-0.008, 0.2-1.3 mm off the
    crown, with an arbitrary u). Then the crown lies inside one face, whose corners' azimuths
    wind once round it; no straight-edged (U, s) chart holds that face unless one of its corners
    is the pole, so its corner nearest the crown (least v) stands in. With neither, the cap
    vertex of least v does. Ties go to the lower index (deterministic).
    """
    cap = np.flatnonzero(mesh.part == CAP)
    if not len(cap):
        return -1
    exact = cap[mesh.v[cap] <= POLE_V]
    if len(exact):
        return int(exact[0])
    enclosing = _winding_faces(mesh.faces, mesh.u, mesh.part == CAP)
    if len(enclosing):
        corners = np.unique(mesh.faces[enclosing])
        corners = corners[mesh.part[corners] == CAP]
        return int(corners[np.argmin(mesh.v[corners])])
    return int(cap[np.argmin(mesh.v[cap])])


def _winding_faces(faces: np.ndarray, u: np.ndarray, on_cap: np.ndarray) -> np.ndarray:
    """Indices of the cap faces whose corners' azimuths wind round the crown: the three
    differences u_b − u_a taken the short way round the circle add up to a whole turn."""
    fu = u[faces]
    turn = np.zeros(len(faces))
    for a, b in ((0, 1), (1, 2), (2, 0)):
        d = fu[:, b] - fu[:, a]
        turn += d - np.rint(d)
    return np.flatnonzero((np.abs(turn) > 0.5) & on_cap[faces].all(axis=1))


def _flow_corners(faces: np.ndarray, u: np.ndarray, s: np.ndarray, pole: int):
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


def _flow_chart(mesh: Mesh, shape) -> _FlowChart:
    """Unwrap (u, strand coordinate) per face corner: cut along u = 0, split the pole, and
    repair (`_repair_flow`) what the decimated mesh's transferred (u, v) fold."""
    faces = mesh.faces
    n = len(mesh.vertices)
    pole = _pole_vertex(mesh)
    u = mesh.u
    s = strand_coordinate(mesh.part, mesh.v, shape.radius, shape.height)
    if pole >= 0:
        s = s.copy()
        s[pole] = 0.0  # the crown is the root of every strand
    u, s, repair = _repair_flow(mesh, u, s, pole, shape)
    U, S, wrapped, around = _flow_corners(faces, u, s, pole)
    key = faces * 2 + wrapped
    fpole = faces == pole
    key[fpole] = 2 * n + np.arange(int(np.count_nonzero(fpole)))
    repair["faces_round_the_crown"] = int(np.count_nonzero(around))
    return _FlowChart(U, S, key, pole, repair)


def flow_extent(shape) -> tuple[float, float]:
    """(W, L) metres: the flow chart's natural width (2πR, a full turn of u at the rim) and
    height (πR/2 + H, a strand's length), the aspect the packing keeps."""
    return 2.0 * np.pi * shape.radius, 0.5 * np.pi * shape.radius + shape.height


def flow_layout(shape, resolution: int, padding: int, U_range=(0.0, 1.0), s_range=(0.0, 1.0)
                ) -> tuple[float, float, float]:
    """(k, x0, y0): the flow chart's uniform scale k (UV units per metre) and where U = 0, s = 1
    lands (x0, y0): a point (U, s) of the chart goes to (x0 + k·W·U, y0 + k·L·(1 − s)).

    The box fitted into [p, 1 − p]² (p = padding/resolution) and centred there is U in [0, 1]
    by s in [0, 1], W x L metres -- widened to U_range / s_range where the chart reaches past
    it. A grid mesh has its cut exactly on the u = 0 column, so its chart is exactly [0, 1]²;
    a decimated mesh has no vertex column there, its faces straddling the cut reach up to one
    face's width past U = 1.
    """
    width, length = flow_extent(shape)
    u_lo, u_hi = min(0.0, U_range[0]), max(1.0, U_range[1])
    s_lo, s_hi = min(0.0, s_range[0]), max(1.0, s_range[1])
    k = (1.0 - 2.0 * padding / resolution) / max(width * (u_hi - u_lo), length * (s_hi - s_lo))
    x0 = 0.5 * (1.0 - k * width * (u_hi + u_lo))
    y0 = 0.5 - k * length * (1.0 - 0.5 * (s_lo + s_hi))
    return k, x0, y0


def _pack_flow(flow: _FlowChart, shape, cfg) -> tuple[np.ndarray, np.ndarray, tuple]:
    """uv (T, 2), uv_faces (F, 3) and the layout (k, x0, y0): the chart scaled uniformly into
    [p, 1 − p]², centred."""
    width, length = flow_extent(shape)
    layout = flow_layout(shape, cfg.resolution, cfg.padding,
                         (float(flow.U.min()), float(flow.U.max())),
                         (float(flow.s.min()), float(flow.s.max())))
    k, x0, y0 = layout
    # UV vertices: one per (vertex, wrapped) pair in use, then the per-face pole corners; slots
    # are numbered by key order, which is deterministic.
    key = flow.key.ravel()
    order = np.zeros(int(key.max()) + 1, bool)
    order[key] = True
    index = np.cumsum(order) - 1
    uv_faces = index[flow.key]
    T = int(index[-1]) + 1
    U = np.empty(T)
    s = np.empty(T)
    U[uv_faces.ravel()] = flow.U.ravel()
    s[uv_faces.ravel()] = flow.s.ravel()
    uv = np.stack([x0 + k * width * U, y0 + k * length * (1.0 - s)], axis=1)
    np.clip(uv, 0.0, 1.0, out=uv)  # rounding only: the chart lies within [p, 1 − p]
    return uv, uv_faces, layout


class _Chart:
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
        p, invalid = self.corners(xy, rows)
        a2, big = _area2_and_span(p)
        # degenerate: the sine of its smallest angle is at rounding level (a packing's scale
        # and offset could turn it over)
        return invalid | (a2 <= _DEGENERATE * big)


def _area2_and_span(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Twice the signed area (k,) of triangles p (k, 3, 2) and their longest edge squared."""
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    a2 = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    d3 = d2 - d1
    big = np.maximum(np.maximum(np.einsum("ij,ij->i", d1, d1), np.einsum("ij,ij->i", d2, d2)),
                     np.einsum("ij,ij->i", d3, d3))
    return a2, big


def _repair(chart: _Chart, bad: np.ndarray) -> tuple[np.ndarray, dict]:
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


def _project(chart: _Chart, xy: np.ndarray, bad: np.ndarray, margin: float = 1e-3,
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

    def __init__(self, chart: _Chart):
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


def _repair_flow(mesh: Mesh, u: np.ndarray, s: np.ndarray, pole: int, shape
                 ) -> tuple[np.ndarray, np.ndarray, dict]:
    """Repair the per-vertex flow chart (u (V,) azimuth, s (V,) strand coordinate) where its
    triangles fold; returns the repaired copies (or the inputs) and `_repair`'s counts (the
    largest move in metres of chart, max_move_m).

    A decimated vertex carries (u, v) transferred by closest-point projection onto the
    full-resolution displaced mesh; where the displacement is steep the transfer can fold a
    thin triangle, and round the crown a thin triangle spanning a wide angle of azimuth folds
    in (u, s) although it does not on the surface (the chart's straight edges are far from the
    surface's there). A folded chart triangle overlaps its neighbours (SPEC §5). The chart is
    repaired per vertex, on x = W·u (periodic: the cut is no boundary), y = −L·s (UV's
    orientation), with the mesh boundary fixed, so U and s keep their meaning everywhere but
    at the few vertices moved, and the chart stays one uniform scale of azimuth and strand.
    """
    width, length = flow_extent(shape)
    faces = mesh.faces

    def corners(xy, rows):
        U, S, _, around = _flow_corners(faces[rows], xy[:, 0] / width, -xy[:, 1] / length,
                                        pole)
        return np.stack([width * U, -length * S], axis=2), around

    chart = _Chart(np.column_stack([width * u, -length * s]), faces, None, mesh.vertices,
                   corners, period=width, pole=pole)
    bad = chart.bad(chart.xy)
    if bad.any():
        chart.free = _inside(faces, len(u))  # the mesh boundary is the chart's outline
        if pole >= 0:
            chart.free[pole] = False
    out, report = _repair(chart, bad)
    report["max_move_m"] = report.pop("max_move")
    if out is chart.xy:
        return u, s, report
    u_new = out[:, 0] / width
    on_cap = mesh.part == CAP
    u_new[on_cap] = np.mod(u_new[on_cap], 1.0)
    return u_new, -out[:, 1] / length, report


def _repair_uv(uv: np.ndarray, uv_faces: np.ndarray, mesh: Mesh, resolution: int
               ) -> tuple[np.ndarray, dict]:
    """Unfold flipped triangles of a face-varying atlas (xatlas's) by `_repair` on its UV
    vertices, the charts' outlines fixed (so packing and padding stay); (uv, counts)."""
    where = np.empty(len(uv), np.int64)
    where[uv_faces.ravel()] = mesh.faces.ravel()  # each UV vertex's mesh vertex

    def corners(xy, rows):
        return xy[uv_faces[rows]], np.zeros(len(rows), bool)

    chart = _Chart(uv, uv_faces, None, mesh.vertices[where], corners)
    bad = chart.bad(uv)
    if bad.any():
        chart.free = _inside(uv_faces, len(uv))
    out, report = _repair(chart, bad)
    report["max_move_texels"] = round(report.pop("max_move") * resolution, 4)
    return out, report


def _inside(faces: np.ndarray, n: int) -> np.ndarray:
    """(n,) bool: the vertices of faces (F, 3) off their boundary (edges used once)."""
    out = np.ones(n, bool)
    edges, counts = edges_with_counts(faces)
    out[edges[counts == 1].ravel()] = False
    return out


# --------------------------------------------------------------------------------------------
# tangents


def _strand_tangents(mesh: Mesh, normals: np.ndarray, flow: _FlowChart, geo: "_Faces",
                     shape) -> np.ndarray:
    """(V, 3) unit tangents along the strands (root -> tip), orthogonal to the normals.

    Per face, dP/ds at constant U (the strand direction of the face, from its corners' chart
    coordinates), its unit vector weighted by the face's area onto the vertices. At the pole
    (whose fan faces point every way) and wherever that sum cancels, the analytic strand
    direction of the base surface at the vertex's (part, u, v) is used; at the pole u = 0: +x.
    """
    faces = mesh.faces
    dU1, dU2 = flow.U[:, 1] - flow.U[:, 0], flow.U[:, 2] - flow.U[:, 0]
    ds1, ds2 = flow.s[:, 1] - flow.s[:, 0], flow.s[:, 2] - flow.s[:, 0]
    sign = np.sign(dU1 * ds2 - dU2 * ds1)
    # det·dP/ds = e2·dU1 − e1·dU2; its length from the face's metric (E, F, G)
    a, b = sign * dU1, -sign * dU2
    length = np.sqrt(np.maximum(a * a * geo.G + 2 * a * b * geo.F + b * b * geo.E, 0.0))
    weight = np.divide(geo.area2, length, out=np.zeros_like(length), where=length > 0)
    a *= weight
    b *= weight
    along = geo.e2 * a[:, None] + geo.e1 * b[:, None]
    # per vertex, the sums over its faces
    sums = scatter_sum(faces.ravel(), np.repeat(np.column_stack([along, geo.area2]), 3, axis=0),
                       len(mesh.vertices))
    acc, total = sums[:, :3], sums[:, 3]
    t = _orthogonalise(acc, normals)
    weak = np.einsum("ij,ij->i", t, t) <= (1e-3 * total) ** 2
    pole = np.zeros(len(weak), bool)
    if flow.pole >= 0:
        pole[flow.pole] = True
    weak |= pole
    if np.any(weak):
        t[weak] = _orthogonalise(_base_strand(mesh, weak, pole, shape), normals[weak])
    norm = np.sqrt(np.einsum("ij,ij->i", t, t))
    still = norm <= 1e-12
    if np.any(still):  # a base strand along the normal: any unit vector orthogonal to it
        t[still] = _any_perpendicular(normals[still])
        norm[still] = np.linalg.norm(t[still], axis=1)
    t /= norm[:, None]
    return t


class _Faces:
    """Per-face edge vectors e1 = q1 − q0, e2 = q2 − q0 (F, 3), metres; their metric
    E = e1·e1, F = e1·e2, G = e2·e2 (F,), m²; area2 (F,) twice the face area, m²."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        q0 = vertices[faces[:, 0]]
        self.e1 = vertices[faces[:, 1]] - q0
        self.e2 = vertices[faces[:, 2]] - q0
        self.E = np.einsum("ij,ij->i", self.e1, self.e1)
        self.F = np.einsum("ij,ij->i", self.e1, self.e2)
        self.G = np.einsum("ij,ij->i", self.e2, self.e2)
        self.area2 = np.sqrt(np.maximum(self.E * self.G - self.F * self.F, 0.0))


def _orthogonalise(t: np.ndarray, n: np.ndarray) -> np.ndarray:
    return t - np.sum(t * n, axis=1, keepdims=True) * n


def _base_strand(mesh: Mesh, which: np.ndarray, pole: np.ndarray, shape) -> np.ndarray:
    """(k, 3) dPdv of the base surface at the selected vertices (SPEC §1), the strand direction;
    at the pole the u = 0 meridian's, whatever u the vertex carries."""
    u = np.where(pole, 0.0, mesh.u)[which]
    v = np.where(pole, 0.0, mesh.v)[which]
    part = mesh.part[which]
    on_cap = cap_surface(u, v, shape.radius).dPdv
    on_back = back_surface(u, v, shape.radius, shape.height).dPdv
    return np.where((part == CAP)[:, None], on_cap, on_back)


def _any_perpendicular(n: np.ndarray) -> np.ndarray:
    axis = np.where((np.abs(n[:, 0]) < 0.9)[:, None], [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    return _orthogonalise(axis, n)


# --------------------------------------------------------------------------------------------
# xatlas


def _base_positions(mesh: Mesh, shape) -> np.ndarray:
    """(V, 3) metres: each vertex moved to the closest point of the undisplaced shell of its part
    (SPEC §1) -- radially onto the sphere of radius R (cap) or the cylinder of radius R about z
    (back). This is the smooth shape xatlas segments.

    The closest point rather than cap(u, v) / back(u, v): a decimated vertex carries u, v
    transferred from the full mesh, and where the displacement moves points along the surface
    (the flow and sway terms) a thin decimated triangle can come out folded in (u, v); xatlas
    cuts the shell into ~70 charts around such folds, against ~5 on the projected shell. The
    projection removes the displacement along the normal (waves, locks, noise) and keeps the
    smooth tangential part, so it cannot fold a triangle that was not folded.
    """
    x = mesh.vertices
    r = shape.radius
    on_cap = r * x / np.maximum(np.linalg.norm(x, axis=1), 1e-300)[:, None]
    rho = np.maximum(np.hypot(x[:, 0], x[:, 1]), 1e-300)
    on_back = np.column_stack([r * x[:, 0] / rho, r * x[:, 1] / rho, x[:, 2]])
    return np.where((mesh.part == CAP)[:, None], on_cap, on_back)


# The worker: numpy, scipy and xatlas only (no hairgen import: it runs as `python -c`). Reads
# in.npz, writes out.npz. It packs at resolution − 2·padding (the parent adds the border); if
# xatlas's estimated scale overshoots that, or if a chart came out mirrored (mirrored here, so
# every chart winds CCW), it repacks the charts with add_uv_mesh at an explicit scale, shrinking
# until they fit one atlas.
_WORKER = r"""
import os, sys
fault = os.environ.get(sys.argv[2])
if fault == "segv":
    import signal
    os.kill(os.getpid(), signal.SIGSEGV)
elif fault == "hang":
    import time
    time.sleep(1e6)
import numpy as np
import xatlas

folder = sys.argv[1]
z = np.load(os.path.join(folder, "in.npz"))
inner, padding = int(z["inner"]), int(z["padding"])
atlas = xatlas.Atlas()
atlas.add_mesh(z["positions"], z["faces"])
pack = xatlas.PackOptions()
pack.padding = padding
pack.resolution = inner
pack.rotate_charts = False  # its 90-degree "rotation" is a transpose: it mirrors the chart
atlas.generate(xatlas.ChartOptions(), pack)
vmapping, indices, uvs = atlas[0]
width, height = atlas.width, atlas.height
raw = uvs.astype(np.float64) * [width, height]
charts = atlas.chart_count
if atlas.atlas_count != 1:
    width = height = 0  # force a repack: several atlases overlap in [0, 1]
# Mirrored charts are mirrored back (within their own extent) so every chart winds CCW.
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
n = len(raw)
graph = coo_matrix((np.ones(2 * len(indices)), (indices[:, 0].repeat(2), indices[:, 1:].ravel())),
                   shape=(n, n))
label = connected_components(graph, directed=False)[1]
p = raw[indices]
area = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
        - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1]))
chart_area = np.bincount(label[indices[:, 0]], weights=area, minlength=n)
mirror = chart_area[label] < 0
if mirror.any():
    lo = np.full(n, np.inf)
    hi = np.full(n, -np.inf)
    np.minimum.at(lo, label, raw[:, 0])
    np.maximum.at(hi, label, raw[:, 0])
    raw[mirror, 0] = lo[label[mirror]] + hi[label[mirror]] - raw[mirror, 0]
repacked = 0
if mirror.any() or max(width, height) > inner or width == 0:
    scale = 0.95 * inner / max(np.ptp(raw[:, 0]), np.ptp(raw[:, 1]), 1e-30)
    for attempt in range(40):
        again = xatlas.Atlas()
        again.add_uv_mesh(raw.astype(np.float32), indices)
        pack = xatlas.PackOptions()
        pack.padding = padding
        pack.resolution = inner
        pack.texels_per_unit = float(scale)
        pack.rotate_charts = False
        again.generate(xatlas.ChartOptions(), pack)
        if again.atlas_count == 1:
            break
        scale *= 0.9
    else:
        sys.exit("xatlas: the charts fit no single atlas")
    vm2, indices, uvs = again[0]
    raw = uvs.astype(np.float64) * [again.width, again.height]
    width, height = again.width, again.height
    vmapping = vmapping[vm2]
    repacked = attempt + 1
np.savez(os.path.join(folder, "out.npz"), vmapping=vmapping, indices=indices, raw=raw,
         size=np.array([width, height]), charts=charts, repacked=repacked)
"""


def _xatlas_uv(positions: np.ndarray, faces: np.ndarray, cfg, timeout_s: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """uv (T, 2), uv_faces (F, 3) from xatlas run on (positions, faces) in a child process.

    The shell is scaled to a mean face area of 1 first: xatlas's tolerances are absolute, and on
    a hair-sized shell (faces of a few mm²) they break smooth regions into hundreds of charts.
    The atlas is then scaled uniformly into [p, 1 − p]², p = padding/resolution; it was packed
    at resolution − 2·padding texels, so the gaps between charts keep at least `padding` texels.
    """
    area = 0.5 * np.linalg.norm(face_normals(positions, faces), axis=1)
    scale = 1.0 / np.sqrt(max(float(area.mean()), 1e-300))
    centred = (positions - positions.mean(axis=0)) * scale
    inner = cfg.resolution - 2 * cfg.padding
    with tempfile.TemporaryDirectory(prefix="hairgen-xatlas-") as folder:
        np.savez(os.path.join(folder, "in.npz"), positions=centred.astype(np.float32),
                 faces=faces.astype(np.uint32), inner=inner, padding=cfg.padding)
        try:
            # -P: the working directory stays off the child's sys.path (a stray numpy.py there
            # must not shadow numpy); the environment is the parent's, so it finds the same
            # numpy, scipy and xatlas
            done = subprocess.run([sys.executable, "-P", "-c", _WORKER, folder, XATLAS_FAULT_ENV],
                                  stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise BuildError(f"uv: xatlas timed out after {timeout_s:g} s "
                             f"({len(faces)} faces)") from None
        if done.returncode < 0:
            try:
                name = signal.Signals(-done.returncode).name
            except ValueError:
                name = "unknown"
            raise BuildError(f"uv: xatlas crashed (signal {-done.returncode}, {name}) on "
                             f"{len(faces)} faces")
        if done.returncode != 0:
            tail = done.stderr.decode(errors="replace").strip().splitlines()[-1:] or ["?"]
            raise BuildError(f"uv: xatlas failed (exit status {done.returncode}): {tail[0]}")
        with np.load(os.path.join(folder, "out.npz")) as out:
            vmapping, indices = out["vmapping"].astype(np.int64), out["indices"].astype(np.int64)
            raw, size = out["raw"], out["size"]
    if indices.shape != faces.shape or not np.array_equal(vmapping[indices], faces):
        raise BuildError("uv: xatlas changed the faces (dropped or reordered some)")
    fit = inner / float(max(size.max(), 1))
    uv = (cfg.padding + raw * fit) / cfg.resolution
    np.clip(uv, 0.0, 1.0, out=uv)
    return uv, indices


# --------------------------------------------------------------------------------------------
# statistics


def uv_report(mesh: Mesh, resolution: int, method: str, strand: np.ndarray | None = None,
              geo: _Faces | None = None) -> dict:
    """The manifest's UV statistics (SPEC §5, §6) of a mesh with uv/uv_faces.

    charts                 connected components of the UV triangles (sharing UV vertices)
    flipped_faces          UV triangles wound clockwise or of zero area (0 for a valid map)
    uv_area_stretch        {l2: Sander et al. 2001 L2 texture stretch, normalised so 1 is an
                            isometry up to scale (sqrt(Σ A3·(Γ²+γ²)/2 / Σ A3 · ΣAuv/ΣA3), Γ, γ
                            the singular values of the UV -> surface Jacobian); area_distortion:
                            ½ Σ |Auv/ΣAuv − A3/ΣA3|, the fraction of texture area that would have
                            to move for even texel density (0 = even, < 1); area_ratio_min/max:
                            the extremes over faces of (Auv/A3)/(ΣAuv/ΣA3) (1 = even)}
    texel_density          sqrt(ΣAuv·resolution² / ΣA3), texels per metre
    texel_density_along_strands (given strand (F,), the faces' strand coordinate; for flow,
                            whose V runs along the strands) {min, max, spread = max/min, bands}:
                            texels per metre along V, area-weighted per 1/16 of the strand
    padding_texels_min     the smallest gap between two charts or a chart and the border, texels
    repair                 (unwrap) {folded_faces: chart triangles folded before the repair,
                            vertices_moved, max_move_texels: the largest move, relax_rounds:
                            rounds of region re-derivation (0: least motion sufficed),
                            unresolved: triangles still folded (0, or the build fails); flow
                            also faces_round_the_crown and crown_vertex_v: the transferred v of
                            the vertex standing for the crown, 0 when the mesh kept its pole}
    uv_utilization         ΣAuv, the fraction of the texture covered
    uv_in_range            all uv in [0, 1]²
    """
    uv, uvf = mesh.uv, mesh.uv_faces
    if geo is None:
        geo = _Faces(mesh.vertices, mesh.faces)
    report = {"method": method}
    report.update(_layout_stats(uv, uvf, resolution))
    report.update(_area_stats(uv, uvf, geo, resolution, strand))
    return report


def _layout_stats(uv: np.ndarray, uvf: np.ndarray, resolution: int) -> dict:
    """charts, uv_vertices, padding_texels_min, uv_in_range (see `uv_report`): what depends on
    the charts' outlines only."""
    labels, charts = _uv_charts(uvf, len(uv))
    return {
        "charts": charts,
        "uv_vertices": int(len(uv)),
        "padding_texels_min": round(_padding_texels(uv, uvf, labels, charts, resolution), 4),
        "uv_in_range": bool(np.all((uv >= 0.0) & (uv <= 1.0))),
    }


def _area_stats(uv: np.ndarray, uvf: np.ndarray, geo: _Faces, resolution: int,
                strand: np.ndarray | None) -> dict:
    """flipped_faces, uv_area_stretch, texel_density(_along_strands), uv_utilization (see
    `uv_report`)."""
    p0 = uv[uvf[:, 0]]
    d1, d2 = uv[uvf[:, 1]] - p0, uv[uvf[:, 2]] - p0
    d1x, d1y, d2x, d2y = d1[:, 0], d1[:, 1], d2[:, 0], d2[:, 1]
    a2 = d1x * d2y - d2x * d1y  # twice the signed UV area
    good = a2 > 0
    inv2 = 1.0 / np.where(good, a2, 1.0) ** 2
    # |dP/dU|² and |dP/dV|² of the UV -> surface map, J = [e1 e2]·[d1 d2]⁻¹, from the metric
    su2 = (geo.E * d2y * d2y - 2.0 * geo.F * d1y * d2y + geo.G * d1y * d1y) * inv2
    sv2 = (geo.G * d1x * d1x - 2.0 * geo.F * d1x * d2x + geo.E * d2x * d2x) * inv2
    a3 = 0.5 * geo.area2
    auv = 0.5 * np.abs(a2)
    a3_total = float(a3.sum())
    auv_total = float(auv.sum())
    l2 = float(np.sqrt(np.dot(a3[good], 0.5 * (su2 + sv2)[good]) / a3_total
                       * auv_total / a3_total))
    ratio = (auv / np.maximum(a3, 1e-300)) / (auv_total / a3_total)
    stats = {
        "flipped_faces": int(np.count_nonzero(~good)),
        "uv_area_stretch": {
            "l2": round(l2, 6),
            "area_distortion": round(float(0.5 * np.abs(auv / auv_total
                                                        - a3 / a3_total).sum()), 6),
            "area_ratio_min": round(float(ratio.min()), 6),
            "area_ratio_max": round(float(ratio.max()), 6),
        },
        "texel_density": round(float(np.sqrt(auv_total * resolution ** 2 / a3_total)), 4),
        "uv_utilization": round(auv_total, 6),
    }
    if strand is not None:
        stats["texel_density_along_strands"] = _along_strands(strand, sv2, a3, good, resolution)
    return stats


def _charts_kernel(uv_faces, labels):
    """Union-find over the edges of uv_faces (F, 3); labels (n,) out, numbered by each chart's
    smallest vertex (the root: unions keep the smaller one). Returns the number of charts."""
    parent = np.arange(labels.shape[0])
    for i in range(uv_faces.shape[0]):
        for k in range(1, 3):
            ra, rb = _find(parent, uv_faces[i, 0]), _find(parent, uv_faces[i, k])
            if ra < rb:
                parent[rb] = ra
            elif rb < ra:
                parent[ra] = rb
    charts = 0
    for v in range(labels.shape[0]):
        root = _find(parent, v)
        if root == v:
            labels[v] = charts
            charts += 1
        else:
            labels[v] = labels[root]
    return charts


_charts = Kernel(_charts_kernel, helpers=(_find,))


def _uv_charts(uv_faces: np.ndarray, n_uv: int) -> tuple[np.ndarray, int]:
    """Chart label per UV vertex (n_uv,) and the number of charts (the connected components of
    the UV vertices joined by the faces' edges)."""
    labels = np.empty(n_uv, np.int64)
    charts = _charts(np.ascontiguousarray(uv_faces, np.int64), labels)
    return labels, int(charts)


def _along_strands(strand: np.ndarray, sv2: np.ndarray, a3: np.ndarray, good: np.ndarray,
                   resolution: int, bands: int = 16) -> dict:
    """Texels per metre along the strands, area-weighted per band of strand coordinate.

    strand (F,) the faces' mean strand coordinate; sv2 (F,) = |dP/dV|², (metres per UV unit)²
    along V, which is the strand direction of the flow chart; a3 (F,) face areas, m².
    """
    per_face = resolution / np.sqrt(np.maximum(sv2, 1e-300))
    band = np.clip((strand * bands).astype(np.int64), 0, bands - 1)
    w = np.where(good, a3, 0.0)
    wsum = np.bincount(band, weights=w, minlength=bands)
    dens = np.bincount(band, weights=w * per_face, minlength=bands)
    used = wsum > 0
    mean = dens[used] / wsum[used]
    return {"min": round(float(mean.min()), 4), "max": round(float(mean.max()), 4),
            "spread": round(float(mean.max() / mean.min()), 6), "bands": int(used.sum())}


def _padding_texels(uv: np.ndarray, uv_faces: np.ndarray, labels: np.ndarray, charts: int,
                    resolution: int) -> float:
    """The smallest gap, in texels, from a chart to the texture's border or to another chart.

    Between charts: the least distance from a boundary vertex of one chart to a boundary edge of
    another (the distance between two disjoint polygons is attained at such a pair), searched
    within a radius that doubles until some pair is found.
    """
    border = float(min(uv.min(), 1.0 - uv.max())) * resolution
    if charts <= 1:
        return border
    from scipy.spatial import cKDTree

    edges, counts = edges_with_counts(uv_faces)
    edges = edges[counts == 1]
    a, b = uv[edges[:, 0]], uv[edges[:, 1]]
    mid = 0.5 * (a + b)
    half = 0.5 * float(np.linalg.norm(b - a, axis=1).max())
    edge_chart = labels[edges[:, 0]]
    verts = np.unique(edges)
    vtree, etree = cKDTree(uv[verts]), cKDTree(mid)
    radius = 2.0 / resolution
    while True:
        # every (vertex, edge) pair closer than `radius` has its edge's midpoint within
        # radius + half of the vertex; once the nearest such pair is within radius it is the
        # global minimum
        pairs = vtree.sparse_distance_matrix(etree, radius + half, output_type="ndarray")
        i, j = verts[pairs["i"]], pairs["j"]
        other = labels[i] != edge_chart[j]
        i, j = i[other], j[other]
        gap = np.inf
        if len(i):
            p, ea, eb = uv[i], a[j], b[j]
            d = eb - ea
            t = np.clip(np.sum((p - ea) * d, axis=1) / np.maximum(np.sum(d * d, axis=1), 1e-300),
                        0.0, 1.0)
            gap = float(np.linalg.norm(p - (ea + t[:, None] * d), axis=1).min())
        if gap <= radius or radius >= 2.0:
            break
        radius *= 2.0
    gap *= resolution
    return min(border, gap)
