"""`python -m hairgen.batch.worker`: one process of the local pool (SPEC §9).

It imports hairgen once and builds many variants in-process, one at a time, with one preview
worker of its own for all of them. It talks to the batch over its `hairgen.processes`
connection (a `multiprocessing.connection.Connection`: pickles):

    in:   ("build", Variant, batch folder, preview: bool)    or None: exit
    out:  ("done", record)

Its own program rather than a multiprocessing child (`hairgen.processes` says why). Ctrl-C is
the batch's to handle: the worker ignores SIGINT and is killed by the batch; it dies with the
batch, however that ends, so that no worker writes into a folder a rerun is using.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from hairgen.processes import parent

CORES_ENV = "HAIRGEN_BATCH_CORES"  # the cores each worker's builds may keep busy


def main() -> int:
    conn = parent(die_with_parent=True)

    from hairgen.batch.jobs import build_into

    cores = int(os.environ.get(CORES_ENV, "0")) or None
    preview = None
    try:
        while True:
            try:
                job = conn.recv()
            except EOFError:
                return 0
            if job is None:
                return 0
            _, variant, batch_dir, wants_preview = job
            if wants_preview and variant.config.preview.enabled and preview is None:
                from hairgen.preview import PreviewWorker

                preview = PreviewWorker(variant.config.preview).start()
            worker = preview if wants_preview and variant.config.preview.enabled else None
            conn.send(("done", build_into(variant, Path(batch_dir), worker, cores)))
    finally:
        if preview is not None:
            preview.close()


if __name__ == "__main__":
    sys.exit(main())
