"""Key paths and `--set KEY.PATH=VALUE` overrides (SPEC §9).

A key path names one config value: mapping keys joined by dots, list items by index, written
`displacement.waves[0].freq` or `displacement.waves.0.freq` (a purely numeric part is an index
where the schema has a list). The same syntax names the keys of `variants`.
"""

from __future__ import annotations

import re
from typing import Any

from hairgen.config.loader import EMPTY, Loader
from hairgen.config.messages import Issue, Where, dotted, issue_text, one_line, unknown_key
from hairgen.config.models import Config
from hairgen.config.schema import KeyPath, nonnull, schema

_KEY = r"[^.\[\]\s=]+"
_KEY_PATH = re.compile(rf"{_KEY}(?:\.{_KEY}|\[[0-9]+\])*")
_KEY_PART = re.compile(rf"({_KEY})|\[([0-9]+)\]")
_INDEX = re.compile(r"[0-9]+")


def split_path(text: str) -> KeyPath | None:
    """'displacement.locks[1].freq' -> ('displacement', 'locks', 1, 'freq'); None if malformed.
    A dotted numeric part stays a string ('locks.1' -> ('locks', '1')): only the schema can say
    whether it is an index (`walk_path`)."""
    if not _KEY_PATH.fullmatch(text):
        return None
    return tuple(name if name else int(index) for name, index in _KEY_PART.findall(text))


def _join(parts: KeyPath) -> str:
    """The inverse of split_path."""
    return "".join(f"[{p}]" if isinstance(p, int) else ("." if i else "") + p
                   for i, p in enumerate(parts))


def walk_path(parts: KeyPath, full: bool = False) -> tuple[KeyPath, tuple[KeyPath, str] | None]:
    """Check a key path against the schema. Returns (path, None), a numeric part where the schema
    has a list made an index and the parts after a free mapping (variants.grid) joined into one
    key as written, or (_, (bad path, problem text)). `full`: the did-you-mean names the whole
    path, spelt as written, rather than the sibling key."""
    node, path, written = schema(), (), ()
    for i, part in enumerate(parts):
        node = nonnull(node)
        is_list = node.get("type") == "array"
        if isinstance(part, str) and is_list and _INDEX.fullmatch(part):
            written, part = written + (part,), int(part)
        else:
            written += (part,)
        if isinstance(part, int):
            if not is_list:
                return path, (path + (part,), f"expected a key name, found the index [{part}]")
            node = node["items"]
        elif "properties" in node:
            if part not in node["properties"]:
                return path, (path + (part,), unknown_key(part, list(node["properties"]),
                                                          written[:-1] if full else None))
            node = node["properties"][part]
        elif isinstance(node.get("additionalProperties"), dict):
            return path + (_join(parts[i:]),), None
        elif is_list:
            return path, (path + (part,), f"expected an index such as {dotted(path)}[0], "
                                          f"found the key {part!r}")
        else:
            return path, (path + (part,), f"expected nothing below {dotted(path)}, "
                                          f"found the key {part!r}")
        path += (part,)
    return path, None


def apply_override(data: dict, where: dict, issues: list, bad: set, arg: str, rank: int) -> None:
    """Apply one --set KEY.PATH=VALUE to the loaded data, recording problems: `where` (key path
    -> Where) and `bad` (paths reported already) as the Loader keeps them, `issues` the list of
    Issue; `rank` orders this --set after the file and the ones before it."""
    key, eq, text = arg.partition("=")
    parts = split_path(key.strip()) if eq else None
    if parts is None:
        issues.append(Issue((rank, 0), one_line(f"--set {arg}: expected KEY=VALUE")))
        return
    here = Where("--set", None, rank)
    path, problem = walk_path(parts)
    if problem is not None:
        issues.append(issue_text(problem[0], here, problem[1]))
        return
    loader = Loader(text, "--set", rank, base=path)
    value = loader.load()
    value = None if value is EMPTY else value
    parent = data
    for i, part in enumerate(path[:-1]):
        index = path[i + 1] if isinstance(path[i + 1], int) else None
        child = parent.get(part) if isinstance(part, str) else parent[part]
        if child is None and isinstance(part, str):
            # A section or list the file leaves out: a list starts as its default, so that
            # material.color[1]=0.5 works; a mapping starts empty and validation fills defaults.
            child = parent[part] = {} if index is None else _default_at(path[:i + 1])
        if not isinstance(child, dict if index is None else list):
            return  # the file's own value is wrong there; validation reports it
        if index is not None and index >= len(child):
            issues.append(issue_text(path[:i + 2], here, f"expected an existing item (the "
                                     f"list has {len(child)}), found index {index}"))
            return
        parent = child
    parent[path[-1]] = value
    replace(where, path, here)
    where.update(loader.where)
    issues.extend(loader.issues)
    bad.update(loader.bad)


def _default_at(path: KeyPath) -> list:
    """A copy of the default list at `path` (a key path of mappings), or []."""
    value: Any = Config().model_dump(mode="json")
    for part in path:
        value = value.get(part) if isinstance(value, dict) else None
    return list(value) if isinstance(value, list) else []


def replace(where: dict, path: KeyPath, source: Where) -> None:
    """The value at `path` now comes from `source`: forget the file's lines at and below it."""
    for p in [p for p in where if p[:len(path)] == path]:
        del where[p]
    where[path] = source
