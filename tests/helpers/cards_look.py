"""A small look with strands for the cards' tests: default.yaml at a small sampling, 2000
strands of 16 points, grown once per session, with its welded full-resolution shell."""

from __future__ import annotations

import functools

from hairgen import displace, surfaces, weld
from hairgen.config import parse_config
from hairgen.pipeline import stage_rng
from hairgen.strands import grow_strands
from tests.helpers import ROOT

SMALL = ["sampling.segments=256", "sampling.cap_rings=64", "sampling.back_rings=128",
         "strands.count=2000", "strands.points=16"]


def config(*overrides):
    text = (ROOT / "configs" / "default.yaml").read_text()
    return parse_config(text, "default.yaml", [*SMALL, "cards={lods: [300, 150, 100, 50, 25]}",
                                               *overrides])


@functools.cache
def look(*overrides):
    """(cfg, grown, mesh) of the small look with `overrides` (--set arguments)."""
    cfg = config(*overrides)
    grid = surfaces.sample(cfg.shape, cfg.sampling)
    field = displace.displace(grid, cfg.displacement, stage_rng(cfg.seed, "displace"))
    mesh = weld.weld(grid, field, cfg.seam)[0]
    return cfg, grow_strands(cfg, cfg.shape, cfg.seed), mesh
