"""`hairgen batch` on the local pool (SPEC §9): every output, failures, resume, Ctrl-C, a kill."""

from __future__ import annotations

import csv
import hashlib
import html
import io
import json
import re
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image, ImageOps

import hairgen
from hairgen.batch import build_batch, expand, page, sheet
from hairgen.cli import main
from hairgen.config import load_config, resolved_dict
from hairgen.errors import OutputFolderError
from tests.helpers.batch_fixtures import (GRID, SIX, asset_hashes, batch_doc, complete_folders,
                                          env, interruptible, processes_marked,
                                          temporary_folders, wait_for, write_config)

ASSET_SUFFIXES = (".obj", ".mtl", ".glb", ".usda", "_payload.usdc", "_geo.usdc", "_mtl.usdc")


def test_each_variant_is_a_complete_asset_folder_named_by_its_id(grid_batch):
    path, batch_dir = grid_batch
    variants = expand(load_config(path))
    assert len(variants) == 4
    assert [p.name for p in complete_folders(batch_dir)] == sorted(v.name for v in variants)
    for v in variants:
        folder = batch_dir / v.name
        names = sorted(p.name for p in folder.iterdir())
        assert names == sorted([f"{v.name}{s}" for s in ASSET_SUFFIXES]
                               + ["manifest.json", "preview.png"])
        manifest = json.loads((folder / "manifest.json").read_text())
        assert manifest["config"] == resolved_dict(v.config)
        assert manifest["seed"] == v.seed
        assert f"o {v.name}\n" in (folder / f"{v.name}.obj").read_text()
    assert temporary_folders(batch_dir) == []


def test_a_variant_is_the_build_of_its_resolved_config_in_batch_json(grid_batch, tmp_path):
    """The loop from the review to one asset: batch.json's config builds the same bytes (with
    its preview, which the USD names as its thumbnail)."""
    _, batch_dir = grid_batch
    record = batch_doc(batch_dir)["variants"][2]
    result = hairgen.build(record["config"], tmp_path)
    for name in (f"{record['name']}{s}" for s in ASSET_SUFFIXES):
        assert (result.folder / name).read_bytes() == (batch_dir / record["name"] / name)\
            .read_bytes(), name


def test_each_card_of_the_review_page_has_the_command_that_writes_its_config(grid_batch,
                                                                             capsys):
    """A built or reused variant's card: `hairgen config <out>/<name>/<folder> > my-look.yaml`
    with --out as the batch was given it, which runs where the batch ran; a failed one: none."""
    _, batch_dir = grid_batch
    text = (batch_dir / "index.html").read_text()
    for r in batch_doc(batch_dir)["variants"]:
        line = f"hairgen config {batch_dir / r['name']} > my-look.yaml"
        assert text.count(html.escape(line)) == 1
        assert main(["config", str(batch_dir / r["name"])]) == 0
        assert yaml.safe_load(capsys.readouterr().out)["name"] == r["name"]
    record = {"id": "a1", "name": "fam-a1", "seed": 1, "values": {}, "status": "reused",
              "error": None, "seconds": 1.0, "faces": 10, "files": {}}
    failed = dict(record, id="b2", name="fam-b2", status="failed", error="boom", faces=None)
    text = page.index_html("fam", [], [record, failed], "out/fam").decode()
    assert text.count("hairgen config ") == 1
    assert "hairgen config out/fam/fam-a1 &gt; my-look.yaml</code>" in text
    assert page.config_line("my out/fam", "fam-a1") == (
        "hairgen config 'my out/fam/fam-a1' > my-look.yaml")


