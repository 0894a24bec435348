"""The displacement budget (SPEC §2, §3): from the config alone, how far each term of the
displacement can move a point, and the limits the shell's geometry, the weld and the grid set on
them. A config outside the budget is refused up front, in the config's words: the key that
contributes most, its value and the largest value that builds (found by bisection over the whole
budget, so that the value printed builds). The derivation is the README's ("The displacement
budget"). This module runs the checks and names the key; in the order they are made:

- the grid (`_grid`, here): every undisplaced grid edge at least 10 nm and 1e-9 of the shell's
  size, so that float64 keeps the vertices apart (named in the shape's words);
- the limits of `config.reach` (`CHECKS`: size, the stretch, the crown, the weld's band, the
  front corners), the stretch named in the shape's words where the shape is the unusual side
  (`_shape_is_unusual`);

then the shape folds of `folds` with what the flow and the sway take of the stretch.
"""

from __future__ import annotations

import math
import re

from hairgen.config import folds
from hairgen.config.messages import issue_text, lookup
from hairgen.config.models import Config
from hairgen.config.reach import (Check, Shell, Terms, bends, front_corners, size_bound,
                                  fold_shares, problems, ring_turn, sway_ellipse, twist, within)
from hairgen.config.schema import KeyPath, number_words
from hairgen.errors import ConfigError


# --- what to name: the key contributing most, and the largest value that builds -------------


def check_budget(cfg: Config, where: dict) -> None:
    """Refuse a config outside the budget (ConfigError, one line), naming the key that
    contributes most, its value and the largest value that builds; or, where the shape is the
    unusual side of a fold, the shape's key and its limit (`folds`); or a grid too fine for
    float64 (`grid`)."""
    problem = _grid(cfg) or _first_problem(cfg)
    if problem is not None:
        path, text = problem
        raise ConfigError(issue_text(path, lookup(where, path), text).text)


def _first_problem(cfg: Config) -> tuple[KeyPath, str] | None:
    found = problems(cfg)
    shares = fold_shares(cfg)
    if not found:
        return folds.first_fold(cfg, *shares)
    check, _ = found[0]
    if check is bends and _shape_is_unusual(cfg):
        shape_fold = folds.first_fold(cfg, *shares)
        if shape_fold is not None:
            cured = _cure(cfg, *shape_fold)
            if cured is not None:
                return cured
    for path in _candidates(cfg, check):
        answer = _limit_text(cfg, path)
        if answer is not None:
            return path, answer
    return folds.first_fold(cfg, *shares)  # (not reached: α = 0 passes all but the shape's checks)


def _cure(cfg: Config, path: KeyPath, text: str) -> tuple[KeyPath, str] | None:
    """A shape fold's message (`folds`: 'expected at least X ...' or 'at most X ...', X from
    the fold's closed form at this config's share of the stretch, which itself moves with the
    shape) with X made the value at which the whole config comes within the budget: the
    boundary found by bisection between the config's value and X (or beyond X, for a lower
    bound, where X is not enough), rounded to 3 digits away from the refused side. None where
    no such value is in the schema's range (then the displacement is named)."""
    limit = re.search(r"expected at (least|most) ([0-9.e+-]+)", text)
    if limit is None:
        return None
    up = limit.group(1) == "least"
    found, x = _value(cfg, path), float(limit.group(2))

    def ok(y: float) -> bool:
        return within(_with_shape(cfg, path, y))

    if not ok(x):
        if not up:
            return None
        x = _first_building(cfg, path, x)
        if not ok(x) or x > _SHAPE_MAX.get(path, 10.0):
            return None
    bad, good = found, x
    for _ in range(50):
        mid = 0.5 * (bad + good)
        bad, good = (bad, mid) if ok(mid) else (mid, good)
    printed = folds.round3(good, up=up)
    if not ok(printed):
        printed = folds.round3(good * (1.0 + 1e-3 if up else 1.0 - 1e-3), up=up)
    return path, text.replace(limit.group(0), f"expected at {limit.group(1)} {printed:.3g}", 1)


def _shape_is_unusual(cfg: Config) -> bool:
    """A fold along N sets the shape's bend against the displacement's reach: the shape is the
    side to change where its bend is further below default.yaml's than the reach is above
    default.yaml's (the reference look: a hemisphere of R = 0.1 m with a reach of 11.8 mm)."""
    reference = Config()
    bend, _ = folds.sharpest_bend(cfg.shape)
    ref_bend, _ = folds.sharpest_bend(reference.shape)
    reach = Terms.of(cfg.displacement, Shell.of(cfg)).reach
    ref_reach = Terms.of(reference.displacement, Shell.of(reference)).reach
    return ref_bend / bend >= reach / ref_reach


