"""install.sh (a user's install) and .ci/setup (the test rig): every check runs before anything
is installed, and a missing tool stops the script with one line naming what to install.

The scripts run on copies of themselves in a folder of their own, with a PATH of this machine's
real tools less the one a test takes away, so that a check that failed to stop them would install
into that folder, not into the repository."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from tests.helpers import ROOT

BASH = shutil.which("bash")


def _path_without(tmp_path: Path, *missing: str) -> str:
    """A PATH of one folder linking every tool this PATH finds (the first of each name), but
    the `missing` ones."""
    tools = tmp_path / "bin"
    tools.mkdir()
    for folder in os.environ["PATH"].split(os.pathsep):
        if not os.path.isdir(folder):
            continue
        for name in os.listdir(folder):
            target = os.path.join(folder, name)
            if (name in missing or (tools / name).exists() or not os.path.isfile(target)
                    or not os.access(target, os.X_OK)):
                continue
            (tools / name).symlink_to(target)
    return str(tools)


def _copy_scripts(tmp_path: Path) -> Path:
    tree = tmp_path / "clone"
    (tree / ".ci").mkdir(parents=True)
    shutil.copy(ROOT / "install.sh", tree / "install.sh")
    shutil.copy(ROOT / ".ci" / "setup", tree / ".ci" / "setup")
    return tree


def _run(script: Path, *args: str, path: str):
    return subprocess.run([BASH, str(script), *args], capture_output=True, text=True,
                          env={**os.environ, "PATH": path}, timeout=60, check=False)


def _files(tree: Path) -> list[str]:
    return sorted(str(p.relative_to(tree)) for p in tree.rglob("*"))


def test_install_without_python3_names_it_and_installs_nothing(tmp_path):
    tree = _copy_scripts(tmp_path)
    before = _files(tree)
    done = _run(tree / "install.sh", path=_path_without(tmp_path, "python3"))
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr == ("hairgen install: needs python3 >= 3.11 (Debian: apt-get install "
                           "python3 python3-venv)\n")
    assert _files(tree) == before  # no .venv, nothing else


def test_setup_without_npm_names_it_before_installing_anything(tmp_path):
    tree = _copy_scripts(tmp_path)
    before = _files(tree)
    done = _run(tree / ".ci" / "setup", path=_path_without(tmp_path, "npm"))
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr == ("hairgen setup: needs npm (Debian: apt-get install npm) for the "
                           "glTF-Validator and three.js\n")
    assert _files(tree) == before  # install.sh did not run: no .venv


def test_setup_checks_what_install_sh_needs_before_installing_anything(tmp_path):
    tree = _copy_scripts(tmp_path)
    for package, version in (("gltf-validator", "2.0.0-dev.3.10"), ("three", "0.187.0")):
        # the npm packages there already, so that setup needs no npm and goes on to install.sh's
        folder = tree / ".ci" / "node" / "node_modules" / package
        folder.mkdir(parents=True)
        (folder / "package.json").write_text(f'{{"name": "{package}", "version": "{version}"}}')
    before = _files(tree)
    done = _run(tree / ".ci" / "setup", path=_path_without(tmp_path, "python3"))
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr == ("hairgen install: needs python3 >= 3.11 (Debian: apt-get install "
                           "python3 python3-venv)\n")
    assert _files(tree) == before


def test_check_mode_checks_and_installs_nothing(tmp_path):
    tree = _copy_scripts(tmp_path)
    before = _files(tree)
    done = _run(tree / "install.sh", "--check", path=os.environ["PATH"])
    assert (done.returncode, done.stdout, done.stderr) == (0, "", "")
    assert _files(tree) == before


def test_an_unknown_option_is_one_line(tmp_path):
    tree = _copy_scripts(tmp_path)
    for script, who in ((tree / "install.sh", "install"), (tree / ".ci" / "setup", "setup")):
        done = _run(script, "--chek", path=os.environ["PATH"])
        assert done.returncode == 1
        assert done.stderr == (f"hairgen {who}: unknown option --chek: use no option to "
                               "install, or --check\n")
