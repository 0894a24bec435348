"""Run the Khronos glTF-Validator (npm package `gltf-validator`, under node) on a GLB.

The package is looked up in $HAIRGEN_GLTF_VALIDATOR_DIR (a node_modules directory, or the
package directory itself), else in <repo>/.ci/node/node_modules, where CI installs it with

    npm install --prefix .ci/node gltf-validator@2.0.0-dev.3.10

A missing node or package raises ValidatorMissing, so tests that need the validator fail with
that message instead of being skipped.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

from tests.helpers import ROOT

REPO = ROOT
INSTALL = "npm install --prefix .ci/node gltf-validator@2.0.0-dev.3.10"

# Reads the asset from stdin and prints the report as JSON. No timestamp, so reports of the
# same bytes are identical; maxIssues 0 lists every issue.
_SCRIPT = r"""
const fs = require('fs');
const validator = require(process.argv[1]);
const data = new Uint8Array(fs.readFileSync(0));
validator.validateBytes(data, {uri: process.argv[2], format: 'glb', maxIssues: 0,
                               writeTimestamp: false})
  .then((report) => { process.stdout.write(JSON.stringify(report)); })
  .catch((error) => { process.stderr.write(String(error)); process.exit(3); });
"""


class ValidatorMissing(RuntimeError):
    """node or the gltf-validator package is not installed."""


def validator_package() -> Path:
    """The gltf-validator package directory."""
    env = os.environ.get("HAIRGEN_GLTF_VALIDATOR_DIR")
    base = Path(env) if env else REPO / ".ci" / "node" / "node_modules"
    for candidate in (base / "gltf-validator", base):
        if (candidate / "package.json").is_file() and (candidate / "index.js").is_file():
            return candidate
    where = f"HAIRGEN_GLTF_VALIDATOR_DIR={env}" if env else str(base)
    raise ValidatorMissing(f"the Khronos glTF-Validator is not installed ({where} has no "
                           f"gltf-validator package): run `{INSTALL}` in {REPO} or set "
                           f"HAIRGEN_GLTF_VALIDATOR_DIR to a node_modules that has it")


def validate_bytes(data: bytes, uri: str = "asset.glb") -> dict:
    """The validator's report (its JSON as a dict) for GLB bytes."""
    package = validator_package()
    node = shutil.which("node")
    if node is None:
        raise ValidatorMissing("node is not on PATH; the glTF-Validator runs under node")
    done = subprocess.run([node, "-e", _SCRIPT, str(package), uri], input=data,
                          capture_output=True, timeout=120)
    if done.returncode != 0:
        raise RuntimeError(f"gltf-validator failed on {uri} (exit {done.returncode}): "
                           f"{done.stderr.decode(errors='replace').strip()}")
    return json.loads(done.stdout)


def validate_glb(path) -> dict:
    """The validator's report (its JSON as a dict) for the GLB file at `path`."""
    path = Path(path)
    return validate_bytes(path.read_bytes(), uri=path.name)


def summary(report: dict) -> str:
    """One line: counts by severity and the codes behind them, e.g. for assertion messages."""
    issues = report["issues"]
    codes = sorted({(m["severity"], m["code"], m.get("pointer", "")) for m in issues["messages"]})
    return (f"errors {issues['numErrors']}, warnings {issues['numWarnings']}, "
            f"infos {issues['numInfos']}, hints {issues['numHints']}: {codes}")
