"""hairgen/config/budget.py: the displacement budget (docs/budget.md). A
config is refused up front (exit 2, one line) naming the key that contributes most, its value
and the largest value that builds -- or it builds. Wild values are the shipped configs' keys set
one at a time to extremes of float64 (tests/wild.py has the long runs)."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings

from hairgen import cli, surfaces
from hairgen.config import Config, parse_config
from hairgen.config.budget import within
from hairgen.errors import ConfigError
from hairgen.mesh import CAP, face_normals, is_disk
from tests.helpers import ROOT, wild
from tests.helpers.meshes import welded

DEFAULT = (ROOT / "configs" / "default.yaml").read_text()
SMALL = ["sampling.segments=32", "sampling.cap_rings=8", "sampling.back_rings=12"]


def refusal(overrides: list[str], text: str = DEFAULT) -> str:
    with pytest.raises(ConfigError) as info:
        parse_config(text, "default.yaml", overrides=overrides)
    return str(info.value)


def limit(message: str) -> tuple[str, float]:
    """('at most' | 'at least', the limit) of a refusal."""
    side, value = re.search(r"(at most|at least) (\S+)$", message).groups()
    return side, float(value)


# --- the issue's configs: each refused in one short line, leading with the key changed -------

ISSUE = [
    # (--set overrides, the exact message)
    (["displacement.sway.0.amp=64"],
     "--set: displacement.sway[0].amp = 64 is too large with displacement.alpha = 0.02: at "
     "most 4.61"),
    (["displacement.locks.1.amp=-1e30"],
     "--set: displacement.locks[1].amp = -1e+30 is too small with displacement.sway[0].amp = "
     "1.3: at least -4.18"),
    (["displacement.sway.0.amp=18446744073709551616"],
     "--set: displacement.sway[0].amp = 2^64 is too large with displacement.alpha = 0.02: at "
     "most 4.61"),
    (["displacement.noise.amp=7"],
     "--set: displacement.noise.amp = 7 is too large with displacement.sway[0].amp = 1.3: at "
     "most 2.24"),
    (["displacement.alpha=1"],  # the issue's: 468 characters of derivation before
     "--set: displacement.alpha = 1 is too large with displacement.sway[0].amp = 1.3: at most "
     "0.0709"),
    (["displacement.alpha=0.1"],  # the issue's: blamed on sway[0].amp (line 41) before
     "--set: displacement.alpha = 0.1 is too large with displacement.sway[0].amp = 1.3: at "
     "most 0.0709"),
    (["displacement.alpha=-0.1"],  # the crown's limit: no other key contributes
     "--set: displacement.alpha = -0.1 is too small (the crown's rings cross the pole): at "
     "least -0.0566"),
    # a number of the shape or the seam changed: that key, its limit found toward default.yaml's
    (["seam.blend=0"],  # the plain weld's corners beside the open front
     "--set: seam.blend = 0 is too small with displacement.sway[0].amp = 1.3: at least 0.00467"),
    (["shape.height=0.01"],  # the weld's band on a short back
     "--set: shape.height = 0.01 is too small with displacement.alpha = 0.02: at least 0.0158"),
    (["shape.cap.height=0.2"],  # a shape fold: its own closed form
     "--set: shape.cap.height = 0.2 is too small for this displacement: at least 0.36"),
    # two keys changed: the one with the largest share that alone cures it
    (["displacement.alpha=0.04", "displacement.sway.0.amp=3"],
     "--set: displacement.sway[0].amp = 3 is too large with displacement.alpha = 0.04: at most "
     "2.3"),
]


@pytest.mark.parametrize("overrides, message", ISSUE, ids=[" ".join(o) for o, _ in ISSUE])
def test_a_refusal_leads_with_the_key_changed_and_the_fix(overrides, message):
    assert refusal(overrides) == message


def test_each_refusal_is_one_line_of_under_120_characters_past_its_source():
    for _, message in ISSUE:
        assert "\n" not in message and len(message.removeprefix("--set: ")) < 120, message


@pytest.mark.parametrize("overrides, message", ISSUE[:3], ids=[o[0] for o, _ in ISSUE[:3]])
def test_the_largest_value_named_builds_and_one_percent_more_is_refused(overrides, message,
                                                                        tmp_path):
    """The printed limit itself is within the budget and builds (a disk, exit 0); 1 % beyond
    it the same key is named again."""
    key = overrides[0].partition("=")[0]
    _, value = limit(message)
    data = yaml.safe_load(DEFAULT)
    path = tmp_path / "at-limit.yaml"
    path.write_text(yaml.safe_dump(data))
    args = ["build", str(path), "--out", str(tmp_path / "out"), "--no-preview", "--quiet",
            "--set", f"{key}={value}", *sum((["--set", s] for s in SMALL), [])]
    assert cli.main(args) == 0
    assert refusal([f"{key}={value * 1.01}"]).startswith(f"--set: {_dotted(key)} = ")


@pytest.mark.parametrize("overrides, message", ISSUE, ids=[" ".join(o) for o, _ in ISSUE])
def test_the_limit_is_exact_to_its_printed_digits(overrides, message):
    """The printed limit is within the budget and the next value of its 3 digits is not: the
    real limit lies between them."""
    key = re.search(r"--set: (\S+) = ", message).group(1)
    side, value = limit(message)
    step = 10.0 ** (math.floor(math.log10(abs(value))) - 2) * (1 if side == "at most" else -1)
    others = [o for o in overrides if not _dotted(o.partition("=")[0]) == key]
    parse_config(DEFAULT, "default.yaml", overrides=[*others, f"{key}={value}"])
    assert refusal([*others, f"{key}={value + step:.3g}"]).startswith(f"--set: {key} = ")


def test_a_batch_variant_is_refused_naming_its_varied_key(tmp_path):
    """The variant's varied key (not the base config's sway) leads, with its variant named."""
    path = tmp_path / "batch.yaml"
    path.write_text(DEFAULT.replace("variants: null", "variants: {grid: {displacement.alpha: "
                                    "[0.02, 0.1]}}", 1))
    from hairgen.batch.variants import expand

    with pytest.raises(ConfigError) as info:
        expand(parse_config(path.read_text(), "batch.yaml"), "batch.yaml")
    assert str(info.value) == (
        "batch.yaml: variant {displacement.alpha: 0.1}: displacement.alpha = 0.1 is too large "
        "with displacement.sway[0].amp = 1.3: at most 0.0709")


def test_a_config_as_written_names_the_term_that_dominates(tmp_path):
    """Every key written in the file, none changed: the term with the largest share, the
    reason and its limit, with the file's line."""
    text = DEFAULT.replace("- {freq: 1, amp: 1.3}", "- {freq: 1, amp: 5}", 1)
    message = refusal([], text)
    assert message == ("default.yaml: line 41: displacement.sway[0].amp = 5 is too large (the "
                       "rim folds beside the open front): at most 4.61")
    assert len(message.removeprefix("default.yaml: line 41: ")) < 120


