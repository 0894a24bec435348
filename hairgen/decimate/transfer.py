"""(part, u, v) carried to the decimated vertices from their closest points on the
full-resolution surface (`surface_parameters`), then unfolded where they fold in the flow
chart's plane (`unfold`): the flow UVs (SPEC §5) are made from them as they are."""

from __future__ import annotations

import numpy as np

from hairgen.chart import (Chart, FlowPlane, flow_coordinates, flow_corners, flow_parameters,
                           interior_vertices, repair_chart)
from hairgen.closest import Projection
from hairgen.decimate.meshes import Full
from hairgen.mesh import BACK, CAP


def surface_parameters(full: Full, proj: Projection):
    """part (n,) int8, u (n,), v (n,) at each closest point (None where the mesh has none).

    Conventions of mesh.py: joint vertices are CAP with v = 1, the pole's u is 0. u is
    interpolated unwrapped across the cap's u = 0/1 meridian, and a triangle at the pole takes
    u from its other corners (the pole has none)."""
    if full.part is None:
        return None, None, None
    tri = full.F[proj.face]
    w = proj.bary
    cp = full.part[tri]
    cu, cv = full.u[tri].copy(), full.v[tri].copy()
    back = (cp == BACK).any(axis=1)
    pole = (cp == CAP) & (cv == 0) & ~back[:, None]
    # On a back triangle the joint corners (CAP, v = 1) are the back's v = 0.
    cv[back[:, None] & (cp == CAP)] = 0.0
    spread = np.where(pole, -np.inf, cu).max(axis=1) - np.where(pole, np.inf, cu).min(axis=1)
    wrap = ~back & (spread > 0.5)
    cu[wrap[:, None] & (cu < 0.5)] += 1.0
    wu = np.where(pole, 0.0, w)
    total = wu.sum(axis=1)
    u = np.where(total > 0, (wu * cu).sum(axis=1) / np.where(total > 0, total, 1.0), 0.0)
    v = np.clip((w * cv).sum(axis=1), 0.0, 1.0)
    part = np.where(back, BACK, CAP).astype(np.int8)
    joint = back & (v <= 0.0)
    part[joint] = CAP
    v[joint] = 1.0
    cap = part == CAP
    u[cap] = np.mod(u[cap], 1.0)
    u[~cap] = np.clip(u[~cap], 0.0, 0.5)
    u[cap & (v <= 0.0)] = 0.0
    return part, u, v


def _off_the_pole(points: np.ndarray, part, v, pole: int, shape) -> None:
    """Give every cap vertex but `pole` that the transfer put at v = 0 (a decimated vertex
    beside the crown whose closest point is the pole itself) the v of its direction from the
    cap's centre instead, (2/π)·atan2(√((x/A)² + (y/B)²), z/C): the pole is one vertex (SPEC §3)."""
    stray = (part == CAP) & (v <= 0.0)
    stray[pole] = False
    if not stray.any():
        return
    a, b, c = (f * shape.radius for f in (shape.cap.width, shape.cap.depth, shape.cap.height))
    x, y, z = points[stray].T
    polar = np.arctan2(np.hypot(x / a, y / b), z / c)
    v[stray] = np.maximum(polar / (0.5 * np.pi), np.finfo(float).tiny)


def unfold(points: np.ndarray, faces: np.ndarray, part, u, v, pole: int | None, shape):
    """The transferred (part, u, v) (V,) of the decimated mesh with what folds in the flow
    chart's plane (SPEC §5) unfolded, and the counts of `chart.repair_chart` (max_move_m: the
    largest move, metres of that plane). points (V, 3) m, faces (F, 3); pole the vertex decimation
    kept at the crown (`crown.keep_pole`), which gets the pole's parameters here, or None where
    the mesh has no pole.

    Where the displacement is steep the closest-point transfer can fold a thin triangle in
    (u, v), and round the crown a thin triangle spanning a wide angle of azimuth folds in the
    chart's plane although it does not on the surface (the chart's straight edges are far from
    the surface's there). A folded chart triangle overlaps its neighbours. The plane is the flow
    chart's before packing, on every shape (`chart.FlowPlane` of `chart.flow_coordinates`):
    x = W·U round the rim (periodic: the cut is no boundary), y = −L·s along the strand, per
    face corner as the chart lays it out (`chart.flow_corners`: across the cut, the pole
    split). The mesh boundary stays fixed and so does the pole.

    The unfolded plane is read back as the repair read it, so that the chart made from the
    result is that plane: (U, s) = (x/W, −y/L) at every vertex, and new parameters
    (`chart.flow_parameters`) wherever the old ones no longer give them: the vertices the
    repair moved, and an unmoved vertex's u where x/W rounds off its U.
    """
    if pole is None:
        pole = -1
    else:
        part[pole], u[pole], v[pole] = CAP, 0.0, 0.0  # the crown: the root of every strand
    plane = FlowPlane.of(shape)

    def corners(xy, rows):
        U, S, _, around = flow_corners(faces[rows], *plane.coordinates(xy), pole)
        return plane.xy(U, S), around

    U, s0 = flow_coordinates(part, u, v, shape)
    chart = Chart(plane.xy(U, s0), faces, None, points, corners, period=plane.width, pole=pole)
    bad = chart.bad(chart.xy)
    if bad.any():
        chart.free = interior_vertices(faces, len(u))  # the mesh boundary is the chart's outline
        if pole >= 0:
            chart.free[pole] = False
    out, report = repair_chart(chart, bad)
    report["max_move_m"] = report.pop("max_move")
    if out is chart.xy:
        if pole >= 0:
            _off_the_pole(points, part, v, pole, shape)
        return part, u, v, report
    U, s = plane.coordinates(out)
    on_cap = part == CAP
    U[on_cap] = np.mod(U[on_cap], 1.0)
    # A vertex the repair left where it was keeps its strand's (part, v): y/L read back can be
    # an ulp off its s, and at the joint an ulp decides the part. Its azimuth is read back as
    # every vertex's (on a round rim U is u: x/W, as the flow chart has always read it).
    still = np.all(out == chart.xy, axis=1)
    s[still] = s0[still]
    new_part, u, new_v = flow_parameters(U, s, shape, near=(part, u, v))
    part, v = np.where(still, part, new_part), np.where(still, v, new_v)
    if pole >= 0:
        _off_the_pole(points, part, v, pole, shape)  # or one the repair moved onto the crown
    return part, u, v, report
