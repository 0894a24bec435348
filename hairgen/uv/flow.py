"""The `flow` chart (SPEC §5): one chart for the whole shell, cut along the u = 0 meridian.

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
  near u = 0, widens the box by the faces straddling the cut.
- The chart is placed by that affine map, in O(n), not by a packer: one chart, an L-shaped
  rectangle (the back spans half the azimuth), has one sensible placement, and xatlas's packer
  would rescale it by its own texel estimate, at many times the cost of this whole stage.
- The pole is one vertex but a whole edge of the chart (s = 0, U in [0, 1]): each fan triangle
  gets its own UV corner there, at the mean U of its other two corners (`chart._flow_corners`,
  the cut and the split pole). A decimated mesh may
  have no vertex at the crown: then the corner nearest the crown of the face round it stands in
  (`_pole_vertex`), with s = 0.

A decimated vertex's (u, v) come from closest-point projection onto the full-resolution
displaced mesh, which can fold thin triangles of the chart; `_repair_flow` unfolds them with
`chart._repair`, moving as few vertices as it can: never the mesh boundary, the cut and the pole's row
only as they follow their vertices. Everywhere else U = azimuth, V = 1 − s exactly.
"""

from __future__ import annotations

import numpy as np

from hairgen.chart import _Chart, _flow_corners, _inside, _repair
from hairgen.mesh import CAP, Mesh
from hairgen.surfaces import strand_coordinate

# A vertex of the cap with v at or below this is the pole: its azimuth u means nothing.
POLE_V = 1e-9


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

    The weld's pole has v = 0. Decimation may remove it or move it a little off the crown, with
    an arbitrary transferred u. Then the crown lies inside one face, whose corners' azimuths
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
