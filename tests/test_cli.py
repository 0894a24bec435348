"""SPEC §9: the command line's exit codes, its one-line errors and its all-or-nothing folders."""

import hashlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from hairgen import cli
from hairgen.cli.build import COLD_NOTICE

HEAD_A = Path(__file__).resolve().parents[1] / "configs" / "heads" / "head-a.obj"

SMALL = """\
name: cli-hair
seed: 11
sampling: {segments: 16, cap_rings: 4, back_rings: 6}
displacement:
  alpha: 0.02
  waves: [{freq: 3, amp: 0.2}]
  locks: [{freq: 4, amp: 0.1}]
  noise: {amp: 0.1, octaves: 2}
decimate: {method: none}
uv: {method: none}
export: {formats: [obj]}
preview: {enabled: false}
"""


FLOW = SMALL.replace("decimate: {method: none}", "decimate: {method: fast-simplification, "
                     "target_faces: 150}").replace("uv: {method: none}", "uv: {method: flow}")


@pytest.fixture
def small_yaml(tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    return path


def _run(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_help_runs_as_a_module_and_entry_point():
    done = subprocess.run([sys.executable, "-m", "hairgen", "--help"], capture_output=True,
                          text=True, check=False)
    assert done.returncode == 0 and "build" in done.stdout and done.stderr == ""


@pytest.mark.subprocess
def test_build_writes_a_complete_folder(small_yaml, tmp_path, capsys):
    out = tmp_path / "out"
    code, stdout, stderr = _run(["build", small_yaml, "--out", out], capsys)
    assert code == 0, stderr
    folder = out / "cli-hair"
    assert sorted(p.name for p in folder.iterdir()) == ["cli-hair.mtl", "cli-hair.obj",
                                                        "manifest.json"]
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["name"] == "cli-hair" and manifest["seed"] == 11
    assert set(manifest["files"]) == {"cli-hair.obj", "cli-hair.mtl"}
    # not a terminal: no progress (on a cold kernel cache, the one line that says so)
    assert stderr in ("", COLD_NOTICE + "\n")
    assert [p.name for p in out.iterdir()] == ["cli-hair"]  # no staging folder left


def test_quiet_prints_nothing(small_yaml, tmp_path, capsys):
    code, stdout, stderr = _run(["build", small_yaml, "--out", tmp_path, "--quiet"], capsys)
    assert (code, stdout, stderr) == (0, "", "")


def test_set_and_seed_override(small_yaml, tmp_path, capsys):
    code, _, err = _run(["build", small_yaml, "--out", tmp_path, "--set", "name=other",
                         "--seed", "5"], capsys)
    assert code == 0, err
    manifest = json.loads((tmp_path / "other" / "manifest.json").read_text())
    assert manifest["seed"] == 5 and manifest["config"]["name"] == "other"


def test_bad_config_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(SMALL.replace("segments: 16", "segments: 15"))
    out = tmp_path / "out"
    code, stdout, stderr = _run(["build", bad, "--out", out], capsys)
    assert code == 2
    assert len(stderr.strip().splitlines()) == 1 and "sampling.segments" in stderr
    assert "Traceback" not in stderr and not out.exists()


# SPEC §13's bad cards: (the config's strands and cards, the key the one line names)
BAD_CARDS = {
    "no_strands": ("cards: {lods: [10, 5]}\n", "cards"),
    "more_cards_than_strands": ("strands: {count: 20, points: 4}\ncards: {lods: [30, 5]}\n",
                                "cards.lods"),
    "levels_not_descending": ("strands: {count: 20, points: 4}\ncards: {lods: [5, 10]}\n",
                              "cards.lods"),
    "cutoff_one": ("strands: {count: 20, points: 4}\ncards: {lods: [10, 5], alpha: {cutoff: 1.0}}"
                   "\n", "cards.alpha.cutoff"),
    "atlas_too_small": ("strands: {count: 20, points: 4}\ncards: {lods: [10, 5], atlas: "
                        "{resolution: 256, textures: 512}}\n", "cards.atlas"),
}


@pytest.mark.parametrize("case", BAD_CARDS)
@pytest.mark.parametrize("how", ["file", "set"])
def test_bad_cards_exit_2_with_one_line_naming_the_key_and_write_nothing(case, how, tmp_path,
                                                                           capsys):
    """Written in the file or given with --set, each bad cards config exits 2 before building,
    with one line naming its key, and leaves the out folder empty."""
    text, key = BAD_CARDS[case]
    out = tmp_path / "out"
    out.mkdir()
    if how == "file":
        path = tmp_path / "bad.yaml"
        path.write_text(SMALL + text)
        argv = ["build", path, "--out", out]
    else:
        import yaml

        path = tmp_path / "small.yaml"
        path.write_text(SMALL)
        sets = [f"{k}={json.dumps(v)}" for k, v in yaml.safe_load(text).items()]
        argv = ["build", path, "--out", out, *(a for s in sets for a in ("--set", s))]
    code, stdout, stderr = _run(argv, capsys)
    assert code == 2 and stdout == ""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    source = path if how == "file" else "--set"
    message = lines[0].removeprefix(f"hairgen: {source}: ")
    assert message.startswith((f"{key} ", f"{key}:")), stderr
    assert len(message) <= 200, message  # the key, value, limit and hint, past the file's name
    assert list(out.iterdir()) == []


def test_usage_error_exits_2(capsys):
    code, _, err = _run(["build"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1


def test_validate_and_schema(small_yaml, capsys):
    code, out, _ = _run(["validate", small_yaml], capsys)
    assert code == 0 and "valid" in out
    code, out, _ = _run(["schema"], capsys)
    schema = json.loads(out)
    assert code == 0 and "sampling" in schema["properties"]


def test_validate_refuses_a_bad_config_with_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("sampling:\n  segments: 9\n")
    code, out, err = _run(["validate", bad], capsys)
    assert (code, out) == (2, "")
    assert err == (f"hairgen: {bad}: sampling.segments (line 2): expected an even integer >= 8, "
                   "found 9\n")


@pytest.mark.subprocess
def test_builds_in_fresh_processes_are_byte_identical(tmp_path):
    """SPEC §6: the same config gives the same OBJ, GLB and USDA bytes in any process, whatever
    its hash seed or numba's thread count; `--no-preview` writes no preview.png although the
    config enables it, and the output root defaults to ./out."""
    config = tmp_path / "flow.yaml"
    config.write_text(FLOW.replace("formats: [obj]", "formats: [obj, glb, usd]")
                      .replace("preview: {enabled: false}", "preview: {enabled: true}"))
    digests = []
    for run, env in enumerate(({"PYTHONHASHSEED": "1", "NUMBA_NUM_THREADS": "1"},
                               {"PYTHONHASHSEED": "2", "NUMBA_NUM_THREADS": "2"})):
        here = tmp_path / f"run{run}"
        here.mkdir()
        subprocess.run([sys.executable, "-m", "hairgen", "build", str(config), "--no-preview",
                        "-q"], cwd=here, env=dict(os.environ, **env), check=True, timeout=300)
        folder = here / "out" / "cli-hair"
        assert sorted(p.name for p in folder.iterdir()) == [
            "cli-hair.glb", "cli-hair.mtl", "cli-hair.obj", "cli-hair.usda",
            "cli-hair_geo.usdc", "cli-hair_mtl.usdc", "cli-hair_payload.usdc", "manifest.json"]
        digests.append({p.name: hashlib.sha256(p.read_bytes()).hexdigest()
                        for p in folder.iterdir() if p.name != "manifest.json"})
    assert digests[0] == digests[1]


@pytest.mark.subprocess
def test_quiet_shows_nothing_on_a_terminal(small_yaml, tmp_path):
    assert _on_a_terminal(["build", str(small_yaml), "--out", str(tmp_path), "--quiet"]) == \
        (0, "")


@pytest.mark.parametrize("under", ["", "sub"])
def test_out_naming_a_file_exits_2_up_front_and_leaves_nothing(under, small_yaml, tmp_path,
                                                                capsys, monkeypatch):
    from hairgen import pipeline

    def no_build(*args, **kwargs):  # the check comes before the build's work
        raise AssertionError("the build ran")

    monkeypatch.setattr(pipeline, "make", no_build)
    blocker = tmp_path / "file-not-dir"
    blocker.write_text("")
    out = blocker / under if under else blocker
    code, _, err = _run(["build", small_yaml, "--out", out], capsys)
    which = f"its parent {blocker} " if under else ""
    assert (code, err) == (2, f"hairgen: --out {out}: {which}is a file, expected a folder\n")
    assert blocker.read_text() == "" and sorted(p.name for p in tmp_path.iterdir()) == \
        ["file-not-dir", "small.yaml"]


def test_the_python_api_refuses_a_file_as_out_before_building(small_yaml, tmp_path):
    import hairgen
    from hairgen.errors import OutputFolderError

    blocker = tmp_path / "out.txt"
    blocker.write_text("")
    with pytest.raises(OutputFolderError, match="^out .*out.txt: is a file, expected a folder$"):
        hairgen.build(small_yaml, blocker)


def test_rebuild_is_byte_identical(small_yaml, tmp_path, capsys):
    for sub in ("a", "b"):
        assert _run(["build", small_yaml, "--out", tmp_path / sub, "-q"], capsys)[0] == 0
    for name in ("cli-hair.obj", "cli-hair.mtl"):
        assert (tmp_path / "a/cli-hair" / name).read_bytes() == \
            (tmp_path / "b/cli-hair" / name).read_bytes()
    ma = json.loads((tmp_path / "a/cli-hair/manifest.json").read_text())
    mb = json.loads((tmp_path / "b/cli-hair/manifest.json").read_text())
    assert ma["files"] == mb["files"] and ma["config_sha256"] == mb["config_sha256"]


def _on_a_terminal(argv) -> tuple[int, str]:
    """(exit status, what stderr showed) of `python -m hairgen *argv` with stderr a terminal."""
    import pty

    leader, follower = pty.openpty()
    done = subprocess.run([sys.executable, "-m", "hairgen", *argv], stderr=follower,
                          stdout=subprocess.DEVNULL, timeout=120, check=False)
    os.close(follower)
    shown = b""
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # EIO: the terminal's other end is closed and drained
            break
        if not chunk:
            break
        shown += chunk
    os.close(leader)
    return done.returncode, shown.decode()


@pytest.mark.subprocess
def test_progress_is_shown_on_a_terminal(small_yaml, tmp_path):
    code, text = _on_a_terminal(["build", str(small_yaml), "--out", str(tmp_path)])
    assert code == 0
    for stage in ("sample", "displace", "weld", "export"):
        assert re.search(rf"{stage}\s+\d+\.\d{{3}} s", text), text


@pytest.mark.subprocess
def test_the_command_line_builds_without_scipy_sparse_or_pxr(tmp_path):
    """The process `hairgen build` runs in loads no scipy.sparse (the flow UV needs none) and
    no pxr (the USD interface is hairgen's own text, its crate layers are written by the USD
    worker, a child of its own)."""
    config = tmp_path / "flow.yaml"
    config.write_text(FLOW.replace("formats: [obj]", "formats: [obj, glb, usd]"))
    probe = ("import sys\nfrom hairgen import cli\n"
             f"code = cli.main(['build', {str(config)!r}, '--out', {str(tmp_path)!r}, '-q'], "
             "own_process=True)\n"
             "print(code, sorted(m for m in ('scipy.sparse', 'pxr') if m in sys.modules))\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["0 []"], done.stdout + done.stderr
    assert sorted(p.name for p in (tmp_path / "cli-hair").iterdir()) == [
        "cli-hair.glb", "cli-hair.mtl", "cli-hair.obj", "cli-hair.usda", "cli-hair_geo.usdc",
        "cli-hair_mtl.usdc", "cli-hair_payload.usdc", "manifest.json"]


@pytest.mark.subprocess
def test_the_command_line_starts_the_preview_worker_before_the_config(tmp_path):
    """`hairgen build` starts its preview worker as soon as its command line is parsed (its
    pyrender import then overlaps the config's load and numba's import: the `preview worker`
    mark comes before the `config` one) and tells it the config's size; --no-preview (or an
    abbreviation argparse takes for it) and the other commands start none, and a bad config
    exits 2 with nothing written."""
    def first(*argv):
        return cli.first_preview_worker(cli.parser().parse_args(list(argv)))

    assert first("build", "a.yaml", "--no-preview") is None
    assert first("build", "a.yaml", "--no-prev") is None
    assert first("validate", "a.yaml") is None
    worker = first("build", "a.yaml")
    try:
        assert worker is not None and worker.alive()
    finally:
        worker.close()
    config = tmp_path / "small.yaml"
    config.write_text(SMALL.replace("preview: {enabled: false}",
                                    "preview: {width: 72, height: 40, head: false}"))
    marks = tmp_path / "marks.tsv"
    env = {**os.environ, "HAIRGEN_SERVE": "0", "HAIRGEN_BENCH_MARKS": str(marks)}
    done = subprocess.run([sys.executable, "-m", "hairgen", "build", str(config), "--out",
                           str(tmp_path / "out"), "-q"], capture_output=True, text=True,
                          timeout=300, env=env, check=False)
    assert done.returncode == 0, done.stderr
    from PIL import Image

    from hairgen import marks as marks_file

    order = [name for name, _, _ in marks_file.read(marks)]
    assert order.index("preview worker") < order.index("config")
    folder = tmp_path / "out" / "cli-hair"
    assert json.loads((folder / "manifest.json").read_text())["preview"]["status"] == "written"
    assert Image.open(folder / "preview.png").size == (72, 40)
    bad = tmp_path / "bad.yaml"
    bad.write_text(SMALL.replace("seed: 11", "seed: eleven"))
    done = subprocess.run([sys.executable, "-m", "hairgen", "build", str(bad), "--out",
                           str(tmp_path / "bad")], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "HAIRGEN_SERVE": "0"}, check=False)
    assert done.returncode == 2 and len(done.stderr.splitlines()) == 1, done.stderr
    assert not (tmp_path / "bad").exists()


def test_a_config_file_with_a_nul_byte_exits_2_with_one_line(tmp_path, capsys):
    path = tmp_path / "nul.yaml"
    path.write_bytes(b"name: x\x00y\n")
    assert cli.main(["build", str(path), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (f"hairgen: {path}: line 1: expected YAML text, found the "
                                       "control character U+0000\n")
    assert not (tmp_path / "out").exists()


def test_seed_option_changes_the_geometry(small_yaml, tmp_path, capsys):
    """SPEC §9 `--seed N` replaces the config's seed: another seed, other noise and other
    vertex positions; the config's own seed given again changes nothing."""
    def positions(sub, *seed):
        assert _run(["build", small_yaml, "--out", tmp_path / sub, "-q", *seed], capsys)[0] == 0
        folder = tmp_path / sub / "cli-hair"
        lines = (folder / "cli-hair.obj").read_text().splitlines()
        manifest = json.loads((folder / "manifest.json").read_text())
        return [line for line in lines if line.startswith("v ")], manifest["seed"]

    own, seed = positions("own")
    same, same_seed = positions("same", "--seed", "11")
    other, other_seed = positions("other", "--seed", "12")
    assert (seed, same_seed, other_seed) == (11, 11, 12)
    assert same == own
    assert len(other) == len(own)
    assert sum(a != b for a, b in zip(own, other)) > 0.9 * len(own)


BATCH = SMALL + """\
variants:
  grid:
    shape.height: [0.2, 0.35]
    displacement.waves[0].freq: [2.0, 4.5]
"""

DRAWS = """\
  count: 3
  random:
    displacement.noise.amp: {uniform: [0.0, 0.3]}
"""


@pytest.mark.parametrize("text, extra, code, out, err", [
    pytest.param(BATCH, [], 0, "valid: a batch of 4 variants", "", id="grid"),
    pytest.param(BATCH.replace("[0.2, 0.35]", "[0.2, 0.35, 0.5]") + DRAWS, [], 0,
                 "valid: a batch of 18 variants", "", id="grid-and-draws"),
    pytest.param(BATCH.replace("[0.2, 0.35]", "[0.2]").replace("[2.0, 4.5]", "[2.0]"), [], 0,
                 "valid: a batch of 1 variant", "", id="one-variant"),
    pytest.param(BATCH, ["--set", "variants=null"], 0, "valid (cli-hair)", "",
                 id="variants-set-null"),
    pytest.param(BATCH.replace("[0.2, 0.35]", "[0.2, -0.35]").replace("[2.0, 4.5]", "[2.0]"),
                 [], 2, "", "variant {shape.height: -0.35, displacement.waves[0].freq: 2}: "
                 "shape.height: expected a number > 0 and <= 1000, found -0.35", id="bad-variant"),
    pytest.param(BATCH + DRAWS.replace("  count: 3\n", ""), [], 2, "", "variants.count: "
                 "expected a number of draws >= 1 for the random keys, found 0",
                 id="draws-without-count"),
    pytest.param(SMALL + "variants: {}\n", [], 2, "", "variants: expected a grid and/or a "
                 "count of random draws for a batch, found none", id="no-variant"),
])
def test_validate_checks_every_variant_of_a_batch(text, extra, code, out, err, tmp_path, capsys):
    """SPEC §9: `hairgen validate` checks a batch's every variant as `hairgen batch` does before
    it runs, and says how many there are; an invalid one exits 2 naming the variant and key."""
    path = tmp_path / "batch.yaml"
    path.write_text(text)
    assert _run(["validate", path, *extra], capsys) == (
        code, f"{path}: {out}\n" if out else "", f"hairgen: {path}: {err}\n" if err else "")


def test_validate_checks_several_configs_one_line_each(tmp_path, capsys):
    """`hairgen validate A B ...` checks each file, --set and --seed applying to each: a line
    each, naming the file; exit 2 if any is invalid, 0 if all are valid."""
    one, batch, bad = tmp_path / "one.yaml", tmp_path / "batch.yaml", tmp_path / "bad.yaml"
    one.write_text(SMALL)
    batch.write_text(BATCH)
    bad.write_text(SMALL.replace("segments: 16", "segments: 9"))
    assert _run(["validate", one, batch, bad], capsys) == (
        2, f"{one}: valid (cli-hair)\n{batch}: valid: a batch of 4 variants\n",
        f"hairgen: {bad}: sampling.segments (line 3): expected an even integer >= 8, found 9\n")
    assert _run(["validate", one, batch, "--set", "name=other", "--seed", "3"], capsys) == (
        0, f"{one}: valid (other)\n{batch}: valid: a batch of 4 variants\n", "")
    assert _run(["validate", one, batch, "--seed", "-1"], capsys) == (2, "", "".join(
        f"hairgen: {p}: --seed: seed: expected an integer >= 0 and < 2^53, found -1\n"
        for p in (one, batch)))


@pytest.mark.parametrize("variants, count", [
    pytest.param(BATCH.split("variants:\n")[1], 4, id="grid"),
    pytest.param(DRAWS, 3, id="draws"),
    pytest.param("  grid:\n    shape.height: [0.2]\n", 1, id="one-variant"),
])
def test_build_refuses_a_batch_and_writes_nothing(variants, count, tmp_path, capsys):
    """SPEC §9: a config with `variants:` is a batch: `hairgen build` refuses it in one line
    (exit 2) rather than build one asset that is none of its variants."""
    path = tmp_path / "batch.yaml"
    path.write_text(SMALL + "variants:\n" + variants)
    out = tmp_path / "out"
    batch = f"a batch of {count} variant{'s' if count > 1 else ''}"
    assert _run(["build", path, "--out", out], capsys) == (
        2, "", f"hairgen: {path}: {batch}: use hairgen batch, or --set variants=null\n")
    assert not out.exists()


def test_build_with_variants_set_null_builds_the_base_config(tmp_path, capsys):
    """The refusal's hint works: `--set variants=null` builds the batch's base config, the same
    bytes as the config without its `variants:` section."""
    batch, base = tmp_path / "batch.yaml", tmp_path / "base.yaml"
    batch.write_text(BATCH)
    base.write_text(SMALL)
    assert _run(["build", batch, "--out", tmp_path / "a", "-q", "--set", "variants=null"],
                capsys) == (0, "", "")
    assert _run(["build", base, "--out", tmp_path / "b", "-q"], capsys) == (0, "", "")
    a, b = tmp_path / "a/cli-hair", tmp_path / "b/cli-hair"
    assert sorted(p.name for p in a.iterdir()) == ["cli-hair.mtl", "cli-hair.obj",
                                                   "manifest.json"]
    for name in ("cli-hair.obj", "cli-hair.mtl"):
        assert (a / name).read_bytes() == (b / name).read_bytes()
    manifests = [json.loads((f / "manifest.json").read_text()) for f in (a, b)]
    assert manifests[0]["config_sha256"] == manifests[1]["config_sha256"]


@pytest.mark.subprocess
def test_a_build_on_a_cold_kernel_cache_says_so_in_one_line_once(small_yaml, tmp_path):
    """A build that compiles hairgen's kernels says so before it does, in one line, and the next
    build on that cache does not; --quiet says nothing, yet leaves the cache warm too."""
    def build(cache, *extra):
        env = {**os.environ, "HAIRGEN_SERVE": "0", "NUMBA_CACHE_DIR": str(tmp_path / cache)}
        done = subprocess.run([sys.executable, "-m", "hairgen", "build", str(small_yaml),
                               "--out", str(tmp_path / "out"), *extra], capture_output=True,
                              text=True, env=env, timeout=600, check=False)
        assert done.returncode == 0, done.stderr
        return done.stderr

    assert build("a") == COLD_NOTICE + "\n"
    assert build("a") == ""
    assert build("b", "--quiet") == ""
    assert build("b") == ""


@pytest.mark.subprocess
@pytest.mark.parametrize("argv", [["schema"], ["init", "--list"]])
def test_a_reader_that_stops_reading_ends_the_command_quietly(argv):
    """`hairgen schema | head -1`: the pipe's reader has gone before the command writes; it ends
    with 141, as a writer killed by SIGPIPE does, and no 'internal error' line."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        writer = subprocess.run([sys.executable, "-m", "hairgen", *argv], stdout=write_end,
                                stderr=subprocess.PIPE, text=True,
                                env={**os.environ, "HAIRGEN_SERVE": "0"})
    finally:
        os.close(write_end)
    assert (writer.returncode, writer.stderr) == (141, "")


@pytest.mark.parametrize("extra, warmed, usd_restarts", [
    ("", 1, 0), ("bake: {resolution: 64, maps: [normal]}\n", 0, 1),
    ("bake: {resolution: 64, maps: [normal, color]}\n", 0, 1),
    (f"head: {{mesh: {HEAD_A}}}\n", 0, 1)])
def test_a_build_that_bakes_or_fits_keeps_its_workers_out_of_the_decimation(
        extra, warmed, usd_restarts, tmp_path):
    """`hairgen build` tells its early preview worker the config's size (the renderer made
    ahead of the first render) unless the config bakes maps or fits a head: the first render
    then makes it, out of the decimation's and the bake's peaks; the USD worker of such a
    build is stopped and started again once the decimation ends. The preview and the USD are
    written either way."""
    from hairgen.cli.build import build
    from hairgen.config import load_config
    from hairgen.exporters.usd.worker import CrateWorker
    from hairgen.preview import PreviewWorker

    class Preview(PreviewWorker):
        warmed = starts = 0

        def warm(self, preview_cfg):
            self.warmed += 1
            super().warm(preview_cfg)

        def start(self):
            self.starts += self._process is None
            return super().start()

    class Crate(CrateWorker):
        starts = 0

        def start(self):
            self.starts += self.pid is None
            return super().start()

    text = FLOW.replace("preview: {enabled: false}", "preview: {width: 72, height: 40}"
                        ).replace("formats: [obj]", "formats: [obj, usd]")
    config = tmp_path / "flow.yaml"
    config.write_text(text + extra)
    args = cli.parser().parse_args(["build", str(config), "--out", str(tmp_path / "out"), "-q"])
    worker, crate = Preview().start(), Crate().start()
    try:
        assert build(load_config(config), args, first_worker=worker, crate=crate) == 0
    finally:
        worker.close()
        crate.close()
    # the preview worker is never started again; the USD worker of a build that bakes or
    # fits is
    assert (worker.warmed, worker.starts, crate.starts - 1) == (warmed, 1, usd_restarts)
    folder = tmp_path / "out" / "cli-hair"
    assert json.loads((folder / "manifest.json").read_text())["preview"]["status"] == "written"
    assert any(p.suffix.startswith(".usd") for p in folder.iterdir())
