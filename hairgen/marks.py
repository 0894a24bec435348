"""Marks: when a process reaches the points of its run, for `hairgen bench`'s breakdown of a
cold `hairgen build` process (hairgen/bench/cold.py).

With HAIRGEN_BENCH_MARKS naming a file, `mark(name)` appends the line `name<TAB>time<TAB>pid` to
it, time being `time.time()` in seconds (one clock for every process, so the launcher's spawn
and reap of the measured process bound its marks); without it, `mark` does nothing but look the
variable up. A line is one short append, so the processes of a build may mark into one file.
This module imports nothing of hairgen's, so that marking the start costs no imports.
"""

from __future__ import annotations

import os
import time

ENV = "HAIRGEN_BENCH_MARKS"


def enabled() -> bool:
    return bool(os.environ.get(ENV))


def mark(name: str) -> None:
    """Append the mark `name` (no tabs or newlines in it), now, to the marks file, if there is
    one."""
    path = os.environ.get(ENV)
    if path:
        with open(path, "a") as f:
            f.write(f"{name}\t{time.time():.6f}\t{os.getpid()}\n")


def read(path) -> list[tuple[str, float, int]]:
    """The marks in the file at `path`, in file order: (name, time.time() seconds, pid). A line
    that is not all three (cut off by a process that was killed while writing) is skipped."""
    out = []
    with open(path) as f:
        for line in f:
            parts = line.rstrip("\n").split("\t")
            if len(parts) != 3:
                continue
            try:
                out.append((parts[0], float(parts[1]), int(parts[2])))
            except ValueError:
                continue
    return out
