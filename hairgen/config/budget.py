"""The displacement budget (SPEC §2, §3): from the config alone, how far each term of the
displacement can move a point, and the limits the shell's geometry, the weld and the grid set on
them. A config outside the budget is refused up front in one short line leading with the key to
change and the fix: the key the user changed (a --set, a batch variant's varied key) where
changing it alone brings the config within the budget, else the key that contributes most; its
value, the other key that contributes most, and the largest value that builds (found by
bisection over the whole budget, so that the value printed builds). The derivation is the
docs/budget.md's; `Refusal.derivation` says it for `hairgen validate
--explain`. This module runs the checks and names the key; in the order they are made:

- the grid (`config.grid`): every undisplaced grid edge at least 10 nm and 1e-9 of the shell's
  size, so that float64 keeps the vertices apart (named in the shape's words);
- the limits of `config.reach` (`CHECKS`: size, the stretch, the crown, the weld's band, the
  front corners), the stretch named in the shape's words where the shape is the unusual side
  (`_shape_is_unusual`);

then the shape folds of `folds` with what the flow and the sway take of the stretch.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from hairgen.config import folds
from hairgen.config.grid import (SHAPE_MAX, first_building, grid_problem, value, with_shape,
                                 with_value)
from hairgen.config.messages import Where, dotted, issue_text, lookup, one_line
from hairgen.config.models import Config
from hairgen.config.reach import (Check, Shell, Terms, bends, front_corners, size_bound,
                                  fold_shares, problems, ring_turn, sway_ellipse, twist, within)
from hairgen.config.schema import KeyPath, number_words
from hairgen.errors import ConfigError


# --- what to name: the key contributing most, and the largest value that builds -------------


def check_budget(cfg: Config, where: dict) -> None:
    """Refuse a config outside the budget (ConfigError, one line): a grid too fine for float64
    (`grid`), or the `refusal`'s short line."""
    problem = grid_problem(cfg)
    if problem is not None:
        path, text = problem
        raise ConfigError(issue_text(path, lookup(where, path), text).text)
    found = refusal(cfg, where)
    if found is not None:
        raise ConfigError(found.line)


@dataclass(frozen=True)
class Limits:
    """The range of one key's values within the budget, the others as they are: [lo, hi]
    rounded toward 0 (so that the printed limits build), and why the config fails beyond the
    side `found` is on."""

    found: float
    lo: float
    hi: float
    why: str
    check: Check | None

    @property
    def text(self) -> str:
        return (f"expected a number between {number_words(self.lo)} and "
                f"{number_words(self.hi)} for this config (beyond, {self.why}), found "
                f"{number_words(self.found)}")


@dataclass(frozen=True)
class Refusal:
    """Why a config is outside the budget: the key to change (`path`, where it came from
    `where`), the short line leading with it and the fix, and the derivation behind it (the
    long 'expected ..., found ...' text, for `hairgen validate --explain`)."""

    path: KeyPath
    where: Where
    short: str
    derivation: str

    @property
    def line(self) -> str:
        head = f"{self.where.source}: " + (f"line {self.where.line}: " if self.where.line
                                            else "")
        return one_line(head + self.short)


