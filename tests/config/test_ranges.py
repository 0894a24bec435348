"""hairgen/config/ranges.py: where the shipped looks live (docs/budget.md, "What it admits"). A
value outside builds if the budget admits it, with one warning line per key on stderr."""

from __future__ import annotations

import re

import pytest

from hairgen import cli
from hairgen.batch.variants import expand
from hairgen.config import RANGES, load_config, unusual_values
from tests.helpers import ROOT

CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
DEFAULT = str(ROOT / "configs" / "default.yaml")
SMALL = ["--set", "sampling.segments=32", "--set", "sampling.cap_rings=8", "--set",
         "sampling.back_rings=12"]
WAVES = ("hairgen: warning: displacement.waves[0].amp = 3 is outside the shipped looks' range "
         "(-0.5..0.5); the result may not read as hair\n")


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_every_shipped_config_and_variant_lies_inside_the_ranges(path):
    cfg = load_config(path)
    configs = [v.config for v in expand(cfg, str(path))] if cfg.variants else [cfg]
    assert unusual_values(*configs) == []


def test_every_range_is_a_range_of_the_configs_keys():
    cfg = load_config(DEFAULT)
    for pattern, (low, high) in RANGES.items():
        node = cfg
        for part in pattern:
            node = node[0] if part == "*" else getattr(node, part)
        assert low < high and isinstance(node, float), pattern


def test_a_build_outside_the_range_warns_in_one_line_and_builds(tmp_path, capsys):
    args = ["build", DEFAULT, "--out", str(tmp_path), "--no-preview", "--quiet", *SMALL,
            "--set", "displacement.waves[0].amp=3"]
    assert cli.main(args) == 0
    assert capsys.readouterr().err == WAVES


def test_validate_warns_and_stays_valid(capsys):
    assert cli.main(["validate", DEFAULT, "--set", "displacement.waves[0].amp=3"]) == 0
    captured = capsys.readouterr()
    assert captured.err == WAVES and captured.out == f"{DEFAULT}: valid (wavy-hair)\n"


def test_a_shipped_config_gets_no_warning(capsys):
    assert cli.main(["validate", *map(str, CONFIGS)]) == 0
    assert capsys.readouterr().err == ""


def test_a_batch_warns_once_per_key_across_its_variants(tmp_path, capsys):
    """explore.yaml's 36 variants with the waves drawn down to -0.8 and the tips up to 1.6:
    two lines, each the value furthest out and in how many variants."""
    path = tmp_path / "wide.yaml"
    path.write_text((ROOT / "configs" / "explore.yaml").read_text()
                    .replace("{uniform: [-0.35, -0.05]}", "{uniform: [-0.8, -0.05]}")
                    .replace("[0.9, 1.15, 1.4]", "[0.9, 1.15, 1.6]"))
    assert cli.main(["batch", str(path), "--dry-run", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "hairgen: warning: shape.back.tip_scale = 1.6 is outside the shipped looks' range "
        "(0.7..1.5) (in 12 of 36 variants); the result may not read as hair",
        "hairgen: warning: displacement.waves[0].amp = -0.652922 is outside the shipped looks' "
        "range (-0.5..0.5) (in 15 of 36 variants); the result may not read as hair"]
    waves = [v.config.displacement.waves[0].amp for v in expand(load_config(path), str(path))]
    assert min(waves) == -0.652922 and sum(a < -0.5 for a in waves) == 15


def test_the_budget_pages_table_is_the_ranges():
    """docs/budget.md's "What it admits" shows RANGES, every key once, so the two cannot drift."""
    text = (ROOT / "docs" / "budget.md").read_text()
    shown = dict(re.findall(r"\| `([\w.\[\]]+)` \| (-?[\d.]+\.\.-?[\d.]+) \|", text))
    assert shown == {dotted_pattern(p): f"{_n(lo)}..{_n(hi)}" for p, (lo, hi) in RANGES.items()}


def dotted_pattern(pattern) -> str:
    return ".".join(pattern).replace(".*", "[]")


def _n(x: float) -> str:
    return str(int(x)) if x == int(x) else str(x)
