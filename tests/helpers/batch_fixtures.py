"""Small batch configs and helpers shared by the batch tests (local pool, Dask, review page)."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.helpers import ROOT


BASE = """\
name: fam
seed: 9
sampling: {segments: 32, cap_rings: 8, back_rings: 12}
displacement:
  waves: [{freq: 3.0, amp: 0.3}]
  locks: [{freq: 6, amp: 0.1}]
  sway: [{freq: 1.0, amp: 0.05}]
  noise: {amp: 0.1, freq: 3.0, octaves: 2}
decimate: {target_faces: 300}
uv: {resolution: 256, padding: 2}
preview: {width: 64, height: 64}
"""

GRID = BASE + """\
variants:
  grid:
    shape.height: [0.2, 0.35]
    displacement.waves[0].freq: [2.0, 4.5]
"""

STRANDS = BASE + """\
strands: {count: 400, points: 8}
variants:
  grid:
    strands.count: [0, 400]
"""

SIX = GRID.replace("[2.0, 4.5]", "[2.0, 3.0, 4.5]")  # 6 variants

RANDOM = BASE.replace("name: fam", "name: crowd") + """\
variants:
  count: 20
  random:
    displacement.noise.amp: {uniform: [0.0, 0.3]}
    displacement.locks[0].freq: {uniform: [3, 12]}
    material.color: {choice: [[0.2, 0.1, 0.04], [0.55, 0.45, 0.3], [0.05, 0.04, 0.03]]}
"""


def write_config(folder: Path, text: str, name: str = "batch.yaml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def interruptible() -> None:
    """`preexec_fn` of a child a test sends Ctrl-C to: SIGINT at its default, which Python then
    turns into KeyboardInterrupt, even where the tests run with it ignored (a shell starts a
    background job so, and its children inherit it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def env(**extra) -> dict[str, str]:
    """The environment of a hairgen child process: this checkout first on its path."""
    out = dict(os.environ)
    out["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [out.get("PYTHONPATH")] if p])
    out.update(extra)
    return out


def hairgen(*args, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hairgen", *map(str, args)],
                          capture_output=True, text=True, env=kwargs.pop("env", env()), **kwargs)


def asset_hashes(batch_dir: Path) -> dict[str, dict[str, str]]:
    """{variant folder: {file: sha256}} of every variant folder's files but manifest.json."""
    out = {}
    for folder in sorted(p for p in batch_dir.iterdir() if p.is_dir()):
        out[folder.name] = {f.name: hashlib.sha256(f.read_bytes()).hexdigest()
                            for f in sorted(folder.iterdir()) if f.name != "manifest.json"}
    return out


def batch_doc(batch_dir: Path) -> dict:
    return json.loads((batch_dir / "batch.json").read_text())


def complete_folders(batch_dir: Path) -> list[Path]:
    return sorted(p for p in batch_dir.iterdir() if p.is_dir() and not p.name.startswith(".")
                  and (p / "manifest.json").exists())


def temporary_folders(batch_dir: Path) -> list[str]:
    return sorted(p.name for p in batch_dir.iterdir() if p.name.endswith((".partial", ".old")))


def processes_marked(mark: str) -> list[int]:
    """Processes whose environment holds HAIRGEN_TEST_MARK=mark (a test's batch and all it
    started: workers, preview workers, decimation helpers)."""
    found = []
    needle = f"HAIRGEN_TEST_MARK={mark}".encode()
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            if needle in Path(f"/proc/{entry}/environ").read_bytes().split(b"\0"):
                state = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[0]
                if state != "Z":
                    found.append(int(entry))
        except OSError:
            continue
    return found


def wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.05)


def slow_grid() -> str:
    """A grid of 6 variants at a sampling that takes a while, so a batch can be stopped mid-way."""
    return GRID.replace("segments: 32, cap_rings: 8, back_rings: 12",
                        "segments: 192, cap_rings: 48, back_rings: 96").replace(
        "[2.0, 4.5]", "[2.0, 3.0, 4.5]").replace("target_faces: 300", "target_faces: 3000")


# A batch dressing two characters (SPEC §11): head-a (cm, +Y up) and a made bust (mm), each
# head.mesh relative to the batch config's folder (heads/ beside it, `two_heads`)
TWO_HEADS = BASE.replace("name: fam", "name: dressed") + """\
variants:
  grid:
    head.mesh: [heads/a.obj, heads/b.obj]
"""


def two_heads(folder: Path) -> Path:
    """heads/a.obj (head-a) and heads/b.obj (a made bust in millimetres) in `folder`, and the
    TWO_HEADS batch config beside them; its path."""
    from tests.helpers.heads import bust, write_head

    (folder / "heads").mkdir(parents=True, exist_ok=True)
    (folder / "heads" / "a.obj").write_bytes(
        (ROOT / "configs" / "heads" / "head-a.obj").read_bytes())
    write_head(folder / "heads" / "b.obj", bust(), "+y", "+z", 0.001)
    return write_config(folder, TWO_HEADS)


# The pictures of a look's levels (SPEC §7, §12, §13) in `levels_batch`, each its own colour
LEVEL_COLOURS = {"preview.png": (200, 60, 60), "preview_cards.png": (60, 200, 60),
                 "preview_strands.png": (60, 60, 200)}


def levels_batch(folder: Path) -> list[dict]:
    """A batch folder written by hand: three variants with the shell's preview, then also the
    cards', then also the strands' (solid squares of LEVEL_COLOURS), and its index.html and
    contact_sheet.png as `hairgen batch` writes them. Returns the variants' records."""
    from PIL import Image

    from hairgen.batch import page, sheet

    records = []
    for n, count in enumerate((1, 2, 3)):
        name = f"fam-v{n}"
        (folder / name).mkdir(parents=True)
        files = {}
        for picture in list(LEVEL_COLOURS)[:count]:
            Image.new("RGB", (64, 64), LEVEL_COLOURS[picture]).save(folder / name / picture)
            files[picture] = {"bytes": 1, "sha256": "0"}
        records.append({"id": f"v{n}", "name": name, "seed": n, "values": {"seed": n},
                        "status": "built", "error": None, "seconds": 1.0, "faces": 100 + n,
                        "files": files})
    (folder / "index.html").write_bytes(page.index_html("fam", ["seed"], records))
    (folder / "contact_sheet.png").write_bytes(sheet.contact_sheet(folder, records, ["seed"]))
    return records
