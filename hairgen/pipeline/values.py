"""What the pipeline hands back: a built asset in memory (`Made`), a written one (`Result`), and
each stage's own random stream."""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hairgen.mesh import Mesh


def stage_rng(seed: int, stage: str) -> np.random.Generator:
    """The random stream of one stage (STYLE: per-stage seeds, never the global RNG)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(zlib.crc32(stage.encode()),)))


@dataclass
class Result:
    folder: Path
    manifest: dict
    files: dict[str, bytes] = field(repr=False)
    mesh: Mesh = field(repr=False)  # LOD0 of a LOD chain
    levels: list[Mesh] | None = field(default=None, repr=False)  # a LOD chain's, LOD0 first


@dataclass
class Made:
    """A built asset in memory, not yet written: its files but the manifest, and the manifest's
    content (whose `seconds` is set when it is written, to time the writing too)."""

    name: str
    manifest: dict
    files: dict[str, bytes] = field(repr=False)
    mesh: Mesh = field(repr=False)
    started: float = field(repr=False)
    levels: list[Mesh] | None = field(default=None, repr=False)


