"""The extras check (`config/extras.py`): `export.formats: [..., abc]` loads where the alembic
extra is installed, and where it is not, a build and `hairgen validate` stop up front with one
line naming the extra (exit 2, nothing written)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from hairgen.config import parse_config, validate_data

from tests.helpers import ROOT

SMALL = """\
name: abc-hair
sampling: {segments: 16, cap_rings: 4, back_rings: 6}
decimate: {method: none}
uv: {method: none}
preview: {enabled: false}
export:
  formats: [obj, abc]
strands: {count: 10, points: 4}
"""

NEEDS = ("export.formats (line 7): abc needs the alembic extra: pip install 'hairgen[alembic]' "
         "(in a clone: pip install '.[alembic]')")


def test_abc_is_a_format_where_the_extra_is_installed():
    pytest.importorskip("alembic3d")
    assert parse_config(SMALL, "abc.yaml").export.formats == ("obj", "abc")
    assert validate_data({"export": {"formats": ["abc"]}, "strands": {"count": 10}},
                         "data").export.formats == ("abc",)


def _without_the_extra(*argv: str) -> subprocess.CompletedProcess:
    """hairgen's command line in a process where the extra's module cannot be imported."""
    probe = ("import sys\nsys.modules['alembic3d'] = None\nfrom hairgen import cli\n"
             f"sys.exit(cli.main({list(argv)!r}))\n")
    return subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          cwd=ROOT, timeout=120, check=False)


@pytest.mark.subprocess
@pytest.mark.parametrize("command", ["build", "validate"])
def test_without_the_extra_abc_is_refused_in_one_line_and_nothing_is_written(command, tmp_path):
    config = tmp_path / "abc.yaml"
    config.write_text(SMALL)
    out = tmp_path / "out"
    argv = [command, str(config)] + (["--out", str(out)] if command == "build" else [])
    done = _without_the_extra(*argv)
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [f"hairgen: {config}: {NEEDS}"]
    assert len(done.stderr.splitlines()[0]) <= 200 + len(str(config))
    assert not out.exists()


@pytest.mark.subprocess
def test_without_the_extra_the_shells_formats_still_load(tmp_path):
    config = tmp_path / "obj.yaml"
    config.write_text(SMALL.replace("[obj, abc]", "[obj]"))
    done = _without_the_extra("validate", str(config))
    assert done.returncode == 0, done.stderr
