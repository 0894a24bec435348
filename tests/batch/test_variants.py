"""SPEC §9 variants: expansion, seeds and ids that do not move, seeds that JSON readers keep (a
variant rebuilt from batch.json read by jq or JavaScript), validation of every variant."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hairgen.batch.variants import expand, variant_seed, varied_keys
from hairgen.config import parse_config, resolved_dict
from hairgen.errors import ConfigError
from tests.helpers.batch_fixtures import BASE as BATCH_BASE
from tests.helpers.batch_fixtures import env, write_config
from tests.helpers.batch_fixtures import hairgen as run_hairgen

BASE = """
name: fam
seed: 21
sampling: {segments: 32, cap_rings: 8, back_rings: 12}
"""


def batch_config(variants: str, base: str = BASE):
    return parse_config(base + "variants:\n" + variants, "fam.yaml")


GRID = """
  grid:
    shape.height: [0.2, 0.3, 0.4]
    displacement.waves[0].freq: [2.0, 3.5]
"""
RANDOM = """
  count: 5
  random:
    displacement.noise.amp: {uniform: [0.0, 0.3]}
    displacement.locks[0].freq: {uniform: [3, 12]}
    material.color: {choice: [[0.2, 0.1, 0.04], [0.6, 0.5, 0.3]]}
