"""The layering of hairgen's modules (pyproject.toml's [tool.importlinter] contracts: front ends
-> pipeline -> stages -> shared -> errors, no import cycle), checked by import-linter itself."""

import os
import subprocess
import sys
from pathlib import Path

from tests.helpers import ROOT



def test_the_import_contracts_hold():
    # The console script beside this interpreter, so that it reads the same installed packages.
    lint = Path(sys.executable).with_name("lint-imports")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.run([str(lint), "--no-cache"], cwd=ROOT, env=env, capture_output=True,
                         text=True)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert "0 broken" in run.stdout