def test_batch_json_and_csv_list_every_variant_in_batch_order(grid_batch):
    path, batch_dir = grid_batch
    variants = expand(load_config(path))
    doc = batch_doc(batch_dir)
    keys = ["shape.height", "displacement.waves[0].freq"]
    assert doc["name"] == "fam" and doc["keys"] == keys and doc["seed"] == 9
    assert doc["counts"] == {"variants": 4, "built": 4, "reused": 0, "failed": 0}
    assert [r["id"] for r in doc["variants"]] == [v.id for v in variants]
    for v, r in zip(variants, doc["variants"]):
        assert (r["seed"], r["values"], r["status"], r["error"]) == (v.seed, v.values, "built",
                                                                     None)
        assert r["config"] == resolved_dict(v.config)
        manifest = json.loads((batch_dir / v.name / "manifest.json").read_text())
        assert r["faces"] == manifest["stages"]["uv"]["mesh"]["faces"]
        assert r["seconds"] == manifest["seconds"]
        for name, entry in r["files"].items():
            data = (batch_dir / v.name / name).read_bytes()
            assert entry == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
        assert set(r["files"]) == {p.name for p in (batch_dir / v.name).iterdir()} - {
            "manifest.json"}

    rows = list(csv.DictReader(io.StringIO((batch_dir / "batch.csv").read_text())))
    assert [row["id"] for row in rows] == [v.id for v in variants]
    for v, row, r in zip(variants, rows, doc["variants"]):
        assert float(row["shape.height"]) == v.values["shape.height"]
        assert float(row["displacement.waves[0].freq"]) == v.values["displacement.waves[0].freq"]
        assert (int(row["seed"]), row["status"], row["error"]) == (v.seed, "built", "")
        assert int(row["faces"]) == r["faces"]
        assert row["sha256:glb"] == r["files"][f"{v.name}.glb"]["sha256"]
        assert row["sha256:preview.png"] == r["files"]["preview.png"]["sha256"]