@pytest.mark.slow
def test_a_vertex_beside_the_crown_that_the_transfer_puts_on_the_pole_is_moved_off_it(tmp_path):
    """The mutation run's one exit 1 (gentle-wave.yaml, sampling.back_rings 1): decimation
    inserted the pole beside its cluster's vertex, 0.12 mm away, whose closest point on the full
    mesh was the pole itself (v = 0); the flow chart then had two crowns. Now it builds, the
    pole one vertex (the uv stage checks it)."""
    config = wild.mutated(ROOT / "configs" / "gentle-wave.yaml", ("sampling", "back_rings"), 1)
    answer = wild.run_build(config, tmp_path)
    assert answer.code == 0, answer.stderr


def _dotted(key: str) -> str:
    return re.sub(r"\.(\d+)\.", r"[\1].", key)


def test_validate_applies_the_budget(capsys):
    assert cli.main(["validate", str(ROOT / "configs" / "default.yaml"), "--set",
                     "displacement.sway.0.amp=64"]) == 2
    err = capsys.readouterr().err
    assert err == ("hairgen: " + str(ROOT / "configs" / "default.yaml") + ": --set: "
                   "displacement.sway[0].amp = 64 is too large with displacement.alpha = 0.02: "
                   "at most 4.61\n")


# --- what the budget admits: the shipped configs and head-shaped looks ---------------------


