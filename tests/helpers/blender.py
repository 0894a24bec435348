"""Blender as an independent reader (SPEC §12's clients): bpy from the package index in an
environment of its own, .venv-blender (made by .ci/blender: bpy 4.5 wants Python 3.11 and
numpy < 2), driven in a subprocess that runs blender_import.py."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from tests.helpers import ROOT

PYTHON = ROOT / ".venv-blender" / "bin" / "python"
SCRIPT = Path(__file__).with_name("blender_import.py")
MARK = "hairgen-blender: "


def blender_import(kind: str, path: Path, *more: tuple[str, Path]) -> dict:
    """What Blender made of the file at `path` (kind "usd", "abc", "obj" or "glb"), and of
    `more` (kind, path) pairs imported into the same scene: {"result", "blender", "objects"}
    as blender_import.py prints it, each object naming the file it came from. Skips where
    .venv-blender is missing."""
    if not PYTHON.exists():
        pytest.skip(f"no Blender here: {PYTHON.relative_to(ROOT)} is missing "
                    "(bash .ci/blender makes it: bpy 4.5 on Python 3.11)")
    args = [str(a) for pair in ((kind, path), *more) for a in pair]
    done = subprocess.run([str(PYTHON), str(SCRIPT), *args], capture_output=True,
                          text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-4000:]
    lines = [line for line in done.stdout.splitlines() if line.startswith(MARK)]
    assert len(lines) == 1, done.stdout[-4000:] + done.stderr[-4000:]
    return json.loads(lines[0][len(MARK):])
