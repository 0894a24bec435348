"""`hairgen batch --scheduler` on a real Dask cluster (SPEC §9): a scheduler and two worker
processes started here on 127.0.0.1; the files are the local run's bytes, and a worker killed
mid-batch loses no variant."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading

import distributed
import pytest

import hairgen
from hairgen.cli import main
from tests.batch_fixtures import (asset_hashes, batch_doc, complete_folders, env,
                                  temporary_folders, wait_for, write_config)
from tests.test_batch import _slow_grid


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """(scheduler address, log folder) of a scheduler with two single-threaded workers."""
    folder = tmp_path_factory.mktemp("dask")
    scheduler_file = folder / "scheduler.json"
    procs = []

    def start(module, *args, log):
        procs.append(subprocess.Popen(
            [sys.executable, "-m", f"distributed.cli.{module}", *args],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=open(folder / log, "wb"), env=env(), cwd=folder))

    try:
        start("dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
              "--scheduler-file", str(scheduler_file), log="scheduler.log")
        wait_for(scheduler_file.exists, 60, "the Dask scheduler")
        wait_for(lambda: "address" in scheduler_file.read_text(), 10, "its address")
        address = json.loads(scheduler_file.read_text())["address"]
        for i in range(2):
            start("dask_worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                  "--host", "127.0.0.1", "--name", f"w{i}", log=f"worker{i}.log")
        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_the_grid_on_dask_is_byte_identical_to_the_local_run(cluster, grid_batch, tmp_path):
    path, local_dir = grid_batch
    assert main(["batch", str(path), "--out", str(tmp_path), "--scheduler", cluster,
                 "--quiet"]) == 0
    assert asset_hashes(tmp_path / "fam") == asset_hashes(local_dir)
    doc, local = batch_doc(tmp_path / "fam"), batch_doc(local_dir)
    assert [(r["id"], r["status"], r["files"]) for r in doc["variants"]] == [
        (r["id"], r["status"], r["files"]) for r in local["variants"]]
    assert (tmp_path / "fam" / "index.html").exists()


def test_twenty_random_variants_on_dask_match_the_local_run(cluster, random_batch, tmp_path):
    path, local_dir = random_batch
    records = hairgen.batch(path, tmp_path, scheduler=cluster)
    assert [r["status"] for r in records] == ["built"] * 20
    assert asset_hashes(tmp_path / "crowd") == asset_hashes(local_dir)


def _worker_pids(address) -> list[int]:
    with distributed.Client(address, timeout=30) as client:
        return sorted(client.run(os.getpid).values())


def test_a_worker_killed_mid_batch_loses_no_variant(cluster, tmp_path):
    path = write_config(tmp_path, _slow_grid())
    local = tmp_path / "local"
    hairgen.batch(path, local, workers=2, preview=False)
    out = tmp_path / "dask"
    records = []
    errors = []

    def run():
        try:
            records.extend(hairgen.batch(path, out, scheduler=cluster, preview=False))
        except Exception as exc:  # shown by the assertion below
            errors.append(exc)

    thread = threading.Thread(target=run)
    thread.start()
    wait_for(lambda: (out / "fam").is_dir() and len(complete_folders(out / "fam")) >= 1, 240,
             "the first variant")
    victim = _worker_pids(cluster)[0]
    subprocess.run(["kill", "-KILL", str(victim)], check=True)
    thread.join(timeout=600)
    assert not thread.is_alive() and errors == []
    assert len(records) == 6
    for r in records:
        assert r["status"] == "built" or (r["status"] == "failed" and r["error"]), r
    assert sum(r["status"] == "built" for r in records) >= 5
    built = {r["name"] for r in records if r["status"] == "built"}
    expected = {k: v for k, v in asset_hashes(local / "fam").items() if k in built}
    assert asset_hashes(out / "fam") == expected
    assert temporary_folders(out / "fam") == []
    with distributed.Client(cluster, timeout=30) as client:  # the nanny brought it back
        client.wait_for_workers(2, timeout=120)


def test_an_unreachable_scheduler_is_one_line_and_exit_1(tmp_path, capsys):
    path = write_config(tmp_path, _slow_grid())
    assert main(["batch", str(path), "--out", str(tmp_path / "out"), "--scheduler",
                 "tcp://127.0.0.1:9", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("hairgen: build failed: batch: cannot reach the Dask scheduler at "
                          "tcp://127.0.0.1:9: ") and err.count("\n") == 1
    assert not (tmp_path / "out" / "fam").exists()
