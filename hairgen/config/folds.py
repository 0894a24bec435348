"""The fold check (SPEC §1's shapes; SPEC §3: the shell stays a disk with outward normals): a
shape that the config's displacement would fold is refused up front, naming the key and its
limit (`first_fold`, called by `budget.check_budget` with the share of the stretch the flow and the
sway take).

The undisplaced shell never folds. The half-ellipsoid is convex and regular but at the pole,
whose normal is +z for every factor (the gradient (x/A², y/B², z/C²) is (0, 0, 1/C) there):
no flat cap flips its crown. The back is a stack of ellipses r(v)·(A cos, B sin) at heights
−Hv with r between 1 and tip_scale, so r > 0 (no tip crosses the axis), and dPdv × dPdu has
the horizontal part 2πrH·(B cos 2πu, A sin 2πu) ≠ 0; at the joint r′ = 0 and its normal is
the rim's. A grid of it is a convex polyhedron (cap) or a stack of convex rings: a coarse one
is faceted, not folded. What folds is the displacement; each of its terms is bounded alone,
to first order (A, B, C = width·R, depth·R, height·R), and `reach.bends` adds them up:

- Along N (waves, locks, noise), by at most D = |α|·(Σ|b_i| + Σ|d_j| + |amp|·(2 − 2^(1−o)))
  whatever their phase (noise and |2·noise − 1| are at most 1; octave k weighs 2^−k).
  P + d·N is regular while 1 − d·κ ≠ 0 for both principal curvatures κ: the shell folds
  where |d| reaches its smallest radius of curvature. The half-ellipsoid's is min²/max of
  A, B, C (at the end of the longest axis, across the shortest: the rim of a flat cap). The
  back's second fundamental form is diagonal in (u, v), and at its ends, where r′ = 0, so is
  its first: there its curvatures are the ellipse's, at most max(A, B)/min(A, B)² over r
  (sharpest at the tips of a narrowing back; at the joint the cap's rim, which the cap's
  bound covers), and the generator's, 6·|tip_scale − 1|·max(A, B)/H² (|r″| is largest at
  both ends) — and there they peak (the tests sample the whole back). A cap pushed inward
  by 6 mm at its rim folds right at this limit (measured: height 0.24 folds, 0.245 not,
  limit 0.2449); one whose waves push outward there folds later than it says.
- Along dPdv (flow), a shift by α in v: regular along a meridian while 1 + α·(ln|dPdv|)′ > 0.
  On the cap (ln|dPdv|)′ = (π/2)(C² − ρ²)·sin θ cos θ/(ρ²cos²θ + C²sin²θ), θ = πv/2, ρ the
  meridian's radius at the rim (between A and B). Where ρ > C (a cap flatter than wide) the
  meridian slows toward the rim, down to −(π/2)(1 − q²)/(2q), q = C/max(A, B), and α > 0
  folds it for q <= q*(4/(π·α)). (α < 0 pulls the points near the crown across the pole on
  every shape, the paper's too, which no shape limit cures: `budget._crown` limits α there. A
  flared back's generator changes speed by at most 3·|tip_scale − 1|·max(A, B)/H:
  `budget.flow_stretch`.)
- Along dPdu (sway), a shift by τ(v), |τ| <= |α|·Σ|f_k|, in u: regular while
  1 + τ·(ln|dPdu|)′ > 0, (ln|dPdu|)′ = 2π(A² − B²)·sin cos/(A²sin² + B²cos²) of 2πu on every
  ring and row, with extremes ±π(1 − q²)/q, q = min(A, B)/max(A, B): folds for
  q <= q*(1/(π|τ|)).

q*(β) = (√(β² + 4) − β)/2 solves (1 − q²)/q = β.
"""

from __future__ import annotations

import math

from hairgen.config.models import Config
from hairgen.config.schema import KeyPath, number_words


def sharpest_bend(shape) -> tuple[float, str]:
    """(metres, in words) the smallest radius of curvature of the undisplaced shell of a
    `config.Shape` (see the module's docstring): the cap's R·min²/max of its factors, the
    narrowed tips' R·tip_scale·min(width, depth)²/max(width, depth), the flared or narrowed
    back's profile H²/(6·|tip_scale − 1|·R·max(width, depth))."""
    r, h, cap, tip = shape.radius, shape.height, shape.cap, shape.back.tip_scale
    factors = (cap.width, cap.depth, cap.height)
    side, wide = min(cap.width, cap.depth), max(cap.width, cap.depth)
    bends = [(r * min(factors) ** 2 / max(factors),
              "the cap's sharpest bend R·min²/max of its width, depth and height")]
    if tip < 1.0:
        bends.append((r * tip * side * side / wide, "the tips' sharpest bend R·tip_scale·"
                      "min(width, depth)²/max(width, depth)"))
    if tip != 1.0:
        bends.append((h * h / (6.0 * abs(tip - 1.0) * r * wide), "the back's bend at the joint "
                      "and the tips H²/(6·|tip_scale − 1|·R·max(width, depth))"))
    return min(bends)


