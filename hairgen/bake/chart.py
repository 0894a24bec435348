"""Texels of the flow chart back to the surface (SPEC §5, §10): the inverse of `uv.flow`.

The flow chart puts the surface point of azimuth u and strand coordinate s (arc length from the
crown as a fraction of the strand) at `uv.FlowLayout.place`(U, s), U = `surfaces.rim_coordinate`(u)
(rebuilt from the uv stage's report by `FlowLayout.of_report`). A texel's centre (column c, row
r, row 0 the image's top, V up) is at x = (c + ½)/n, y = 1 − (r + ½)/n; from it U, s follow by
the layout's affine inverse (`FlowLayout.locate`, which also says which chart of `packed` holds
it), u by inverting the rim's arc length (the identity on a round rim), then the part and v
by inverting the strand's arc length (`surfaces.strand_coordinate`): s up to the cap's share
of the strand is the cap, the rest the back. Where U passes 1 (faces straddling the cut) the cap's u wraps.
"""

from __future__ import annotations

import numpy as np

from hairgen.mesh import BACK, CAP
from hairgen.uv.layout import FlowLayout
from hairgen.surfaces import TAU, back_arc, back_scale, cap_arc, rim_length

NEWTON_STEPS = 8


def texel_chart(layout: FlowLayout, shape, resolution: int, index: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where the texels of flat index (m,) (row · n + column, row 0 the image's top) lie on the
    surface, by `layout`'s inverse (`FlowLayout.locate`, either chart of `packed`): (part (m,)
    int8, key (m,) int64, v (m,), azimuths (k,)), the texel's azimuth azimuths[key] (not
    wrapped; the cap's is wrapped by the caller). Texels of one column and chart share an
    azimuth, so there are at most two per column: the rim's inverse is taken once for each."""
    n = int(resolution)
    rows, cols = np.divmod(index, n)
    # `layout.locate` of the texel centres, by its separable halves: once per column and row
    centre = (np.arange(n) + 0.5) / n
    U1, U2, across = layout.locate_x(centre)
    s1, s2, along = layout.locate_y(1.0 - centre)
    second = across[cols] & along[rows]
    U = np.where(second, U2[cols], U1[cols])
    s = np.where(second, s2[rows], s1[rows])
    # the (column, chart) groups by a table of the 2n possible ones, not a sort; U is the same
    # for every texel of a group (it depends on the column and the chart only), so any
    # member's U is the group's
    group = cols + n * second
    present = np.zeros(2 * n, bool)
    present[group] = True
    key = np.cumsum(present)[group] - 1
    member = np.empty(2 * n, np.int64)
    member[group] = np.arange(len(group))
    azimuths = rim_azimuth(U[member[present]], shape)
    part, v = strand_point(shape, azimuths[key], np.clip(s, 0.0, 1.0))
    return part, key.astype(np.int64), v, azimuths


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
