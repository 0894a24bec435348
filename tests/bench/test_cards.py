"""hairgen.bench.cards (`hairgen bench --cards`): the report's shape, the text and the CLI. No
timed assertions: times are only checked to be measured."""

import json

import pytest

from hairgen import bench
from hairgen.cli import main

TINY = """\
name: bench-cards
seed: 5
sampling: {segments: 64, cap_rings: 16, back_rings: 32}
strands: {count: 300, points: 8}
cards: {lods: [40, 20, 10], atlas: {resolution: 256, textures: 8}}
preview: {enabled: false}
export: {formats: [glb]}
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bench-cards")
    (folder / "tiny.yaml").write_text(TINY)
    (folder / "none.yaml").write_text(TINY.replace("cards: {lods: [40, 20, 10], atlas: "
                                                   "{resolution: 256, textures: 8}}\n", ""))
    return folder


def test_the_report_has_every_part_level_and_the_target(tiny):
    messages = []
    report = bench.cards_rates(str(tiny / "tiny.yaml"), repeat=1, progress=messages.append)
    assert set(report["seconds"]) == {"strips", "atlas", "meshes"}
    assert all(s > 0 for s in report["seconds"].values()) and report["peak_mb"] > 0
    assert report["total"] == pytest.approx(sum(report["seconds"].values()), abs=1e-3)
    assert [f["cards"] for f in report["figures"]] == [40, 20, 10]
    assert all(f["vertices"] <= f["budget"] for f in report["figures"])
    assert [t["name"] for t in report["targets"]] == [
        "cards, 3 levels, 256² atlas, 300 strands"]
    assert json.loads(json.dumps(report, allow_nan=False)) == report
    text = bench.format_cards_text(report)
    assert text.startswith("hairgen bench --cards: ") and "strips" in text
    assert any("warm-up" in m for m in messages)


def test_a_config_without_cards_exits_2_in_one_line(tiny, capsys):
    assert main(["bench", "--cards", str(tiny / "none.yaml"), "--repeat", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "has no cards" in err


def test_the_cli_reports_the_cards_as_json(tiny, capsys):
    assert main(["bench", "--cards", str(tiny / "tiny.yaml"), "--repeat", "1", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["levels"] == [40, 20, 10] and report["atlas"] == 256
