"""Scaled samplings: one build process and one in-process build at about k times the vertices,
and the growth exponents p of time and memory ~ vertices^p fitted over them."""

from __future__ import annotations

import gc
import json
import math
import statistics
from pathlib import Path

from hairgen.bench.processes import COLD, build_argv, preview_worker, timed_process
from hairgen.bench.targets import STAGES
from hairgen.errors import ConfigError

def growth_exponent(sizes, values) -> float:
    """The exponent p of the least-squares fit values ~ c·sizes^p (log values against log sizes).

    sizes, values: sequences of positive numbers of the same length, with at least two distinct
    sizes. Raises ValueError otherwise."""
    xs = [float(s) for s in sizes]
    ys = [float(v) for v in values]
    if len(xs) != len(ys):
        raise ValueError(f"{len(xs)} sizes but {len(ys)} values")
    if any(not (x > 0 and math.isfinite(x)) for x in xs + ys):
        raise ValueError("sizes and values must be positive and finite")
    lx = [math.log(x) for x in xs]
    ly = [math.log(y) for y in ys]
    mx, my = statistics.fmean(lx), statistics.fmean(ly)
    sxx = sum((x - mx) ** 2 for x in lx)
    if sxx == 0:
        raise ValueError("a growth exponent needs at least two distinct sizes")
    return sum((x - mx) * (y - my) for x, y in zip(lx, ly)) / sxx


def scaled_sampling(sampling, k: float) -> dict[str, int]:
    """Sampling intervals giving ~k times the vertices of `sampling` (config.Sampling): segments
    and rings each scaled by sqrt(k), segments kept even (SPEC §1: the back gets segments/2)."""
    if not (k > 0 and math.isfinite(k)):
        raise ValueError(f"a scale factor must be positive, found {k}")
    r = math.sqrt(k)
    return {"segments": max(8, 2 * round(sampling.segments * r / 2)),
            "cap_rings": max(2, round(sampling.cap_rings * r)),
            "back_rings": max(1, round(sampling.back_rings * r))}


def sampled_faces(sampling: dict[str, int]) -> int:
    """Triangles of the full-resolution mesh of {segments, cap_rings, back_rings} (SPEC §1): the
    pole's fan and the cap's quads (segments · (2·cap_rings − 1)), the back's quads
    (back_rings · segments/2, two triangles each)."""
    return (sampling["segments"] * (2 * sampling["cap_rings"] - 1)
            + sampling["back_rings"] * sampling["segments"])


