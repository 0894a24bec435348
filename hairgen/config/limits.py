"""The size check (SPEC §8): a config whose estimated mesh exceeds `limits.max_vertices` or the
machine's memory is refused up front, with the estimate, not after minutes of work."""

from __future__ import annotations

import os
from pathlib import Path

from hairgen.config.messages import Where, issue_text
from hairgen.config.models import Config
from hairgen.errors import ConfigError

# Peak memory of a build per vertex of the full-resolution mesh, bytes.
# Per vertex: positions, dPdu, dPdv, N and the displaced copy (5 x 24 B), normals and tangents
# (48 B), u, v, part (17 B), ~2 faces of 3 int64 (48 B) with their normals and areas (~64 B):
# ~300 B, doubled for the transient copies of the weld, the decimator and the exporters.
BYTES_PER_VERTEX = 600


def estimate_vertices(cfg: Config) -> int:
    """Vertices of the full-resolution welded mesh (SPEC §1, §3): the pole, cap_rings rings of
    `segments` on the cap (the meridian shared), back_rings rows of segments/2 + 1 on the back
    (its top row is the cap's rim)."""
    s = cfg.sampling
    return 1 + s.cap_rings * s.segments + s.back_rings * (s.segments // 2 + 1)


def _machine_memory() -> int | None:
    """Bytes of memory this process can have: physical memory, or a smaller cgroup limit;
    None where the platform does not say."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        total = None
    for limit_file in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            limit = int(Path(limit_file).read_text().strip())
        except (OSError, ValueError):
            continue  # absent, or "max"
        total = limit if total is None else min(total, limit)
    return total


def _gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB"


def check_size(cfg: Config, where: dict) -> None:
    """Refuse a mesh bigger than limits.max_vertices or the machine's memory. `where`: key path
    -> Where of the loaded config, to cite what set the sampling."""
    n = estimate_vertices(cfg)
    # Cite the last source that touched sampling: its --set, or the file's sampling line.
    touched = [w for p, w in where.items() if p[:1] == ("sampling",)]
    at = max(touched, key=lambda w: w.rank) if touched else Where(where[()].source, None)
    if at.rank == 0 and ("sampling",) in where:
        at = where[("sampling",)]
    if n > cfg.limits.max_vertices:
        raise ConfigError(issue_text(("sampling",), at, (
            f"expected at most {cfg.limits.max_vertices} vertices (limits.max_vertices), found "
            f"an estimated {n} (1 + cap_rings*segments + back_rings*(segments/2 + 1))")).text)
    memory = _machine_memory()
    if memory is not None and n * BYTES_PER_VERTEX > memory:
        raise ConfigError(issue_text(("sampling",), at, (
            f"expected a mesh that fits in this machine's {_gib(memory)} of memory, found an "
            f"estimated {n} vertices needing ~{_gib(n * BYTES_PER_VERTEX)} "
            f"(~{BYTES_PER_VERTEX} bytes each)")).text)
