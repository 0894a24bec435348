"""`python -m hairgen.batch.worker`: one process of the local pool (SPEC §9).

It imports hairgen once and builds many variants in-process, one at a time, with one preview
worker of its own for all of them. It talks to the batch over its stdin and stdout, framed by
`multiprocessing.connection` (length-prefixed pickles):

    in:   ("build", Variant, batch folder, preview: bool)    or None: exit
    out:  ("done", record)

Its own program rather than a multiprocessing child: spawn would re-import the caller's main
script (a pipeline script without an `if __name__ == "__main__":` guard, a notebook, a host
application's embedded Python), and fork would copy numba's threads.
Ctrl-C is the batch's to handle: the worker ignores SIGINT and is killed by the batch.
"""

from __future__ import annotations

import os
import signal
import sys
from multiprocessing.connection import Connection
from pathlib import Path

CORES_ENV = "HAIRGEN_BATCH_CORES"  # the cores each worker's builds may keep busy


def _die_with_parent() -> None:
    """Linux: be killed when the batch process ends, however it ends (even by SIGKILL), so no
    worker outlives its batch and writes into a folder a rerun is using."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() == 1:  # the batch ended before the request was made
        os._exit(0)


def main() -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    # The protocol owns the real stdout; anything a library prints goes to stderr instead.
    answers = Connection(os.dup(sys.stdout.fileno()), readable=False)
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    jobs = Connection(os.dup(sys.stdin.fileno()), writable=False)

    from hairgen.batch.jobs import build_into

    cores = int(os.environ.get(CORES_ENV, "0")) or None
    preview = None
    try:
        while True:
            try:
                job = jobs.recv()
            except EOFError:
                return 0
            if job is None:
                return 0
            _, variant, batch_dir, wants_preview = job
            if wants_preview and variant.config.preview.enabled and preview is None:
                from hairgen.preview import PreviewWorker

                preview = PreviewWorker(variant.config.preview).start()
            worker = preview if wants_preview and variant.config.preview.enabled else None
            answers.send(("done", build_into(variant, Path(batch_dir), worker, cores)))
    finally:
        if preview is not None:
            preview.close()


if __name__ == "__main__":
    os._exit(main())  # skip the interpreter's teardown, as the command line does
