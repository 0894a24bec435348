"""(part, u, v) carried to the decimated vertices from their closest points on the
full-resolution surface (`surface_parameters`), then unfolded where they fold in the flow
chart's plane (`unfold`): the flow UVs (SPEC §5) are made from them as they are."""

from __future__ import annotations

import numpy as np

from hairgen.chart import _Chart, _flow_corners, _inside, _repair
from hairgen.closest import Projection
from hairgen.decimate.meshes import Full
from hairgen.mesh import BACK, CAP
from hairgen.surfaces import mean_strand_length, rim_coordinate, rim_length, strand_coordinate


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


def unfold(points: np.ndarray, faces: np.ndarray, part, u, v, pole: int | None, shape):
    """The transferred (part, u, v) (V,) of the decimated mesh with what folds in the flow
    chart's plane (SPEC §5) unfolded, and the counts of `chart._repair` (max_move_m: the largest
    move, metres of that plane). points (V, 3) m, faces (F, 3); pole the vertex decimation
    kept at the crown (`crown.keep_pole`), which gets the pole's parameters here, or None where
    the mesh has no pole.

    Where the displacement is steep the closest-point transfer can fold a thin triangle in
    (u, v), and round the crown a thin triangle spanning a wide angle of azimuth folds in the
    chart's plane although it does not on the surface (the chart's straight edges are far from
    the surface's there). A folded chart triangle overlaps its neighbours. The plane is the flow
    chart's before packing: x = W·u round the rim (periodic: the cut is no boundary), y = −L·s
    along the strand (`surfaces.strand_coordinate`), per face corner as the chart lays it out
    (`chart._flow_corners`: across the cut, the pole split). The mesh boundary stays fixed and
    so does the pole.

    The unfolded plane is read back as the repair read it, so that the chart made from the
    result is that plane: u = x/W at every vertex, and a new (part, v) wherever v no longer
    gives the plane's s (the vertices the repair moved; `_from_strand`).
    """
    if pole is None:
        pole = -1
    else:
        part[pole], u[pole], v[pole] = CAP, 0.0, 0.0  # the crown: the root of every strand
    width, length = _flow_extent(shape)
    s = strand_coordinate(part, u, v, shape)

    def corners(xy, rows):
        U, S, _, around = _flow_corners(faces[rows], xy[:, 0] / width, -xy[:, 1] / length,
                                        pole)
        return np.stack([width * U, -length * S], axis=2), around

    chart = _Chart(np.column_stack([width * rim_coordinate(u, shape), -length * s]), faces, None, points, corners,
                   period=width, pole=pole)
    bad = chart.bad(chart.xy)
    if bad.any():
        chart.free = _inside(faces, len(u))  # the mesh boundary is the chart's outline
        if pole >= 0:
            chart.free[pole] = False
    out, report = _repair(chart, bad)
    report["max_move_m"] = report.pop("max_move")
    if out is chart.xy:
        return part, u, v, report
    u = out[:, 0] / width
    on_cap = part == CAP
    u[on_cap] = np.mod(u[on_cap], 1.0)
    s = -out[:, 1] / length
    stale = np.flatnonzero(strand_coordinate(part, u, v, shape) != s)
    part[stale], v[stale] = _from_strand(s[stale], shape)
    return part, u, v, report


def _flow_extent(shape) -> tuple[float, float]:
    """(W, L) metres: the flow chart's plane per unit u (2πR, round the rim) and per unit
    strand coordinate (πR/2 + H, a strand's length), as `uv.flow.flow_extent`."""
    return rim_length(shape), mean_strand_length(shape)


def _from_strand(s: np.ndarray, shape):
    """part (n,) int8 and v (n,) at strand coordinates s (n,): `surfaces.strand_coordinate`
    inverted (the cap's meridian is πR/2 long and the back H), the joint on the cap (v = 1).
    Their strand coordinate is s to within two ulps (exactly, for most s)."""
    cap_len = 0.5 * np.pi * shape.radius
    total = cap_len + shape.height
    on_cap = s <= cap_len / total
    arc = s * total
    v = np.where(on_cap, arc / cap_len, (arc - cap_len) / shape.height)
    return np.where(on_cap, CAP, BACK).astype(np.int8), v
