"""The README and the docs site (mkdocs.yml, docs/): the README short and opening with the two
commands CI runs, its Python example a working build, the site built strictly (every page, link,
anchor and image resolved), every "SPEC §N" the code cites a section of the method page, and
nothing in the repository pointing at files outside it. tests/test_docs_site.py looks at the
built site in Chromium."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from tests.helpers import ROOT

README = ROOT / "README.md"
COMMANDS = ("bash install.sh && .venv/bin/hairgen build configs/default.yaml",
            "bash .ci/setup && .venv/bin/python -m pytest")


def readme_commands() -> list[str]:
    """The README's indented command lines, in order."""
    return [line.strip() for line in README.read_text().splitlines()
            if line.startswith("    ") and line.strip()]


def test_the_readme_is_short_and_opens_with_the_two_commands():
    assert len(README.read_text().splitlines()) <= 200
    assert tuple(readme_commands()[:2]) == COMMANDS


@pytest.mark.slow
@pytest.mark.subprocess
def test_the_readmes_python_example_builds_the_asset(tmp_path):
    """The README's Python block, run as written in a folder holding the shipped configs."""
    code = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    assert len(code.strip().splitlines()) <= 10
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    (tmp_path / "example.py").write_text(code)
    done = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 0, done.stderr
    folder = tmp_path / "out" / "wavy-hair"
    assert (folder / "manifest.json").is_file() and (folder / "wavy-hair.glb").is_file()
    assert "wavy-hair.glb" in done.stdout and "(5000, 3)" in done.stdout


def build_site(out) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet",
                           "--site-dir", str(out)], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)


@pytest.mark.slow
@pytest.mark.subprocess
def test_the_site_builds_strictly_with_every_page_in_the_navigation(tmp_path):
    done = build_site(tmp_path / "site")
    assert done.returncode == 0, done.stderr
    nav = re.findall(r"([\w/-]+)\.md", (ROOT / "mkdocs.yml").read_text())
    pages = sorted(p.relative_to(ROOT / "docs").with_suffix("").as_posix()
                   for p in (ROOT / "docs").rglob("*.md"))
    assert sorted(nav) == pages
    for page in pages:
        assert (tmp_path / "site" / f"{page}.html").is_file()
    assert (tmp_path / "site" / "previews" / "default.png").is_file()
    assert (tmp_path / "site" / "search" / "search_index.json").is_file()


def cited_sections() -> set[int]:
    """Every N of "SPEC §N" (and of "§N" in a "SPEC §1-§3" range) in hairgen/, tests/, configs/."""
    cited = set()
    for folder in ("hairgen", "tests", "configs"):
        for path in (ROOT / folder).rglob("*"):
            if path.suffix in (".py", ".yaml", ".toml", ".md") and path.is_file():
                for ref in re.findall(r"SPEC (§\d+(?:[-–, ]+§\d+)*)", path.read_text()):
                    cited |= {int(n) for n in re.findall(r"§(\d+)", ref)}
    return cited


def test_every_spec_section_the_code_cites_is_a_section_of_the_method_page():
    method = (ROOT / "docs" / "method.md").read_text()
    sections = {int(n) for n in re.findall(r"^## §(\d+) .* \{#s\1\}$", method, re.M)}
    assert sections == set(range(1, 14))
    assert cited_sections() <= sections
    assert '"SPEC §N" in hairgen\'s code' in method.replace("**", "")


def tracked_files() -> list:
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True)
    names = [n for n in listed.stdout.decode().split("\0") if n]
    return [ROOT / n for n in names if (ROOT / n).is_file() and not (ROOT / n).is_symlink()]


def test_nothing_in_the_repository_points_at_files_outside_it():
    outside = re.compile(r"\.\./shared|\bshared/(?:vectors|heads|seeds|SPEC)|kept beside the repo"
                         r"|SPEC\.md|/work/")
    found = []
    for path in tracked_files():
        if path == ROOT / "tests" / "test_docs.py":  # its own pattern above
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        found += [f"{path.relative_to(ROOT)}: {m.group(0)}" for m in outside.finditer(text)]
    assert not found
