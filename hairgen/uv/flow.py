"""The `flow` chart (SPEC §5): one chart for the whole shell, cut along the u = 0 meridian.

- U = x across the strands = the azimuth measured round the rim, `surfaces.rim_coordinate`:
  the arc length from u = 0 as a fraction of the rim's perimeter (u itself on the paper's round
  rim; cap U in [0, 1], back U in [0, 1/2]).
- V = y along the strands = 1 − s, s = `surfaces.strand_coordinate` (arc length from the crown
  as a fraction of the strand): the **roots are at the top of the image** and the tips at the
  bottom, as hair hangs, and texel density is even along every strand.
- The natural chart is W wide, the rim's perimeter (2πR on the paper's hemisphere: the rim's
  and the back's length per unit U), and L tall, the strands' mean length over U (πR/2 + H),
  in metres (`chart.flow_extent`); `uv.layout` places it in the texture by one uniform scale.
- The pole is one vertex (`_pole_vertex`) but a whole edge of the chart (s = 0, U in [0, 1]):
  each fan triangle gets its own UV corner there, at the mean U of its other two corners
  (`chart.flow_corners`, the cut and the split pole).

The chart is the mesh's (u, v) as they are: (U, s) = `chart.flow_coordinates`(part, u, v), V =
1 − s, exactly at every vertex. The mesh comes with one vertex at the crown, at v = 0 exactly,
and with (u, v) that do not fold in the chart's plane (`chart.FlowPlane`) -- the weld's grid,
or decimation's transferred (u, v), which it unfolds in that same plane where they fold
(`decimate.transfer.unfold`). The chart asserts both (`flow_chart`'s `folded`, `unwrap`'s
BuildError) rather than repairing what it is given.
"""

from __future__ import annotations

import numpy as np

from hairgen.chart import FlowPlane, flow_coordinates, flow_corners, folded_triangles
from hairgen.errors import BuildError
from hairgen.mesh import CAP, Mesh


class FlowChart:
    """The flow chart, per face corner: U (F, 3) the unwrapped azimuth (in [0, 1] on a grid
    mesh; up to a face's width past 1 where faces straddle the cut), s (F, 3) the strand
    coordinate in [0, 1], key (F, 3) int64 the UV vertex's identity (vertex·2 + wrapped for
    ordinary corners, one of its own per face at the pole, from 2·n on); pole the crown's vertex
    index; folded how many chart triangles fold (clockwise, degenerate or round the crown),
    around how many of them go round the crown (0 and 0 for the (u, v) the weld and decimation
    hand on); n the mesh's vertex count."""

    def __init__(self, U, s, key, pole, folded, around, n=0):
        self.U, self.s, self.key, self.pole = U, s, key, pole
        self.folded, self.around, self.n = folded, around, n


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


def flow_chart(mesh: Mesh, shape) -> FlowChart:
    """Unwrap (u, strand coordinate) per face corner: cut along u = 0, split the pole, and
    count what folds."""
    faces = mesh.faces
    n = len(mesh.vertices)
    pole = _pole_vertex(mesh)
    U, S, wrapped, around = flow_corners(faces, *flow_coordinates(mesh.part, mesh.u, mesh.v,
                                                                   shape), pole)
    folded = folded_triangles(FlowPlane.of(shape).xy(U, S), around)
    key = faces * 2 + wrapped
    fpole = faces == pole
    key[fpole] = 2 * n + np.arange(int(np.count_nonzero(fpole)))
    return FlowChart(U, S, key, pole, int(np.count_nonzero(folded)),
                      int(np.count_nonzero(around)), n)

