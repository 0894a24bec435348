"""The JSON Schema of a config: editors' view of it (`hairgen schema`), and the source of the
"expected ..." wording of every message, so that the two never disagree.

Nodes are navigated by key path: a tuple of mapping keys (str) and list indices (int).
"""

from __future__ import annotations

import functools
import json

from hairgen.config.models import NAME_PATTERN, NAME_WORDS, Config

KeyPath = tuple[str | int, ...]


def config_schema() -> dict:
    """JSON Schema (draft 2020-12) of a config file, for editors and `hairgen schema`."""
    return json.loads(json.dumps(schema()))


@functools.cache
def schema() -> dict:
    """The schema itself, shared (not to be changed): `config_schema` gives a copy."""
    body = Config.model_json_schema()
    body.pop("title", None)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "hairgen config", **body}


@functools.cache
def key_paths() -> tuple[str, ...]:
    """Every dotted key path of mappings (not inside lists, not variants), for 'did you mean'."""
    out = []

    def walk(node: dict, path: tuple[str, ...]) -> None:
        for name, child in (nonnull(node).get("properties") or {}).items():
            if path + (name,) != ("variants",):
                out.append(".".join(path + (name,)))
                walk(child, path + (name,))
    walk(schema(), ())
    return tuple(out)


def deref(node: dict) -> dict:
    while "$ref" in node:
        node = schema()["$defs"][node["$ref"].rsplit("/", 1)[-1]]
    return node


def nonnull(node: dict) -> dict:
    """The node itself, or the non-null branch of an optional value."""
    node = deref(node)
    for branch in node.get("anyOf", ()):
        if deref(branch).get("type") != "null":
            return deref(branch)
    return node


def schema_at(path: KeyPath) -> dict | None:
    """The node of the value at `path`, or None where the schema has none."""
    node = schema()
    for part in path:
        node = nonnull(node)
        if isinstance(part, int):
            node = node.get("items")
        elif "properties" in node:
            node = node["properties"].get(part)
        else:
            node = node.get("additionalProperties")
        if not isinstance(node, dict):
            return None
    return node


def wants_string(node: dict) -> bool:
    node = deref(node)
    return (node.get("type") == "string" or "enum" in node
            or any(wants_string(b) for b in node.get("anyOf", ())))


def number_words(x: float) -> str:
    """A number as a message shows it: whole floats without '.0', powers of two from 2^32 as
    2^n, other whole floats of 17 digits or more in exponent form (1e+30, as written)."""
    if isinstance(x, float) and x.is_integer():
        if abs(x) >= 1e16 and not (x > 0 and int(x) & (int(x) - 1) == 0):
            return repr(x)
        x = int(x)
    if isinstance(x, int) and x >= 2**32 and x & (x - 1) == 0:
        return f"2^{x.bit_length() - 1}"
    return str(x)


def describe(node: dict, finite: bool = False) -> str:
    """What a schema node accepts, in words: 'an even integer >= 8', 'one of usda, usdc, usdz'."""
    node = deref(node)
    if "anyOf" in node:
        # ", or" after a list's items, so that "or null" is not read as one of them
        words = [describe(b, finite) for b in node["anyOf"]]
        return "".join(w + (", or " if deref(b).get("type") == "array" else " or ")
                       for w, b in zip(words, node["anyOf"][:-1])) + words[-1]
    if "enum" in node:
        return "one of " + ", ".join(str(v) for v in node["enum"])
    kind = node.get("type")
    if kind in ("integer", "number"):
        step = node.get("multipleOf")
        if kind == "integer":
            words = "an even integer" if step == 2 else "an integer"
        else:
            words = "a whole number" if step == 1 else "a finite number" if finite else "a number"
        ops = (("exclusiveMinimum", ">"), ("minimum", ">="), ("exclusiveMaximum", "<"),
               ("maximum", "<="))
        bounds = [f"{op} {number_words(node[k])}" for k, op in ops if k in node]
        return " ".join([words, " and ".join(bounds)]).strip()
    if kind == "string":
        return NAME_WORDS if node.get("pattern") == NAME_PATTERN else "a string"
    if kind == "boolean":
        return "true or false"
    if kind == "null":
        return "null"
    if kind == "array":
        items = deref(node.get("items") or {})
        if "enum" in items:
            return ("a list of " + ", ".join(map(str, items["enum"]))
                    + (", each at most once" if node.get("uniqueItems") else ""))
        size = node.get("minItems")
        if items and size is not None and size == node.get("maxItems"):
            return f"a list of {size} items, each {describe(items)}"
        if items:
            return f"a {'non-empty ' if size else ''}list, each item {describe(items)}"
        return "a non-empty list" if size else "a list"
    if kind == "object":
        names = list(node.get("properties") or ())
        return "a mapping with keys " + ", ".join(names) if names else "a mapping"
    return "a valid value"
