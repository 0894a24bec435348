"""The displacement budget's reach and limits (SPEC §2, §3): from the config alone, how far
each term of the displacement can move a point (`Terms` on the undisplaced `Shell`), and the
checks of where the shell would fold, each (cfg, shell, terms) -> why it folds, or None.
`config.budget` runs them and names, in the config's words, the key to change. The derivation
is docs/budget.md's; the checks, in the order they are made (`CHECKS`):

- size (`size_bound`): the bound |D| <= |α|·(|dPdv|max [flow] + Σ|b_i| + Σ|d_j| + Σ|f_k|·|dPdu|max
  + noise) within half the undisplaced shell's bounding-box diagonal;
- the stretch (`bends`): the reach along N over the sharpest bend (`folds`), the flow's and the
  sway's overtaking and the sway's rings turning over add up to less than 1;
- the crown (`_crown`): a negative α with the flow term pulls no ring across the pole;
- the weld's band (`_weld_band`): the rim's mismatch with the back's top squeezes no band past
  folding;
- the front corners (`front_corners`): beside the open front, where the weld's blend tapers
  off, the sway's twist and mismatch and the flow's mismatch fold no face.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from hairgen.config import folds
from hairgen.config.models import Config, Displacement
from hairgen.config.schema import KeyPath

# The largest of each check's first-order fold measures that still builds: a margin for the
# terms the first-order bounds leave out (each mechanism is measured alone).
MARGIN = 0.9
# max over t in [0, 1] of t·(1 − 3t² + 2t³): the weld's C¹ ease times the distance it spans
EASE_TIMES_T = 0.25882
# The weld's taper of the blend beside the open front is a quarter of seam.blend wide in u, so
# its slope reaches 1.5/(blend/4); times EASE_TIMES_T·blend of the twist's travel, 6·0.2588.
FRONT_TAPER = 6.0 * EASE_TIMES_T


@dataclass(frozen=True)
class Shell:
    """The undisplaced shell's numbers (SPEC §1), metres: A, B, C the cap's semi-axes, H the
    back's length, t its tip_scale."""

    R: float
    A: float
    B: float
    C: float
    H: float
    t: float

    @staticmethod
    def of(cfg: Config) -> Shell:
        s = cfg.shape
        return Shell(s.radius, s.cap.width * s.radius, s.cap.depth * s.radius,
                     s.cap.height * s.radius, s.height, s.back.tip_scale)

    @property
    def wide(self) -> float:
        return max(self.A, self.B)

    @property
    def du_max(self) -> float:
        """max |dPdu|: 2π·max(A, B) on the cap's rim, times r(v) <= max(1, t) on the back."""
        return 2.0 * math.pi * self.wide * max(1.0, self.t)

    @property
    def dv_max(self) -> float:
        """max |dPdv|: (π/2)·√(ρ²cos² + C²sin²) <= (π/2)·max(A, B, C) on the cap;
        √(H² + (ρ·r′)²) with |r′| <= 1.5·|t − 1| on the back."""
        return max(0.5 * math.pi * max(self.A, self.B, self.C),
                   math.hypot(self.H, 1.5 * abs(self.t - 1.0) * self.wide))

    @property
    def half_size(self) -> float:
        """Half the diagonal of the undisplaced shell's bounding box."""
        m = max(1.0, self.t)
        return 0.5 * math.sqrt((2 * self.A * m) ** 2 + (self.B * (1 + m)) ** 2
                               + (self.C + self.H) ** 2)


def noise_bound(noise) -> float:
    """|noise_1/f| <= |amp|·Σ_o 2^−o = |amp|·(2 − 2^(1−octaves)): noise() is proven to lie in
    [0, 1] (hairgen.noise), so each of its three forms in [−1, 1]."""
    return abs(noise.amp) * (2.0 - 2.0 ** (1 - noise.octaves))


