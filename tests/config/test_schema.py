"""hairgen/config/schema.py and the config's canonical forms: the JSON schema accepts what the
models accept, the resolved dict round-trips, the sha ignores how the file was written."""

from __future__ import annotations

import hashlib
import json

import pytest
import yaml

from hairgen.config import (Config, config_schema, config_sha256, estimate_vertices, load_config,
                            parse_config, resolved_dict)
from hairgen.errors import ConfigError
from tests.helpers import ROOT

CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))


def test_schema_is_titled_and_described():
    schema = config_schema()
    assert schema["title"] == "hairgen config" and schema["description"]
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["$defs"]["Sampling"]["properties"]["segments"]["multipleOf"] == 2
    json.dumps(schema)  # plain JSON


def test_schema_accepts_the_configs_and_rejects_what_the_models_reject():
    import jsonschema  # a declared test dependency: missing is a failure, not a skip
    schema = config_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    for path in CONFIGS:
        assert not list(validator.iter_errors(yaml.safe_load(path.read_text()))), path
    for text in ("sampling: {segments: 9}", "displacement: {locks: [{freq: 7.5, amp: 1}]}",
                 "decimate: {target_faces: 1000, ratio: 0.5}",
                 "decimate: {target_faces: 1000, lods: [500, 200]}",
                 "decimate: {ratio: 0.5, lods: [500, 200]}", "decimate: {lods: []}",
                 "uv: {layout: square}", "name: '..'", "name: a/b",
                 "export: {formats: [obj, obj]}", "material: {color: [0.1, 0.2]}",
                 "shape: {radius: 0}", "colour: red", "uv: {method: XATLAS}",
                 f"seed: {2**53}", "seed: -1", "cards: {lods: [0]}",
                 "cards: {alpha: {cutoff: 1}}", "cards: {per_clump: 2}",
                 "cards: {atlas: {reserve: 0.95}}"):
        assert list(validator.iter_errors(yaml.safe_load(text))), text
        with pytest.raises(ConfigError):
            parse_config(text, "x.yaml")
    assert not list(validator.iter_errors({"seed": 2**53 - 1}))
    assert parse_config(f"seed: {2**53 - 1}", "x.yaml").seed == 2**53 - 1


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_resolved_dict_round_trips(path):
    cfg = load_config(path)
    data = resolved_dict(cfg)
    assert json.loads(json.dumps(data, allow_nan=False)) == data
    assert Config.model_validate(data) == cfg
    assert Config.model_validate(json.loads(json.dumps(data))) == cfg


def test_sha_is_of_the_canonical_json_and_ignores_how_the_file_was_written():
    cfg = load_config(ROOT / "configs/default.yaml")
    canonical = json.dumps(resolved_dict(cfg), sort_keys=True, separators=(",", ":"))
    assert config_sha256(cfg) == hashlib.sha256(canonical.encode()).hexdigest()
    a = parse_config("seed: 1\nshape: {radius: 0.1, height: 1}\n", "a.yaml")
    b = parse_config("# same, written otherwise\nshape:\n  height: 1.0\nseed: 1\n", "b.yaml")
    again = Config.model_validate(resolved_dict(a))
    assert config_sha256(a) == config_sha256(b) == config_sha256(again)
    assert config_sha256(parse_config("seed: 2\n", "c.yaml")) != config_sha256(a)


def test_estimate_vertices_counts_pole_cap_rings_and_back_rows():
    # 1 pole + 2 cap rings of 8 + 1 back row of 8/2 + 1 (the back's top row is the cap's rim)
    assert estimate_vertices(Config.model_validate({"sampling": {"segments": 8, "cap_rings": 2,
                                                                 "back_rings": 1}})) == 22
    assert estimate_vertices(Config()) == 1 + 256 * 1024 + 512 * 513
