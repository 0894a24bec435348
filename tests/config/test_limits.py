"""The size check (SPEC §8, `config/limits.py`): the estimate of a build's peak memory covers the
peaks `hairgen bench --scale` measured, and a refusal is one line with the estimate, the limit
and the key."""

from __future__ import annotations

import re

import pytest

from hairgen.config import Config, estimate_vertices, load_config
from hairgen.config.limits import (BYTES_PER_VERTEX, FIXED_BYTES, admitted_vertices,
                                   estimate_bytes, machine_memory)
from hairgen.errors import ConfigError


# The process tree's peak (summed Pss, sampled every 50 ms: bench's tree_rss_bytes) of cold
# builds of default.yaml at scaled samplings, preview on, uv flow, on the reference machine.
MEASURED = [
    ("fast-simplification", (1024, 256, 512), 787_544_064),
    ("fast-simplification", (2048, 512, 1024), 2_569_562_112),
    ("fast-simplification", (2896, 724, 1448), 4_238_104_576),
    ("fast-simplification", (4096, 1024, 2048), 8_240_918_528),
    ("fast-simplification", (1024, 256, 512), 890_773_504),  # game-ready's LOD chain and bake
    ("pymeshlab", (1024, 256, 512), 1_071_653_888),
    ("pymeshlab", (2048, 512, 1024), 2_810_073_088),
    ("pymeshlab", (4096, 1024, 2048), 10_514_096_128),  # in its decimation, stopped there
    ("none", (1024, 256, 512), 1_400_300_544),
    ("none", (2048, 512, 1024), 3_350_724_608),
    ("none", (4096, 1024, 2048), 13_239_823_360),
    ("fast-simplification", (6636, 1659, 3318), 21_541_862_400),  # the most it admits here
]


@pytest.mark.parametrize("method, sampling, peak", MEASURED,
                         ids=[f"{m}-{s[0]}-{i}" for i, (m, s, _) in enumerate(MEASURED)])
def test_the_estimate_covers_each_measured_peak_with_a_margin(method, sampling, peak):
    cfg = Config.model_validate({"decimate": {"method": method}, "sampling": dict(zip(
        ("segments", "cap_rings", "back_rings"), sampling))})
    assert estimate_bytes(cfg) >= 1.08 * peak


def test_the_estimate_is_the_fixed_part_and_the_method_s_bytes_per_vertex():
    cfg = Config.model_validate({"sampling": {"segments": 8, "cap_rings": 2, "back_rings": 1}})
    assert estimate_vertices(cfg) == 1 + 2 * 8 + 1 * 5
    assert estimate_bytes(cfg) == FIXED_BYTES + 22 * BYTES_PER_VERTEX["fast-simplification"]
    none = cfg.model_copy(update={"decimate": cfg.decimate.model_copy(update={"method": "none"})})
    assert estimate_bytes(none) == FIXED_BYTES + 22 * BYTES_PER_VERTEX["none"]
    assert set(BYTES_PER_VERTEX) == {"fast-simplification", "pymeshlab", "none"}


@pytest.mark.parametrize("memory", [2**30, 23.5 * 2**30, 64 * 2**30])
def test_admitted_vertices_is_the_most_whose_estimate_fits(memory):
    cfg = Config()
    n = admitted_vertices(cfg, int(memory))
    per = BYTES_PER_VERTEX["fast-simplification"]
    assert FIXED_BYTES + n * per <= memory < FIXED_BYTES + (n + 1) * per


def test_the_refusal_is_one_line_with_the_estimate_the_limit_and_the_key(tmp_path):
    memory = machine_memory()
    if memory is None:
        pytest.skip("this platform does not say how much memory it has")
    cfg = Config()
    most = admitted_vertices(cfg, memory)
    segments = 2 * (int((most / 1.5) ** 0.5) // 2 + 1)  # cap_rings = back_rings = segments
    path = tmp_path / "big.yaml"
    path.write_text(f"sampling: {{segments: {segments}, cap_rings: {segments}, "
                    f"back_rings: {segments}}}\nlimits: {{max_vertices: 10000000000}}\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    text = str(info.value)
    big = Config.model_validate({"sampling": {"segments": segments, "cap_rings": segments,
                                              "back_rings": segments}})
    n = estimate_vertices(big)
    assert n > most
    expected = (f"{path}: sampling (line 1): an estimated {n} vertices need "
                f"~{estimate_bytes(big) / 2**30:.1f} GiB at peak, over this machine's "
                f"{memory / 2**30:.1f} GiB: at most {most} here (limits.max_vertices: "
                f"10000000000)")
    assert text == expected and "\n" not in text and len(text) - len(str(path)) < 200


def test_over_max_vertices_names_the_key_the_limit_and_the_estimate(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text("sampling: {segments: 1024, cap_rings: 256, back_rings: 512}\n"
                    "limits: {max_vertices: 500000}\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert re.fullmatch(
        r".*big\.yaml: sampling \(line 1\): expected at most 500000 vertices "
        r"\(limits\.max_vertices\), found an estimated 524801 .*", str(info.value))
