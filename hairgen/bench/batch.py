"""Batches (SPEC §9): variants per minute on the local pool and on a local Dask cluster."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Callable

from hairgen.bench.targets import BATCH_TARGET_PER_MINUTE, DASK_TOLERANCE, median
from hairgen.errors import BuildError

def batch_rates(config_path: str, count: int, overrides=(), out_dir=None,
                progress: Callable[[str], None] | None = None) -> dict:
    """Variants per minute of a batch of `count` seed variants of the config: on the local pool
    with 1 and with 2 workers, and on a 2-worker local Dask cluster (processes, one thread
    each). Each run starts its workers cold, as a batch does; the Dask cluster is started before
    its run is timed (an existing cluster, SPEC §9), its workers importing hairgen on their first
    variant as the local ones do."""
    from hairgen.batch import build_batch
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
            records = build_batch(cfg, out / label.replace(" ", "-"), force=True, **how)
            seconds = time.perf_counter() - start
            failed = [r for r in records if r["status"] != "built"]
            if failed:
                raise BuildError(f"bench: batch ({label}): {failed[0]['error']}")
            runs[label] = {"variants": count, "seconds": round(seconds, 3),
                           "per_minute": round(60.0 * count / seconds, 2),
                           "build_seconds": median([r["seconds"] for r in records])}

        timed("local 1 worker", workers=1)
        timed("local 2 workers", workers=2)
        import logging

        from dask import config as dask_config
        from distributed import LocalCluster

        from hairgen.batch.cluster import WORKER_ENVIRON

        environ = {f"distributed.nanny.pre-spawn-environ.{k}": v
                   for k, v in WORKER_ENVIRON.items()}
        with dask_config.set(environ), LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                silence_logs=logging.ERROR) as cluster:  # workers set up as docs/batches.md says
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
