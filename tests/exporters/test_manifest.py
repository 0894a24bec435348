"""SPEC §6's manifest.json, recomputed from outside: its config hash from its own config, its
library versions from the installed distributions, its timings against a measured wall time,
and that it is written after every other file of the asset."""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import time

import numpy as np
import pytest

from hairgen.config import parse_config
from hairgen.exporters import manifest as manifest_module
from hairgen.pipeline import build

CONFIG = """\
name: manifest-hair
seed: 4
sampling: {segments: 32, cap_rings: 8, back_rings: 16}
displacement:
  alpha: 0.02
  waves: [{freq: 3.5, amp: 0.3}]
  locks: [{freq: 8, amp: 0.1}]
  noise: {amp: 0.1, octaves: 3}
decimate: {method: fast-simplification, target_faces: 600}
uv: {method: flow, resolution: 256, padding: 2}
export: {formats: [obj, glb, usd]}
preview: {enabled: false}
"""
# SPEC §6: "versions of the libraries used" -- every distribution a stage imports.
LIBRARIES = ["numpy", "numba", "scipy", "pydantic", "PyYAML", "fast-simplification",
             "pymeshlab", "xatlas", "usd-core", "pyrender2", "PyOpenGL", "OpenEXR"]


@pytest.fixture(scope="module")
def observed(tmp_path_factory):
    """One build, timed from outside, with what the asset's parent folder held at the moment
    the manifest was encoded (the manifest observed, not replaced: it still writes the file)."""
    out = tmp_path_factory.mktemp("out")
    seen = []
    encode = manifest_module.encode

    def observing(doc):
        seen.append({
            "published": (out / "manifest-hair").exists(),
            "staging": {p.name: {q.name: q.read_bytes() for q in p.iterdir()}
                        for p in out.iterdir() if p.name != "manifest-hair"},
        })
        return encode(doc)

    cfg = parse_config(CONFIG, "manifest.yaml")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(manifest_module, "encode", observing)
        start = time.perf_counter()
        result = build(cfg, out)
        wall = time.perf_counter() - start
    folder = out / "manifest-hair"
    written = json.loads((folder / "manifest.json").read_text())
    return {"out": out, "folder": folder, "result": result, "manifest": written, "wall": wall,
            "seen": seen}


def test_config_hash_is_the_sha256_of_the_manifests_own_config_as_canonical_json(observed):
    m = observed["manifest"]
    canonical = json.dumps(m["config"], sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    assert m["config_sha256"] == hashlib.sha256(canonical.encode("ascii")).hexdigest()
    assert m["config"]["name"] == "manifest-hair" and m["config"]["seed"] == m["seed"] == 4
    assert m["config"]["decimate"]["target_faces"] == 600  # the resolved config, as given


def test_library_versions_are_the_installed_ones(observed):
    libraries = observed["manifest"]["libraries"]
    assert libraries == {name: importlib.metadata.version(name) for name in LIBRARIES}


def test_timings_fit_inside_the_measured_wall_time(observed):
    m, wall = observed["manifest"], observed["wall"]
    stages = m["stages"]
    assert set(stages) == {"sample", "displace", "weld", "decimate", "uv", "export"}
    # The stages run one after the other inside the build, which the caller timed around it
    # (every value is rounded to 4 decimals: up to 5e-5 each).
    total = sum(stage["seconds"] for stage in stages.values())
    assert 0 < total <= m["seconds"] + 7 * 5e-5 and m["seconds"] <= wall + 5e-5
    assert all(0 <= stage["seconds"] <= m["seconds"] for stage in stages.values())
    assert stages["decimate"]["seconds"] > 0 and stages["export"]["seconds"] > 0


def test_manifest_is_written_after_every_other_file(observed):
    """When the manifest is encoded the other files are already on disk, complete, in a staging
    folder beside the asset folder, which does not exist yet; afterwards the asset folder holds
    exactly those files and the manifest, and no staging folder is left."""
    (moment,) = observed["seen"]
    assert moment["published"] is False
    (staged,) = moment["staging"].values()
    files = observed["result"].files
    assert "manifest.json" not in staged
    assert staged == {name: data for name, data in files.items() if name != "manifest.json"}
    folder = observed["folder"]
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == files
    assert [p.name for p in observed["out"].iterdir()] == ["manifest-hair"]
    listed = observed["manifest"]["files"]
    assert set(listed) == set(staged)
    for name, entry in listed.items():
        assert entry == {"bytes": len(staged[name]),
                         "sha256": hashlib.sha256(staged[name]).hexdigest()}


def test_file_entries_hash_every_file_by_name_on_one_thread_or_two():
    from hairgen.exporters.manifest import THREADED_FROM, file_entries

    rng = np.random.default_rng(3)
    small = {"b.obj": b"v 0 0 0\n", "a.mtl": b"", "c.glb": rng.bytes(1000)}
    big = {**small, "d_normal.png": rng.bytes(THREADED_FROM), "e.usda": rng.bytes(5000)}
    for files in (small, big):  # below and above the size hashed on two threads
        entries = file_entries(files)
        assert list(entries) == sorted(files)
        assert entries == {name: {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
                           for name, data in files.items()}