def first_fold(cfg: Config, shared: float = 0.0, sway_room: float = 1.0
          ) -> tuple[KeyPath, str] | None:
    """The first fold the module's docstring describes, as (key path, 'expected ..., found
    ...'), or None.

    shared: the fraction of the shell's stretch the flow and the sway take where the reach
    along N bends it (`reach.bends`): the bend must be wider than reach/(1 − shared). Where
    they take it all, no shape cures the reach: only the flow's and the sway's own limits are
    looked for. sway_room: the fraction the rest leaves to the sway's overtaking on the rim's
    ellipse (which must stay below it rather than below 1)."""
    shape, d = cfg.shape, cfg.displacement
    r, h = shape.radius, shape.height
    cap, tip = shape.cap, shape.back.tip_scale
    factors = {"width": cap.width, "depth": cap.depth, "height": cap.height}
    side, wide = min(cap.width, cap.depth), max(cap.width, cap.depth)
    noise = abs(d.noise.amp) * (2.0 - 2.0 ** (1 - d.noise.octaves))
    alone = abs(d.alpha) * (sum(abs(t.amp) for t in d.waves) + sum(abs(t.amp) for t in d.locks)
                            + noise)
    reach = alone / (1.0 - shared) if shared < 1.0 else 0.0

    def along_n(limit: str, bend: str, radius: float, found: float) -> str:
        return (f"expected {limit} for this shape and displacement, as {bend} ({_mm(radius)}) "
                f"must exceed the reach along N ({_mm(reach)}) or the shell folds, found "
                f"{number_words(found)}")

    # the cap's sharpest bend, R·min²/max: raising the smallest factor (height first) cures it
    low = min(factors, key=lambda k: (factors[k], ("height", "width", "depth").index(k)))
    high = max(factors, key=factors.get)
    m, big = factors[low], factors[high]
    if r * m * m / big <= reach:
        bend = "the cap's sharpest bend"
        if r * big <= reach:  # no factor alone can: the radius must grow
            return ("shape", "radius"), along_n(
                f"at least {rounded_limit(reach * big / (m * m), up=True)}", bend,
                r * m * m / big, r)
        return ("shape", "cap", low), along_n(
            f"at least {rounded_limit(math.sqrt(reach * big / r), up=True)}", bend,
            r * m * m / big, m)
    if tip < 1.0 and r * tip * side * side / wide <= reach:
        return ("shape", "back", "tip_scale"), along_n(
            f"at least {rounded_limit(reach * wide / (r * side * side), up=True)}",
            "the tips' bend",
            r * tip * side * side / wide, tip)
    profile = h * h / (6.0 * abs(tip - 1.0) * r * wide) if tip != 1.0 else math.inf
    if profile <= reach:
        room = h * h / (6.0 * r * wide * reach)  # |tip_scale − 1| must stay below it
        limit = (f"at most {rounded_limit(1.0 + room, up=False)}" if tip > 1.0
                 else f"at least {rounded_limit(1.0 - room, up=True)}")
        return ("shape", "back", "tip_scale"), along_n(limit, "the back's bend", profile, tip)

    def overtakes(limit: str, term: str, found: float) -> str:
        return (f"expected {limit} for this displacement, as its {term}, points overtake "
                f"and the shell folds, found {number_words(found)}")

    if d.flow and d.alpha > 0.0:
        q = overtaking(4.0 / (math.pi * d.alpha))
        if cap.height / wide <= q:
            return ("shape", "cap", "height"), overtakes(
                f"at least {rounded_limit(q * wide, up=True)}",
                "flow shifts points along a cap this flat", cap.height)
    sway = abs(d.alpha) * sum(abs(t.amp) for t in d.sway)
    if sway > 0.0:
        q = overtaking(sway_room / (math.pi * sway)) if sway_room > 0.0 else 1.0
    else:
        q = 0.0
    if side / wide <= q:
        narrow = "width" if cap.width <= cap.depth else "depth"
        return ("shape", "cap", narrow), overtakes(
            f"at least {rounded_limit(q * wide, up=True)}", "sway shifts points around a rim this "
            "narrow", factors[narrow])
    return None


def overtaking(beta: float) -> float:
    """q in (0, 1) with (1 − q²)/q = beta: the ratio at which a shift overtakes (see the
    module's docstring)."""
    return (math.sqrt(beta * beta + 4.0) - beta) / 2.0


def rounded_limit(x: float, up: bool) -> str:
    """x to 3 significant digits, rounded away from the refused side (up for a lower bound)."""
    if x <= 0 or not math.isfinite(x):
        return number_words(x)
    return f"{round3(x, up):.3g}"


def round3(x: float, up: bool) -> float:
    """x > 0 to 3 significant digits, up or down (within 1e-9 of x counts as x: 0.3440000001
    is 0.344 either way). Through the decimal exponent, as 10^k underflows for tiny x."""
    mantissa, exponent = f"{x:.6e}".split("e")
    digits = (math.ceil if up else math.floor)(float(mantissa) * 100.0 - (1e-7 if up else -1e-7))
    value = float(f"{digits / 100.0}e{exponent}")
    if up and value < x * (1.0 - 1e-9):
        value = float(f"{(digits + 1) / 100.0}e{exponent}")
    elif not up and value > x * (1.0 + 1e-9):
        value = float(f"{(digits - 1) / 100.0}e{exponent}")
    return value


def _mm(metres: float) -> str:
    return f"{metres * 1000:.3g} mm"