def refusal(cfg: Config, where: dict) -> Refusal | None:
    """None within the budget; else the key to name: the displacement key the user changed
    (a --set, --seed or a batch variant's varied key: `where` rank > 0) that alone brings the
    config back within the budget, the largest share first; else the key contributing most
    (`_first_problem`), unless the user changed another number of the shape, the seam or the
    displacement that alone brings it back (`_nearest_within`): then that one. The short
    line reads '<key> = <value> is too large with <the other key that contributes most> =
    <its value>: at most <limit>'; `derivation` is the long text of the key contributing
    most."""
    if within(cfg):
        return None
    failed = problems(cfg)
    check = failed[0][0] if failed else bends
    for path in _touched(cfg, where, check):
        limits = key_limits(cfg, path)
        if limits is not None:
            return Refusal(path, lookup(where, path), _short(cfg, path, limits, touched=True),
                           f"{dotted(path)}: {limits.text}")
    path, answer = _first_problem(cfg)
    if isinstance(answer, Limits):
        derivation = f"{dotted(path)}: {answer.text}"
        short = _short(cfg, path, answer, touched=False)
    else:
        derivation, short = f"{dotted(path)}: {answer}", _short_fold(cfg, path, answer)
    for other in [] if lookup(where, path).rank > 0 else _touched_elsewhere(cfg, where):
        bound = _nearest_within(cfg, other)
        if bound is not None:
            found = value(cfg, other)
            size, fix = ("small", "at least") if bound > found else ("large", "at most")
            named = [p for p in _candidates(cfg, check) if p != other][:1]
            beside = (f" with {dotted(named[0])} = {number_words(value(cfg, named[0]))}"
                      if named else "")
            return Refusal(other, lookup(where, other), f"{dotted(other)} = "
                           f"{number_words(found)} is too {size}{beside}: {fix} "
                           f"{number_words(bound)}", derivation)
    return Refusal(path, lookup(where, path), short, derivation)


def _touched_elsewhere(cfg: Config, where: dict) -> list[KeyPath]:
    """The other real numbers of the shape, the seam and the displacement (the freqs) the user
    changed (rank > 0), in the order given: the keys `largest` does not move."""
    moved = displacement_keys(cfg)
    keys = []
    for path, source in sorted(where.items(), key=lambda kv: kv[1].rank):
        if source.rank == 0 or not path or path[0] not in ("shape", "seam", "displacement"):
            continue
        try:
            found = value(cfg, path)
        except (AttributeError, IndexError, TypeError):
            continue
        if type(found) is float and path not in moved and path not in keys:
            keys.append(path)
    return keys


def _nearest_within(cfg: Config, path: KeyPath) -> float | None:
    """The value of the key at `path` nearest its own at which the config is within the budget,
    found by bisection toward default.yaml's value (where that is within), 3 digits rounded
    toward it so that the value printed is within; None where default.yaml has no such key
    or its value is not within either."""
    found = value(cfg, path)
    try:
        good = value(Config(), path)
    except IndexError:
        return None
    if not within(with_value(cfg, path, good)):
        return None
    bad = found
    for _ in range(60):
        mid = 0.5 * (bad + good)
        bad, good = (bad, mid) if within(with_value(cfg, path, mid)) else (mid, good)
    inward = 1.0 if good > bad else -1.0
    step = 10.0 ** (math.floor(math.log10(abs(good))) - 2) if good else 1e-3
    printed = float(f"{good:.3g}")
    for _ in range(3):
        if (printed - good) * inward >= 0.0 and within(with_value(cfg, path, printed)):
            return printed
        printed = float(f"{printed + inward * step:.3g}")
    return None


def _touched(cfg: Config, where: dict, check: Check) -> list[KeyPath]:
    """The displacement keys the user changed, the largest share first: those whose values came
    from a --set or a batch variant (rank > 0); else, in a file that leaves some of them to
    default.yaml, those it writes."""
    ranked = _candidates(cfg, check)
    keys = [p for p in ranked + [p for p in displacement_keys(cfg) if p not in ranked]
            if value(cfg, p) != 0.0]
    changed = [p for p in keys if lookup(where, p).rank > 0]
    written = [p for p in keys if p in where]
    return changed or (written if len(written) < len(keys) else [])


def displacement_keys(cfg: Config) -> list[KeyPath]:
    """Every key `largest` can move: α, each term's amp, the noise's amp."""
    d = cfg.displacement
    keys: list[KeyPath] = [("displacement", "alpha")]
    for name in ("waves", "locks", "sway"):
        keys += [("displacement", name, i, "amp") for i in range(len(getattr(d, name)))]
    return keys + [("displacement", "noise", "amp")]


