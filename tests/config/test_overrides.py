"""hairgen/config/overrides.py: --set KEY=VALUE and --seed (SPEC §8): typed values, list items by
index either way, the last --set winning, and one clean line for each bad override."""

from __future__ import annotations

import json

import pytest

from hairgen.config import Config, parse_config, resolved_dict
from tests.helpers.configs import NAME, error_of


def test_set_parses_yaml_values_into_typed_keys():
    cfg = parse_config("name: x\n", "good.yaml", overrides=[
        "sampling.segments=64", "displacement.locks=[{freq: 8, amp: 0.1}]", "name=foo",
        "decimate.ratio=0.25", "preview.enabled=false", "material.color=[0.1, 0.2, 0.3]"])
    assert cfg.sampling.segments == 64 and cfg.sampling.cap_rings == 256
    assert cfg.displacement.locks[0].freq == 8.0 and cfg.displacement.locks[0].amp == 0.1
    assert cfg.name == "foo" and cfg.decimate.ratio == 0.25 and cfg.preview.enabled is False
    assert cfg.material.color == (0.1, 0.2, 0.3)


def test_set_replaces_a_bad_file_value_and_the_last_set_wins():
    cfg = parse_config("sampling: {segments: 9}\n", "x.yaml",
                       overrides=["sampling.segments=32", "sampling.segments=48"])
    assert cfg.sampling.segments == 48


def test_set_items_by_index_in_the_file_and_in_defaults():
    text = "displacement:\n  locks:\n    - {freq: 8, amp: 0.1}\n    - {freq: 16, amp: 0.1}\n"
    cfg = parse_config(text, "x.yaml", overrides=["displacement.locks[1].amp=0.3",
                                                   "material.color[1]=0.5"])
    assert [lock.amp for lock in cfg.displacement.locks] == [0.1, 0.3]
    assert cfg.material.color == (0.20, 0.5, 0.04)  # default.yaml's colour, one item replaced


# A list item by either spelling: `[0]` (--set) or `.0` (SPEC §9's variant keys).
SAME_ITEM = [
    ("wave_freq", "displacement.waves[0].freq=3", "displacement.waves.0.freq=3"),
    ("lock_amp", "displacement.locks[2].amp=0.5", "displacement.locks.2.amp=0.5"),
    ("color_item", "material.color[1]=0.5", "material.color.1=0.5"),
    ("whole_item", "displacement.sway[0]={freq: 2, amp: 1}",
     "displacement.sway.0={freq: 2, amp: 1}"),
]


@pytest.mark.parametrize("bracketed, dotted", [pytest.param(b, d, id=i) for i, b, d in SAME_ITEM])
def test_set_list_items_by_dotted_index(bracketed, dotted):
    by_bracket = parse_config("name: x\n", "x.yaml", overrides=[bracketed])
    by_dot = parse_config("name: x\n", "x.yaml", overrides=[dotted])
    assert by_bracket == by_dot != parse_config("name: x\n", "x.yaml")


def test_variant_keys_name_list_items_either_way():
    text = ("variants:\n  grid:\n    displacement.waves.0.freq: [2, 3]\n"
            "    displacement.locks[1].amp: [0.1]\n"
            "  count: 2\n  random:\n    material.color.0: {uniform: [0.1, 0.3]}\n")
    variants = parse_config(text, "x.yaml").variants
    assert variants.grid == {"displacement.waves.0.freq": (2, 3),
                             "displacement.locks[1].amp": (0.1,)}  # kept as written
    assert list(variants.random) == ["material.color.0"]


def test_overrides_of_python_values_written_as_json():
    # parse_config's recipe for applying values held in memory (a batch variant's)
    values = {"displacement.waves.0.freq": 1e-05, "name": "v-1", "preview.enabled": False,
              "material.color": [0.1, 0.2, 0.3], "decimate.ratio": None,
              "decimate.method": "none", "sampling.segments": 64}
    cfg = parse_config("decimate: {ratio: 0.5}\n", "x.yaml",
                       overrides=[f"{key}={json.dumps(value)}" for key, value in values.items()])
    assert cfg.displacement.waves[0].freq == 1e-05 and cfg.name == "v-1"
    assert cfg.preview.enabled is False and cfg.material.color == (0.1, 0.2, 0.3)
    assert cfg.decimate.ratio is None and cfg.decimate.method == "none"
    assert cfg.sampling.segments == 64


def test_set_into_variants_grid_takes_the_rest_as_one_key():
    cfg = parse_config("{}", "x.yaml", overrides=["variants.grid.sampling.segments=[32, 64]"])
    assert cfg.variants.grid == {"sampling.segments": (32, 64)}
    assert Config.model_validate(resolved_dict(cfg)) == cfg


