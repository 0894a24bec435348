"""`hairgen init`: every shipped look written out as its own config, never over a file, an
unknown look named with its near miss and the list; the looks are the package's data."""

from __future__ import annotations

import pytest

from hairgen import cli
from hairgen.cli.init import LOOKS, shipped_looks
from hairgen.config import load_config
from tests.helpers import CONFIGS


def _run(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_the_looks_are_the_shipped_configs_and_each_has_a_line():
    files = sorted(p.stem for p in CONFIGS.glob("*.yaml"))
    assert shipped_looks() == files
    assert sorted(LOOKS) == files


@pytest.mark.parametrize("look", sorted(LOOKS))
def test_init_writes_a_look_that_loads_as_the_shipped_one(look, tmp_path, capsys):
    path = tmp_path / "mine.yaml"
    code, out, err = _run(["init", look, path], capsys)
    assert (code, err) == (0, "")
    assert path.read_bytes() == (CONFIGS / f"{look}.yaml").read_bytes()
    assert str(path) in out and len(out.splitlines()) == 1
    # the same config from where the user put it (no path in it resolved against configs/)
    assert load_config(path) == load_config(CONFIGS / f"{look}.yaml")


def test_init_defaults_to_the_default_look_in_the_current_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, _, err = _run(["init"], capsys)
    assert (code, err) == (0, "")
    assert (tmp_path / "default.yaml").read_bytes() == (CONFIGS / "default.yaml").read_bytes()
    code, _, err = _run(["init", "film", "."], capsys)  # a folder: LOOK.yaml in it
    assert (code, err) == (0, "")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["default.yaml", "film.yaml"]


def test_a_config_written_by_init_builds(tmp_path, capsys):
    path = tmp_path / "start.yaml"
    assert _run(["init", "default", path], capsys)[0] == 0
    small = ["--set", "sampling={segments: 32, cap_rings: 8, back_rings: 16}",
             "--set", "decimate.target_faces=500", "--no-preview", "--quiet"]
    code, out, err = _run(["build", path, "--out", tmp_path / "out", *small], capsys)
    assert (code, out) == (0, "")
    assert (tmp_path / "out" / "wavy-hair" / "wavy-hair.obj").is_file()


def test_init_never_writes_over_a_file(tmp_path, capsys):
    path = tmp_path / "mine.yaml"
    path.write_text("name: mine\n")
    code, out, err = _run(["init", "rough", path], capsys)
    assert (code, out) == (2, "")
    assert err.startswith(f"hairgen: init: {path} exists") and len(err.splitlines()) == 1
    assert path.read_text() == "name: mine\n"


def test_init_of_an_unknown_look_names_the_near_miss_and_the_looks(tmp_path, capsys):
    code, out, err = _run(["init", "gentle-waves", tmp_path / "x.yaml"], capsys)
    assert (code, out) == (2, "")
    first, *looks = err.splitlines()
    assert first == "hairgen: init: no look 'gentle-waves'; did you mean gentle-wave? the looks:"
    assert [line.split()[0] for line in looks] == sorted(LOOKS)  # as --list gives them
    assert list(tmp_path.iterdir()) == []


def test_init_list_gives_every_look_a_line(capsys):
    code, out, err = _run(["init", "--list"], capsys)
    assert (code, err) == (0, "")
    lines = out.splitlines()
    assert [line.split()[0] for line in lines] == sorted(LOOKS)
    assert all(LOOKS[line.split()[0]] in line for line in lines)


def test_init_fitted_copies_its_head_beside_the_config_where_it_validates(tmp_path, capsys):
    # the fitted look names heads/head-a.obj relative to itself: init puts the head there too
    code, out, err = _run(["init", "fitted", tmp_path], capsys)
    assert (code, err) == (0, "")
    head = tmp_path / "heads" / "head-a.obj"
    assert head.read_bytes() == (CONFIGS / "heads" / "head-a.obj").read_bytes()
    code, out, err = _run(["validate", tmp_path / "fitted.yaml"], capsys)
    assert (code, err) == (0, "")
    assert out.endswith("fitted to head-a.obj (cm inferred)\n")
    # a second copy beside the first keeps the same head; another head there is never replaced
    assert _run(["init", "fitted", tmp_path / "again.yaml"], capsys)[0] == 0
    head.write_bytes(b"v 0 0 0\n")
    code, _, err = _run(["init", "fitted", tmp_path / "third.yaml"], capsys)
    assert code == 2 and err == (f"hairgen: init: {head} exists and is another head; name "
                                 "another folder, e.g. hairgen init fitted my-fitted/\n")
    assert not (tmp_path / "third.yaml").exists() and head.read_bytes() == b"v 0 0 0\n"