def _short(cfg: Config, path: KeyPath, limits: Limits, touched: bool) -> str:
    """'<key> = <value> is too large with <other> = <value>: at most <limit>' (touched), with
    the other key that contributes most to the check that sets the limit; else, or where the
    check has no other key, '<key> = <value> is too large (<why>): at most <limit>'."""
    up = limits.found > 0
    size = f"{dotted(path)} = {number_words(limits.found)} is too {'large' if up else 'small'}"
    fix = f"at most {number_words(limits.hi)}" if up else f"at least {number_words(limits.lo)}"
    others = [p for p in _candidates(cfg, limits.check or bends) if p != path]
    if touched and others:
        other = others[0]
        return f"{size} with {dotted(other)} = {number_words(value(cfg, other))}: {fix}"
    return f"{size} ({limits.why}): {fix}"


_FOLD_LIMIT = re.compile(r"expected at (least|most) (\S+) for this (shape and displacement|"
                         r"displacement)")


def _short_fold(cfg: Config, path: KeyPath, text: str) -> str:
    """A shape fold's message (`folds`, `_cure`) as '<key> = <value> is too small for this
    displacement: at least <limit>'."""
    limit = _FOLD_LIMIT.search(text)
    if limit is None:  # every fold's text names its limit; this keeps any other one whole
        return text
    up = limit.group(1) == "least"
    return (f"{dotted(path)} = {number_words(value(cfg, path))} is too "
            f"{'small' if up else 'large'} for this displacement: at {limit.group(1)} "
            f"{limit.group(2)}")


def _first_problem(cfg: Config) -> tuple[KeyPath, Limits | str]:
    """The key contributing most to the first check failed, with its limits; or, where the
    shape is the unusual side of a fold, the shape's key and its fold's text (`folds`)."""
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
        answer = key_limits(cfg, path)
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
    found, x = value(cfg, path), float(limit.group(2))

    def ok(y: float) -> bool:
        return within(with_shape(cfg, path, y))

    if not ok(x):
        if not up:
            return None
        x = first_building(cfg, path, x)
        if not ok(x) or x > SHAPE_MAX.get(path, 10.0):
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


def key_limits(cfg: Config, path: KeyPath) -> Limits | None:
    """The range of the key at `path` within the budget, or None where no value of it alone
    brings the config within the budget. The reason given is the check that sets the limit
    (the first one failed just beyond it), with this config's numbers."""
    found = value(cfg, path)
    hi = largest(cfg, path, 1.0)
    lo = largest(cfg, path, -1.0) if path == ("displacement", "alpha") else hi
    if hi is None or lo is None:
        return None
    beyond = hi if found > 0 else -lo
    check, why = _why_beyond(cfg, path, beyond * (1.0 + 1e-9) + math.copysign(1e-300, beyond))
    # 3 significant digits toward 0, so that the printed limits themselves build
    return Limits(found, -_round_down(lo), _round_down(hi), why, check)


def _why_beyond(cfg: Config, path: KeyPath, x: float) -> tuple[Check | None, str]:
    """Why the config fails with `path` = x: the first check it fails there, in the numbers of
    the config as it is (each check fails there too: they only grow with |x|)."""
    moved = _with(cfg, path, x)
    failing = [check for check, _ in problems(moved)]
    if failing:
        shell = Shell.of(cfg)
        why = failing[0](cfg, shell, Terms.of(cfg.displacement, shell))
        if why is not None:
            return failing[0], why
        return failing[0], "the shell folds"
    return None, "the shell folds"


def _round_down(x: float) -> float:
    """x >= 0 to 3 significant digits toward 0, never above x."""
    if x <= 0.0 or not math.isfinite(x):
        return x
    value = folds.round3(x, up=False)
    return value if value <= x else folds.round3(x * (1.0 - 2e-9), up=False)