def _candidates(cfg: Config, check: Check) -> list[KeyPath]:
    """The keys that feed `check`, the largest share first, then α (which scales them all)."""
    shell = Shell.of(cfg)
    terms, d = Terms.of(cfg.displacement, shell), cfg.displacement
    sway_keys = {("displacement", "sway", k, "amp"): t for k, t in enumerate(d.sway)}
    if check is size_bound:
        sized = {**terms.along_n, **terms.sway}
    elif check is bends:
        bend, _ = folds.sharpest_bend(cfg.shape)
        sized = {p: m / bend for p, m in terms.along_n.items()}
        rate = max(twist(d)[1], 1e-300)
        moved = sway_ellipse(d, shell) + ring_turn(d)
        sized.update({p: moved * abs(t.amp * t.freq) * 2 * math.pi * abs(d.alpha) / rate
                      for p, t in sway_keys.items()})
    elif check is front_corners:
        sized = {p: abs(t.amp) * (abs(t.freq) + abs(math.sin(2 * math.pi * t.freq)))
                 for p, t in sway_keys.items()}
    else:
        sized = {}
    ranked = [p for p, size in sorted(sized.items(), key=lambda kv: -kv[1]) if size > 0]
    return ranked + [("displacement", "alpha")]


def _with(cfg: Config, path: KeyPath, x: float) -> Config:
    """cfg with the displacement value at `path` set to x (no validation: for the checks)."""
    d = cfg.displacement
    if path == ("displacement", "alpha"):
        d = d.model_copy(update={"alpha": x})
    elif path == ("displacement", "noise", "amp"):
        d = d.model_copy(update={"noise": d.noise.model_copy(update={"amp": x})})
    else:
        _, name, index, _ = path
        items = list(getattr(d, name))
        items[index] = items[index].model_copy(update={"amp": x})
        d = d.model_copy(update={name: tuple(items)})
    return cfg.model_copy(update={"displacement": d})


def _value(cfg: Config, path: KeyPath) -> float:
    node = cfg
    for part in path:
        node = node[part] if isinstance(part, int) else getattr(node, part)
    return node


def largest(cfg: Config, path: KeyPath, sign: float) -> float | None:
    """The largest x >= 0 (sign 1) or the largest −x <= 0 in size (sign −1) such that the config
    with `path` = sign·x is within the budget, or None if not even 0 is. Each check only grows
    with |x| on each side of 0, so this is a bisection: over the binary exponent, then within
    its octave."""
    def ok(x: float) -> bool:
        return within(_with(cfg, path, sign * x))

    if not ok(0.0):
        return None
    lo, hi = -1075, 1024  # exponents: 2^lo is 0, 2^hi overflows
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ok(math.ldexp(1.0, mid)):
            lo = mid
        else:
            hi = mid
    if lo == 1023 and ok(math.ldexp(1.0, 1023) * 1.9999999999999998):
        return math.inf
    a, b = math.ldexp(1.0, lo), math.ldexp(1.0, lo + 1)
    for _ in range(60):
        m = 0.5 * (a + b)
        if ok(m):
            a = m
        else:
            b = m
    return a


def _limit_text(cfg: Config, path: KeyPath) -> str | None:
    """'expected ..., found ...' for the key at `path`, or None where no value of it alone
    brings the config within the budget. The reason given is the check that sets the limit
    (the first one failed just beyond it), with this config's numbers."""
    found = _value(cfg, path)
    hi = largest(cfg, path, 1.0)
    lo = largest(cfg, path, -1.0) if path == ("displacement", "alpha") else hi
    if hi is None or lo is None:
        return None
    beyond = hi if found > 0 else -lo
    why = _why_beyond(cfg, path, beyond * (1.0 + 1e-9) + math.copysign(1e-300, beyond))
    # 3 significant digits toward 0, so that the printed limits themselves build
    hi, lo = _round_down(hi), _round_down(lo)
    return (f"expected a number between {number_words(-lo)} and {number_words(hi)} for this "
            f"config (beyond, {why}), found {number_words(found)}")


def _why_beyond(cfg: Config, path: KeyPath, x: float) -> str:
    """Why the config fails with `path` = x: the first check it fails there, in the numbers of
    the config as it is (each check fails there too: they only grow with |x|)."""
    moved = _with(cfg, path, x)
    failing = [check for check, _ in problems(moved)]
    if failing:
        shell = Shell.of(cfg)
        why = failing[0](cfg, shell, Terms.of(cfg.displacement, shell))
        if why is not None:
            return why
    return "the shell folds"


def _round_down(x: float) -> float:
    """x >= 0 to 3 significant digits toward 0, never above x."""
    if x <= 0.0 or not math.isfinite(x):
        return x
    value = folds.round3(x, up=False)
    return value if value <= x else folds.round3(x * (1.0 - 2e-9), up=False)