def test_the_shipped_configs_and_head_shaped_looks_are_within_the_budget():
    for path in sorted((ROOT / "configs").glob("*.yaml")):
        parse_config(path.read_text(), str(path))
    looks = 0
    for width, depth, height, tip in ((0.85, 1.2, 1.15, 0.7), (0.95, 1.05, 1.0, 1.5),
                                      (0.9, 1.12, 1.08, 1.25)):
        for back, blend in ((0.2, 0.15), (0.4, 0.1), (0.6, 0.3)):
            for waves, locks, sway in ((0.6, 0.2, 2.0), (-0.3, 0.1, 1.3), (0.15, 0.05, 4.5)):
                data = {"shape": {"height": back, "cap": {"width": width, "depth": depth,
                                                          "height": height},
                                  "back": {"tip_scale": tip}},
                        "seam": {"blend": blend},
                        "displacement": {"alpha": 0.02,
                                         "waves": [{"freq": 3.0, "amp": waves}],
                                         "locks": [{"freq": 8, "amp": locks},
                                                   {"freq": 24, "amp": locks / 3}],
                                         "sway": [{"freq": 0.5 if sway > 2 else 1.0,
                                                   "amp": sway}],
                                         "noise": {"amp": 0.2}}}
                parse_config(yaml.safe_dump(data), "look.yaml")
                looks += 1
    assert looks == 27


# --- the limits are where the shell folds ---------------------------------------------------

STILL = {"waves": [], "locks": [], "noise": {"amp": 0.0}, "flow": False}
FINE = {"segments": 256, "cap_rings": 64, "back_rings": 128}


def flipped(data: dict) -> int:
    """Faces of the welded shell (at FINE) facing away from SPEC §1's N of the undisplaced
    shell at their corner 1 (never the pole)."""
    cfg = Config.model_validate({**data, "sampling": FINE}, strict=False)
    mesh = welded(cfg)[0]
    base = np.where((mesh.part == CAP)[:, None], surfaces.cap_of(cfg.shape, mesh.u, mesh.v).N,
                    surfaces.back_of(cfg.shape, mesh.u, mesh.v).N)[mesh.faces[:, 1]]
    return int(np.sum(np.einsum("ij,ij->i", face_normals(mesh.vertices, mesh.faces), base) < 0))


# (mechanism, config, the key, a value inside the budget, one beyond where the shell folds)
MECHANISMS = [
    ("the weld's taper beside the open front", {"displacement": {**STILL, "sway": [
        {"freq": 1, "amp": 4.0}]}}, ("displacement", "sway", 0, "amp"), 4.0, 6.0),
    ("the sway's mismatch at the rim", {"seam": {"blend": 0.05}, "displacement": {
        **STILL, "sway": [{"freq": 0.75, "amp": 0.5}]}}, ("displacement", "sway", 0, "amp"),
     0.5, 1.5),
    ("the sway's rings turning over (plain weld)", {"seam": {"blend": 0.0}, "displacement": {
        **STILL, "sway": [{"freq": 1, "amp": 6.0}]}}, ("displacement", "sway", 0, "amp"),
     6.0, 10.0),
    ("the flow's mismatch sheared by the sway", {
        "shape": {"height": 2.0}, "seam": {"blend": 0.05},
        "displacement": {**STILL, "flow": True, "sway": [{"freq": 2, "amp": 0.6}]}},
     ("displacement", "sway", 0, "amp"), 0.5, 1.0),
    ("a negative α pulling the crown across the pole", {"displacement": {
        **STILL, "flow": True, "sway": []}}, ("displacement", "alpha"), -0.085, -0.11),
    ("the weld squeezing a short back's band", {"shape": {"height": 0.02}, "displacement": {
        **STILL, "flow": True, "sway": []}}, ("displacement", "alpha"), 0.025, 0.035),
]


@pytest.mark.parametrize("data, key, inside, beyond",
                         [pytest.param(d, k, i, b, id=m) for m, d, k, i, b in MECHANISMS])
def test_each_limit_is_where_the_welded_shell_folds(data, key, inside, beyond):
    """Inside the budget no face of the welded shell turns over; beyond it the budget refuses
    and the shell has turned-over faces."""
    def at(value):
        moved = copy.deepcopy(data)
        node = moved
        for part in key[:-1]:
            node = node.setdefault(part, {}) if isinstance(part, str) else node[part]
        node[key[-1]] = value
        return moved

    inside_cfg = Config.model_validate({**at(inside), "sampling": FINE}, strict=False)
    beyond_cfg = Config.model_validate({**at(beyond), "sampling": FINE}, strict=False)
    assert within(inside_cfg) and flipped(at(inside)) == 0
    assert not within(beyond_cfg) and flipped(at(beyond)) > 0


