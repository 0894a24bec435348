"""hairgen/config/reference.py: docs/reference/keys.md, the key reference, is generated from the
config's models; the committed page is what the models give today, and it has every key."""

from __future__ import annotations

import re

from hairgen.config.reference import keys_page
from hairgen.config.schema import key_paths
from tests.helpers import ROOT

PAGE = ROOT / "docs" / "reference" / "keys.md"


def test_the_committed_key_reference_is_what_the_models_give():
    assert PAGE.read_text() == keys_page(), (
        "docs/reference/keys.md is stale: python -m hairgen.config.reference > "
        "docs/reference/keys.md")


def test_every_key_path_has_a_row_with_its_type():
    """A top-level section is a heading of its own; every other key path a row."""
    page = keys_page()
    rows = dict(re.findall(r"^\| `([\w.\[\]]+)` \| ((?:[^|\\]|\\\|)+?) \|", page, re.M))
    sections = set(re.findall(r"^## (\w+)$", page, re.M))
    missing = [k for k in key_paths() if k not in rows and k not in sections]
    assert not missing and "variants" in sections
    assert "variants.grid" in rows and "displacement.waves[].freq" in rows
    assert all(rows[k].strip() for k in rows)


def row(key: str) -> str:
    return next(line for line in keys_page().splitlines() if line.startswith(f"| `{key}` "))


def test_a_row_gives_the_default_range_and_description_of_the_model():
    assert row("sampling.segments") == (
        "| `sampling.segments` | integer | `1024` | x ≥ 8; even | intervals around a full turn of "
        "the cap; even, the back gets segments/2 |")
    assert "| required |" in row("head.mesh") and "not empty" in row("head.mesh")


def test_spec_sections_link_to_the_method_page():
    assert "[SPEC §11](../method.md#s11)" in keys_page()
