"""`hairgen bench`: the one place speed is measured (SPEC §9 "per-stage timings").

run() builds a config in-process after a warm-up and takes the median of each stage's seconds
from the manifest (SPEC §6 records per-stage timings); it then times whole `hairgen build`
processes (wall seconds, CPU seconds and peak resident memory, from os.wait4), `hairgen --help`,
and, for each scale factor k, one build process whose sampling has ~k times the vertices, and fits
how time and memory grow with the vertex count. The report is plain JSON-ready data; format_text()
renders it as a table. Nothing here prints: the CLI does.

Tests never assert on time; they run this on a tiny config and check the report's shape.
"""

from __future__ import annotations

import gc
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

from hairgen.errors import BuildError, ConfigError

DEFAULT_CONFIG = "configs/default.yaml"

# Pipeline stages in build order (hairgen/pipeline.py); a stage absent from a manifest (its
# method is none, the preview was skipped) is reported as absent.
STAGES = ("sample", "displace", "weld", "decimate", "uv", "export", "preview")

# What each stage's throughput counts: the full-resolution mesh's vertices for the
# stages that make it, the decimator's input faces, the final mesh's faces after that.
THROUGHPUT_BASIS = {"sample": "vertices", "displace": "vertices", "sample+displace": "vertices",
                    "weld": "vertices", "decimate": "input faces", "uv": "faces",
                    "export": "faces", "preview": "faces"}

# The speed targets for configs/default.yaml on a 2-core machine.
TARGETS = {
    "end_to_end_seconds": 3.0,        # a whole `hairgen build` process, median wall time
    "help_seconds": 0.3,              # `hairgen --help` process, median wall time
    "sample_displace_vertices_per_second": 5e6,   # with 5-octave noise
    "weld_seconds": 0.1,
    "decimate_seconds": 1.2,          # 1M -> 50k faces
    "uv_seconds": 0.2,
    "export_seconds": 0.4,            # every format together
    "preview_seconds": 0.7,
    "peak_rss_bytes": 1e9,            # 1 GB, of the build process
    "time_growth_exponent": 1.0,      # time ~ vertices^p with p <= 1 (at most linear)
    "memory_growth_exponent": 1.0,
}
# A fit over a few noisy points is not exact: an exponent up to this much above 1 still counts
# as linear growth. The measured exponent is always reported as is.
GROWTH_TOLERANCE = 0.05
# "a 16M-triangle sampling finishes on this machine"
LARGE_FACES = 16_000_000


# --------------------------------------------------------------------------------------------
# Pure helpers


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


def _median(xs):
    return statistics.median(xs) if xs else None


def _per_second(count, seconds):
    return count / seconds if count and seconds else None


def _check(value, limit, at_most=True):
    if value is None:
        return None
    return bool(value <= limit) if at_most else bool(value >= limit)


# --------------------------------------------------------------------------------------------
# The machine and the processes


def machine() -> dict:
    """CPU count and model, memory, load average, Python and library versions."""
    from hairgen.pipeline import library_versions

    model = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        memory = None
    found = library_versions(("numpy", "numba"))
    libs = {dist: found.get(dist) for dist in ("numpy", "numba")}
    affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    return {"cpu_count": os.cpu_count(), "cpus_usable": affinity, "cpu_model": model,
            "memory_bytes": memory, "load_average": _load(), "platform": platform.platform(),
            "python": platform.python_version(), **libs}


def _load():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _maxrss_bytes(ru_maxrss: int) -> int:
    # getrusage reports KiB on Linux, bytes on macOS.
    return ru_maxrss if sys.platform == "darwin" else ru_maxrss * 1024


def _child_env() -> dict[str, str]:
    """The environment of a child `python -m hairgen`: this hairgen first on its path (the
    package need not be installed)."""
    root = str(Path(__file__).resolve().parent.parent)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in [env.get("PYTHONPATH")] if p])
    return env


