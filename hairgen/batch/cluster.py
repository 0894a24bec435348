"""A batch on an existing Dask cluster (SPEC §9, `--scheduler ADDRESS`).

Workers (`dask worker ADDRESS`, with hairgen installed) build each variant in memory and return
its files' bytes; this process writes each asset folder (all or nothing), so the cluster needs no
shared file system and the files are the bytes a local run writes. A few variants per worker are
in flight at a time and each result is written and dropped as it arrives, so the client's memory
stays flat however long the batch. A variant whose worker dies is rescheduled by Dask on another
worker; after `distributed.scheduler.allowed-failures` deaths (3 by default) Dask gives it up
and it is recorded as failed, never dropped.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Iterator

from hairgen.batch.jobs import build_files, failure_text, record
from hairgen.errors import BuildError, SchedulerUnreachable

IN_FLIGHT_PER_WORKER = 2  # queued beside the running one, so a worker never waits for the client
ANSWER_SECONDS = 3.0  # a scheduler answers in milliseconds on a network; a wrong address never
CONNECT_SECONDS = 20.0  # the client's handshake, once the scheduler has answered
# For a Dask nanny's `distributed.nanny.pre-spawn-environ` (docs/batches.md): glibc's heap
# thresholds as a process of its own reaches them, in place of the nanny's
# MALLOC_TRIM_THRESHOLD_=65536, which fixes the mmap threshold at 128 KiB and has a build fault
# its mid-sized arrays in afresh.
WORKER_ENVIRON = {"MALLOC_TRIM_THRESHOLD_": 64 * 2**20, "MALLOC_MMAP_THRESHOLD_": 32 * 2**20}

# One build at a time per worker process (a Dask worker may run several threads), with one
# preview worker kept for all of them.
_lock = threading.Lock()
_preview = {}


def _remote(variant, preview: bool):
    """Runs on a Dask worker: (record, files, manifest) of one variant, on one core (a Dask
    worker runs a build per process and a process per core: docs/batches.md)."""
    from hairgen.jit import numba

    with _lock:
        numba().set_num_threads(1)  # this thread's parallel kernels
        worker = None
        if preview and variant.config.preview.enabled:
            from hairgen.preview import PreviewWorker

            worker = _preview.get("worker")
            if worker is None:
                worker = _preview["worker"] = PreviewWorker(variant.config.preview,
                                                            threads=1).start()
        return build_files(variant, worker, cores=1)


def answer(address: str, seconds: float = ANSWER_SECONDS) -> None:
    """Raise SchedulerUnreachable unless something at `address` completes Dask's handshake
    within `seconds`. A bare connection first, not a Client: a Client that never connected
    still waits twice its timeout to close when it is collected."""
    import asyncio

    from distributed.comm import connect

    async def hello():
        comm = await connect(address, timeout=seconds)
        await comm.close()

    try:
        asyncio.run(hello())
    except Exception as exc:  # refused, unresolved, timed out, or not Dask's protocol
        raise SchedulerUnreachable(address, seconds) from exc


def run(variants: list, batch_dir: Path, address: str, preview: bool) -> Iterator[dict]:
    """Build `variants` on the Dask cluster at `address`, writing them into `batch_dir`; yields
    each record as its variant ends."""
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise BuildError("batch: --scheduler needs Dask's distributed package "
                         "(pip install distributed)") from exc
    from hairgen.exporters import manifest as manifest_codec
    from hairgen.exporters import write_folder

    answer(address)
    try:
        client = Client(address, timeout=CONNECT_SECONDS, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise BuildError(f"batch: cannot reach the Dask scheduler at {address}: "
                         f"{' '.join(str(exc).split()) or type(exc).__name__}") from exc
    try:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        todo = list(reversed(variants))
        running = {}

        def submit():
            variant = todo.pop()
            future = client.submit(_remote, variant, preview, pure=False,
                                   key=f"hairgen-{variant.name}-{len(todo)}")
            running[future.key] = variant
            return future

        done = as_completed([submit() for _ in range(min(len(todo),
                                                         workers * IN_FLIGHT_PER_WORKER))],
                             loop=client.loop)
        for future in done:
            variant = running.pop(future.key)
            try:
                rec, files, manifest = future.result()
            except Exception as exc:  # KilledWorker, or the worker could not run it at all
                rec, files, manifest = record(variant, "failed", error=failure_text(
                    BuildError(f"on the Dask cluster: {type(exc).__name__}: {exc}"))), None, None
            future.release()
            if todo:
                done.add(submit())
            if files is not None:
                try:
                    write_folder(batch_dir / variant.name, files,
                                 lambda: {"manifest.json": manifest_codec.encode(manifest)})
                except BuildError as exc:
                    rec = record(variant, "failed", error=failure_text(exc))
            del files
            yield rec
    finally:
        client.close()
