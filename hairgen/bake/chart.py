"""Texels of the flow chart back to the surface (SPEC §5, §10): the inverse of `uv.flow`.

The flow chart puts the surface point of azimuth u and strand coordinate s (arc length from the
crown as a fraction of the strand) at x = u_min + (u_max − u_min)·U, y = tip_v + (root_v −
tip_v)·(1 − s), U = `surfaces.rim_coordinate`(u): `Layout` holds those four numbers, the uv
stage's report of them. A texel's centre (column c, row r, row 0 the image's top, V up) is at
x = (c + ½)/n, y = 1 − (r + ½)/n; from it U, s follow by the affine inverse, u by inverting the
rim's arc length (the identity on a round rim), then the part and v by inverting the strand's arc
length (`surfaces.strand_coordinate`): s up to the cap's share of the strand is the cap, the rest
the back. Where U passes 1 (faces straddling the cut) the cap's u wraps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgen.mesh import BACK, CAP
from hairgen.surfaces import TAU, back_arc, back_scale, cap_arc, rim_length

NEWTON_STEPS = 8


@dataclass(frozen=True)
class Layout:
    """Where the flow chart lies in [0, 1]² (the uv report's `layout`): U = 0 at x = u_min, U = 1
    at u_max; the roots (s = 0) at y = root_v, the tips (s = 1) at tip_v."""

    u_min: float
    u_max: float
    root_v: float
    tip_v: float

    @classmethod
    def of(cls, report: dict) -> "Layout":
        """From the uv stage's report (`uv.unwrap`'s `layout`)."""
        lay = report["layout"]
        return cls(lay["u_min"], lay["u_max"], lay["root_v"], lay["tip_v"])


def texel_columns(layout: Layout, shape, resolution: int) -> np.ndarray:
    """u (n,) of each texel column's centre: the rim's azimuth (not wrapped; may pass 1 or
    fall below 0 outside the chart)."""
    x = (np.arange(resolution) + 0.5) / resolution
    U = (x - layout.u_min) / (layout.u_max - layout.u_min)
    return rim_azimuth(U, shape)


def texel_rows(layout: Layout, resolution: int) -> np.ndarray:
    """s (n,) of each texel row's centre, row 0 the image's top (the roots' side)."""
    y = 1.0 - (np.arange(resolution) + 0.5) / resolution
    return (layout.root_v - y) / (layout.root_v - layout.tip_v)


def rim_azimuth(U: np.ndarray, shape) -> np.ndarray:
    """The azimuth u whose `rim_coordinate` is U (any real U: the coordinate gains 1 a turn)."""
    a, b = shape.cap.width * shape.radius, shape.cap.depth * shape.radius
    if a == b:
        return np.asarray(U, float).copy()
    from hairgen.surfaces import rim_coordinate

    turns = np.floor(U)
    frac = U - turns
    u = frac.copy()
    perimeter = rim_length(shape)
    for _ in range(NEWTON_STEPS):  # the rim's speed is bounded away from 0: Newton converges
        speed = TAU * np.hypot(a * np.sin(TAU * u), b * np.cos(TAU * u)) / perimeter
        u = np.clip(u - (rim_coordinate(u, shape) - frac) / speed, 0.0, 1.0)
    return turns + u


def strand_point(shape, u: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(part (n,) int8, v (n,)) of the points at azimuth u (n,) and strand coordinate s (n,) in
    [0, 1]: the inverse of `surfaces.strand_coordinate`. u is the unwrapped azimuth."""
    u, s = np.broadcast_arrays(np.asarray(u, float), np.asarray(s, float))
    a, b, c = (f * shape.radius for f in (shape.cap.width, shape.cap.depth, shape.cap.height))
    h, flared = shape.height, shape.back.tip_scale != 1.0
    um = np.mod(u, 1.0)
    cap_len = np.broadcast_to(cap_arc(shape, um, np.ones_like(um)), um.shape)
    back_len = back_arc(shape, um, np.ones_like(um)) if flared else np.full(um.shape, h)
    arc = s * (cap_len + back_len)
    on_cap = arc <= cap_len
    part = np.where(on_cap, CAP, BACK).astype(np.int8)
    v = np.empty(u.shape)
    # the cap: arc = cap_arc(v), |dPdv| = (π/2)·√(ρ²cos²(πv/2) + C²sin²(πv/2))
    target, uc = arc[on_cap], um[on_cap]
    if a == b == c:
        v[on_cap] = target / cap_len[on_cap]
    else:
        rho = np.hypot(a * np.cos(TAU * uc), b * np.sin(TAU * uc))
        vc = target / cap_len[on_cap]
        for _ in range(NEWTON_STEPS):
            speed = 0.5 * np.pi * np.hypot(rho * np.cos(0.5 * np.pi * vc),
                                           c * np.sin(0.5 * np.pi * vc))
            vc = np.clip(vc - (cap_arc(shape, uc, vc) - target) / speed, 0.0, 1.0)
        v[on_cap] = vc
    # the back: arc − cap = back_arc(v), |dPdv| = √((ρ·r′(v))² + H²)
    target, ub = (arc - cap_len)[~on_cap], um[~on_cap]
    if not flared:
        v[~on_cap] = target / h
    else:
        rho = np.hypot(a * np.cos(TAU * ub), b * np.sin(TAU * ub))
        vb = target / back_len[~on_cap]
        for _ in range(NEWTON_STEPS):
            speed = np.hypot(rho * back_scale(vb, shape.back.tip_scale)[1], h)
            vb = np.clip(vb - (back_arc(shape, ub, vb) - target) / speed, 0.0, 1.0)
        v[~on_cap] = vb
    return part, np.clip(v, 0.0, 1.0)