# A launcher between the bench and the measured process. A process's ru_maxrss starts at the
# high-water mark of the address space it replaced at exec, and a child of the bench replaces a
# copy of the bench itself (its in-process builds: over a GB); the launcher is a bare interpreter
# (-I -S, a few MB), so the process it starts is measured from nearly zero. It times the process,
# reaps it with wait4 and writes "exit-status wall-seconds ru_maxrss user-seconds sys-seconds".
_LAUNCHER = """\
import os, sys, time
start = time.perf_counter()
pid = os.posix_spawn(sys.argv[2], sys.argv[2:], os.environ)
_, status, ru = os.wait4(pid, 0)
wall = time.perf_counter() - start
code = os.waitstatus_to_exitcode(status)
code = code if code >= 0 else 128 - code
with open(sys.argv[1], "w") as f:
    f.write(f"{code} {wall} {ru.ru_maxrss} {ru.ru_utime} {ru.ru_stime}")
"""
_POLL_SECONDS = 0.05


def _descendants(pid: int) -> list[int]:
    """pid's descendant processes now (Linux /proc: the children of each of its threads)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{p}/task")
        except OSError:
            continue
        for tid in tasks:
            try:
                kids = Path(f"/proc/{p}/task/{tid}/children").read_text().split()
            except OSError:
                continue
            out += map(int, kids)
            todo += map(int, kids)
    return out


def _resident_bytes(pids) -> int:
    """The tree's memory as the sum of proportional set sizes (Pss): a page shared by a forked
    child and its parent (copy-on-write) counts once, not once per process as RSS would."""
    total = 0
    for p in pids:
        try:
            for line in Path(f"/proc/{p}/smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    total += int(line.split()[1]) * 1024
                    break
        except (OSError, IndexError, ValueError):
            pass  # it has just exited
    return total


def timed_process(argv: list[str], sample_memory: bool = True) -> dict:
    """Run argv (argv[0] a path) to completion and measure it: wall and CPU seconds, exit status,
    the tail of stderr, and its memory two ways:

    - peak_rss_bytes: the exact peak resident size of the largest single process of its tree
      (ru_maxrss from wait4: the process, or the largest of the children it waited for);
    - tree_rss_bytes: the largest sum of proportional set sizes (Pss) over the whole tree (the
      build and any worker process running beside it), sampled every 50 ms from /proc; None
      where there is no /proc (or sample_memory is False). Pages shared between processes (a
      fork's copy-on-write) are split between them, so each counts once. Reading Pss walks the
      processes' page tables, which takes CPU from the measured build: time it unsampled."""
    with tempfile.TemporaryDirectory(prefix="hairgen-bench-") as tmp:
        result = Path(tmp) / "rusage"
        with open(Path(tmp) / "stderr", "w+b") as err:
            proc = subprocess.Popen([sys.executable, "-I", "-S", "-c", _LAUNCHER, str(result),
                                     *argv], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                    stderr=err, env=_child_env())
            tree = 0 if sample_memory and Path(f"/proc/{proc.pid}/task").is_dir() else None
            while proc.poll() is None:
                if tree is not None:
                    tree = max(tree, _resident_bytes(_descendants(proc.pid)))
                time.sleep(_POLL_SECONDS)
            err.seek(0)
            stderr = err.read()[-2000:].decode("utf-8", "replace").strip()
        try:
            code, wall, maxrss, utime, stime = result.read_text().split()
        except (OSError, ValueError):
            raise BuildError(f"bench: could not measure {' '.join(argv[:4])} ...: launcher exited "
                             f"{proc.returncode}: {stderr}") from None
    peak = _maxrss_bytes(int(maxrss))
    return {"seconds": float(wall), "cpu_seconds": float(utime) + float(stime),
            "peak_rss_bytes": peak, "tree_rss_bytes": None if tree is None else max(tree, peak),
            "returncode": int(code), "stderr": stderr}


def _build_argv(config_path: str, out: Path, sets: list[str]) -> list[str]:
    argv = [sys.executable, "-m", "hairgen", "build", config_path, "--out", str(out), "--quiet"]
    for s in sets:
        argv += ["--set", s]
    return argv


# --------------------------------------------------------------------------------------------
# The bench


def run(config_path: str = DEFAULT_CONFIG, repeat: int = 3, scales: tuple[float, ...] = (),
        overrides=(), out_dir=None, progress: Callable[[str], None] | None = None) -> dict:
    """Benchmark the build of `config_path` on this machine; returns the report (plain data).

    repeat: in-process builds (after one warm-up) and end-to-end processes to take medians of.
    scales: factors k; for each, one build process with ~k times the sampled vertices (the
    decimation target kept at the config's). overrides: `--set KEY=VALUE` strings. out_dir:
    where builds are written (kept); None uses a temporary folder, removed afterwards.
    progress(message) is told what runs next (the CLI shows it on a terminal).
    Raises ConfigError for a bad config, repeat or scale, BuildError when a build fails (a scaled
    build that fails is recorded in the report instead: whether it finishes is a target)."""
    # usage errors are ConfigErrors: exit status 2, nothing run (SPEC §9)
    if not (isinstance(repeat, int) and repeat >= 1):
        raise ConfigError(f"bench: --repeat: expected an integer >= 1, found {repeat!r}")
    bad = [k for k in scales if not (isinstance(k, (int, float)) and 0 < k < math.inf)]
    if bad:
        raise ConfigError(f"bench: --scale: expected positive factors, found {bad[0]!r}")
    say = progress or (lambda message: None)
    if out_dir is None:
        with tempfile.TemporaryDirectory(prefix="hairgen-bench-") as tmp:
            return _run(config_path, repeat, tuple(scales), list(overrides), Path(tmp), say)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return _run(config_path, repeat, tuple(scales), list(overrides), out, say)


def _run(config_path, repeat, scales, overrides, out: Path, say) -> dict:
    from hairgen.config import estimate_vertices, load_config
    from hairgen.pipeline import build

    config_path = str(Path(config_path).resolve())
    sets = list(overrides)
    cfg = load_config(config_path, overrides=sets)
    report = {"hairgen_bench": 1, "machine": machine(), "repeat": repeat}

    # In-process: the warm-up pays numba's compile (or cache load) and the imports, the
    # preview worker's too: the builds share one worker (as a batch would), so that no stage
    # is timed beside a pyrender import, which only a cold process pays (end-to-end, below).
    say(f"warm-up build of {cfg.name}")
    worker = _preview_worker(cfg)
    try:
        warmed = build(cfg, out / "warm-up", worker=worker)
        warm = warmed.manifest
        manifests = []
        for i in range(repeat):
            gc.collect()
            say(f"in-process build {i + 1}/{repeat}")
            manifests.append(build(cfg, out / "in-process", worker=worker).manifest)
    finally:
        if worker is not None:
            worker.close()
    full = warm["full_resolution"]
    final_faces = len(warmed.mesh.faces)
    report["config"] = {
        "path": config_path, "name": cfg.name, "overrides": sets,
        "sampling": cfg.sampling.model_dump(), "estimated_vertices": estimate_vertices(cfg),
        "vertices": full["vertices"], "faces": full["faces"], "final_faces": final_faces,
        "noise_octaves": cfg.displacement.noise.octaves, "noise_amp": cfg.displacement.noise.amp,
        "decimate": warm["decimate"].get("method", cfg.decimate.method),
        "uv": cfg.uv.method, "formats": list(cfg.export.formats),
        "preview": warm["preview"]["status"]}
    counts = {"vertices": full["vertices"], "input faces": full["faces"], "faces": final_faces}
    report["stages"] = _stage_table(manifests, counts)
    report["in_process_seconds"] = _median([m["seconds"] for m in manifests])

    # End-to-end: whole processes, as a user or a build farm runs them.
    # `repeat` unsampled runs time it; one more, sampling the tree's memory, weighs it.
    runs = []
    for i in range(repeat + 1):
        say(f"end-to-end build process {i + 1}/{repeat + 1}")
        r = timed_process(_build_argv(config_path, out / "end-to-end", sets),
                          sample_memory=i == repeat)
        if r["returncode"] != 0:
            raise BuildError(f"bench: `hairgen build` exited {r['returncode']}: {r['stderr']}")
        runs.append(r)
    timed, weighed = runs[:-1], runs[-1]
    report["end_to_end"] = {
        "seconds": _median([r["seconds"] for r in timed]),
        "cpu_seconds": _median([r["cpu_seconds"] for r in timed]),
        "peak_rss_bytes": weighed["peak_rss_bytes"],
        "tree_rss_bytes": weighed["tree_rss_bytes"],
        "samples": [round(r["seconds"], 4) for r in timed]}
    say("hairgen --help")
    helps = [timed_process([sys.executable, "-m", "hairgen", "--help"]) for _ in range(repeat)]
    report["help"] = {"seconds": _median([h["seconds"] for h in helps]),
                      "samples": [round(h["seconds"], 4) for h in helps]}

    report["scales"] = _scales(cfg, config_path, sets, scales, out, say)
    report["growth"] = _growth(report["scales"])
    report["targets"] = _targets(report)
    report["machine"]["load_average_after"] = _load()
    return report


def _stage_table(manifests: list[dict], counts: dict) -> dict:
    """Per stage: median seconds, every sample, the throughput and what it counts."""
    seconds = {name: [m["stages"][name]["seconds"] for m in manifests if name in m["stages"]]
               for name in STAGES}
    both = [m["stages"]["sample"]["seconds"] + m["stages"]["displace"]["seconds"]
            for m in manifests if "sample" in m["stages"] and "displace" in m["stages"]]
    table = {}
    for name, samples in [*seconds.items(), ("sample+displace", both)]:
        if len(samples) < len(manifests):
            table[name] = {"present": False}  # absent from a manifest: not run in this build
            continue
        median = _median(samples)
        basis = THROUGHPUT_BASIS[name]
        table[name] = {"present": True, "seconds": median, "samples": samples, "basis": basis,
                       "count": counts[basis], "per_second": _per_second(counts[basis], median)}
        # a stage run beside others (the preview worker, SPEC §7) says which in the manifest
        overlapped = manifests[-1]["stages"].get(name, {}).get("overlapped")
        if overlapped:
            table[name]["overlapped"] = list(overlapped)
    return table


def _preview_worker(cfg):
    """A started preview worker for in-process builds of cfg, or None without a preview."""
    if not cfg.preview.enabled:
        return None
    from hairgen.preview import PreviewWorker

    return PreviewWorker(cfg.preview).start()


def scale_overrides(cfg, k: float) -> list[str]:
    """The `--set` arguments that scale config `cfg`'s sampling to ~k times the vertices, with
    its decimation target fixed at what it is for the unscaled sampling (a ratio would scale it)."""
    sets = []
    if cfg.decimate.ratio is not None:
        faces = cfg.decimate.faces_for(sampled_faces(cfg.sampling.model_dump()))
        sets = ["decimate.ratio=null", f"decimate.target_faces={faces}"]
    return sets + [f"sampling.{key}={value}" for key, value in scaled_sampling(cfg.sampling, k).items()]


def _scales(cfg, config_path, sets, scales, out: Path, say) -> list[dict]:
    """Per scale factor k: one build process (wall time, memory) and one in-process build (stage
    times free of the process's start-up, numba's compile or cache load and the preview
    worker's import, which are fixed costs that would flatten the growth), at ~k times the
    vertices and the same decimation target."""
    worker = _preview_worker(cfg)
    try:
        return [_scale_row(cfg, config_path, sets, k, out, say, worker) for k in scales]
    finally:
        if worker is not None:
            worker.close()


def _scale_row(cfg, config_path, sets, k: float, out: Path, say, worker) -> dict:
    """One row of `_scales`, for scale factor k; the in-process build renders with `worker`."""
    from hairgen.config import estimate_vertices, load_config
    from hairgen.pipeline import build

    sampling = scaled_sampling(cfg.sampling, k)
    scaled = cfg.model_copy(update={"sampling": cfg.sampling.model_copy(update=sampling)})
    # estimates from the sampling; a finished build's manifest replaces them
    row = {"factor": k, "sampling": sampling, "vertices": estimate_vertices(scaled),
           "faces": sampled_faces(sampling)}
    say(f"scale {k:g}: build process of {row['vertices']} vertices")
    folder = out / f"scale-{k:g}"
    scale_sets = sets + scale_overrides(cfg, k)
    r = timed_process(_build_argv(config_path, folder, scale_sets))
    row.update({key: r[key] for key in ("seconds", "cpu_seconds", "peak_rss_bytes",
                                         "tree_rss_bytes", "returncode")})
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
                    out / f"scale-{k:g}-in-process", worker=worker).manifest
    except ConfigError as exc:  # the process passed the same check; keep the row anyway
        row["error"] = str(exc)
    else:
        row.update(in_process_seconds=doc["seconds"],
                   in_process_stages={n: st["seconds"] for n, st in doc["stages"].items()})
    return row