BAD_SET = [
    ("control_character", ["name=a\x01"],
     "--set: name: expected YAML text, found the control character U+0001"),
    ("unknown_path", ["sampling.segmnets=64"],
     "--set: sampling.segmnets: unknown key; did you mean 'segments'?"),
    ("no_equals", ["foo"], "--set foo: expected KEY=VALUE"),
    ("no_key", ["=3"], "--set =3: expected KEY=VALUE"),
    ("empty_part", ["sampling..segments=3"], "--set sampling..segments=3: expected KEY=VALUE"),
    ("bad_value", ["sampling.segments=9"],
     "--set: sampling.segments: expected an even integer >= 8, found 9"),
    ("quoted_number", ["shape.radius='0.2'"],
     "--set: shape.radius: expected a number > 0 and <= 100, found the string '0.2'"),
    ("bad_item", ["displacement.locks=[{freq: 8.5, amp: 0.1}]"],
     "--set: displacement.locks[0].freq: expected a whole number >= -1000000 and <= 1000000, "
     "found 8.5"),
    ("duplicate_in_value", ["displacement.waves=[{freq: 1, amp: 1, freq: 2}]"],
     "--set: displacement.waves[0].freq: expected each key once, found it again"),
    ("malformed_value", ["shape.radius=[0.1"],
     "--set: shape.radius: expected valid YAML, found a syntax error (expected ',' or ']', but "
     "got '<stream end>')"),
    ("empty_value", ["name="], f"--set: name: expected {NAME}, found null"),
    ("index_out_of_range", ["displacement.locks[3].amp=1"],
     "--set: displacement.locks[3]: expected an existing item (the list has 3), found index 3"),
    ("index_on_mapping", ["shape[0]=1"],
     "--set: shape[0]: expected a key name, found the index [0]"),
    ("dotted_index_out_of_range", ["displacement.locks.3.amp=1"],
     "--set: displacement.locks[3]: expected an existing item (the list has 3), found index 3"),
    ("dotted_index_on_mapping", ["shape.0=1"],
     "--set: shape.0: unknown key; expected one of radius, height, cap, back"),
    ("dotted_index_then_typo", ["displacement.waves.0.frq=1"],
     "--set: displacement.waves[0].frq: unknown key; did you mean 'freq'?"),
    ("dotted_index_bad_value", ["material.color.2=2"],
     "--set: material.color[2]: expected a number >= 0 and <= 1, found 2"),
    ("below_a_value", ["seed.x=1"],
     "--set: seed.x: expected nothing below seed, found the key 'x'"),
    ("key_on_list", ["displacement.waves.amp=1"],
     "--set: displacement.waves.amp: expected an index such as displacement.waves[0], found the "
     "key 'amp'"),
    ("in_order", ["shape.radius=0", "sampling.segments=7"],
     "--set: shape.radius: expected a number > 0 and <= 100, found 0 (and 1 more)"),
]


@pytest.mark.parametrize("overrides, message", [pytest.param(o, m, id=i) for i, o, m in BAD_SET])
def test_bad_set_message(overrides, message):
    assert error_of("name: x\n", "x.yaml", overrides=overrides) == message


def test_every_set_message_is_one_line_of_at_most_200_characters():
    for _, _, message in BAD_SET:
        assert "\n" not in message and len(message) <= 200, message


def test_file_errors_come_before_set_errors():
    assert error_of("seed: -1\n", overrides=["sampling.segments=7"]) == \
        "bad.yaml: seed (line 1): expected an integer >= 0 and < 2^53, found -1 (and 1 more)"


def test_seed_argument_overrides_and_is_validated():
    assert parse_config("seed: 3\n", "x.yaml", seed=11).seed == 11
    assert parse_config("seed: -3\n", "x.yaml", seed=11).seed == 11  # the file's is replaced
    assert error_of("seed: 3\n", "x.yaml", seed=-1) == \
        "--seed: seed: expected an integer >= 0 and < 2^53, found -1"
    assert error_of("seed: 3\n", "x.yaml", seed=True) == \
        "--seed: seed: expected an integer >= 0 and < 2^53, found true"


def test_size_error_cites_the_set_that_made_it_too_big():
    assert error_of("sampling: {segments: 64}\n", overrides=["sampling.cap_rings=1000000"]) == \
        ("--set: sampling: expected at most 40000000 vertices (limits.max_vertices), found an "
         "estimated 64016897 (1 + cap_rings*segments + back_rings*(segments/2 + 1))")
