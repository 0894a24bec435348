"""Cold processes: a `hairgen build` process by part (from its marks, hairgen/marks.py) against
the in-process build, a build handed to a running `hairgen serve` beside it, and a cold process
of every build config in a folder.

A cold process is a fresh interpreter with the kernels already in numba's disk cache (the bench's
warm-up has put them there). Its parts, in the order they run, each the time between two marks
less the kernel loads within it (which are a part of their own):

    start     the launcher's spawn -> `main` (cli.run): the interpreter's start and imports
    preview worker start   `main` -> `preview worker`: the worker process started, first thing
              (it imports pyrender on the other core while this one reads the config and
              imports numba, and the geometry is built: what of that is on the critical path
              shows in the preview stage's wait, and as contention in the stages); and
              `build` -> the first stage (where the build starts its own worker, without
              that mark)
    config    `preview worker` (or `main`) -> `config`: argument parsing, the config's load and
              validation
    numba     `config` -> `build`: numba's import
    kernels   every kernel's first call in this process: its load from the cache (jit.Kernel)
    stage <s> each stage, from its start to its end (the preview's: the wait for its PNG)
    between   the first stage's start -> `made`, less the stages: the mesh checks after each
              stage, the manifest's content, closing the preview worker
    write     `made` -> `written`: the files written, renamed into place
    exit      `written` -> the launcher's reap: the process's teardown and exit
"""

from __future__ import annotations

import os
import signal
import socket
import tempfile
import time
from pathlib import Path

from hairgen import marks
from hairgen.bench.processes import COLD, build_argv, timed_process
from hairgen.bench.targets import median
from hairgen.errors import BuildError
from hairgen.processes import Child, module_argv

BEFORE = (("start", "interpreter start + imports"),
          ("preview worker start", "preview worker start"),
          ("config", "config load + validate"), ("numba", "numba import"),
          ("kernels", "kernel loads (first calls)"))
AFTER = (("between", "between the stages"), ("write", "write"), ("exit", "process exit"))


def kernel_spans(found: list[tuple[str, float, int]], pid: int) -> list[tuple[str, float, float]]:
    """(kernel, begin, end) of each kernel load marked by process `pid`."""
    spans, open_ = [], {}
    for name, t, p in found:
        if p != pid or not name.startswith("kernel "):
            continue
        kernel, _, edge = name[len("kernel "):].rpartition(" ")
        if edge == "begin":
            open_[kernel] = t
        elif edge == "end" and kernel in open_:
            spans.append((kernel, open_.pop(kernel), t))
    return spans


def parts(found: list[tuple[str, float, int]], spawned: float | None = None,
          reaped: float | None = None) -> dict[str, float]:
    """Seconds per part (the module's docstring) of one build from its marks: a cold process's
    (spawned and reaped, time.time(), from the launcher) or an in-process build's (from its
    `build` mark on, no spawn). The marks are the ones of the process that marked `build`; a part
    whose marks are missing is left out."""
    pid = next((p for name, _, p in found if name == "build"), None)
    if pid is None:
        return {}
    at: dict[str, float] = {}
    stages: list[tuple[str, float, float]] = []
    begun: dict[str, float] = {}
    for name, t, p in found:
        if p != pid:
            continue
        at.setdefault(name, t)
        if name.startswith("stage "):
            stage, _, edge = name[len("stage "):].rpartition(" ")
            if edge == "begin":
                begun[stage] = t
            elif stage in begun:
                stages.append((stage, begun.pop(stage), t))
    if spawned is not None:
        at["spawn"] = spawned
    if reaped is not None:
        at["reap"] = reaped
    loads = kernel_spans(found, pid)

    def net(t0, t1):  # t1 - t0 less the kernel loads within
        return (t1 - t0) - sum(max(0.0, min(e, t1) - max(b, t0)) for _, b, e in loads)

    out = {}
    first = stages[0][1] if stages else at.get("made")
    early = "preview worker" in at and "main" in at  # started first thing (cli.run)
    for key, a, b in (("start", "spawn", "main"),
                      ("config", "preview worker" if early else "main", "config"),
                      ("numba", "config", "build")):
        if a in at and b in at:
            out[key] = net(at[a], at[b])
    if first is not None:
        out["preview worker start"] = net(at["build"], first) + (
            net(at["main"], at["preview worker"]) if early else 0.0)
    out["kernels"] = sum(e - b for _, b, e in loads)
    for stage, b, e in stages:
        out[f"stage {stage}"] = net(b, e)
    if first is not None and "made" in at:
        out["between"] = net(first, at["made"]) - sum(net(b, e) for _, b, e in stages)
    for key, a, b in (("write", "made", "written"), ("exit", "written", "reap")):
        if a in at and b in at:
            out[key] = net(at[a], at[b])
    return out