# --- the grid: float64 at the grid spacing ---------------------------------------------------

# the smallest undisplaced grid edge, in metres and relative to the shell
MIN_EDGE_M = 1e-8
MIN_EDGE_FRACTION = 1e-9


def grid_edges(cfg: Config) -> list[tuple[float, tuple[KeyPath, ...]]]:
    """The shortest undisplaced grid edges, metres, each with the keys that lengthen it (the
    factor that shortens it first, then the radius): around the first ring of the cap
    (2π·min(A, B)·sin(π/(2·cap_rings))/segments, at most), down the cap's meridians
    ((π/2)·min(A, B, C)/cap_rings), around the tips (2π·min(A, B)·tip_scale/segments) and down
    the back (H/back_rings)."""
    shell, s, cap = Shell.of(cfg), cfg.sampling, cfg.shape.cap
    side = min(shell.A, shell.B)
    narrow = ("shape", "cap", "width" if cap.width <= cap.depth else "depth")
    flat = narrow if side <= shell.C else ("shape", "cap", "height")
    radius = ("shape", "radius")
    ring = 2.0 * math.pi * side * math.sin(0.5 * math.pi / s.cap_rings) / s.segments
    meridian = 0.5 * math.pi * min(side, shell.C) / s.cap_rings
    tips = 2.0 * math.pi * side * min(1.0, shell.t) / s.segments
    return [(ring, (narrow, radius)), (meridian, (flat, radius)),
            (tips, (("shape", "back", "tip_scale"), narrow, radius)),
            (shell.H / s.back_rings, (("shape", "height"),))]


def _with_shape(cfg: Config, path: KeyPath, x: float) -> Config:
    """cfg with the shape value at `path` (shape.radius, shape.height, shape.cap.*,
    shape.back.tip_scale) set to x, unvalidated."""
    node = {path[-1]: x}
    for i in range(len(path) - 2, 0, -1):
        node = {path[i]: getattr(_value(cfg, path[:i + 1]), "model_copy")(update=node)}
    return cfg.model_copy(update={"shape": cfg.shape.model_copy(update=node)})


def _first_building(cfg: Config, path: KeyPath, x: float) -> float:
    """The smallest y >= x at which the config with the shape value at `path` set to y is
    within the budget (found by doubling, then bisection), or x where no y up to 2^64·x is."""
    def ok(y: float) -> bool:
        moved = _with_shape(cfg, path, y)
        return _grid_floor_met(moved) and within(moved)

    if ok(x):
        return x
    for k in range(1, 65):
        if ok(x * 2.0 ** k):
            lo, hi = x * 2.0 ** (k - 1), x * 2.0 ** k
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if ok(mid) else (mid, hi)
            return hi
    return x


def _grid_floor_met(cfg: Config) -> bool:
    floor = max(MIN_EDGE_M, MIN_EDGE_FRACTION * Shell.of(cfg).half_size)
    return min(e for e, _ in grid_edges(cfg)) >= floor


# The schema's largest shape values (config.models)
_SHAPE_MAX = {("shape", "radius"): 100.0, ("shape", "height"): 1000.0}


def _grid(cfg: Config) -> tuple[KeyPath, str] | None:
    """A grid edge too short for float64, naming the first of its keys that (below 1 for a
    factor, within the schema) can lengthen it enough, else the sampling."""
    if _grid_floor_met(cfg):
        return None
    floor = max(MIN_EDGE_M, MIN_EDGE_FRACTION * Shell.of(cfg).half_size)
    edges = grid_edges(cfg)
    which = min(range(len(edges)), key=lambda i: edges[i][0])
    shortest, keys = edges[which]
    why = f"as the shortest grid edge ({shortest:.3g} m) must exceed {floor:.3g} m for float64"
    for path in keys:
        found = _value(cfg, path)
        if path not in _SHAPE_MAX and found >= 1.0:
            continue  # a factor of 1 or more is not what makes the edge short
        # the edge is proportional to the key's value (the floor barely moves with it)
        per_unit = grid_edges(_with_shape(cfg, path, 1.0))[which][0]
        if not per_unit > 0.0:
            continue
        needed = _first_building(cfg, path, floor / per_unit)
        if needed <= _SHAPE_MAX.get(path, 1.0):
            return path, (f"expected at least {folds.rounded_limit(needed, up=True)} for this "
                          f"sampling and displacement, {why}, found {number_words(found)}")
    path = ("sampling", "segments") if keys[0] != ("shape", "height") else ("sampling",
                                                                            "back_rings")
    return path, (f"expected a coarser sampling for this shape, {why}, found "
                  f"{number_words(_value(cfg, path))}")