def _times(a: float, b: float) -> float:
    """a·b for a, b >= 0 that is 0 where either is (never inf·0 = nan)."""
    return 0.0 if a == 0.0 or b == 0.0 else a * b


@dataclass(frozen=True)
class Terms:
    """Each term's bound on the displacement: {key path: metres}, the key being the config
    value that sets the term (the flow term's is displacement.alpha's coefficient, under
    ("displacement", "flow"))."""

    along_n: dict[KeyPath, float]
    flow: float
    sway: dict[KeyPath, float]

    @staticmethod
    def of(d: Displacement, shell: Shell) -> Terms:
        a = abs(d.alpha)
        along_n = {("displacement", "waves", i, "amp"): _times(a, abs(t.amp))
                   for i, t in enumerate(d.waves)}
        along_n.update({("displacement", "locks", j, "amp"): _times(a, abs(t.amp))
                        for j, t in enumerate(d.locks)})
        along_n[("displacement", "noise", "amp")] = _times(a, noise_bound(d.noise))
        sway = {("displacement", "sway", k, "amp"): _times(_times(a, abs(t.amp)), shell.du_max)
                for k, t in enumerate(d.sway)}
        return Terms(along_n, _times(a, shell.dv_max) if d.flow else 0.0, sway)

    @property
    def reach(self) -> float:
        """The reach along N, metres."""
        return sum(self.along_n.values())

    @property
    def total(self) -> float:
        return self.reach + self.flow + sum(self.sway.values())


def twist(d: Displacement) -> tuple[float, float]:
    """(swing, rate): the sway's shift around the rings |τ| <= |α|·Σ|f_k|·min(1, 2π|e_k|) (a
    sine that starts at v = 0 is at most 2π|e|·v) and its rate along the strands
    |τ′| <= 2π·|α|·Σ|f_k·e_k|, in turns (u) and turns per unit of v."""
    a = abs(d.alpha)
    swing = sum(_times(a, _times(abs(t.amp), min(1.0, 2 * math.pi * abs(t.freq))))
                for t in d.sway)
    rate = sum(_times(a, _times(abs(t.amp), 2 * math.pi * abs(t.freq))) for t in d.sway)
    return swing, rate


# --- the checks: each (cfg, shell, terms) -> why it folds, or None ---------------------------

Check = Callable[[Config, Shell, Terms], "str | None"]


def size_bound(cfg: Config, shell: Shell, terms: Terms) -> str | None:
    """The displacement's bound must stay within half the shell's size (SPEC §3: no fold)."""
    if terms.total <= shell.half_size:
        return None
    return "parts of the shell pass through each other"


def sway_ellipse(d: Displacement, shell: Shell) -> float:
    """The sway's overtaking around an elliptic rim (`folds`): |τ|·π(1 − q²)/q, q = min(A, B)/
    max(A, B), which the shift τ turns into a relative stretch of the rings."""
    q = min(shell.A, shell.B) / shell.wide
    return _times(twist(d)[0], math.pi * (1.0 - q * q) / q)


def ring_turn(d: Displacement) -> float:
    """The sway's unevenly widened rings (`bends`): 2·|τ′|·min(½, h(2π·|τ|)), h(x) = x/(1+x²)."""
    swing, rate = twist(d)
    x = 2.0 * math.pi * swing
    return 2.0 * _times(rate, min(0.5, x / (1.0 + x * x)))


def flow_stretch(d: Displacement, shell: Shell) -> float:
    """The flow term's overtaking along the strands, α·(ln|dPdv|)′ where it is negative: on
    the cap, where the meridian of radius ρ at the rim slows toward the rim (ρ > C) for α > 0
    and speeds up (ρ < C) for α < 0, at most (π/2)(1 − q²)/(2q), q = C/max(A, B) or
    min(A, B)/C (`folds`); on the back |ρ·r″|/H <= 6·|t − 1|·max(A, B)/H, of either sign."""
    if not d.flow or d.alpha == 0.0:
        return 0.0
    q = (shell.C / shell.wide if d.alpha > 0.0 else min(shell.A, shell.B) / shell.C)
    cap = 0.5 * math.pi * (1.0 - q * q) / (2.0 * q) if q < 1.0 else 0.0
    back = 6.0 * abs(shell.t - 1.0) * shell.wide / shell.H
    return _times(abs(d.alpha), max(cap, back))


