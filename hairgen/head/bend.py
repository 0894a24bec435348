"""The displacement budget on a conformed shell (SPEC §8, §11; docs/budget.md).

The budget's analytic bounds hold for the base surfaces only. Where the conform lifts the
shell they are measured instead, on the lift's own samples (`Measures`):

- the sharpest bend: the principal curvatures, the shape operator I⁻¹·II from the conformed
  frames' analytic partials and the normal's central differences;
- the flow's overtaking along the strands, α·(ln|dP'dv|)′, and the sway's around the rings,
  τ·(ln|dP'du|)′ (`config.folds`), from the partials' central differences.

Each decides with the analytic one where that is the worse, and the check is the budget's
stretch (`config.reach.bends`): the reach along N over the bend, with the flow's and the
sway's shares, must stay below 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hairgen import surfaces
from hairgen.surfaces import Frame
from hairgen.config import folds, reach
from hairgen.errors import ConfigError
from hairgen.head.conform import SAMPLE, Lift, conformed_frame
from hairgen.shell import PER_STEP

# the step of the central differences, in u and v
STEP = 1e-5
# the cap's rings nearer the pole than this share of v are left out (there I is singular; the
# lift is smooth in space, so its bend there is that of the rings around)
POLE = 0.05


@dataclass(frozen=True)
class Measures:
    """The conformed shell's numbers where the lift moves it (0 where it moves nothing).

    curvature   the largest principal curvature |κ|, 1/m
    slowing     the largest −(ln|dP'dv|)′ (the meridians slowing toward the tips), per unit v
    speeding    the largest (ln|dP'dv|)′, per unit v
    turning     the largest |(ln|dP'du|)′| (the rings' uneven speed), per unit u
    """

    curvature: float = 0.0
    slowing: float = 0.0
    speeding: float = 0.0
    turning: float = 0.0

    def worst(self, other: Measures) -> Measures:
        return Measures(*(max(a, b) for a, b in zip(
            (self.curvature, self.slowing, self.speeding, self.turning),
            (other.curvature, other.slowing, other.speeding, other.turning))))


def measure(shape, lift: Lift) -> Measures:
    """The conformed shell's Measures at the lift's sampling (`head.conform`), both parts."""
    spacing = 1.0 / (lift.lattice[PER_STEP] * SAMPLE)
    a, b, c = (f * shape.radius for f in (shape.cap.width, shape.cap.depth, shape.cap.height))
    wide = max(a, b) * max(1.0, shape.back.tip_scale)
    segments = 2 * math.ceil(math.pi * wide / spacing)
    rings = math.ceil(0.5 * math.pi * max(a, b, c) / spacing)
    rows = math.ceil(shape.height / spacing)
    worst = Measures()
    for part, columns, v in (
            (0, np.arange(segments) / segments, POLE + (1 - POLE) * (np.arange(rings) + 0.5)
             / rings),
            (1, np.arange(segments // 2 + 1) / segments, (np.arange(rows) + 0.5) / rows)):
        u, v = np.meshgrid(columns, v)
        worst = worst.worst(_measures(shape, lift, part, u.ravel(), v.ravel()))
    return worst


def sharpest_bend(shape, lift: Lift) -> float:
    """The smallest radius of curvature (m) of the conformed shell where the lift moves it;
    inf where it moves nothing measured."""
    most = measure(shape, lift).curvature
    return math.inf if most == 0.0 else 1.0 / most


def base_at(shape, part: int, u, v):
    """The base surface's Frame of a part (0 the cap, 1 the back) at u, v."""
    return (surfaces.cap_of if part == 0 else surfaces.back_of)(shape, u, v)


def _measures(shape, lift: Lift, part: int, u, v) -> Measures:
    """The Measures of the conformed surface at (u, v) (n,) of a part where the lift moves it."""
    base = base_at(shape, part, u, v)
    f = conformed_frame(base, lift)
    moved = np.any(base.P != f.P, axis=1)
    if not moved.any():
        return Measures()
    u, v = u[moved], v[moved]
    f = Frame(f.P[moved], f.dPdu[moved], f.dPdv[moved], f.N[moved])
    ahead_u, behind_u = (conformed_frame(base_at(shape, part, u + s, v), lift) for s in
                         (STEP, -STEP))
    ahead_v, behind_v = (conformed_frame(base_at(shape, part, u, v + s), lift) for s in
                         (STEP, -STEP))
    n_u = (ahead_u.N - behind_u.N) / (2 * STEP)
    n_v = (ahead_v.N - behind_v.N) / (2 * STEP)
    pu, pv = f.dPdu, f.dPdv

    def dot(x, y):
        return np.einsum("ij,ij->i", x, y)

    e, ff, g = dot(pu, pu), dot(pu, pv), dot(pv, pv)
    l2, m2, n2 = -dot(n_u, pu), -0.5 * (dot(n_u, pv) + dot(n_v, pu)), -dot(n_v, pv)
    det_i = e * g - ff * ff
    # the shape operator's half trace and determinant, I⁻¹·II
    mean = 0.5 * (l2 * g - 2 * m2 * ff + n2 * e) / det_i
    gauss = (l2 * n2 - m2 * m2) / det_i
    curvature = np.abs(mean) + np.sqrt(np.maximum(mean * mean - gauss, 0.0))
    # the partials' log-speeds' rates along their own parameters
    along_v = (np.log(np.linalg.norm(ahead_v.dPdv, axis=1))
               - np.log(np.linalg.norm(behind_v.dPdv, axis=1))) / (2 * STEP)
    along_u = (np.log(np.linalg.norm(ahead_u.dPdu, axis=1))
               - np.log(np.linalg.norm(behind_u.dPdu, axis=1))) / (2 * STEP)
    return Measures(curvature=float(curvature.max()), slowing=float(max(0.0, -along_v.min())),
                    speeding=float(max(0.0, along_v.max())),
                    turning=float(np.abs(along_u).max()))


def check_conformed(cfg, lift: Lift | None) -> None:
    """Refuse, in one line naming displacement.alpha and its limit, a config (`config.Config`,
    its shape the fitted one) whose displacement would fold the shell the lift conforms: the
    budget's stretch (`config.reach.bends`) with the conformed shell's measures where they are
    the worse. Nothing to check without a lift."""
    if lift is None:
        return
    d = cfg.displacement
    shell = reach.Shell.of(cfg)
    measured = measure(cfg.shape, lift)
    bend = folds.sharpest_bend(cfg.shape)[0]
    if measured.curvature > 0.0:
        bend = min(bend, 1.0 / measured.curvature)
    flow = reach.flow_stretch(d, shell)
    if d.flow and d.alpha != 0.0:
        flow = max(flow, abs(d.alpha) * (measured.slowing if d.alpha > 0 else measured.speeding))
    sway = max(reach.sway_ellipse(d, shell), reach.twist(d)[0] * measured.turning)
    share = reach.Terms.of(d, shell).reach / bend + flow + sway + reach.ring_turn(d)
    if share < 1.0:
        return
    # every share grows with |α| (to first order in proportion): the α that brings it to 1
    limit = folds.rounded_limit(abs(d.alpha) / share, up=False)
    raise ConfigError(f"displacement.alpha = {d.alpha:g} is too large for the conformed shell "
                      f"(its sharpest bend {bend * 1000:.3g} mm): at most {limit}")
