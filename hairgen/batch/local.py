"""The local process pool (SPEC §9, `--workers N`): N `hairgen.batch.worker` programs.

Each worker builds one variant at a time and writes its asset folder itself (all or nothing,
`exporters.write_folder`); the pool hands out variants as workers come free and yields each
record as it arrives. A worker that dies takes its variant with it: the variant is retried once
on a fresh worker, then recorded as failed, never dropped. On Ctrl-C (or any exception in the
caller) every worker is killed at once and the staging folders they leave are removed, so only
complete variant folders remain.
"""

from __future__ import annotations

import os
import tempfile
from collections import deque
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Iterator

from hairgen.batch.jobs import failure_text, record
from hairgen.batch.worker import CORES_ENV
from hairgen.errors import BuildError
from hairgen.exporters import remove_stale_staging
from hairgen.processes import Child, module_argv

RETRIES = 1  # a variant whose worker died is built once more, on a fresh worker


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


class _Worker:
    """One worker program (a `Child` in a process group of its own: Ctrl-C is the batch's, and
    killing it kills what it started, its preview worker and decimation's helper)."""

    def __init__(self, env: dict[str, str], log_dir: Path, number: int):
        self.log = open(log_dir / f"worker-{number}.log", "w+b")
        try:
            self.child = Child(module_argv("hairgen.batch.worker"), env=env, log=self.log,
                               own_group=True)
        except BaseException:
            self.log.close()
            raise
        self.answers = self.child.conn
        self.variant = None  # the variant it is building

    def give(self, variant, batch_dir: Path, preview: bool) -> None:
        """Send a variant. A worker that is gone is noticed when its connection ends."""
        self.variant = variant
        try:
            self.child.send(("build", variant, str(batch_dir), preview))
        except OSError:
            pass

    def death(self) -> str:
        """Why the worker ended, in words, with the last line it wrote."""
        how = self.child.ending(timeout=5.0)
        self.kill()  # whatever it left running too
        last = self.child.last_line()
        return f"the worker process {how}" + (f" ({last})" if last else "")

    def kill(self) -> None:
        """Kill the worker and what it started."""
        self.child.kill()

    def close(self) -> None:
        self.child.close()
        self.log.close()


def _env(workers: int) -> dict[str, str]:
    """What a worker's environment sets: the cores shared out among the workers: each build's
    own (decimation's parts one after the other where a worker has a core), numba's threads
    and Mesa's (llvmpipe renders the preview on LP_NUM_THREADS)."""
    share = str(max(1, cores() // workers))
    env = {CORES_ENV: share}
    for threads in ("NUMBA_NUM_THREADS", "LP_NUM_THREADS"):
        env[threads] = os.environ.get(threads, share)
    return env


def run(variants: list, batch_dir: Path, workers: int, preview: bool) -> Iterator[dict]:
    """Build `variants` into `batch_dir` on `workers` local processes; yields each record as
    its variant ends (in the order they end)."""
    todo = deque(variants)
    tries = {v.id: 0 for v in variants}
    workers = max(1, min(workers, len(variants)))
    env = _env(workers)
    with tempfile.TemporaryDirectory(prefix="hairgen-batch-") as logs:
        pool: list[_Worker] = []
        try:
            try:
                pool = [_Worker(env, Path(logs), i) for i in range(workers)]
            except OSError as exc:
                raise BuildError(f"batch: cannot start a worker process: {exc}") from exc
            idle = list(pool)
            busy: dict[Connection, _Worker] = {}
            spawned = workers
            while todo or busy:
                while todo and idle:
                    worker = idle.pop()
                    variant = todo.popleft()
                    worker.give(variant, batch_dir, preview)
                    busy[worker.answers] = worker
                for conn in wait(list(busy)):
                    worker = busy.pop(conn)
                    try:
                        _, rec = conn.recv()
                    except (EOFError, OSError):
                        variant, why = worker.variant, worker.death()
                        worker.close()
                        pool.remove(worker)
                        tries[variant.id] += 1
                        if tries[variant.id] > RETRIES:
                            remove_stale_staging(batch_dir, variant.name)
                            yield record(variant, "failed", error=failure_text(BuildError(
                                f"{why} while building it ({tries[variant.id]} tries)")))
                        else:
                            todo.appendleft(variant)
                        if todo:
                            replacement = _Worker(env, Path(logs), spawned)
                            spawned += 1
                            pool.append(replacement)
                            idle.append(replacement)
                        continue
                    worker.variant = None
                    idle.append(worker)
                    yield rec
        finally:
            for worker in pool:  # all killed first, then each reaped
                worker.kill()
            for worker in pool:
                worker.close()
            remove_stale_staging(batch_dir)