def fold_shares(cfg: Config) -> tuple[float, float]:
    """(shared, sway_room) for `folds.first_fold`: what the flow and the sway take of the stretch
    the reach along N bends, and what the rest leaves to the sway's overtaking on the rim's
    ellipse."""
    shell, d = Shell.of(cfg), cfg.displacement
    bend, _ = folds.sharpest_bend(cfg.shape)
    others = flow_stretch(d, shell) + ring_turn(d)
    reach = Terms.of(d, shell).reach / bend
    return others + sway_ellipse(d, shell), 1.0 - others - reach


def bends(cfg: Config, shell: Shell, terms: Terms) -> str | None:
    """The shell's first-order stretch (SPEC §3: no fold): where a term shrinks the shell's
    tangent plane by a fraction, the terms that can meet add their fractions, which must stay
    below 1 -- the reach along N over the sharpest bend, the flow's and the sway's overtaking,
    the sway's rings turning over. (Each is checked at its worst place and phase.)"""
    bend, _ = folds.sharpest_bend(cfg.shape)
    d = cfg.displacement
    along_n = terms.reach / bend
    # summed in this order, as the bisection's limits were found with
    if along_n + flow_stretch(d, shell) + sway_ellipse(d, shell) + ring_turn(d) < 1.0:
        return None
    if along_n == 0.0:
        return "the flow and the sway fold the shell"
    return "the shell folds at its sharpest bend"


def crown_limit(cfg: Config) -> float:
    """The most negative α the crown takes with the flow term: it pulls a ring at v toward the
    pole by |α|·(1 − w(v)) of the meridian's speed, w the weld's ease toward the pole, which is
    regular while |α| < 2·blend/3 (|w′| <= 1.5/blend) and keeps the first ring, at v = 1/cap_rings,
    off the axis while |α| < (2/π)·tan(π/(2·cap_rings))."""
    v1 = 1.0 / cfg.sampling.cap_rings
    return max(2.0 * cfg.seam.blend / 3.0, (2.0 / math.pi) * math.tan(0.5 * math.pi * v1))


def _crown(cfg: Config, shell: Shell, terms: Terms) -> str | None:
    """A negative α pulls the crown's rings toward the pole (`crown_limit`), while the reach
    along N may already shrink them by up to reach/bend: the two fractions add."""
    d = cfg.displacement
    if not d.flow or d.alpha >= 0.0:
        return None
    limit = crown_limit(cfg)
    bend, _ = folds.sharpest_bend(cfg.shape)
    pulled = -d.alpha / limit
    if pulled + terms.reach / bend < MARGIN:
        return None
    return "the crown's rings cross the pole"


def _weld_band(cfg: Config, shell: Shell, terms: Terms) -> str | None:
    """The cap's rim moves by α·(π/2)·C along −z and the back's top by α·H: the weld closes the
    difference G, half on each side, within its band (seam.blend of v, or one grid row): where
    G squeezes the band, the ease's slope 1.5/band times G/2 must stay below 1."""
    d = cfg.displacement
    gap = _times(abs(d.alpha), abs(0.5 * math.pi * shell.C - shell.H))
    if not d.flow or gap == 0.0 or d.alpha * (0.5 * math.pi * shell.C - shell.H) < 0.0:
        return None  # no gap, or the rim hangs above the back's top: both bands stretch
    blend, s = cfg.seam.blend, cfg.sampling
    bands = {"the cap": max(blend, 1.0 / s.cap_rings) * 0.5 * math.pi * shell.C,
             "the back": max(blend, 1.0 / s.back_rings) * shell.H}
    side, band = min(bands.items(), key=lambda kv: kv[1])
    if 1.5 * 0.5 * gap < MARGIN * band:
        return None
    return f"the weld folds the blend band of {side}"