# --- float64: the grid and the extremes ------------------------------------------------------


@pytest.mark.parametrize("key, value", [("shape.back.tip_scale", "1e-300"),
                                        ("shape.radius", "1e-9"), ("shape.cap.depth", "5e-324"),
                                        ("shape.height", "1e-300")])
def test_a_shape_too_fine_for_float64_is_refused_with_the_value_that_builds(key, value):
    """Grid edges of 1e-304 m: refused naming the key with the smallest value that builds
    (3 digits, rounded up), which then validates; 3 % below it is still refused."""
    message = refusal([f"{key}={value}"])
    printed = float(re.match(rf"--set: {re.escape(key)}: expected at least (\S+) for this "
                             r"sampling and displacement, as the shortest grid edge", message)[1])
    assert "float64" in message and printed > float(value)
    parse_config(DEFAULT, "default.yaml", overrides=[f"{key}={printed}"])
    refusal([f"{key}={printed * 0.97}"])  # (by this check or, for H, the weld's band)


NUMERIC = [key for key, value in wild.leaves(yaml.safe_load(DEFAULT))
           if key[0] in ("shape", "displacement") and isinstance(value, float)]


@pytest.mark.parametrize("key", NUMERIC, ids=lambda k: ".".join(map(str, k)))
def test_every_number_of_the_shape_and_displacement_at_float64s_extremes(key, tmp_path):
    """default.yaml with one key at each extreme of float64 (small sampling): refused in one
    line before any work, or built; never a failure while building."""
    for value in wild.EXTREME_FLOATS:
        answer = wild.run_build(wild.mutated(ROOT / "configs" / "default.yaml", key, value),
                                tmp_path / f"{value!r}")
        assert answer.code in (0, 2), (value, answer.stderr)
        assert answer.stderr.count("\n") == 0


# --- random configs within the schema --------------------------------------------------------


@pytest.mark.slow
@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
@given(wild.configs())
def test_a_random_config_within_the_schema_is_refused_up_front_or_builds_a_disk(config):
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        answer = wild.run_build(config, Path(tmp))
        assert answer.code in (0, 2), answer.stderr
        if answer.code == 2:
            assert answer.stderr.startswith("hairgen: ") and "\n" not in answer.stderr
        else:
            manifest = yaml.safe_load((Path(tmp) / "out" / "wild" / "manifest.json").read_text())
            for stage in ("weld", "decimate", "uv"):
                if "mesh" in manifest["stages"].get(stage, {}):
                    assert is_disk(manifest["stages"][stage]["mesh"])


# --- hairgen validate --explain: the derivation behind the short line -----------------------


def test_explain_gives_a_valid_configs_terms_bound_margin_and_ranges(capsys):
    assert cli.main(["validate", "--explain", str(ROOT / "configs" / "default.yaml")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "    displacement.waves[0].amp                     5 mm" in out  # 0.02·0.25
    assert ("  bound |D| <= 34.1 mm, within half the shell's size 245 mm: 14 % of the limit"
            in out)
    assert "    displacement.alpha             0.02  -0.0566 .. 0.0709" in out
    assert "    displacement.sway[0].amp        1.3  -4.61 .. 4.61" in out
    assert out[-2:] == ["  within the budget", f"{ROOT / 'configs' / 'default.yaml'}: valid "
                        "(wavy-hair)"]


def test_explain_gives_a_refused_configs_derivation(capsys):
    path = str(ROOT / "configs" / "default.yaml")
    assert cli.main(["validate", "--explain", path, "--set", "displacement.alpha=0.1"]) == 2
    captured = capsys.readouterr()
    assert captured.out.splitlines()[-1] == (
        "  outside the budget: displacement.alpha: expected a number between -0.0566 and 0.0709 "
        "for this config (beyond, the rim folds beside the open front), found 0.1")
    assert "the stretch, below 1: 1.39, 139 % of the limit" in captured.out
    assert captured.err == (f"hairgen: {path}: --set: displacement.alpha = 0.1 is too large "
                            "with displacement.sway[0].amp = 1.3: at most 0.0709\n")
