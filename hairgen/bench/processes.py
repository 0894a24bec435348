"""The machine and whole processes: what a cold `hairgen build` costs, wall, CPU and memory.

A measured process is started through a bare launcher interpreter (so its peak RSS starts near
zero) and reaped with wait4; the memory of its whole tree (the build, the decimation helper, the
preview worker) is sampled from /proc as summed Pss.
"""

from __future__ import annotations

import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from hairgen.errors import BuildError
from hairgen.processes import Child


def build_cpu_seconds(worker=None) -> float:
    """CPU seconds (user + system) used so far by what an in-process build runs on: this
    process's threads, its children that have ended (decimation's forked helper, xatlas's
    worker) and the preview worker `worker`, which lives on between builds (read from
    /proc/<pid>/stat; 0 where that cannot be read). The difference over one build is its CPU."""
    import resource

    total = 0.0
    for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN):
        usage = resource.getrusage(who)
        total += usage.ru_utime + usage.ru_stime
    pid = None if worker is None else worker.pid
    if pid is not None:
        try:
            # the fields after the command's closing parenthesis: utime and stime are the 12th
            # and 13th of them, in clock ticks
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):
            pass
    return total


def machine() -> dict:
    """CPU count and model, memory, load average, Python and library versions."""
    from hairgen.exporters.manifest import library_versions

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
            "memory_bytes": memory, "load_average": load_average(), "platform": platform.platform(),
            "python": platform.python_version(), **libs}


def load_average():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _maxrss_bytes(ru_maxrss: int) -> int:
    # getrusage reports KiB on Linux, bytes on macOS.
    return ru_maxrss if sys.platform == "darwin" else ru_maxrss * 1024



# A launcher between the bench and the measured process. A process's ru_maxrss starts at the
# high-water mark of the address space it replaced at exec, and a child of the bench replaces a
# copy of the bench itself (its in-process builds: over a GB); the launcher is a bare interpreter
# (-I -S, a few MB), so the process it starts is measured from nearly zero. It times the process,
# reaps it with wait4 and writes "exit-status wall-seconds ru_maxrss user-seconds sys-seconds
# spawned reaped", the last two time.time() (the clock of hairgen.marks) just before the spawn
# and just after wait4 returned.
_LAUNCHER = """\
import os, sys, time
try:  # Linux: the build's orphans (children it does not wait for) come here, to be counted
    import ctypes
    ctypes.CDLL(None).prctl(36, 1, 0, 0, 0)  # PR_SET_CHILD_SUBREAPER
except (OSError, AttributeError):
    pass
spawned = time.time()
start = time.perf_counter()
pid = os.posix_spawn(sys.argv[2], sys.argv[2:], os.environ)
_, status, ru = os.wait4(pid, 0)
wall = time.perf_counter() - start
reaped = time.time()
maxrss, utime, stime = ru.ru_maxrss, ru.ru_utime, ru.ru_stime
while True:  # the rest of its tree: the processes it ended but left to exit on their own
    try:
        _, _, ru = os.wait4(-1, 0)
    except ChildProcessError:
        break
    maxrss, utime, stime = max(maxrss, ru.ru_maxrss), utime + ru.ru_utime, stime + ru.ru_stime
code = os.waitstatus_to_exitcode(status)
code = code if code >= 0 else 128 - code
with open(sys.argv[1], "w") as f:
    f.write(f"{code} {wall} {maxrss} {utime} {stime} {spawned} {reaped}")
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


def _high_water_bytes(pids, peaks: dict) -> None:
    """Raise peaks[pid] to each process's VmHWM (its own peak resident size, from /proc)."""
    for p in pids:
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmHWM:"):
                    peaks[p] = max(peaks.get(p, 0), int(line.split()[1]) * 1024)
                    break
        except (OSError, IndexError, ValueError):
            pass  # it has just exited


def timed_process(argv: list[str], sample_memory: bool = True, env: dict | None = None) -> dict:
    """Run argv (argv[0] a path) to completion and measure it: wall seconds (to its exit), CPU
    seconds of its whole tree (the launcher is a subreaper on Linux: the processes it leaves to
    exit on their own, a killed preview worker, an idle decimation helper told to end, are
    waited for there and counted), exit status, the tail of stderr, when it was spawned and
    reaped (time.time(), `spawned`, `reaped`), and its memory two ways:

    - peak_rss_bytes: the exact peak resident size of the largest single process of its tree
      (ru_maxrss from wait4: the process, or the largest of the children it waited for);
    - tree_rss_bytes: the largest sum of proportional set sizes (Pss) over the whole tree (the
      build and any worker process running beside it), sampled every 50 ms from /proc; None
      where there is no /proc (or sample_memory is False). Pages shared between processes (a
      fork's copy-on-write) are split between them, so each counts once. Reading Pss walks the
      processes' page tables, which takes CPU from the measured build: time it unsampled.
      Sampling misses a peak shorter than 50 ms: it is a lower bound of the tree's peak;
    - tree_hwm_bytes: the sum over the tree's processes of each one's own peak (VmHWM, its last
      sample before it exited): an upper bound of the tree's peak, as if every process peaked at
      once and no page were shared; None where tree_rss_bytes is None.

    env: variables to set in its environment besides `processes.child_env()`'s."""
    with tempfile.TemporaryDirectory(prefix="hairgen-bench-") as tmp:
        result = Path(tmp) / "rusage"
        with open(Path(tmp) / "stderr", "w+b") as err:
            with Child([sys.executable, "-I", "-S", "-c", _LAUNCHER, str(result), *argv],
                       env=env, connect=False, log=err) as launcher:
                tree = 0 if sample_memory and Path(f"/proc/{launcher.pid}/task").is_dir() else None
                peaks = {}
                while launcher.alive():
                    if tree is not None:
                        pids = _descendants(launcher.pid)
                        tree = max(tree, _resident_bytes(pids))
                        _high_water_bytes(pids, peaks)
                    time.sleep(_POLL_SECONDS)
                exited = launcher.wait()
            err.seek(0)
            stderr = err.read()[-2000:].decode("utf-8", "replace").strip()
        try:
            code, wall, maxrss, utime, stime, spawned, reaped = result.read_text().split()
        except (OSError, ValueError):
            raise BuildError(f"bench: could not measure {' '.join(argv[:4])} ...: launcher exited "
                             f"{exited}: {stderr}") from None
    peak = _maxrss_bytes(int(maxrss))
    return {"seconds": float(wall), "cpu_seconds": float(utime) + float(stime),
            "peak_rss_bytes": peak, "tree_rss_bytes": None if tree is None else max(tree, peak),
            "tree_hwm_bytes": None if tree is None else max(sum(peaks.values()), peak),
            "returncode": int(code), "stderr": stderr, "spawned": float(spawned),
            "reaped": float(reaped)}


# A cold build process builds in its own process, never in a `hairgen serve` that may be running.
COLD = {"HAIRGEN_SERVE": "0"}


def build_argv(config_path: str, out: Path, sets: list[str]) -> list[str]:
    argv = [sys.executable, "-m", "hairgen", "build", config_path, "--out", str(out), "--quiet"]
    for s in sets:
        argv += ["--set", s]
    return argv


def preview_worker(cfg):
    """A started preview worker for in-process builds of cfg, or None without a preview."""
    if not cfg.preview.enabled:
        return None
    from hairgen.preview import PreviewWorker

    return PreviewWorker(cfg.preview).start()
