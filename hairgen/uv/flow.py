"""The `flow` chart (SPEC §5): one chart for the whole shell, cut along the u = 0 meridian.

- U = x across the strands = the azimuth measured round the rim, `surfaces.rim_coordinate`:
  the arc length from u = 0 as a fraction of the rim's perimeter (u itself on the paper's round
  rim; cap U in [0, 1], back U in [0, 1/2]).
- V = y along the strands = 1 − s, s = `surfaces.strand_coordinate` (arc length from the crown
  as a fraction of the strand): the **roots are at the top of the image** and the tips at the
  bottom, as hair hangs, and texel density is even along every strand.
- The natural chart is W wide, the rim's perimeter (2πR on the paper's hemisphere: the rim's
  and the back's length per unit U), and L tall, the strands' mean length over U (πR/2 + H),
  in metres. It is scaled uniformly to fit [p, 1 − p]², p = padding/resolution, and centred
  (`flow_layout`): texels are square where the surface is developable and its strand is of the
  mean length (the whole back of the paper's shapes; the back of an elliptic cap but for the
  strands' spread of length). On a grid mesh the layout depends only on the shape: the same
  texel maps to the same (u, s) for every sampling and resolution, so one painted strand
  texture fits every variant of a shape; a decimated mesh, whose cut zig-zags between vertices
  near u = 0, widens the box by the faces straddling the cut.
- The chart is placed by that affine map, in O(n), not by a packer: one chart, an L-shaped
  rectangle (the back spans half the azimuth), has one sensible placement, and xatlas's packer
  would rescale it by its own texel estimate, at many times the cost of this whole stage.
- The pole is one vertex (`_pole_vertex`) but a whole edge of the chart (s = 0, U in [0, 1]):
  each fan triangle gets its own UV corner there, at the mean U of its other two corners
  (`chart._flow_corners`, the cut and the split pole).

The chart is the mesh's (u, v) as they are: (U, s) = `chart.flow_coordinates`(part, u, v), V =
1 − s, exactly at every vertex. The mesh comes with one vertex at the crown, at v = 0 exactly,
and with (u, v) that do not fold in the chart's plane (`chart.FlowPlane`) -- the weld's grid,
or decimation's transferred (u, v), which it unfolds in that same plane where they fold
(`decimate.transfer.unfold`). The chart asserts both (`_flow_chart`'s `folded`, `unwrap`'s
BuildError) rather than repairing what it is given.
"""

from __future__ import annotations

import numpy as np

from hairgen.chart import FlowPlane, _flow_corners, _folded, flow_coordinates, flow_extent
from hairgen.errors import BuildError
from hairgen.mesh import CAP, Mesh


class _FlowChart:
    """The flow chart, per face corner: U (F, 3) the unwrapped azimuth (in [0, 1] on a grid
    mesh; up to a face's width past 1 where faces straddle the cut), s (F, 3) the strand
    coordinate in [0, 1], key (F, 3) int64 the UV vertex's identity (vertex·2 + wrapped for
    ordinary corners, one of its own per face at the pole); pole the crown's vertex index;
    folded how many chart triangles fold (clockwise, degenerate or round the crown), around
    how many of them go round the crown (0 and 0 for the (u, v) the weld and decimation hand
    on)."""

    def __init__(self, U, s, key, pole, folded, around):
        self.U, self.s, self.key, self.pole = U, s, key, pole
        self.folded, self.around = folded, around


def _pole_vertex(mesh: Mesh) -> int:
    """The crown's vertex (the pole of SPEC §1), whose azimuth u means nothing: the one cap
    vertex at v = 0, as the weld makes it and decimation keeps it (`decimate.crown.keep_pole`).
    Raises BuildError where there is not exactly one."""
    at = np.flatnonzero((mesh.part == CAP) & (mesh.v == 0))
    if len(at) != 1:
        raise BuildError(f"uv: the flow chart needs one vertex at the crown (part CAP, v = 0), "
                         f"the mesh has {len(at)} (SPEC §1: the weld makes the pole one vertex "
                         f"and decimation keeps it)")
    return int(at[0])


def _flow_chart(mesh: Mesh, shape) -> _FlowChart:
    """Unwrap (u, strand coordinate) per face corner: cut along u = 0, split the pole, and
    count what folds."""
    faces = mesh.faces
    n = len(mesh.vertices)
    pole = _pole_vertex(mesh)
    U, S, wrapped, around = _flow_corners(faces, *flow_coordinates(mesh.part, mesh.u, mesh.v,
                                                                   shape), pole)
    folded = _folded(FlowPlane.of(shape).xy(U, S), around)
    key = faces * 2 + wrapped
    fpole = faces == pole
    key[fpole] = 2 * n + np.arange(int(np.count_nonzero(fpole)))
    return _FlowChart(U, S, key, pole, int(np.count_nonzero(folded)),
                      int(np.count_nonzero(around)))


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