def rim_swing(d: Displacement) -> float:
    """The sway's shift at the cap's rim, |α·Σ f_k·sin(2π·e_k)| turns: the back's top has none
    (sin 0), so the weld closes this mismatch around the rim (0 for whole sway freqs)."""
    # sin of the fractional part: exactly 0 for a whole freq (sin(2π·k) rounds to 1e-16)
    return abs(d.alpha * sum(t.amp * math.sin(2.0 * math.pi * (t.freq - round(t.freq)))
                             for t in d.sway)) if d.alpha != 0.0 else 0.0


# Where the flow's mismatch at the rim, faded in around the rim, meets the sway's shear down
# the meridian, beside the open front, the shell folds from about this much of the cross
# measure of `front_corners` (measured on fine grids: 1.6 to 1.9 over blends 0 to 0.15 and
# backs 0.3 to 2 m long), and the stretch around the rim weighs about a fifth as much there.
CROSS_FOLDS = 1.5
CROSS_STRETCH = 0.2


def front_corners(cfg: Config, shell: Shell, terms: Terms) -> str | None:
    """Beside the open front, at the ends of the joint (u = 0 and ½), the weld's blend band
    tapers off in u over a quarter of seam.blend of a turn (or one grid step where that is
    wider: `width`), and there the rim's corrections fade in around the rim:

    - around the rim, the taper turns the sway's change across the band into a shift that
      varies around the rim, FRONT_TAPER·|τ′| (or 12·|τ|/blend), and the rim's half of the
      sway's mismatch |α·Σ f_k·sin(2π·e_k)| (the back's top has none) fades in,
      1.5·(mismatch/2)/width (1 for a grid step); with the sway's overtaking on an elliptic
      rim, this stretch must stay below MARGIN;
    - down the meridian, half the flow's mismatch of the rim and the back's top, G =
      |α|·|π/2·C − H|, fades in around the rim too, and the sway's shear down the meridian
      tilts it into a fold: the cross measure |τ′|·(G/2)/(width·(π/2)·C), over CROSS_FOLDS,
      plus CROSS_STRETCH times the stretch around the rim, must stay below MARGIN."""
    d, blend = cfg.displacement, cfg.seam.blend
    swing, rate = twist(d)
    mismatch = rim_swing(d)
    if not math.isfinite(rate + mismatch):
        return "the sway's twist is not finite"
    step = 1.0 / cfg.sampling.segments
    width, slope = (blend / 4.0, 1.5) if blend / 4.0 >= step else (step, 1.0)
    taper = min(FRONT_TAPER * rate, 12.0 * swing / blend) if blend > 0.0 else 0.0
    around = taper + slope * 0.5 * mismatch / width + sway_ellipse(d, shell)
    gap = _times(abs(d.alpha), abs(0.5 * math.pi * shell.C - shell.H)) if d.flow else 0.0
    cross = _times(rate, 0.5 * gap) / (width * 0.5 * math.pi * shell.C) / CROSS_FOLDS
    if around < MARGIN and cross + CROSS_STRETCH * around < MARGIN:
        return None
    if around >= MARGIN:
        return "the rim folds beside the open front"
    return "the front's rim folds: widen seam.blend"


CHECKS: tuple[Check, ...] = (size_bound, bends, _crown, _weld_band, front_corners)


def problems(cfg: Config) -> list[tuple[Check, str]]:
    """(check, why) of every budget check the config fails."""
    shell = Shell.of(cfg)
    terms = Terms.of(cfg.displacement, shell)
    return [(check, why) for check in CHECKS if (why := check(cfg, shell, terms)) is not None]


def within(cfg: Config) -> bool:
    return not problems(cfg) and folds.first_fold(cfg, *fold_shares(cfg)) is None