# The stages whose work grows with the sampling; the later ones see the fixed decimation target.
SCALING_STAGES = ("sample", "displace", "weld", "decimate")


def _growth(rows: list[dict]) -> dict:
    """Over the scales that finished: exponents p of value ~ vertices^p, and the marginal memory
    per vertex (least-squares slope of peak RSS on vertices, bytes; compare config's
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


def _targets(report: dict) -> list[dict]:
    """The targets, each with its measured value and whether it is met (None: not measured)."""
    stages, growth, cfg = report["stages"], report["growth"], report["config"]

    def stage_seconds(name):
        return stages[name]["seconds"] if stages[name]["present"] else None

    rows = []

    def add(name, measured, limit, unit, at_most=True, note=None):
        rows.append({"name": name, "measured": measured, "target": limit, "unit": unit,
                     "at_most": at_most, "ok": _check(measured, limit, at_most), "note": note})

    add("end-to-end build process", report["end_to_end"]["seconds"],
        TARGETS["end_to_end_seconds"], "s")
    add("hairgen --help", report["help"]["seconds"], TARGETS["help_seconds"], "s")
    noise = None if cfg["noise_octaves"] == 5 and cfg["noise_amp"] else (
        f"the target is for 5-octave noise; this config has {cfg['noise_octaves']} "
        f"octaves, amp {cfg['noise_amp']}")
    add("sample + displace", stages["sample+displace"].get("per_second"),
        TARGETS["sample_displace_vertices_per_second"], "vertices/s", at_most=False, note=noise)
    for name in ("weld", "decimate", "uv", "export", "preview"):
        note = None if stages[name]["present"] else "stage not run"
        add(name, stage_seconds(name), TARGETS[f"{name}_seconds"], "s", note=note)
    e = report["end_to_end"]
    add("peak memory of a build process", max(e["peak_rss_bytes"], e["tree_rss_bytes"] or 0),
        TARGETS["peak_rss_bytes"], "bytes", note="the larger of the largest process's peak and "
        "the process tree's sampled sum")
    linear = TARGETS["time_growth_exponent"] + GROWTH_TOLERANCE
    memory_key = "tree_rss_bytes" if "tree_rss_bytes" in growth else "peak_rss_bytes"
    for key, label, target_key in (
            ("in_process_scaling_stages_seconds", "time growth exponent (sample..decimate)",
             "time_growth_exponent"),
            (memory_key, "memory growth exponent", "memory_growth_exponent")):
        p = growth.get(key)
        add(label, p, TARGETS[target_key], "", note=None if p is None else
            f"{key}; a fit over noisy points: up to {linear:g} counts as linear")
        if p is not None:
            rows[-1]["ok"] = bool(p <= linear)
    large = [r for r in report["scales"] if r["faces"] >= LARGE_FACES]
    if large:
        r = max(large, key=lambda r: r["vertices"])
        rows.append({"name": f"a {r['faces'] / 1e6:.1f}M-triangle sampling finishes",
                     "measured": r["returncode"], "target": 0, "unit": "exit status",
                     "at_most": True, "ok": r["returncode"] == 0, "note": r.get("error")})
    return rows


# --------------------------------------------------------------------------------------------
# Plain text


def _si(x: float | None, unit: str) -> str:
    if x is None:
        return "-"
    for scale, prefix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(x) >= scale:
            return f"{x / scale:.2f} {prefix}{unit}"
    return f"{x:.0f} {unit}"


def _mib(n: float | None) -> str:
    return "-" if n is None else f"{n / 2**20:.0f} MiB"


def _ok(flag) -> str:
    return {True: "ok", False: "FAIL", None: "-"}[flag]


def _measured(t: dict) -> str:
    m = t["measured"]
    if m is None:
        return "-"
    if t["unit"] == "bytes":
        return _mib(m)
    if t["unit"] == "vertices/s":
        return _si(m, "vert/s")
    if t["unit"] == "s":
        return f"{m:.3f} s"
    if t["unit"] == "":
        return f"{m:.3f}"
    return f"exit {m}"


def _target(t: dict) -> str:
    op = "==" if t["unit"] == "exit status" else "<=" if t["at_most"] else ">="
    limit = {"bytes": lambda v: f"{v / 1e9:g} GB", "vertices/s": lambda v: _si(v, "vert/s"),
             "s": lambda v: f"{v:g} s", "exit status": lambda v: f"exit {v}"}.get(
                 t["unit"], lambda v: f"{v:g}")(t["target"])
    return f"{op} {limit}"


def format_text(report: dict) -> str:
    """The report as a plain-text table: stages (median s, throughput, target, ok), the processes,
    the targets and the growth over the scales."""
    m, c = report["machine"], report["config"]
    lines = [
        f"hairgen bench: {c['name']} ({c['path']})",
        f"machine: {m['cpu_count']} CPUs ({m['cpu_model']}), {_gib(m['memory_bytes'])}, "
        f"Python {m['python']}, numpy {m['numpy']}, numba {m['numba']}, load average "
        f"{_loadstr(m['load_average'])} before, {_loadstr(m.get('load_average_after'))} after",
        f"sampled: {c['vertices']} vertices, {c['faces']} faces (segments "
        f"{c['sampling']['segments']}, cap_rings {c['sampling']['cap_rings']}, back_rings "
        f"{c['sampling']['back_rings']}); final mesh {c['final_faces']} faces; decimate "
        f"{c['decimate']}, uv {c['uv']}, formats {', '.join(c['formats'])}, preview {c['preview']}",
    ]
    if c["overrides"]:
        lines.append("overrides: " + " ".join(f"--set {s}" for s in c["overrides"]))
    lines += ["", f"in-process, median of {report['repeat']} after a warm-up:",
              f"  {'stage':<16} {'median s':>9} {'throughput':>22}  {'target':<12} ok"]
    targets = {t["name"]: t for t in report["targets"]}
    target_of = {"sample+displace": "sample + displace"}
    for name in (*STAGES[:2], "sample+displace", *STAGES[2:]):
        s = report["stages"][name]
        if not s["present"]:
            lines.append(f"  {name:<16} {'absent':>9}")
            continue
        t = targets.get(target_of.get(name, name))
        rate = f"{_si(s['per_second'], '')}{_basis_unit(s['basis'])}"
        beside = f"  (beside {', '.join(s['overlapped'])})" if s.get("overlapped") else ""
        lines.append(f"  {name:<16} {s['seconds']:9.4f} {rate:>22}  "
                     f"{_target(t) if t else '':<12} {_ok(t['ok']) if t else ''}".rstrip() + beside)
    lines.append(f"  {'build (total)':<16} {report['in_process_seconds']:9.4f}")
    e = report["end_to_end"]
    lines += ["", "processes, median of {}:".format(report["repeat"]),
              f"  hairgen build     {e['seconds']:7.3f} s wall, {e['cpu_seconds']:.3f} s CPU, "
              f"peak RSS {_mib(e['peak_rss_bytes'])} (largest process), "
              f"{_mib(e['tree_rss_bytes'])} (process tree)",
              f"  hairgen --help    {report['help']['seconds']:7.3f} s wall"]
    if report["scales"]:
        lines += ["", "scales (a build process, then an in-process build, each; decimation target "
                  "fixed):",
                  f"  {'k':>6} {'vertices':>10} {'faces':>10} {'wall s':>8} {'build s':>8} "
                  f"{'in-proc s':>9} {'peak RSS':>10} {'tree RSS':>10}  in-process stages s"]
        for r in report["scales"]:
            head = (f"  {r['factor']:6g} {r['vertices']:10d} {r['faces']:10d} {r['seconds']:8.2f}")
            if r["returncode"] != 0:
                lines.append(f"{head} {'-':>8} {'-':>9} {_mib(r['peak_rss_bytes']):>10} "
                             f"{_mib(r['tree_rss_bytes']):>10}  FAILED (exit {r['returncode']}): "
                             f"{r.get('error', '')[-200:]}")
                continue
            inproc = r.get("in_process_seconds")
            stages = " ".join(f"{n} {v:.3f}" for n, v in r.get("in_process_stages", {}).items())
            lines.append(f"{head} {r['build_seconds']:8.2f} "
                         f"{'-' if inproc is None else f'{inproc:.2f}':>9} "
                         f"{_mib(r['peak_rss_bytes']):>10} {_mib(r['tree_rss_bytes']):>10}  "
                         f"{stages or r.get('error', '')}")
        growth = dict(report["growth"])
        if growth:
            per_vertex = growth.pop("bytes_per_vertex")
            lines.append("  growth exponent p (value ~ vertices^p, least squares over the scales):")
            lines += [f"    {k:<40} {_exp(v)}" for k, v in growth.items()]
            lines.append(f"  marginal memory: {per_vertex:.0f} bytes per vertex")
    lines += ["", "targets:"]
    for t in report["targets"]:
        note = f"  ({t['note']})" if t["note"] else ""
        lines.append(f"  {_ok(t['ok']):<4} {t['name']:<44} {_measured(t):>16}  "
                     f"{_target(t)}{note}")
    return "\n".join(lines) + "\n"


def _basis_unit(basis: str) -> str:
    return {"vertices": "vert/s", "input faces": "faces in/s", "faces": "faces/s"}[basis]


def _exp(p):
    return "-" if p is None else f"{p:.3f}"


def _gib(n):
    return "? GiB" if n is None else f"{n / 2**30:.1f} GiB"


def _loadstr(load):
    return "-" if not load else " ".join(f"{x:.2f}" for x in load)


# --------------------------------------------------------------------------------------------
# Batches (SPEC §9): variants per minute

BATCH_TARGET_PER_MINUTE = 24.0  # locally, default size, this 2-core machine
DASK_TOLERANCE = 0.15  # a Dask run within 15 % of the local one


def batch_rates(config_path: str, count: int, overrides=(), out_dir=None,
                progress: Callable[[str], None] | None = None) -> dict:
    """Variants per minute of a batch of `count` seed variants of the config: on the local pool
    with 1 and with 2 workers, and on a 2-worker local Dask cluster (processes, one thread
    each). Each run starts its workers cold, as a batch does; the Dask cluster is started before
    its run is timed (an existing cluster, SPEC §9), its workers importing hairgen on their first
    variant as the local ones do."""
    from hairgen.batch import batch
    from hairgen.config import load_config, resolved_dict, validate_data

    say = progress or (lambda message: None)
    base = load_config(config_path, overrides=list(overrides))
    data = resolved_dict(base)
    data["variants"] = {"count": count}
    cfg = validate_data(data, str(config_path))
    with tempfile.TemporaryDirectory(prefix="hairgen-bench-batch-") as tmp:
        out = Path(out_dir or tmp)
        runs = {}

        def timed(label, **how):
            say(f"batch of {count} variants: {label}")
            start = time.perf_counter()
            records = batch(cfg, out / label.replace(" ", "-"), force=True, **how)
            seconds = time.perf_counter() - start
            failed = [r for r in records if r["status"] != "built"]
            if failed:
                raise BuildError(f"bench: batch ({label}): {failed[0]['error']}")
            runs[label] = {"variants": count, "seconds": round(seconds, 3),
                           "per_minute": round(60.0 * count / seconds, 2),
                           "build_seconds": _median([r["seconds"] for r in records])}

        timed("local 1 worker", workers=1)
        timed("local 2 workers", workers=2)
        from distributed import LocalCluster

        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster:
            timed("dask 2 workers", scheduler=cluster.scheduler_address)
    best_local = max(runs["local 1 worker"]["per_minute"], runs["local 2 workers"]["per_minute"])
    dask = runs["dask 2 workers"]["per_minute"]
    return {"config": str(config_path), "count": count, "runs": runs,
            "targets": [
                {"name": "batch, local", "measured": best_local,
                 "target": BATCH_TARGET_PER_MINUTE, "unit": "variants/min", "at_most": False,
                 "ok": best_local >= BATCH_TARGET_PER_MINUTE, "note": None},
                {"name": "batch, Dask within 15 % of local", "measured": dask,
                 "target": round(best_local * (1 - DASK_TOLERANCE), 2), "unit": "variants/min",
                 "at_most": False, "ok": dask >= best_local * (1 - DASK_TOLERANCE),
                 "note": None}]}


def format_batch_text(report: dict) -> str:
    lines = [f"hairgen bench --batch {report['count']}: {report['config']}",
             f"  {'run':<18} {'variants':>8} {'wall s':>8} {'per minute':>11} "
             f"{'median build s':>15}"]
    for label, r in report["runs"].items():
        lines.append(f"  {label:<18} {r['variants']:8d} {r['seconds']:8.2f} {r['per_minute']:11.2f}"
                     f" {r['build_seconds']:15.3f}")
    lines.append("targets:")
    for t in report["targets"]:
        lines.append(f"  {_ok(t['ok']):<4} {t['name']:<36} {t['measured']:10.2f} variants/min"
                     f"  >= {t['target']:g}")
    return "\n".join(lines) + "\n"
