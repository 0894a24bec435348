"""The one-line messages of config errors (SPEC §8, STYLE "Config and errors"):

    <file>: <dotted.key.path> (line N): expected <what>, found <what was found>

with a near-miss key's "did you mean". A message is an `Issue`, ordered by where its value came
from (`Where`: the file by line, then each --set in argument order, then --seed), so that the
first problem in file order is the one reported.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass
from typing import Any

from hairgen.config.schema import (KeyPath, describe, key_paths, nonnull, schema_at,
                                   wants_string)


@dataclass(frozen=True)
class Where:
    """Where a value came from: the file (rank 0), the rank-th --set, or --seed (last)."""

    source: str
    line: int | None  # 1-based; None for --set / --seed
    rank: int = 0


@dataclass(frozen=True)
class Issue:
    order: tuple[int, int]  # (rank, line): file order, then --set in argument order, then --seed
    text: str


_PLAIN_KEY = re.compile(r"[A-Za-z0-9_-]+")


def dotted(path: KeyPath) -> str:
    """('displacement', 'locks', 1, 'freq') -> 'displacement.locks[1].freq'."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        elif isinstance(part, str) and _PLAIN_KEY.fullmatch(part):
            out += ("." if out else "") + part
        else:
            out += f"[{part!r}]"
    return out


def one_line(text: str) -> str:
    return " ".join(text.splitlines())


def issue_text(path: KeyPath, where: Where, problem: str) -> Issue:
    """The message `problem` about the value at `path`, headed by where it came from."""
    loc = dotted(path)
    line = f"line {where.line}" if where.line is not None else ""
    if loc:
        head = f"{where.source}: {loc}" + (f" ({line})" if line else "")
    else:
        head = f"{where.source}" + (f": {line}" if line else "")
    return Issue((where.rank, where.line or 0), one_line(f"{head}: {problem}"))


def lookup(where: dict, path: KeyPath) -> Where:
    """Where the value at `path` came from: the nearest recorded key at or above it."""
    for n in range(len(path), -1, -1):
        if path[:n] in where:
            return where[path[:n]]
    return Where("config", None)


_WORDS = {"int_type": "an integer", "int_from_float": "an integer", "float_type": "a number",
          "bool_type": "true or false", "string_type": "a string", "model_type": "a mapping",
          "dict_type": "a mapping", "tuple_type": "a list", "list_type": "a list"}


def validation_issue(err: dict, where: dict, bad: set) -> Issue | None:
    """One pydantic error in our words (SPEC §8), or None if its place was reported already."""
    loc = tuple(err["loc"])
    key_error = bool(loc) and loc[-1] == "[key]"  # the error is about a mapping's key
    if key_error:
        loc = loc[:-1]
    if any(loc[:n] in bad for n in range(len(loc) + 1)):
        return None
    kind, ctx, value = err["type"], err.get("ctx") or {}, err["input"]
    if kind == "missing" and loc and isinstance(loc[-1], int):
        loc, kind = loc[:-1], "too_short"  # a fixed-length list (material.color) too short
    node = schema_at(loc)
    if kind == "extra_forbidden" or (key_error and kind == "literal_error"):
        parent = nonnull(schema_at(loc[:-1]) or {})
        names = list(parent.get("properties") or parent.get("propertyNames", {}).get("enum", ()))
        problem = unknown_key(loc[-1], names)
    elif kind == "hairgen_path":
        problem = ctx["problem"]
    else:
        if kind == "hairgen":
            expected = ctx["expected"]
        elif node is not None:
            expected = describe(node, finite=kind == "finite_number")
        else:
            expected = _WORDS.get(kind, "a valid value")
        if "found" in ctx:
            found = ctx["found"]
        elif kind == "missing":
            found = "nothing (the key is missing)"
        else:
            found = show(value, strings=key_error or (node is not None and wants_string(node)))
        problem = f"expected {expected}, found {found}"
        if kind == "literal_error" and isinstance(value, str) and node is not None:
            close = _close(value, [str(v) for v in nonnull(node).get("enum", ())], cutoff=0.5)
            problem += f"; did you mean {close!r}?" if close else ""
    return issue_text(loc, lookup(where, loc), problem)


def _close(word: str, choices: list[str], cutoff: float) -> str | None:
    """The choice most like `word` (ignoring case), if any is close enough."""
    lowered = {c.lower(): c for c in choices}
    found = difflib.get_close_matches(word.lower(), list(lowered), n=1, cutoff=cutoff)
    return lowered[found[0]] if found else None


def unknown_key(key: Any, siblings: list[str], prefix: KeyPath | None = None) -> str:
    """'unknown key; did you mean ...?': the same key in another section if there is exactly one,
    else the closest sibling key (difflib). With `prefix`, the suggestion is the whole path."""
    elsewhere = [p for p in key_paths() if p.rsplit(".", 1)[-1] == key]
    if len(elsewhere) == 1:  # the right key in the wrong section
        return f"unknown key here; did you mean {elsewhere[0]!r}?"
    close = _close(str(key), siblings, cutoff=0.6)
    if close:
        hint = dotted(prefix + (close,)) if prefix is not None else close
        return f"unknown key; did you mean {hint!r}?"
    return "unknown key; expected one of " + ", ".join(siblings)


def show(value: Any, strings: bool = True, limit: int = 80) -> str:
    """A found value as the user wrote it in YAML terms, clipped to one short line. `strings`:
    a string was expected (else a string reads "the string '0.1'")."""
    if value is None:
        text = "null"
    elif isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, float) and not math.isfinite(value):
        text = ".nan" if math.isnan(value) else ("-.inf" if value < 0 else ".inf")
    elif isinstance(value, (int, float)):
        text = repr(value)
    elif isinstance(value, str):
        text = repr(value) if len(value) <= 40 else f"{value[:40]!r}... ({len(value)} characters)"
        text = text if strings else f"the string {text}"
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(show(v, limit=limit) for v in value) + "]"
    elif isinstance(value, dict):
        text = "{" + ", ".join(f"{k}: {show(v, limit=limit)}" for k, v in value.items()) + "}"
    else:
        text = str(value)
    text = one_line(text)
    return text if len(text) <= limit else text[:limit - 3] + "..."