"""


def by_values(variants):
    return {json.dumps(v.values, sort_keys=True): v for v in variants}


def test_a_grid_is_the_cartesian_product_in_key_order():
    variants = expand(batch_config(GRID))
    assert len(variants) == 6
    assert [(v.values["shape.height"], v.values["displacement.waves[0].freq"])
            for v in variants] == [(0.2, 2.0), (0.2, 3.5), (0.3, 2.0), (0.3, 3.5), (0.4, 2.0),
                                   (0.4, 3.5)]
    for v in variants:
        assert v.config.shape.height == v.values["shape.height"]
        assert v.config.displacement.waves[0].freq == v.values["displacement.waves[0].freq"]
        assert v.draw is None


def test_random_draws_stay_in_their_ranges_and_choices():
    variants = expand(batch_config(RANDOM))
    assert len(variants) == 5 and [v.draw for v in variants] == [0, 1, 2, 3, 4]
    amps = [v.values["displacement.noise.amp"] for v in variants]
    freqs = [v.values["displacement.locks[0].freq"] for v in variants]
    assert all(0.0 <= a <= 0.3 for a in amps) and len(set(amps)) == 5
    # locks' freq takes whole numbers: a uniform draw gives integers, both ends included
    assert all(isinstance(f, int) and 3 <= f <= 12 for f in freqs)
    for v in variants:
        assert v.values["material.color"] in ([0.2, 0.1, 0.04], [0.6, 0.5, 0.3])
        assert v.config.displacement.noise.amp == v.values["displacement.noise.amp"]
        assert tuple(v.config.material.color) == tuple(v.values["material.color"])
        # a uniform draw is kept to 6 significant digits, so batch.csv shows the value used
        assert float(f"{v.values['displacement.noise.amp']:.6g}") == \
            v.values["displacement.noise.amp"]


def test_grid_times_draws():
    variants = expand(batch_config(GRID + RANDOM.replace("\n  count: 5", "\n  count: 3")))
    assert len(variants) == 18
    assert len({v.id for v in variants}) == 18
    # the same draw number gives the same random values at every grid point
    for draw in range(3):
        amps = {v.values["displacement.noise.amp"] for v in variants if v.draw == draw}
        assert len(amps) == 1


def test_expansion_is_deterministic():
    a, b = expand(batch_config(GRID + RANDOM)), expand(batch_config(GRID + RANDOM))
    assert [(v.id, v.seed, v.values) for v in a] == [(v.id, v.seed, v.values) for v in b]


def test_adding_grid_values_and_draws_keeps_every_existing_variant():
    small = expand(batch_config(GRID + RANDOM))
    bigger = expand(batch_config(
        GRID.replace("[0.2, 0.3, 0.4]", "[0.25, 0.2, 0.3, 0.4]").replace("[2.0, 3.5]",
                                                                          "[2.0, 3.5, 5.0]")
        + RANDOM.replace("count: 5", "count: 9")))
    assert len(bigger) == 4 * 3 * 9
    old, new = by_values(small), by_values(bigger)
    for values, v in old.items():
        assert values in new
        w = new[values]
        assert (w.id, w.seed, w.draw) == (v.id, v.seed, v.draw)
        assert resolved_dict(w.config) == resolved_dict(v.config)


def test_adding_a_random_key_keeps_the_other_keys_draws():
    a = expand(batch_config(RANDOM))
    b = expand(batch_config(RANDOM + "    shape.radius: {uniform: [0.08, 0.12]}\n"))
    for v, w in zip(a, b):
        for key in v.values:
            assert w.values[key] == v.values[key]


def test_seed_comes_from_the_batch_seed_grid_point_and_draw():
    variants = expand(batch_config(GRID + RANDOM))
    for v in variants:
        point = {k: v.values[k] for k in ("shape.height", "displacement.waves[0].freq")}
        text = json.dumps({"seed": 21, "grid": point, "draw": v.draw}, sort_keys=True,
                          separators=(",", ":"))
        expected = int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "big") % 2**53
        assert v.seed == expected == v.config.seed == variant_seed(21, point, v.draw)
        assert 0 <= v.seed < 2**53 and int(float(v.seed)) == v.seed  # a JSON double holds it
    other = expand(parse_config(BASE.replace("seed: 21", "seed: 22") + "variants:\n" + GRID,
                                "fam.yaml"))
    assert {v.seed for v in other}.isdisjoint({v.seed for v in variants})


def test_a_varied_seed_is_the_seed():
    variants = expand(batch_config("  grid:\n    seed: [1, 2, 3]\n"))
    assert [v.seed for v in variants] == [1, 2, 3]
    assert [v.config.seed for v in variants] == [1, 2, 3]


def test_the_id_is_a_short_hash_of_the_resolved_config():
    for v in expand(batch_config(GRID)):
        data = resolved_dict(v.config)
        data["name"] = "fam"  # the id hashes the config as the batch names it
        canonical = json.dumps(data, sort_keys=True, separators=(",", ":"))
        assert v.id == hashlib.sha256(canonical.encode()).hexdigest()[:10]
        assert v.config.name == f"fam-{v.id}" and v.config.variants is None


def test_count_alone_varies_the_seed_only():
    variants = expand(batch_config("  count: 4\n"))
    assert len(variants) == 4 and len({v.seed for v in variants}) == 4
    assert varied_keys(batch_config("  count: 4\n")) == []


BAD = [
    ("invalid_value", "  grid:\n    shape.height: [0.3, -0.1]\n",
     "fam.yaml: variant {shape.height: -0.1}: shape.height: expected a number > 0 and <= 1000, "
     "found -0.1"),
    ("missing_item", "  grid:\n    displacement.waves[3].freq: [1.0]\n",
     "fam.yaml: variant {displacement.waves[3].freq: 1}: displacement.waves[3]: expected an "
     "existing item (the list has 1), found index 3"),
    ("fractional_locks", "  count: 2\n  random:\n    displacement.locks[0].freq: "
     "{choice: [3, 4.5]}\n",
     "fam.yaml: variant {displacement.locks[0].freq: 4.5} (draw 1): displacement.locks[0].freq: "
     "expected a whole number >= -1000000 and <= 1000000, found 4.5"),
    ("too_big", "  grid:\n    sampling.cap_rings: [8, 10000000]\n",
     "fam.yaml: variant {sampling.cap_rings: 10000000}: sampling: expected at most 40000000 "
     "vertices (limits.max_vertices), found an estimated 320000205 (1 + cap_rings*segments + "
     "back_rings*(segments/2 + 1))"),
    ("nothing_to_vary", "  grid: {}\n",
     "fam.yaml: variants: expected a grid and/or a count of random draws for a batch, found none"),
    ("random_without_count", "  random:\n    shape.radius: {uniform: [0.1, 0.2]}\n",
     "fam.yaml: variants.count: expected a number of draws >= 1 for the random keys, found 0"),
    ("same_twice", "  grid:\n    seed: [4, 4]\n",
     "fam.yaml: variants: expected distinct variants, found {seed: 4} the same as {seed: 4}"),
]


@pytest.mark.parametrize("case, variants, message", BAD, ids=[b[0] for b in BAD])
def test_an_invalid_variant_is_one_line_naming_it_and_the_key(case, variants, message):
    with pytest.raises(ConfigError) as err:
        expand(batch_config(variants), "fam.yaml")
    assert str(err.value) == message


def test_list_items_are_named_by_index_either_way():
    dots = expand(batch_config("  grid:\n    displacement.waves.0.freq: [2.0, 3.5]\n"))
    brackets = expand(batch_config("  grid:\n    displacement.waves[0].freq: [2.0, 3.5]\n"))
    assert [v.config.displacement.waves[0].freq for v in dots] == [2.0, 3.5]
    # the key is kept as written (it names the column), the asset is the same
    assert [resolved_dict(v.config) for v in dots] == [resolved_dict(v.config) for v in brackets]


# --- batch.json read by JSON readers that hold numbers as doubles ----------------------------

ASSET_SUFFIXES = (".obj", ".mtl", ".glb", ".usda", "_payload.usdc", "_geo.usdc", "_mtl.usdc")
PAIR = BATCH_BASE + """\
variants:
  grid:
    shape.height: [0.2, 0.35]