def breakdown(cold: list[dict[str, float]], in_process: list[dict[str, float]],
              cold_seconds: float, in_process_seconds: float) -> dict:
    """The table of a cold process by part against the in-process build: per part the median
    seconds of each (None where the in-process build has no such part) and the difference.
    cold, in_process: `parts` of each run; *_seconds: the medians of the whole (the process's
    wall, the build's manifest seconds)."""
    stage_keys = [k for k in (cold[0] if cold else {}) if k.startswith("stage ")]
    rows = []
    for key, label in (*BEFORE, *((k, k) for k in stage_keys), *AFTER):
        c = median([p[key] for p in cold if key in p])
        i = median([p[key] for p in in_process if key in p])
        if c is None:
            continue
        rows.append({"part": key, "label": label, "cold_seconds": round(c, 4),
                     "in_process_seconds": None if i is None else round(i, 4),
                     "extra_seconds": round(c - (i or 0.0), 4)})
    extra = {r["part"]: r["extra_seconds"] for r in rows}
    return {"parts": rows, "cold_seconds": cold_seconds, "in_process_seconds": in_process_seconds,
            "extra_seconds": round(cold_seconds - in_process_seconds, 4),
            # the worker's start on the build's critical path: its own start in the build, the
            # longer wait for the PNG (still importing pyrender when the render was asked for)
            "preview_critical_seconds": round(extra.get("preview worker start", 0.0)
                                              + extra.get("stage preview", 0.0), 4)}


def cold_runs(config_path: str, out: Path, sets: list[str], repeat: int, say) -> list[dict]:
    """`repeat` cold build processes with marks, then one more sampling its tree's memory (its
    marks are not used: sampling takes CPU from it). Each: `timed_process`'s measures, `parts`
    and its kernel loads [(kernel, seconds)]. Raises BuildError if one fails."""
    runs = []
    with tempfile.TemporaryDirectory(prefix="hairgen-bench-marks-") as tmp:
        for i in range(repeat + 1):
            say(f"end-to-end build process {i + 1}/{repeat + 1}")
            path = Path(tmp) / f"marks-{i}.tsv"
            r = timed_process(build_argv(config_path, out / "end-to-end", sets),
                              sample_memory=i == repeat, env={**COLD, marks.ENV: str(path)})
            if r["returncode"] != 0:
                raise BuildError(f"bench: `hairgen build` exited {r['returncode']}: "
                                 f"{r['stderr']}")
            found = marks.read(path) if path.exists() else []
            r["parts"] = parts(found, r["spawned"], r["reaped"])
            pid = next((p for name, _, p in found if name == "build"), None)
            r["kernels"] = [(k, round(e - b, 4)) for k, b, e in kernel_spans(found, pid)]
            runs.append(r)
    return runs


