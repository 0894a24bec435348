"""Where the shipped looks live (docs/budget.md, "What it admits"): for each key of the shape and
the displacement that sets how the hair reads, the range of configs/*.yaml (the batch's variants
included), rounded outward. A value outside it is legal and builds if the budget admits it;
`unusual_values` names it, for the command line to warn in one line (the library never prints).
tests/config/test_ranges.py keeps every shipped config inside these ranges."""

from __future__ import annotations

from dataclasses import dataclass

from hairgen.config.messages import dotted
from hairgen.config.models import Config
from hairgen.config.schema import KeyPath, number_words

# key path ("*" for every item of a list) -> (low, high), inclusive
RANGES: dict[KeyPath, tuple[float, float]] = {
    ("shape", "cap", "width"): (0.85, 1.05),
    ("shape", "cap", "depth"): (0.95, 1.2),
    ("shape", "cap", "height"): (0.95, 1.15),
    ("shape", "back", "tip_scale"): (0.7, 1.5),
    ("displacement", "alpha"): (0.01, 0.03),
    ("displacement", "waves", "*", "freq"): (0.0, 10.0),
    ("displacement", "waves", "*", "amp"): (-0.5, 0.5),
    ("displacement", "locks", "*", "freq"): (0.0, 200.0),
    ("displacement", "locks", "*", "amp"): (-0.2, 0.2),
    ("displacement", "sway", "*", "freq"): (0.0, 4.0),
    ("displacement", "sway", "*", "amp"): (-4.5, 4.5),
    ("displacement", "noise", "amp"): (-1.0, 1.0),
    ("displacement", "noise", "freq"): (0.0, 8.0),
}


@dataclass(frozen=True)
class Unusual:
    """A value outside the shipped looks' range: `key` (dotted), the value furthest outside
    among `of` configs (a batch's variants) and in how many of them it is outside."""

    key: str
    value: float
    low: float
    high: float
    count: int = 1
    of: int = 1

    def __str__(self) -> str:
        where = f" (in {self.count} of {self.of} variants)" if self.of > 1 else ""
        return (f"{self.key} = {number_words(self.value)} is outside the shipped looks' range "
                f"({number_words(self.low)}..{number_words(self.high)}){where}; the result may "
                "not read as hair")

    @property
    def distance(self) -> float:
        return max(self.low - self.value, self.value - self.high)


def _values(cfg: Config, pattern: KeyPath) -> list[tuple[KeyPath, float]]:
    """(key path, value) of every config value the pattern names."""
    nodes: list[tuple[KeyPath, object]] = [((), cfg)]
    for part in pattern:
        if part == "*":
            nodes = [(p + (i,), item) for p, node in nodes for i, item in enumerate(node)]
        else:
            nodes = [(p + (part,), getattr(node, part)) for p, node in nodes]
    return nodes  # type: ignore[return-value]


def unusual_values(*configs: Config) -> list[Unusual]:
    """The values of `configs` outside the shipped looks' range, one per key (the furthest
    outside, and in how many of the configs), in the order of RANGES."""
    found: dict[str, Unusual] = {}
    for pattern, (low, high) in RANGES.items():
        for cfg in configs:
            for path, value in _values(cfg, pattern):
                if low <= value <= high:
                    continue
                key = dotted(path)
                seen = found.get(key)
                here = Unusual(key, value, low, high, 1, len(configs))
                if seen is None:
                    found[key] = here
                else:
                    furthest = here if here.distance > seen.distance else seen
                    found[key] = Unusual(key, furthest.value, low, high, seen.count + 1,
                                         len(configs))
    return list(found.values())
