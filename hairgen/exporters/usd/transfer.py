"""The USD worker's jobs across its pipe (`worker.CrateWorker`, `child`): the layouts' text and
each array's type and shape in one pickled message, then each array's bytes as a raw message of
its own, and the answer's files likewise, so that neither process holds a pickled copy of
everything beside the arrays themselves (a build's peak memory is at its export).

A layout is `crate.usdc_files`': USDA text in pieces, bytes, and (attribute path, numpy values)
pairs; a plan is the same list with (attribute path, dtype string, shape) in the pairs' place.
The worker reads each array only when its layer takes it (`Arrays`).
"""

from __future__ import annotations

from functools import partial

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


class Arrays:
    """The plan's arrays as the worker reads them: each received when the layer it goes into
    asks for it, so that only one is held beside the layers' own copies; `drain` reads the
    rest, where a layer failed before asking, to keep the pipe in step."""

    def __init__(self, planned: dict[str, list], receive):
        self.left = sum(not isinstance(p, bytes) for parts in planned.values() for p in parts)
        self.receive = receive

    def next(self, dtype: str, shape: tuple) -> np.ndarray:
        self.left -= 1
        return np.frombuffer(self.receive(), dtype=dtype).reshape(shape)

    def drain(self) -> None:
        while self.left:
            self.left -= 1
            self.receive()


def layouts(planned: dict[str, list], arrays: Arrays) -> dict[str, list]:
    """The layouts of a plan for `crate.usdc_files`, each array a function reading it from
    `arrays` (called once each, in the plan's order, as usdc_files writes the layers)."""
    return {name: [part if isinstance(part, bytes) else
                   (part[0], partial(arrays.next, part[1], part[2])) for part in parts]
            for name, parts in planned.items()}