def served_builds(config_path: str, out: Path, sets: list[str], repeat: int, say) -> dict:
    """`repeat` `hairgen build` processes of the config handed to a `hairgen serve` started for
    them (on a socket of its own, stopped afterwards): their median wall, the client's CPU, how
    long the server took to start serving, and whether every build was served (not built in the
    client's own process for want of a server)."""
    with tempfile.TemporaryDirectory(prefix="hairgen-bench-serve-") as tmp:
        sock = Path(tmp) / "private" / "serve.sock"
        env = {"HAIRGEN_SOCKET": str(sock), "HAIRGEN_SERVE": "1"}
        say("hairgen serve: starting")
        with open(Path(tmp) / "server-stderr", "w+b") as log:
            start = time.perf_counter()
            with Child(module_argv("hairgen", "serve"), env=env, connect=False,
                       log=log) as server:
                try:
                    _wait_for(sock, server, log)
                    ready = time.perf_counter() - start
                    runs = []
                    for i in range(repeat):
                        say(f"served build {i + 1}/{repeat}")
                        path = Path(tmp) / f"marks-{i}.tsv"
                        r = timed_process(build_argv(config_path, out / "served", sets),
                                          sample_memory=False, env={**env, marks.ENV: str(path)})
                        if r["returncode"] != 0:
                            raise BuildError(f"bench: served `hairgen build` exited "
                                             f"{r['returncode']}: {r['stderr']}")
                        r["served"] = path.exists() and any(
                            name == "served" for name, _, _ in marks.read(path))
                        runs.append(r)
                finally:
                    server.signal(signal.SIGTERM)  # it stops as on Ctrl-C, removing the socket
                    server.wait(timeout=30)  # (killed on leaving `with` where it has not)
    return {"seconds": median([r["seconds"] for r in runs]),
            "client_cpu_seconds": median([r["cpu_seconds"] for r in runs]),
            "samples": [round(r["seconds"], 4) for r in runs],
            "served": all(r["served"] for r in runs), "server_ready_seconds": round(ready, 3)}


def _wait_for(sock: Path, server: Child, log, timeout: float = 300.0) -> None:
    """Wait until the server at `sock` accepts connections (it listens once warmed up)."""
    deadline = time.perf_counter() + timeout
    while time.perf_counter() < deadline:
        if not server.alive():
            log.seek(0)
            raise BuildError(f"bench: `hairgen serve` exited {server.wait()}: "
                             f"{log.read()[-2000:].decode('utf-8', 'replace').strip()}")
        probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            probe.connect(str(sock))
            return
        except OSError:
            time.sleep(0.1)
        finally:
            probe.close()
    raise BuildError(f"bench: `hairgen serve` was not serving on {sock} after {timeout:g} s")


def every_config(folder: Path, out: Path, repeat: int, say) -> list[dict]:
    """A cold build process of every config in `folder` (*.yaml, by name) that is a build, not a
    batch (`variants:`): `repeat` timed, one more weighing the tree's memory. Per config: its
    path and name, or `skipped` with the reason (a batch, an invalid config), else the median
    wall and CPU, the peak RSS of the largest process and of the tree, the exit status."""
    from hairgen.config import load_config
    from hairgen.errors import ConfigError

    rows = []
    for path in sorted(Path(folder).glob("*.yaml")):
        row = {"path": str(path.resolve())}
        try:
            cfg = load_config(path)
        except ConfigError as exc:
            rows.append({**row, "name": path.stem, "skipped": f"invalid: {exc}"})
            continue
        row["name"] = cfg.name
        if cfg.variants is not None:
            rows.append({**row, "skipped": "a batch (variants:)"})
            continue
        runs = []
        for i in range(repeat + 1):
            say(f"cold build process of {path.name} {i + 1}/{repeat + 1}")
            r = timed_process(build_argv(str(path), out / "configs" / path.stem, []),
                              sample_memory=i == repeat, env=COLD)
            runs.append(r)
            if r["returncode"] != 0:
                break
        timed, weighed = runs[:-1] or runs, runs[-1]
        row.update(returncode=weighed["returncode"],
                   seconds=median([r["seconds"] for r in timed]),
                   cpu_seconds=median([r["cpu_seconds"] for r in timed]),
                   peak_rss_bytes=weighed["peak_rss_bytes"],
                   tree_rss_bytes=weighed["tree_rss_bytes"],
                   samples=[round(r["seconds"], 4) for r in timed])
        if weighed["returncode"] != 0:
            row["error"] = weighed["stderr"]
        rows.append(row)
    return rows


def served_available() -> bool:
    """Whether a `hairgen serve` can run here (Unix sockets and fork)."""
    return hasattr(socket, "AF_UNIX") and hasattr(os, "fork")
