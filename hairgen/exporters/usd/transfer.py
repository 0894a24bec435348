"""The USD worker's jobs across its pipe (`worker.CrateWorker`, `child`): the layouts' text and
each array's type and shape in one pickled message, then each array's bytes as a raw message of
its own, and the answer's files likewise, so that neither process holds a pickled copy of
everything beside the arrays themselves (a build's peak memory is at its export).

A layout is `crate.usdc_files`': USDA text in pieces, bytes, and (attribute path, numpy values)
pairs; a plan is the same list with (attribute path, dtype string, shape) in the pairs' place.
"""

from __future__ import annotations

import numpy as np


def plan(layouts: dict[str, list]) -> tuple[dict[str, list], list[np.ndarray]]:
    """(the plan of `layouts`, their arrays in the plan's order, each C-contiguous)."""
    arrays = []
    out = {}
    for name, layout in layouts.items():
        parts = []
        for part in layout:
            if isinstance(part, bytes):
                parts.append(part)
                continue
            path, values = part
            values = np.ascontiguousarray(values)
            arrays.append(values)
            parts.append((path, values.dtype.str, values.shape))
        out[name] = parts
    return out, arrays


def raw(values: np.ndarray) -> np.ndarray:
    """The bytes of a C-contiguous array as a 1-D uint8 view (no copy), zero-sized ones too."""
    return values.reshape(-1).view(np.uint8)


def layouts(planned: dict[str, list], receive) -> dict[str, list]:
    """The layouts of a plan, each array read by `receive()` (the next raw message's bytes),
    in the plan's order."""
    out = {}
    for name, parts in planned.items():
        out[name] = [part if isinstance(part, bytes) else
                     (part[0], np.frombuffer(receive(), dtype=part[1]).reshape(part[2]))
                     for part in parts]
    return out
