"""`hairgen bench`: the one place speed is measured (SPEC §9 "per-stage timings").

    builds.py     run(): in-process builds after a warm-up (median seconds per stage), whole
                  `hairgen build` processes, `hairgen --help`, the scales
    processes.py  the machine, and a whole process's wall, CPU and memory
    cold.py       a cold process by part (from hairgen.marks), a served build, every config
    scales.py     scaled samplings and the growth exponents of time and memory
    baking.py     bake_rate(): the bake stage's seconds per megatexel (SPEC §10)
    batch.py      batch_rates(): variants per minute of a batch, local and on Dask
    strands.py    strands_rates(): strands grown and written at several counts x points
    cards.py      cards_rates(): the hair cards made by part, measured, their memory
    heads.py      head_rates(): a character's head read, fitted, conformed and measured, as
                  given and subdivided (`--head`, SPEC §11)
    targets.py    what is measured and the targets it is held to
    text.py       the reports as plain-text tables

Every report is plain JSON-ready data. Nothing here prints: the CLI does. Tests never assert on
time; they run this on a tiny config and check the report's shape.
"""

from __future__ import annotations

from hairgen.bench.batch import batch_rates
from hairgen.bench.builds import DEFAULT_CONFIG, run
from hairgen.bench.cards import CARDS_CONFIG, cards_rates
from hairgen.bench.heads import HEAD_CONFIG, head_rates
from hairgen.bench.processes import machine, timed_process
from hairgen.bench.scales import (growth_exponent, parse_scales, sampled_faces, scale_overrides,
                                  scaled_sampling)
from hairgen.bench.strands import parse_sizes, strands_rates
from hairgen.bench.targets import STAGES, TARGETS
from hairgen.bench.text import (format_batch_text, format_cards_text, format_head_text,
                                format_strands_text, format_text)

__all__ = ["CARDS_CONFIG", "DEFAULT_CONFIG", "HEAD_CONFIG", "STAGES", "TARGETS", "batch_rates",
           "cards_rates", "format_batch_text", "format_cards_text", "format_head_text", "format_strands_text", "format_text",
           "growth_exponent", "head_rates", "machine", "parse_scales", "parse_sizes", "run",
           "sampled_faces", "scale_overrides", "scaled_sampling", "strands_rates",
           "timed_process"]