"""


@pytest.fixture(scope="module")
def pair_batch(tmp_path_factory):
    """A 2-variant batch built by `hairgen batch` without previews: its batch.json's path."""
    root = tmp_path_factory.mktemp("pair")
    done = run_hairgen("batch", write_config(root, PAIR), "--out", root / "out", "--workers",
                       "1", "--no-preview", "--quiet", env=env(HAIRGEN_SERVE="0"))
    assert done.returncode == 0, done.stderr
    return root / "out" / "fam" / "batch.json"


def assert_rebuilds_the_variant(picked: Path, record: dict, batch_dir: Path, out: Path):
    """`hairgen build picked` writes the variant's own OBJ, MTL, GLB and USD, byte for byte."""
    done = run_hairgen("build", picked, "--out", out, "--no-preview", "--quiet",
                       env=env(HAIRGEN_SERVE="0"))
    assert done.returncode == 0, done.stderr
    for name in (f"{record['name']}{s}" for s in ASSET_SUFFIXES):
        assert (out / record["name"] / name).read_bytes() == \
            (batch_dir / record["name"] / name).read_bytes(), name


@pytest.mark.subprocess
def test_the_readmes_jq_route_rebuilds_the_variant(pair_batch, tmp_path):
    jq = shutil.which("jq")
    assert jq, "jq is not on PATH: .ci/setup installs it (apt-get install jq)"
    record = json.loads(pair_batch.read_text())["variants"][0]
    picked = tmp_path / "picked.json"
    with picked.open("w") as f:
        subprocess.run([jq, f'.variants[] | select(.id == "{record["id"]}") | .config',
                        str(pair_batch)], stdout=f, check=True)
    assert json.loads(picked.read_text())["seed"] == record["seed"]
    assert_rebuilds_the_variant(picked, record, pair_batch.parent, tmp_path / "out")


@pytest.mark.subprocess
def test_a_javascript_round_trip_rebuilds_the_variant(pair_batch, tmp_path):
    """The review page's reader: JSON.parse, then JSON.stringify of the variant's config."""
    node = shutil.which("node")
    assert node, "node is not on PATH: the JavaScript round trip needs Node.js (npm comes with it)"
    record = json.loads(pair_batch.read_text())["variants"][1]
    picked = tmp_path / "picked.json"
    script = ("const fs = require('fs'); const doc = JSON.parse(fs.readFileSync(process.argv[1]));"
              "const v = doc.variants.find(v => v.id === process.argv[2]);"
              "fs.writeFileSync(process.argv[3], JSON.stringify(v.config));")
    subprocess.run([node, "-e", script, str(pair_batch), record["id"], str(picked)], check=True)
    assert json.loads(picked.read_text())["seed"] == record["seed"]
    assert_rebuilds_the_variant(picked, record, pair_batch.parent, tmp_path / "out")


