"""The displacement budget's grid check (SPEC §3; docs/budget.md, 2): every
undisplaced grid edge at least 10 nm and 1e-9 of the shell's size, so that float64 keeps the
vertices apart, named in the shape's words (the key that lengthens the shortest edge and the
smallest value that builds)."""

from __future__ import annotations

import math

from hairgen.config import folds
from hairgen.config.models import Config
from hairgen.config.reach import Shell, within
from hairgen.config.schema import KeyPath, number_words


def value(cfg: Config, path: KeyPath) -> float:
    """The config's value at a key path."""
    node = cfg
    for part in path:
        node = node[part] if isinstance(part, int) else getattr(node, part)
    return node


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


def with_value(node, path: KeyPath, x: float):
    """The config (or model, or tuple of models) `node` with the value at `path` set to x,
    unvalidated (for the checks)."""
    if not path:
        return x
    head, rest = path[0], path[1:]
    if isinstance(head, int):
        items = list(node)
        items[head] = with_value(items[head], rest, x)
        return tuple(items)
    return node.model_copy(update={head: with_value(getattr(node, head), rest, x)})


def with_shape(cfg: Config, path: KeyPath, x: float) -> Config:
    """cfg with the shape value at `path` (shape.radius, shape.height, shape.cap.*,
    shape.back.tip_scale) set to x, unvalidated."""
    node = {path[-1]: x}
    for i in range(len(path) - 2, 0, -1):
        node = {path[i]: getattr(value(cfg, path[:i + 1]), "model_copy")(update=node)}
    return cfg.model_copy(update={"shape": cfg.shape.model_copy(update=node)})


def first_building(cfg: Config, path: KeyPath, x: float) -> float:
    """The smallest y >= x at which the config with the shape value at `path` set to y is
    within the budget (found by doubling, then bisection), or x where no y up to 2^64·x is."""
    def ok(y: float) -> bool:
        moved = with_shape(cfg, path, y)
        return grid_floor_met(moved) and within(moved)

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


def grid_floor_met(cfg: Config) -> bool:
    floor = max(MIN_EDGE_M, MIN_EDGE_FRACTION * Shell.of(cfg).half_size)
    return min(e for e, _ in grid_edges(cfg)) >= floor


# The schema's largest shape values (config.models)
SHAPE_MAX = {("shape", "radius"): 100.0, ("shape", "height"): 1000.0}


def grid_problem(cfg: Config) -> tuple[KeyPath, str] | None:
    """A grid edge too short for float64, naming the first of its keys that (below 1 for a
    factor, within the schema) can lengthen it enough, else the sampling."""
    if grid_floor_met(cfg):
        return None
    floor = max(MIN_EDGE_M, MIN_EDGE_FRACTION * Shell.of(cfg).half_size)
    edges = grid_edges(cfg)
    which = min(range(len(edges)), key=lambda i: edges[i][0])
    shortest, keys = edges[which]
    why = f"as the shortest grid edge ({shortest:.3g} m) must exceed {floor:.3g} m for float64"
    for path in keys:
        found = value(cfg, path)
        if path not in SHAPE_MAX and found >= 1.0:
            continue  # a factor of 1 or more is not what makes the edge short
        # the edge is proportional to the key's value (the floor barely moves with it)
        per_unit = grid_edges(with_shape(cfg, path, 1.0))[which][0]
        if not per_unit > 0.0:
            continue
        needed = first_building(cfg, path, floor / per_unit)
        if needed <= SHAPE_MAX.get(path, 1.0):
            return path, (f"expected at least {folds.rounded_limit(needed, up=True)} for this "
                          f"sampling and displacement, {why}, found {number_words(found)}")
    path = ("sampling", "segments") if keys[0] != ("shape", "height") else ("sampling",
                                                                            "back_rings")
    return path, (f"expected a coarser sampling for this shape, {why}, found "
                  f"{number_words(value(cfg, path))}")
