"""The displacement budget spelt out (`hairgen validate --explain`): the terms' reach, the
bound and its margin, the stretch and each check, and each displacement key's range within the
budget, the others as they are; for a config outside it, the refusal and its derivation. The
derivation itself is docs/budget.md's."""

from __future__ import annotations

import math

from hairgen.config import folds
from hairgen.config.budget import displacement_keys, key_limits, refusal
from hairgen.config.grid import grid_problem, value
from hairgen.config.messages import dotted
from hairgen.config.models import Config
from hairgen.config.reach import (CHECKS, Shell, Terms, flow_stretch, fold_shares, ring_turn,
                                  sway_ellipse)
from hairgen.config.schema import number_words

# What each check of `reach.CHECKS` is, in docs/budget.md's words
CHECK_NAMES = ("the size bound", "the stretch", "the crown", "the weld's band",
               "the rim beside the open front")


def explain(cfg: Config, where: dict, source: str) -> str:
    """The budget of `cfg` (validated but for the budget; `where` as the loader records it), as
    lines of text ending in a newline."""
    shell, d = Shell.of(cfg), cfg.displacement
    terms = Terms.of(d, shell)
    lines = [f"{source}: the displacement budget (docs/budget.md)",
             "  how far each term can move a point, |alpha| times its bound:"]
    rows = [(dotted(p), _mm(m)) for p, m in terms.along_n.items()]
    if d.flow:
        rows.append(("flow, alpha·|dPdv| (max)", _mm(terms.flow)))
    rows += [(f"{dotted(p)}, times |dPdu| (max)", _mm(m)) for p, m in terms.sway.items()]
    width = max(len(k) for k, _ in rows)
    lines += [f"    {k:<{width}}  {v}" for k, v in rows]
    lines.append(f"  bound |D| <= {_mm(terms.total)}, within half the shell's size "
                 f"{_mm(shell.half_size)}: {_share(terms.total, shell.half_size)}")
    bend, bend_words = folds.sharpest_bend(cfg.shape)
    parts = (terms.reach / bend, flow_stretch(d, shell), sway_ellipse(d, shell), ring_turn(d))
    lines.append(f"  the stretch, below 1: {sum(parts):.3g}, {_share(sum(parts), 1.0)}: the reach "
                 f"along N {_mm(terms.reach)} over {bend_words} ({_mm(bend)}) {parts[0]:.3g}")
    lines.append(f"    + the flow {parts[1]:.3g} + the sway around an elliptic rim "
                 f"{parts[2]:.3g} + its rings turning over {parts[3]:.3g}")
    failed = [(name, check(cfg, shell, terms)) for name, check in zip(CHECK_NAMES, CHECKS)]
    fold = folds.first_fold(cfg, *fold_shares(cfg))
    checks = [f"{name} {'holds' if why is None else 'fails: ' + why}" for name, why in failed]
    checks.append("the shape's fold check " + ("holds" if fold is None else "fails"))
    lines.append("  checks: " + "; ".join(checks))
    lines.append("  each key's range within the budget, the others as they are:")
    keys = displacement_keys(cfg)
    width = max(len(dotted(p)) for p in keys)
    for path in keys:
        limits = key_limits(cfg, path)
        span = ("no value of it alone builds" if limits is None else
                f"{number_words(limits.lo)} .. {number_words(limits.hi)}")
        lines.append(f"    {dotted(path):<{width}}  {number_words(value(cfg, path)):>8}  {span}")
    grid = grid_problem(cfg)
    refused = refusal(cfg, where) if grid is None else None
    if grid is not None:
        lines.append(f"  outside the budget: {dotted(grid[0])}: {grid[1]}")
    elif refused is not None:
        lines.append(f"  outside the budget: {refused.derivation}")
    else:
        lines.append("  within the budget")
    return "\n".join(lines) + "\n"


def _mm(metres: float) -> str:
    return f"{metres * 1000:.3g} mm"


def _share(x: float, limit: float) -> str:
    """'38 % of the limit' (the margin is the rest)."""
    if not math.isfinite(x) or limit <= 0.0:
        return "beyond the limit"
    return f"{100.0 * x / limit:.0f} % of the limit"

