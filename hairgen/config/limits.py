"""The size check (SPEC §8): a config whose estimated mesh exceeds `limits.max_vertices` or the
machine's memory is refused up front, with the estimate, not after minutes of work."""

from __future__ import annotations

import os
from pathlib import Path

from hairgen.config.messages import Where, issue_text, lookup
from hairgen.config.models import Config
from hairgen.config.strands import smallest_radius_of_curvature, strand_vertices
from hairgen.errors import ConfigError

# The peak memory of a build's whole process tree (the build, decimation's helper and the
# preview worker, each resident page counted once: summed Pss, as `hairgen bench --scale`
# measures it), bytes: a fixed part (the interpreters, their imports, the preview's GL context)
# and a part per vertex of the full-resolution mesh, which depends on what holds the full mesh
# at the peak: the build and its decimator's copy of it, or, undecimated, the UV stage, the
# preview and the exporters. Set above the measured peaks with a margin (docs/performance.md).
FIXED_BYTES = 512 * 2**20
BYTES_PER_VERTEX = {"fast-simplification": 1100, "pymeshlab": 1400, "none": 1900}


def estimate_vertices(cfg: Config) -> int:
    """Vertices of the full-resolution welded mesh (SPEC §1, §3): the pole, cap_rings rings of
    `segments` on the cap (the meridian shared), back_rings rows of segments/2 + 1 on the back
    (its top row is the cap's rim)."""
    s = cfg.sampling
    return 1 + s.cap_rings * s.segments + s.back_rings * (s.segments // 2 + 1)


def machine_memory() -> int | None:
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


def estimate_bytes(cfg: Config) -> int:
    """The estimated peak memory of building `cfg`, bytes: FIXED_BYTES plus
    BYTES_PER_VERTEX[decimate.method] for each of `estimate_vertices(cfg)`."""
    return FIXED_BYTES + BYTES_PER_VERTEX[cfg.decimate.method] * estimate_vertices(cfg)


def admitted_vertices(cfg: Config, memory: int) -> int:
    """The most vertices whose estimated peak (decimated as `cfg` says) fits in `memory` bytes."""
    return max(0, (memory - FIXED_BYTES) // BYTES_PER_VERTEX[cfg.decimate.method])


def _gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB"


def check_size(cfg: Config, where: dict) -> None:
    """Refuse a mesh bigger than limits.max_vertices or the machine's memory. `where`: key path
    -> Where of the loaded config, to cite what set the sampling. limits.max_vertices counts
    the strands' points too (SPEC §12)."""
    n = estimate_vertices(cfg)
    strands = strand_vertices(cfg)
    if n + strands > cfg.limits.max_vertices and strands:
        at = lookup(where, ("strands", "count"))
        raise ConfigError(issue_text(("strands", "count"), at, (
            f"expected at most {cfg.limits.max_vertices} vertices (limits.max_vertices), found "
            f"an estimated {n} of the mesh and {strands} strand points (count*points)")).text)
    # Cite the last source that touched sampling: its --set, or the file's sampling line.
    touched = [w for p, w in where.items() if p[:1] == ("sampling",)]
    at = max(touched, key=lambda w: w.rank) if touched else Where(where[()].source, None)
    if at.rank == 0 and ("sampling",) in where:
        at = where[("sampling",)]
    if n > cfg.limits.max_vertices:
        raise ConfigError(issue_text(("sampling",), at, (
            f"expected at most {cfg.limits.max_vertices} vertices (limits.max_vertices), found "
            f"an estimated {n} (1 + cap_rings*segments + back_rings*(segments/2 + 1))")).text)
    memory = machine_memory()
    need = estimate_bytes(cfg)
    if memory is not None and need > memory:
        raise ConfigError(issue_text(("sampling",), at, (
            f"an estimated {n} vertices need ~{_gib(need)} at peak, over this machine's "
            f"{_gib(memory)}: at most {admitted_vertices(cfg, memory)} here (limits.max_vertices: "
            f"{cfg.limits.max_vertices})")).text)


def check_thickness(cfg, where: dict) -> None:
    """Refuse a `strands.thickness` at or past the cap's smallest radius of curvature: the
    scalp, the cap moved inward by it, would fold there (ConfigError, one line)."""
    if cfg.strands.count == 0:
        return
    limit = smallest_radius_of_curvature(cfg.shape)
    if cfg.strands.thickness >= limit:
        path = ("strands", "thickness")
        raise ConfigError(issue_text(path, lookup(where, path), (
            f"expected a number < {limit:.6g} (the cap's smallest radius of curvature: the scalp "
            f"folds beyond it), found {cfg.strands.thickness}")).text)


def check_cards(cfg, where: dict) -> None:
    """Refuse cards without strands, or more clumps (LOD0's cards) or flyaways than strands:
    each card draws at least one strand (ConfigError, one line)."""
    cards = cfg.cards
    if cards is None:
        return
    count = cfg.strands.count
    if count == 0:
        path = ("cards",)
        raise ConfigError(issue_text(path, lookup(where, path),
                                     "cards need strands (strands.count > 0)").text)
    for key, n in (("lods", cards.lods[0]), ("flyaways", cards.flyaways)):
        if n > count:
            path = ("cards", key)
            what = "clumps at LOD0" if key == "lods" else "flyaways"
            raise ConfigError(issue_text(path, lookup(where, path), (
                f"expected at most strands.count ({count}) {what}, each drawing a strand of its "
                f"own, found {n}")).text)
