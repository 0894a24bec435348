"""`hairgen bench --cards` (SPEC §13): a config's hair cards made in-process from its strands, by
part (the strips, the atlas with its textures, the meshes on it with their hair cap), their
alpha-tested measures, and the peak of Python's and numpy's allocations while they are made
(tracemalloc).

The strands and the welded full-resolution shell they grow in are made once, as the build makes
them; the cards are made `repeat` times after a warm-up (kernels compiled or loaded) and the
median of each part is reported. The game-ready build with cards as a whole, its process-tree
memory among it, is `hairgen bench configs/game-cards.yaml`.
"""

from __future__ import annotations

import statistics
import time
import tracemalloc
from typing import Callable

from hairgen.errors import ConfigError

CARDS_CONFIG = "configs/game-cards.yaml"
# SPEC §13's target: the cards of five levels with a 2048² atlas from 20,000 strands, in-process
TARGET_SECONDS = 2.0
PARTS = ("strips", "atlas", "meshes")


def cards_rates(config_path: str, overrides=(), repeat: int = 3,
                progress: Callable[[str], None] | None = None) -> dict:
    """{config, strands, points, levels, atlas, seconds: {part: median}, total, measure_s,
    peak_mb, figures: [per level], targets} of the config's cards (ConfigError where it has
    none)."""
    from hairgen import displace, surfaces, weld
    from hairgen.cards import make_cards
    from hairgen.config import load_config
    from hairgen.pipeline import stage_rng
    from hairgen.strands import grow_strands

    say = progress or (lambda message: None)
    if not (isinstance(repeat, int) and repeat >= 1):
        raise ConfigError(f"bench: --repeat: expected an integer >= 1, found {repeat!r}")
    cfg = load_config(config_path, overrides=list(overrides))
    if cfg.cards is None or not cfg.strands.count:
        raise ConfigError(f"bench: --cards: {config_path} has no cards (expected a cards "
                          f"section and strands.count > 0)")
    section = cfg.cards
    say(f"the shell and {cfg.strands.count} strands of {cfg.strands.points} points")
    grid = surfaces.sample(cfg.shape, cfg.sampling)
    field = displace.displace(grid, cfg.displacement, stage_rng(cfg.seed, "displace"))
    mesh = weld.weld(grid, field, cfg.seam)[0]
    del grid, field
    grown = grow_strands(cfg, cfg.shape, cfg.seed)

    def once():
        at = [time.perf_counter()]
        cards = make_cards(cfg, grown, mesh, cfg.shape, cfg.seed, laps=at)
        return [b - a for a, b in zip(at, at[1:])], cards.figures, cards.atlas, cards.meshes

    say("warm-up")
    once()
    runs = []
    for k in range(repeat):
        say(f"cards {k + 1} of {repeat}")
        runs.append(once())
    seconds = {part: round(statistics.median(r[0][i] for r in runs), 4)
               for i, part in enumerate(PARTS)}
    total = round(statistics.median(sum(r[0]) for r in runs), 4)
    tracemalloc.start()
    _, figures, atlas, meshes = once()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    say("the alpha-tested measures")
    measure_s, measured = _measured(cfg, mesh, meshes, atlas)
    if measured is not None:
        figures = [{**f, **{k: v for k, v in m.items() if k != "views"}}
                   for f, m in zip(figures, measured)]
    return {"config": str(config_path), "strands": cfg.strands.count,
            "points": cfg.strands.points, "levels": list(section.lods),
            "atlas": section.atlas.resolution, "repeat": repeat, "seconds": seconds,
            "total": total, "measure_s": measure_s, "peak_mb": round(peak / 2**20, 1),
            "figures": figures,
            "targets": [{"name": f"cards, {len(section.lods)} levels, "
                         f"{section.atlas.resolution}² atlas, {cfg.strands.count} strands",
                         "unit": "s", "target": TARGET_SECONDS, "measured": total,
                         "ok": total <= TARGET_SECONDS, "at_most": True, "note": None}]}


def _measured(cfg, mesh, meshes, atlas):
    """(seconds, measure_cards' figures or None without EGL) over the strands' scalp."""
    from hairgen.mesh import Mesh
    from hairgen.preview.cards import measure_cards
    from hairgen.strands.roots import scalp_mesh

    scalp = Mesh(*scalp_mesh(cfg.shape, cfg.strands.thickness))
    started = time.perf_counter()
    measured = measure_cards(meshes, atlas.images["color"], cfg.cards.alpha.cutoff, mesh, scalp)
    return round(time.perf_counter() - started, 4), measured