def parse_scales(text: str) -> tuple[float, ...]:
    """'0.25,1,4' -> (0.25, 1.0, 4.0), for `--scale`. Raises ValueError (argparse's usage error)."""
    try:
        scales = tuple(float(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise ValueError(f"expected comma-separated numbers like 0.25,1,4, found {text!r}") from None
    if not scales or any(not (k > 0 and math.isfinite(k)) for k in scales):
        raise ValueError(f"expected positive scale factors like 0.25,1,4, found {text!r}")
    return scales


def scale_overrides(cfg, k: float) -> list[str]:
    """The `--set` arguments that scale config `cfg`'s sampling to ~k times the vertices, with
    its decimation target fixed at what it is for the unscaled sampling (a ratio would scale it)."""
    sets = []
    if cfg.decimate.ratio is not None:
        faces = cfg.decimate.faces_for(sampled_faces(cfg.sampling.model_dump()))
        sets = ["decimate.ratio=null", f"decimate.target_faces={faces}"]
    return sets + [f"sampling.{key}={value}" for key, value in scaled_sampling(cfg.sampling, k).items()]


def scale_rows(cfg, config_path, sets, scales, out: Path, say) -> list[dict]:
    """Per scale factor k: one build process (wall time, memory, against the size check's
    estimate of its peak, `estimated_peak_bytes`) and one in-process build (stage
    times free of the process's start-up, numba's compile or cache load and the preview
    worker's import, which are fixed costs that would flatten the growth), at ~k times the
    vertices and the same decimation target."""
    worker = preview_worker(cfg)
    try:
        return [_scale_row(cfg, config_path, sets, k, out, say, worker) for k in scales]
    finally:
        if worker is not None:
            worker.close()


def _scale_row(cfg, config_path, sets, k: float, out: Path, say, worker) -> dict:
    """One row of `scale_rows`, for scale factor k; the in-process build renders with `worker`."""
    from hairgen.config import estimate_vertices, load_config
    from hairgen.config.limits import estimate_bytes
    from hairgen.pipeline import build

    sampling = scaled_sampling(cfg.sampling, k)
    scaled = cfg.model_copy(update={"sampling": cfg.sampling.model_copy(update=sampling)})
    # estimates from the sampling; a finished build's manifest replaces them
    row = {"factor": k, "sampling": sampling, "vertices": estimate_vertices(scaled),
           "faces": sampled_faces(sampling), "estimated_peak_bytes": estimate_bytes(scaled)}
    say(f"scale {k:g}: build process of {row['vertices']} vertices")
    folder = out / f"scale-{k:g}"
    scale_sets = sets + scale_overrides(cfg, k)
    r = timed_process(build_argv(config_path, folder, scale_sets), env=COLD)
    row.update({key: r[key] for key in ("seconds", "cpu_seconds", "peak_rss_bytes",
                                         "tree_rss_bytes", "tree_hwm_bytes", "returncode")})
    if r["returncode"] != 0:
        row["error"] = r["stderr"]
        return row
    doc = json.loads((folder / cfg.name / "manifest.json").read_text())
    row.update(faces=doc["full_resolution"]["faces"], vertices=doc["full_resolution"]["vertices"],
               build_seconds=doc["seconds"],
               stages={name: st["seconds"] for name, st in doc["stages"].items()})
    say(f"scale {k:g}: in-process build")
    gc.collect()
    try:
        doc = build(load_config(config_path, overrides=scale_sets),
                    out / f"scale-{k:g}-in-process", worker=worker,
                    folder=Path(config_path).resolve().parent).manifest
    except ConfigError as exc:  # the process passed the same check; keep the row anyway
        row["error"] = str(exc)
    else:
        row.update(in_process_seconds=doc["seconds"],
                   in_process_stages={n: st["seconds"] for n, st in doc["stages"].items()})
    return row

# The stages whose work grows with the sampling; the later ones see the fixed decimation target.
SCALING_STAGES = ("sample", "displace", "weld", "decimate")


def growth(rows: list[dict]) -> dict:
    """Over the scales that finished: exponents p of value ~ vertices^p, and the marginal memory
    per vertex (least-squares slope of peak RSS on vertices, bytes; compare config.limits'
    BYTES_PER_VERTEX, the size check's estimate).

    Series: seconds (process wall time: includes the interpreter's start, imports and numba's
    cache load, fixed costs that pull p down), build_seconds (the child's manifest),
    in_process_seconds, in_process_scaling_stages_seconds (sample, displace, weld, decimate; the
    one the time target judges), in_process_stage:<name>, peak_rss_bytes, tree_rss_bytes."""
    done = [r for r in rows if r["returncode"] == 0 and "in_process_stages" in r]
    sizes = [r["vertices"] for r in done]
    if len(set(sizes)) < 2:
        return {}
    series = {"seconds": [r["seconds"] for r in done],
              "build_seconds": [r["build_seconds"] for r in done],
              "in_process_seconds": [r["in_process_seconds"] for r in done],
              "in_process_scaling_stages_seconds": [
                  sum(r["in_process_stages"].get(n, 0) for n in SCALING_STAGES) for r in done]}
    names = set.intersection(*(set(r["in_process_stages"]) for r in done))
    series.update({f"in_process_stage:{n}": [r["in_process_stages"][n] for r in done]
                   for n in STAGES if n in names})
    series["peak_rss_bytes"] = [r["peak_rss_bytes"] for r in done]
    if all(r["tree_rss_bytes"] for r in done):
        series["tree_rss_bytes"] = [r["tree_rss_bytes"] for r in done]
    out = {}
    for key, values in series.items():
        try:
            out[key] = growth_exponent(sizes, values)
        except ValueError:  # a stage too fast to time (0 s) has no exponent
            out[key] = None
    memory = series.get("tree_rss_bytes", series["peak_rss_bytes"])
    out["bytes_per_vertex"] = statistics.linear_regression(sizes, memory).slope
    return out
