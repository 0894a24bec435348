"""exporters.write_folder (SPEC §6, §9): an asset folder is complete or absent, also when many
builds write the same folder at once, and a killed build's staging folder does not stay."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import threading

import pytest

from hairgen.errors import BuildError, ConfigError, OutputFolderError
from hairgen.exporters import HOST, check_out, remove_stale_staging, write_folder
from tests.helpers.batch_fixtures import BASE, env, write_config


def _files(tag: str) -> dict[str, bytes]:
    return {f"a.{k}": (tag * 1000 + k).encode() for k in ("obj", "glb", "usda")}


def test_threads_publishing_one_folder_each_leave_it_whole(tmp_path):
    folder = tmp_path / "a"
    versions = [_files(str(i)) for i in range(8)]
    errors = []

    def publish(files):
        try:
            for _ in range(5):
                write_folder(folder, files, lambda: {"manifest.json": b"{}"})
        except Exception as exc:  # reported by the assertion below
            errors.append(exc)

    threads = [threading.Thread(target=publish, args=(v,)) for v in versions]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    final = {p.name: p.read_bytes() for p in folder.iterdir()}
    assert any(final == {**v, "manifest.json": b"{}"} for v in versions)  # one whole version
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]  # no staging or old folder left


@pytest.mark.subprocess
def test_concurrent_builds_of_one_asset_both_succeed_with_the_same_bytes(tmp_path):
    path = write_config(tmp_path, BASE)
    out = tmp_path / "out"
    builds = [subprocess.Popen([sys.executable, "-m", "hairgen", "build", str(path), "--out",
                                str(out), "--quiet"], stderr=subprocess.PIPE, text=True,
                               env=env()) for _ in range(3)]
    results = [(b.wait(timeout=300), b.stderr.read()) for b in builds]
    assert results == [(0, "")] * 3
    alone = tmp_path / "alone"
    done = subprocess.run([sys.executable, "-m", "hairgen", "build", str(path), "--out",
                           str(alone), "--quiet"], env=env())
    assert done.returncode == 0
    for f in (alone / "fam").iterdir():
        if f.name != "manifest.json":
            assert (out / "fam" / f.name).read_bytes() == f.read_bytes(), f.name
    assert sorted(p.name for p in out.iterdir()) == ["fam"]


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_staging_folders_of_killed_builds_are_removed_by_the_next_build(tmp_path):
    dead = _dead_pid()
    stale = [tmp_path / f".a.{dead}@{HOST}.x1y2z3.partial",
             tmp_path / f".a.{dead}@{HOST}.q9w8e7.old"]
    live = tmp_path / f".a.{os.getpid()}@{HOST}.k4j5h6.partial"  # a build running beside
    elsewhere = tmp_path / f".a.{dead}@otherhost.m1n2b3.partial"  # another machine's
    other_asset = tmp_path / f".b.{dead}@{HOST}.p0o9i8.partial"
    for d in [*stale, live, elsewhere, other_asset]:
        d.mkdir()
        (d / "a.obj").write_bytes(b"half")
    write_folder(tmp_path / "a", _files("1"), lambda: {})
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted(["a", live.name, elsewhere.name, other_asset.name])
    remove_stale_staging(tmp_path)  # every asset's, as a batch does when it stops
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["a", live.name,
                                                                  elsewhere.name])


def test_a_failure_while_writing_keeps_the_older_folder_byte_identical(tmp_path):
    folder = tmp_path / "a"
    write_folder(folder, _files("1"), lambda: {"manifest.json": b"{}"})
    before = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}

    def failing_manifest():
        raise BuildError("the manifest could not be made")

    with pytest.raises(BuildError, match="could not be made"):
        write_folder(folder, _files("2"), failing_manifest)
    assert {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in folder.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]


def test_check_out_refuses_a_file_and_a_file_as_a_parent_in_one_line(tmp_path):
    blocker = tmp_path / "out.txt"
    blocker.write_text("x")
    with pytest.raises(OutputFolderError) as info:
        check_out(blocker, "--out")
    assert str(info.value) == f"--out {blocker}: is a file, expected a folder"
    with pytest.raises(OutputFolderError) as info:
        check_out(blocker / "sub" / "deeper")
    assert str(info.value) == (f"out {blocker / 'sub' / 'deeper'}: its parent {blocker} is a "
                               "file, expected a folder")
    assert isinstance(info.value, ConfigError)  # exit status 2


def test_check_out_accepts_a_folder_yet_to_be_made_and_makes_nothing(tmp_path):
    check_out(tmp_path / "a" / "b")
    check_out(tmp_path)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into any folder, whatever its mode")
def test_check_out_refuses_a_folder_it_cannot_write_into(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o555)
    try:
        with pytest.raises(OutputFolderError) as info:
            check_out(locked / "assets", "--out")
        assert str(info.value) == f"--out {locked / 'assets'}: its parent {locked} is not writable"
        with pytest.raises(OutputFolderError) as info:
            check_out(locked, "--out")
        assert str(info.value) == f"--out {locked}: the folder is not writable"
    finally:
        locked.chmod(0o755)
