"""A built asset's config back as YAML (`hairgen config FOLDER`, `config/dump.py`): every key
in default.yaml's order, read back as the same config, and built back as the same bytes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from hairgen.cli import main
from hairgen.config import config_sha256, load_config, parse_config
from hairgen.config.dump import asset_config_yaml, config_yaml
from tests.helpers import ROOT

CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))


def key_paths(data, prefix: str = "") -> list[str]:
    """Every key path of nested mappings, in the order written."""
    out = []
    for key, value in data.items():
        out.append(prefix + key)
        if isinstance(value, dict):
            out += key_paths(value, prefix + key + ".")
    return out


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_a_config_reads_back_as_itself_with_every_key_in_default_yaml_order(path):
    cfg = load_config(path)
    text = config_yaml(cfg, "a header\nof two lines")
    assert text.startswith("# a header\n# of two lines\n\n")
    again = parse_config(text, "dumped.yaml")
    assert again == cfg and config_sha256(again) == config_sha256(cfg)
    default = key_paths(yaml.safe_load((ROOT / "configs/default.yaml").read_text()))
    # a batch's own variants below `variants`, a fitted look's head below `head`, a look's
    # cards below `cards`
    written = key_paths(yaml.safe_load(text))
    assert [p for p in written if not p.startswith(("variants.", "head.", "cards."))] == default


def test_floats_read_back_as_the_same_doubles():
    """Python's shortest repr, which YAML reads as the same double (1e-05 is written 1.0e-05:
    YAML 1.1 reads a float only with a dot)."""
    cfg = load_config(ROOT / "configs/default.yaml", overrides=[
        "displacement.alpha=0.020000000000000004", "displacement.noise.amp=1e-05",
        "displacement.waves=[{freq: 2.75, amp: -0.123456789012345678}]", "shape.height=0.35"])
    again = parse_config(config_yaml(cfg), "dumped.yaml")
    assert again.displacement.alpha == 0.020000000000000004
    assert again.displacement.noise.amp == 1e-05
    assert again.displacement.waves[0].amp == -0.123456789012345678
    assert again == cfg


def test_hairgen_config_of_a_variant_builds_the_same_bytes(grid_batch, tmp_path, capsys):
    _, batch_dir = grid_batch
    record = json.loads((batch_dir / "batch.json").read_text())["variants"][1]
    folder = batch_dir / f"fam-{record['id']}"
    assert main(["config", str(folder)]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    assert out.startswith(f"# The resolved config of {folder}\n")
    saved = tmp_path / "picked.yaml"
    saved.write_text(out)
    cfg = load_config(saved)
    assert cfg.name == f"fam-{record['id']}" and cfg.variants is None
    assert config_sha256(cfg) == json.loads((folder / "manifest.json").read_text())[
        "config_sha256"]
    assert main(["build", str(saved), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    rebuilt = tmp_path / "again" / cfg.name
    names = sorted(p.name for p in folder.iterdir() if p.name != "manifest.json")
    assert names == sorted(p.name for p in rebuilt.iterdir() if p.name != "manifest.json")
    assert {f"{cfg.name}.obj", f"{cfg.name}.glb", f"{cfg.name}.usda"} <= set(names)
    for name in names:
        assert (folder / name).read_bytes() == (rebuilt / name).read_bytes(), name


WANTS = "hairgen config wants a built asset folder (with manifest.json)"


@pytest.mark.parametrize("what, make, said", [
    ("missing", lambda d: d / "nothing-here", "{path}: no such folder; " + WANTS),
    ("empty folder", lambda d: d, "{path} has no manifest.json; " + WANTS),
    ("a batch's folder", lambda d: _write(d / "batch.json", "{}"),
     "{path} is a batch's folder; " + WANTS + ": one of its variants', e.g. {path}/<name>-<id>"),
    ("a config file", lambda d: _write(d / "some.yaml", "name: x\n") / "some.yaml",
     "{path} is a config file; " + WANTS + "; to check a config: hairgen validate {path}"),
    ("a config file named .txt",
     lambda d: _write(d / "look.txt", "name: x\nseed: 3\n") / "look.txt",
     "{path} is a config file; " + WANTS + "; to check a config: hairgen validate {path}"),
    ("not JSON", lambda d: _write(d / "manifest.json", "{not json"),
     "{path}/manifest.json: not JSON (line 1: Expecting property name enclosed in double "
     "quotes); " + WANTS),
    ("not hairgen's", lambda d: _write(d / "manifest.json", '{"hairgen": "0.1.0"}'),
     "{path}/manifest.json: not hairgen's manifest (no resolved config in it); " + WANTS),
    ("bad config", lambda d: _write(d / "manifest.json", '{"config": {"seed": -1}}'), None),
])
def test_not_an_asset_folder_says_what_it_wants_in_one_line_and_exit_2(tmp_path, capsys, what,
                                                                         make, said):
    path = make(tmp_path)
    assert main(["config", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and len(err.replace(str(path), "P")) < 200, err
    if said is None:
        assert "config: seed: expected an integer >= 0" in err
    else:
        assert err == f"hairgen: {said.format(path=path)}\n"


def test_a_manifest_file_names_its_folder_too(grid_batch):
    _, batch_dir = grid_batch
    folder = next(p for p in sorted(batch_dir.iterdir()) if (p / "manifest.json").is_file())
    by_file = asset_config_yaml(folder / "manifest.json")
    assert by_file.split("\n", 1)[1] == asset_config_yaml(folder).split("\n", 1)[1]


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path.parent