def test_the_contact_sheet_holds_every_preview_with_its_label(grid_batch):
    _, batch_dir = grid_batch
    doc = batch_doc(batch_dir)
    image = Image.open(batch_dir / "contact_sheet.png").convert("RGB")
    cols = 2
    tile = sheet.TILE
    assert image.width == sheet.GAP + cols * (tile + sheet.GAP)
    lines = 1 + len(doc["keys"])
    font = tile // 16
    cell_h = tile + sheet.GAP + (font + 3) * lines
    for i, r in enumerate(doc["variants"]):
        x = sheet.GAP + (i % cols) * (tile + sheet.GAP)
        y = sheet.GAP + (i // cols) * (cell_h + sheet.GAP)
        preview = Image.open(batch_dir / r["name"] / "preview.png").convert("RGB")
        expected = ImageOps.contain(preview, (tile, tile), Image.Resampling.LANCZOS)
        assert image.crop((x, y, x + tile, y + tile)).tobytes() == expected.tobytes()
        label = image.crop((x, y + tile, x + tile, y + cell_h))
        assert (np.asarray(label) != sheet.BACKGROUND).any()  # the text is drawn
    assert sheet.labels(doc["variants"][0], doc["keys"]) == [
        doc["variants"][0]["id"], "shape.height=0.2", "waves[0].freq=2"]


def test_a_sheet_with_strands_shows_each_variants_strands_beside_its_shell(strands_batch):
    doc = batch_doc(strands_batch)
    image = Image.open(strands_batch / "contact_sheet.png").convert("RGB")
    tile, gap = sheet.TILE, sheet.GAP
    cell_w = 2 * tile + gap  # a shell's tile, then a strands' one
    assert image.width == gap + 2 * (cell_w + gap)
    pixels = np.asarray(image)
    for i, r in enumerate(doc["variants"]):
        x = gap + i * (cell_w + gap)
        for j, picture in enumerate(sheet.pictures(doc["variants"])):
            crop = image.crop((x + j * (tile + gap), gap, x + j * (tile + gap) + tile, gap + tile))
            if picture in r["files"]:
                shown = Image.open(strands_batch / r["name"] / picture).convert("RGB")
                expected = ImageOps.contain(shown, (tile, tile), Image.Resampling.LANCZOS)
                assert crop.tobytes() == expected.tobytes()
            else:  # the variant growing none: an empty frame where its strands would be
                assert (j, r["values"]["strands.count"]) == (1, 0)
                inner = pixels[gap + 4:gap + tile // 2 - 20, x + j * (tile + gap) + 4:
                               x + j * (tile + gap) + tile - 4]
                assert (inner == sheet.BACKGROUND).all()
    assert sheet.pictures(doc["variants"]) == ("preview.png", "preview_strands.png")
    assert sum("preview_strands.png" in r["files"] for r in doc["variants"]) == 1


def test_a_long_batch_continues_on_further_sheets():
    assert sheet.sheet_names(1) == sheet.sheet_names(100) == ["contact_sheet.png"]
    assert sheet.sheet_names(101) == ["contact_sheet.png", "contact_sheet-2.png"]
    assert sheet.sheet_names(250) == ["contact_sheet.png", "contact_sheet-2.png",
                                      "contact_sheet-3.png"]


def test_twenty_random_variants_are_built_with_distinct_ids(random_batch):
    path, batch_dir = random_batch
    doc = batch_doc(batch_dir)
    assert doc["counts"] == {"variants": 20, "built": 20, "reused": 0, "failed": 0}
    assert len({r["id"] for r in doc["variants"]}) == 20
    assert len(complete_folders(batch_dir)) == 20
    for r in doc["variants"]:
        assert 0.0 <= r["values"]["displacement.noise.amp"] <= 0.3
        assert r["config"]["displacement"]["noise"]["amp"] == r["values"]["displacement.noise.amp"]
    glbs = {r["files"][f"{r['name']}.glb"]["sha256"] for r in doc["variants"]}
    assert len(glbs) == 20  # every draw is its own asset


@pytest.mark.slow
def test_a_rerun_reuses_complete_variants_and_force_rebuilds(tmp_path):
    path = write_config(tmp_path, GRID)
    out = tmp_path / "out"
    assert main(["batch", str(path), "--out", str(out), "--workers", "1", "--quiet",
                 "--no-preview"]) == 0
    batch_dir = out / "fam"
    first = asset_hashes(batch_dir)
    stamps = {p.name: (p / "manifest.json").stat().st_mtime_ns for p in complete_folders(batch_dir)}
    records = hairgen.build_batch(path, out, workers=1, preview=False)
    assert [r["status"] for r in records] == ["reused"] * 4
    assert {p.name: (p / "manifest.json").stat().st_mtime_ns
            for p in complete_folders(batch_dir)} == stamps
    # a folder that is not complete for the same config is built again
    victim = complete_folders(batch_dir)[1]
    (victim / f"{victim.name}.glb").write_bytes(b"truncated")
    records = hairgen.build_batch(path, out, workers=1, preview=False)
    assert sorted(r["status"] for r in records) == ["built", "reused", "reused", "reused"]
    assert asset_hashes(batch_dir) == first
    records = hairgen.build_batch(path, out, workers=2, force=True, preview=False)
    assert [r["status"] for r in records] == ["built"] * 4
    assert asset_hashes(batch_dir) == first


def test_a_failing_variant_is_recorded_and_the_others_finish(failing_batch):
    code, err, batch_dir = failing_batch
    assert code == 1
    doc = batch_doc(batch_dir)
    failed = [r for r in doc["variants"] if r["status"] == "failed"]
    built = [r for r in doc["variants"] if r["status"] == "built"]
    assert [r["values"]["uv.method"] for r in failed] == ["xatlas", "xatlas"]
    assert [r["values"]["uv.method"] for r in built] == ["flow", "flow"]
    for r in failed:
        assert r["error"].startswith("uv: xatlas crashed") and "\n" not in r["error"]
        assert r["files"] == {} and r["faces"] is None
        assert not (batch_dir / r["name"]).exists()
        assert f"hairgen: variant {r['id']} failed: {r['error']}" in err
    assert len(err) == 2
    assert doc["counts"] == {"variants": 4, "built": 2, "reused": 0, "failed": 2}
    assert temporary_folders(batch_dir) == []


def test_an_invalid_variant_exits_2_before_anything_is_written(tmp_path, capsys):
    path = write_config(tmp_path, GRID.replace("[0.2, 0.35]", "[0.2, -1]"))
    assert main(["batch", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == (f"hairgen: {path}: variant {{shape.height: -1, displacement.waves[0].freq: 2}}"
                   ": shape.height: expected a number > 0 and <= 1000, found -1\n")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("under", ["", "sub"])
def test_out_naming_a_file_exits_2_before_any_variant(under, tmp_path, capsys):
    path = write_config(tmp_path, GRID)
    blocker = tmp_path / "out.txt"
    blocker.write_text("")
    out = blocker / under if under else blocker
    assert main(["batch", str(path), "--out", str(out)]) == 2
    which = f"its parent {blocker} " if under else ""
    assert capsys.readouterr().err == f"hairgen: --out {out}: {which}is a file, expected a folder\n"
    with pytest.raises(OutputFolderError, match=f"^{re.escape(f'out {out}: {which}is a file')}"):
        build_batch(load_config(path), out)
    assert blocker.read_text() == ""


def test_dry_run_lists_the_variants_and_builds_nothing(tmp_path, capsys):
    path = write_config(tmp_path, GRID)
    assert main(["batch", str(path), "--out", str(tmp_path / "out"), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    variants = expand(load_config(path))
    assert lines[0].split() == ["id", "seed", "shape.height", "displacement.waves[0].freq",
                                "status"]
    for v, line in zip(variants, lines[1:]):
        assert line.split() == [v.id, str(v.seed), f"{v.values['shape.height']:g}",
                                f"{v.values['displacement.waves[0].freq']:g}", "to", "build"]
    assert lines[-1] == "4 variants, 4 to build (dry run: nothing built)"
    assert not (tmp_path / "out").exists()


def _start_batch(path: Path, out: Path, mark: str, hold: Path, workers: int = 1
                 ) -> subprocess.Popen:
    """The batch, whose first variant to start decimating waits there while `hold` is there to
    take (hairgen/hold.py), so that a variant is mid-way whenever the test stops the batch."""
    hold.touch()
    return subprocess.Popen([sys.executable, "-m", "hairgen", "batch", str(path), "--out",
                             str(out), "--workers", str(workers), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env(HAIRGEN_TEST_MARK=mark, HAIRGEN_HOLD=f"decimate:{hold}"),
                            preexec_fn=interruptible)


def _held_batch(tmp_path: Path, complete: int):
    """SIX's batch on 2 workers, once one variant is held mid-way and `complete` are built:
    (the running batch, the config's path, the output root, the batch folder, its mark)."""
    path = write_config(tmp_path, SIX)
    out = tmp_path / "out"
    mark = uuid.uuid4().hex
    batch = _start_batch(path, out, mark, tmp_path / "hold", workers=2)
    batch_dir = out / "fam"
    wait_for(lambda: (tmp_path / "hold.held").exists() and batch_dir.is_dir()
             and len(complete_folders(batch_dir)) >= complete, 240,
             f"a variant held and {complete} built")
    return batch, path, out, batch_dir, mark


@pytest.mark.subprocess
def test_ctrl_c_exits_130_keeping_complete_variants_and_a_rerun_resumes(tmp_path):
    batch, path, out, batch_dir, mark = _held_batch(tmp_path, 1)
    sent = time.monotonic()
    batch.send_signal(signal.SIGINT)
    _, err = batch.communicate(timeout=30)
    stopped = time.monotonic() - sent
    assert batch.returncode == 130, err
    print(f"Ctrl-C to exit: {stopped:.2f} s")
    wait_for(lambda: processes_marked(mark) == [], 10, "the workers to be gone")
    done = complete_folders(batch_dir)
    assert 1 <= len(done) < 6
    assert err.strip().splitlines()[-1] == (
        f"hairgen: interrupted: {len(done)} of 6 variants done; rerun to resume")
    assert temporary_folders(batch_dir) == []
    assert not (batch_dir / "batch.json").exists()
    for folder in done:
        manifest = json.loads((folder / "manifest.json").read_text())
        for name, entry in manifest["files"].items():
            assert hashlib.sha256((folder / name).read_bytes()).hexdigest() == entry["sha256"]
    records = hairgen.build_batch(path, out, workers=2)
    statuses = {r["name"]: r["status"] for r in records}
    assert sorted(n for n, s in statuses.items() if s == "reused") == [f.name for f in done]
    assert list(statuses.values()).count("built") == 6 - len(done)


@pytest.mark.subprocess
def test_a_batch_killed_mid_way_loses_nothing_complete_and_resumes(tmp_path):
    batch, path, out, batch_dir, mark = _held_batch(tmp_path, 2)
    batch.kill()  # SIGKILL: no clean-up of its own
    batch.wait(timeout=10)
    wait_for(lambda: processes_marked(mark) == [], 10, "the workers to die with the batch")
    done = [f.name for f in complete_folders(batch_dir)]
    records = hairgen.build_batch(path, out, workers=2)
    assert sorted(r["name"] for r in records if r["status"] == "reused") == done
    assert temporary_folders(batch_dir) == []  # a killed worker's staging folder is gone
    resumed = asset_hashes(batch_dir)
    fresh = tmp_path / "fresh"
    hairgen.build_batch(path, fresh, workers=2)
    assert resumed == asset_hashes(fresh / "fam")


@pytest.mark.slow
def test_the_python_api_takes_a_parsed_dict_and_returns_the_records(tmp_path):
    records = hairgen.build_batch(yaml.safe_load(GRID), tmp_path, workers=1, preview=False)
    assert [r["status"] for r in records] == ["built"] * 4
    assert [r["values"] for r in records] == [v.values for v in expand(
        hairgen.load_config(write_config(tmp_path, GRID)))]
    assert (tmp_path / "fam" / "index.html").exists()


def test_a_build_on_one_core_writes_the_same_files(tmp_path, monkeypatch):
    """A batch worker builds with cores=1 (decimation's two parts one after the other): the
    files are those of a build on every core, which splits the decimation across two."""
    from hairgen.decimate import two_cores
    from hairgen.pipeline import build

    monkeypatch.setattr(two_cores, "FROM_FACES", 500)  # the small grid takes the two-core path
    forked = []
    split = two_cores.decimate_in_parts

    def spy(*args):
        dec, helper, dropped = split(*args)
        forked.append(helper.child is not None)
        return dec, helper, dropped

    monkeypatch.setattr(two_cores, "decimate_in_parts", spy)
    cfg = expand(hairgen.load_config(write_config(tmp_path, GRID)))[0].config
    both = build(cfg, tmp_path / "all", preview=False)
    one = build(cfg, tmp_path / "one", preview=False, cores=1)
    assert forked == [True, False]
    assert both.manifest["decimate"] == one.manifest["decimate"]
    for name in (f"{cfg.name}{s}" for s in ASSET_SUFFIXES):
        assert (both.folder / name).read_bytes() == (one.folder / name).read_bytes(), name


def test_the_public_function_is_build_batch_and_the_package_stays_a_package():
    """`hairgen.build_batch` is the batch function whether or not a module of the package
    `hairgen.batch` was imported; `dir(hairgen)` lists the public API."""
    import hairgen.batch.local  # noqa: F401  (binds the package as `hairgen.batch`)

    assert hairgen.build_batch is hairgen.batch.build_batch
    assert not callable(hairgen.batch)
    assert {"build", "build_batch", "load_config", "Mesh"} <= set(dir(hairgen))


@pytest.mark.subprocess
def test_a_batch_dresses_two_heads(tmp_path, monkeypatch):
    import hairgen.pipeline

    from tests.helpers.batch_fixtures import two_heads

    path = two_heads(tmp_path / "batch")
    out = tmp_path / "out"
    read, real = [], hairgen.pipeline.read_character

    def reading(cfg, folder, source="config"):  # the real read, counted
        read.append(cfg.head.mesh)
        return real(cfg, folder, source)

    monkeypatch.setattr(hairgen.pipeline, "read_character", reading)
    assert main(["batch", str(path), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    assert sorted(read) == ["heads/a.obj", "heads/b.obj"]  # each head read once a batch
    folders = complete_folders(out / "dressed")
    heads = {}
    for folder in folders:
        manifest = json.loads((folder / "manifest.json").read_text())
        heads[manifest["config"]["head"]["mesh"]] = manifest["head"]
        assert (folder / "preview.png").exists()
    assert sorted(heads) == ["heads/a.obj", "heads/b.obj"]
    assert (heads["heads/a.obj"]["units"], heads["heads/b.obj"]["units"]) == ("cm", "mm")
    for mesh, section in heads.items():
        assert section["sha256"] == hashlib.sha256((path.parent / mesh).read_bytes()).hexdigest()
    # a rerun reuses both; a head file changed under its path is built again
    assert main(["batch", str(path), "--out", str(out), "--quiet"]) == 0
    assert [r["status"] for r in batch_doc(out / "dressed")["variants"]] == ["reused"] * 2
    from tests.helpers.heads import bust, write_head

    write_head(path.parent / "heads" / "b.obj", bust(ears=0.01), "+y", "+z", 0.001)
    assert main(["batch", str(path), "--out", str(out), "--quiet"]) == 0
    assert [r["status"] for r in batch_doc(out / "dressed")["variants"]] == ["reused", "built"]
