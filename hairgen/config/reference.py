"""The config's key reference (docs/reference/keys.md): every key path with its type, default,
range and description, read from the JSON Schema the models generate (`schema.schema`), so a
section added to the models is in the page once it is regenerated:

    python -m hairgen.config.reference > docs/reference/keys.md
"""

from __future__ import annotations

import json
import re

from hairgen.config.schema import deref, number_words, schema

HEAD = """# Config key reference

Every key of a config, generated from the config's models (`hairgen/config/models.py` and the
sections it imports) by `python -m hairgen.config.reference > docs/reference/keys.md`; a test
fails when this page and the models disagree. A key left out takes its default, which is
`configs/default.yaml`'s value. List items are written `key[].item` here and addressed by index
on the command line (`--set displacement.waves[0].freq=3`). The displacement's amplitudes and
`alpha` are bounded together by [the displacement budget](../budget.md), which no single
key's range can say; "SPEC §N" is [the method page](../method.md)'s §N.
"""

_TYPES = {"integer": "integer", "number": "number", "string": "string", "boolean": "boolean",
          "null": "null", "object": "mapping"}


def _branches(node: dict) -> list[dict]:
    node = deref(node)
    return [deref(b) for b in node["anyOf"]] if "anyOf" in node else [node]


def _type(node: dict) -> str:
    """A schema node's type in a word or two: 'integer', 'list of number', 'one of a, b'."""
    words = []
    for b in _branches(node):
        if "enum" in b:
            words.append(" \\| ".join(f"`{json.dumps(v)}`" for v in b["enum"]))
        elif b.get("type") == "array":
            items = deref(b.get("items") or {})
            if "enum" in items:
                words.append("list of " + " \\| ".join(f"`{v}`" for v in items["enum"]))
            elif "properties" in items:
                words.append("list of {" + ", ".join(items["properties"]) + "}")
            else:
                words.append("list of " + _type(items) if items else "list")
        elif "properties" in b:
            words.append("section")
        else:
            words.append(_TYPES.get(b.get("type"), "any"))
    return " or ".join(words)


def _range(node: dict) -> str:
    """The bounds a node's value must keep, in words ('0 < x ≤ 10', '3 items'); '' where none."""
    out = []
    for b in _branches(node):
        if b.get("type") == "array":
            size = (b.get("minItems"), b.get("maxItems"))
            if size[0] is not None and size[0] == size[1]:
                out.append(f"{size[0]} items")
            elif size[0]:
                out.append(f"at least {size[0]} item" + ("s" if size[0] > 1 else ""))
            if b.get("uniqueItems"):
                out.append("each at most once")
            items = deref(b.get("items") or {})
            if items and "properties" not in items and _range(items):
                out.append("each " + _range(items))
            continue
        low = next((f"{number_words(b[k])} {op} " for k, op in (("minimum", "≤"),
                    ("exclusiveMinimum", "<")) if k in b), "")
        high = next((f" {op} {number_words(b[k])}" for k, op in (("maximum", "≤"),
                     ("exclusiveMaximum", "<")) if k in b), "")
        if low and not high:
            out.append("x " + {"≤": "≥", "<": ">"}[low.split()[1]] + " " + low.split()[0])
        elif high:
            out.append(f"{low}x{high}")
        if b.get("multipleOf") == 2:
            out.append("even")
        elif b.get("multipleOf") == 1:
            out.append("whole")
        if "pattern" in b:
            out.append(f"matches `{b['pattern']}`")
        if b.get("minLength"):
            out.append("not empty")
    return "; ".join(out)


def _default(prop: dict, required: bool) -> str:
    if required:
        return "required"
    if "default" not in prop:
        return ""
    value = prop["default"]
    if isinstance(value, dict) and value and all(not isinstance(v, dict) for v in value.values()):
        return ""  # a section: its keys' own rows give each default
    if isinstance(value, dict) and value:
        return ""
    return f"`{json.dumps(value, ensure_ascii=False)}`"


def _cell(text: str) -> str:
    """Text in one table cell, each "SPEC §N" a link to that section of the method page."""
    text = " ".join(text.replace("|", "\\|").split())
    return re.sub(r"SPEC §(\d+)", r"[SPEC §\1](../method.md#s\1)", text)


def _rows(node: dict, path: str, out: list[tuple[str, ...]]) -> None:
    """The rows of every key under `node` (a section's schema), depth first in the models'
    order; a list of sections gets its items' keys as `path[].key`."""
    node = deref(node)
    required = set(node.get("required", ()))
    for name, prop in (node.get("properties") or {}).items():
        key = f"{path}.{name}" if path else name
        section = next((b for b in _branches(prop) if "properties" in b), None)
        items = next((deref(b["items"]) for b in _branches(prop)
                      if b.get("type") == "array" and "properties" in deref(b.get("items", {}))),
                     None)
        words = prop.get("description") or (section or items or {}).get("description") or ""
        out.append((f"`{key}`", _type(prop), _default(prop, name in required), _range(prop),
                    _cell(words)))
        if section is not None:
            _rows(section, key, out)
        if items is not None:
            _rows(items, f"{key}[]", out)


def keys_page() -> str:
    """docs/reference/keys.md: a table per top-level section, every key path a row."""
    root = schema()
    parts = [HEAD]
    top: list[tuple[str, ...]] = []
    for name, prop in root["properties"].items():
        rows: list[tuple[str, ...]] = []
        _rows({"properties": {name: prop}}, "", rows)
        if len(rows) == 1:
            top += rows
            continue
        parts.append(f"\n## {name}\n\n{rows[0][4]}\n\n" + _table(rows[1:]))
    parts.insert(1, "\n## Top-level keys\n\n" + _table(top))
    return "".join(parts)


def _table(rows: list[tuple[str, ...]]) -> str:
    lines = ["| key | type | default | range | description |", "| --- | --- | --- | --- | --- |"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(keys_page(), end="")
