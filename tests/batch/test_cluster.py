"""`hairgen batch --scheduler` on a real Dask cluster (SPEC §9): a scheduler and two worker
processes started here on 127.0.0.1; the files are the local run's bytes, and a worker killed
mid-batch loses no variant.

Every Dask client runs in a child process (the command line, or a short script): a client
leaves threads in its process, and the tests that follow in this one must be able to fork
(decimation forks its helper only from a process with one thread)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.helpers.batch_fixtures import (asset_hashes, batch_doc, complete_folders, env, hairgen,
                                          slow_grid, temporary_folders, wait_for, write_config)

pytestmark = pytest.mark.cluster


def _client(address: str, code: str) -> str:
    """Run `code` with a Dask client `c` of the scheduler at `address` in a child process; its
    stdout."""
    script = (f"import json, os\nfrom distributed import Client\n"
              f"with Client({address!r}, timeout=30) as c:\n" +
              "".join(f"    {line}\n" for line in code.splitlines()))
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          env=env(), timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """The address of a scheduler with two single-threaded workers (each with a nanny)."""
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
        _client(address, "c.wait_for_workers(2, timeout=120)")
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
    done = hairgen("batch", path, "--out", tmp_path, "--scheduler", cluster, "--quiet")
    assert (done.returncode, done.stderr) == (0, "")
    assert asset_hashes(tmp_path / "fam") == asset_hashes(local_dir)
    doc, local = batch_doc(tmp_path / "fam"), batch_doc(local_dir)
    assert [(r["id"], r["status"], r["files"]) for r in doc["variants"]] == [
        (r["id"], r["status"], r["files"]) for r in local["variants"]]
    assert (tmp_path / "fam" / "index.html").exists()


def test_twenty_random_variants_on_dask_match_the_local_run(cluster, random_batch, tmp_path):
    path, local_dir = random_batch
    done = hairgen("batch", path, "--out", tmp_path, "--scheduler", cluster, "--quiet")
    assert (done.returncode, done.stderr) == (0, "")
    assert [r["status"] for r in batch_doc(tmp_path / "crowd")["variants"]] == ["built"] * 20
    assert asset_hashes(tmp_path / "crowd") == asset_hashes(local_dir)


def test_a_worker_killed_mid_batch_loses_no_variant(cluster, tmp_path):
    path = write_config(tmp_path, slow_grid())
    local = tmp_path / "local"
    assert hairgen("batch", path, "--out", local, "--no-preview", "--quiet").returncode == 0
    out = tmp_path / "dask"
    batch = subprocess.Popen([sys.executable, "-m", "hairgen", "batch", str(path), "--out",
                              str(out), "--scheduler", cluster, "--no-preview", "--quiet"],
                             stderr=subprocess.PIPE, text=True, env=env())
    wait_for(lambda: (out / "fam").is_dir() and len(complete_folders(out / "fam")) >= 1, 240,
             "the first variant")
    victim = json.loads(_client(cluster, "print(json.dumps(sorted(c.run(os.getpid).values())))"))[0]
    subprocess.run(["kill", "-KILL", str(victim)], check=True)
    _, err = batch.communicate(timeout=600)
    records = batch_doc(out / "fam")["variants"]
    assert len(records) == 6
    for r in records:
        assert r["status"] == "built" or (r["status"] == "failed" and r["error"]), r
    built = {r["name"] for r in records if r["status"] == "built"}
    assert len(built) >= 5 and batch.returncode == (0 if len(built) == 6 else 1), err
    expected = {k: v for k, v in asset_hashes(local / "fam").items() if k in built}
    assert asset_hashes(out / "fam") == expected
    assert temporary_folders(out / "fam") == []
    _client(cluster, "c.wait_for_workers(2, timeout=120)")  # the nanny brought it back


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:9", "tcp://no-such-host.invalid:8786"],
                         ids=["a port nobody listens on", "a host that does not resolve"])
def test_an_unreachable_scheduler_is_its_own_line_and_exit_1(address, tmp_path):
    from hairgen.batch.cluster import ANSWER_SECONDS

    path = write_config(tmp_path, slow_grid())
    done = hairgen("batch", path, "--out", tmp_path / "out", "--scheduler", address, "--quiet")
    assert (done.returncode, done.stderr) == (1, (
        f"hairgen: --scheduler: no Dask scheduler answered at {address} within "
        f"{ANSWER_SECONDS:g} s (is `dask scheduler` running there?)\n"))
    assert not (tmp_path / "out" / "fam").exists()


def test_two_heads_on_dask_are_the_local_runs_bytes(cluster, tmp_path):
    """The workers run in a folder of their own, where the heads' relative paths name nothing:
    they get the heads fitted on the client, as arrays (SPEC §9: no shared file system)."""
    from tests.helpers.batch_fixtures import two_heads

    path = two_heads(tmp_path / "batch")
    local = hairgen("batch", path, "--out", tmp_path / "local", "--workers", "2", "--quiet")
    assert (local.returncode, local.stderr) == (0, "")
    done = hairgen("batch", path, "--out", tmp_path / "dask", "--scheduler", cluster, "--quiet")
    assert (done.returncode, done.stderr) == (0, "")
    assert asset_hashes(tmp_path / "dask" / "dressed") == asset_hashes(tmp_path / "local" /
                                                                       "dressed")
    assert len(complete_folders(tmp_path / "dask" / "dressed")) == 2