def test_the_docs_explore_example_is_a_variant_of_the_shipped_batch():
    """docs/looks.md's "Exploring a look" picks a card by id: that id is one of explore.yaml's."""
    import re

    from hairgen.config import load_config
    from tests.helpers import CONFIGS, ROOT

    named = set(re.findall(r"explore-([0-9a-f]{10})", (ROOT / "docs" / "looks.md").read_text()))
    ids = {v.id for v in expand(load_config(CONFIGS / "explore.yaml"), "explore.yaml")}
    assert named and named <= ids, (named, sorted(ids)[:3])


def test_head_mesh_is_a_grid_key_or_a_choice_relative_to_the_batch_config(tmp_path,
                                                                          monkeypatch):
    from tests.helpers.batch_fixtures import two_heads

    path = two_heads(tmp_path / "batch")
    cfg = parse_config(path.read_text(), str(path))
    monkeypatch.chdir(tmp_path)  # elsewhere: the heads are found beside the batch config
    variants = expand(cfg, str(path), path.parent)
    assert [v.values for v in variants] == [{"head.mesh": "heads/a.obj"},
                                            {"head.mesh": "heads/b.obj"}]
    assert [v.character.file for v in variants] == ["a.obj", "b.obj"]
    assert [v.character.fit.head.units for v in variants] == ["cm", "mm"]
    # a choice among them, the base config with no head at all; each head read once
    text = path.read_text().split("variants:")[0] + (
        "variants:\n  count: 6\n  random: {head.mesh: {choice: [heads/a.obj, heads/b.obj]}}\n")
    drawn = expand(parse_config(text, str(path)), str(path), path.parent)
    assert {v.values["head.mesh"] for v in drawn} == {"heads/a.obj", "heads/b.obj"}
    same = [v.character for v in drawn if v.values["head.mesh"] == "heads/a.obj"]
    assert len(same) > 1 and all(c is same[0] for c in same)



def test_each_variant_is_conformed_for_its_own_displacement_on_the_head_they_share(tmp_path):
    """The conform and the fitted shell's budget are a variant's own (SPEC §11: the gap is the
    clearance plus its displacement's reach), though its head is read and fitted once: a grid
    over displacement.alpha gives each alpha the lift a build of that variant alone makes."""
    from hairgen.pipeline import fit

    from tests.helpers import CONFIGS

    shutil.copytree(CONFIGS / "heads", tmp_path / "heads")
    text = (CONFIGS / "fitted.yaml").read_text().replace(
        "variants: null",
        "variants:\n  grid: {displacement.alpha: [0.005, 0.03], material.roughness: [0.1, 0.2]}")
    path = write_config(tmp_path, text)
    variants = expand(parse_config(text, str(path)), str(path), tmp_path)
    assert len({id(v.character.fit) for v in variants}) == 1  # one read, one fit
    for v in variants:
        alone = fit(v.config, tmp_path, str(path))
        assert v.character.lift.gap == alone.lift.gap
        assert np.array_equal(v.character.lift.coef, alone.lift.coef)
    gaps = {v.config.displacement.alpha: v.character.lift.gap for v in variants}
    assert gaps[0.03] > gaps[0.005]

def test_a_bad_head_in_a_variant_stops_the_batch_naming_it(tmp_path):
    from tests.helpers.batch_fixtures import two_heads

    path = two_heads(tmp_path)
    (tmp_path / "heads" / "b.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(ConfigError) as caught:
        expand(parse_config(path.read_text(), str(path)), str(path), tmp_path)
    assert str(caught.value) == (f"{path}: variant {{head.mesh: heads/b.obj}}: head.mesh: "
                                 "expected a mesh with faces, found a point cloud")
