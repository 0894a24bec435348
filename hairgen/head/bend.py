"""The displacement budget on a conformed shell (SPEC §8, §11; README "The displacement budget").

The budget's analytic bound on the shell's sharpest bend holds for the base surfaces only. Where
the conform lifts the shell, its principal curvatures are measured instead: the shape operator
I⁻¹·II from the conformed frames' analytic partials and the normal's central differences, on the
lift's own samples. The bend that decides is the smaller of the analytic one and the measured
one, and the check is the budget's stretch (`config.reach.bends`): the reach along N over the
bend, with the flow's and the sway's shares, must stay below 1.
"""

from __future__ import annotations

import math

import numpy as np

from hairgen import surfaces
from hairgen.config import folds, reach
from hairgen.errors import ConfigError
from hairgen.head.conform import LATTICE, SAMPLE, Lift, conformed_frame

# the step of the normal's central differences, in u and v
STEP = 1e-5
# the cap's rings nearer the pole than this share of v are left out (there I is singular; the
# lift is smooth in space, so its bend there is that of the rings around)
POLE = 0.05


def sharpest_bend(shape, lift: Lift) -> float:
    """The smallest radius of curvature (m) of the conformed shell where the lift moves it,
    measured at the lift's sampling (`head.conform`); inf where it moves nothing measured."""
    spacing = LATTICE * shape.radius / SAMPLE
    a, b, c = (f * shape.radius for f in (shape.cap.width, shape.cap.depth, shape.cap.height))
    wide = max(a, b) * max(1.0, shape.back.tip_scale)
    segments = 2 * math.ceil(math.pi * wide / spacing)
    rings = math.ceil(0.5 * math.pi * max(a, b, c) / spacing)
    rows = math.ceil(shape.height / spacing)
    most = 0.0
    for part, columns, v in (
            (0, np.arange(segments) / segments, POLE + (1 - POLE) * (np.arange(rings) + 0.5)
             / rings),
            (1, np.arange(segments // 2 + 1) / segments, (np.arange(rows) + 0.5) / rows)):
        u, v = np.meshgrid(columns, v)
        most = max(most, _largest_curvature(shape, lift, part, u.ravel(), v.ravel()))
    return math.inf if most == 0.0 else 1.0 / most


def _largest_curvature(shape, lift: Lift, part: int, u, v) -> float:
    """max |κ| (1/m) of the conformed surface at (u, v) (n,) of a part where the lift moves it."""
    base = base_at(shape, part, u, v)
    f = conformed_frame(base, lift)
    moved = np.any(base.P != f.P, axis=1)
    if not moved.any():
        return 0.0
    u, v = u[moved], v[moved]
    f = conformed_frame(base_at(shape, part, u, v), lift)
    n_u = (_normal(shape, lift, part, u + STEP, v) - _normal(shape, lift, part, u - STEP, v)) \
        / (2 * STEP)
    n_v = (_normal(shape, lift, part, u, v + STEP) - _normal(shape, lift, part, u, v - STEP)) \
        / (2 * STEP)
    pu, pv = f.dPdu, f.dPdv

    def dot(x, y):
        return np.einsum("ij,ij->i", x, y)

    e, ff, g = dot(pu, pu), dot(pu, pv), dot(pv, pv)
    l2, m2, n2 = -dot(n_u, pu), -0.5 * (dot(n_u, pv) + dot(n_v, pu)), -dot(n_v, pv)
    det_i = e * g - ff * ff
    # the shape operator's trace and determinant, I⁻¹·II
    mean = 0.5 * (l2 * g - 2 * m2 * ff + n2 * e) / det_i
    gauss = (l2 * n2 - m2 * m2) / det_i
    spread = np.sqrt(np.maximum(mean * mean - gauss, 0.0))
    return float(np.max(np.abs(mean) + spread))


def base_at(shape, part: int, u, v):
    """The base surface's Frame of a part (0 the cap, 1 the back) at u, v."""
    return (surfaces.cap_of if part == 0 else surfaces.back_of)(shape, u, v)


def _normal(shape, lift: Lift, part: int, u, v) -> np.ndarray:
    return conformed_frame(base_at(shape, part, u, v), lift).N


def check_conformed(cfg, lift: Lift | None) -> None:
    """Refuse, in one line naming displacement.alpha and its limit, a config (`config.Config`,
    its shape the fitted one) whose displacement would fold the shell the lift conforms: the
    budget's stretch (`config.reach.bends`) with the conformed shell's measured sharpest bend.
    Nothing to check without a lift."""
    if lift is None:
        return
    d = cfg.displacement
    shell = reach.Shell.of(cfg)
    measured = sharpest_bend(cfg.shape, lift)
    bend = min(folds.sharpest_bend(cfg.shape)[0], measured)
    share = (reach.Terms.of(d, shell).reach / bend + reach.flow_stretch(d, shell)
             + reach.sway_ellipse(d, shell) + reach.ring_turn(d))
    if share < 1.0:
        return
    # every share grows with |α| (to first order in proportion): the α that brings it to 1
    limit = folds.rounded_limit(abs(d.alpha) / share, up=False)
    raise ConfigError(f"displacement.alpha = {d.alpha:g} is too large for the shell fitted to "
                      f"head.mesh (its sharpest bend {bend * 1000:.3g} mm): at most {limit}")
