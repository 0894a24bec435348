"""YAML safe-loading that keeps where every value stands (SPEC §8): duplicate keys, tags and
non-string keys are reported with their lines rather than loaded, and the line of every key and
list item is recorded by key path for the messages."""

from __future__ import annotations

import re
from typing import Any

import yaml

from hairgen.config.messages import Issue, Where, dotted, issue_text, one_line, show
from hairgen.config.schema import KeyPath
from hairgen.errors import ConfigError

EMPTY = object()  # what an empty document loads as
# What YAML 1.1 (PyYAML's reader) refuses in a stream: NUL and the other control characters
# but tab, newline and carriage return, and the non-characters.
_UNPRINTABLE = re.compile("[^\x09\x0A\x0D\x20-\x7E\x85\xA0-\uD7FF\uE000-\uFFFD"
                          "\U00010000-\U0010FFFF]")
MAX_NODES = 100_000  # a config has a few hundred; this stops alias bombs


class Loader(yaml.SafeLoader):
    """yaml.SafeLoader that rejects duplicate and non-string keys, records where every key and
    list item stands (`where`, by key path), and reads YAML 1.2 floats such as 1e-3 as numbers
    (YAML 1.1 wants 1.0e-3, so 1e-3 would silently be a string).

    `base` is the key path the document is put at (a --set value); `rank` orders sources."""

    def __init__(self, text: str, source: str, rank: int = 0, base: KeyPath = ()):
        bad = _UNPRINTABLE.search(text)
        if bad is not None:  # a config error, where PyYAML's reader would raise at once
            head = f"{source}: " + (f"{dotted(base)}: " if base else "")
            line = text.count("\n", 0, bad.start()) + 1
            where = f"line {line}: " if rank == 0 else ""
            raise ConfigError(f"{head}{where}expected YAML text, found the control character "
                              f"U+{ord(bad.group()):04X}")
        super().__init__(text)
        self.source, self.rank, self.base = source, rank, base
        self.where: dict[KeyPath, Where] = {}
        self.issues: list[Issue] = []
        self.bad: set[KeyPath] = set()  # paths already reported: no second message at or below
        self._nodes = 0
        self._open: set[int] = set()
        self._pairs: dict[int, list] = {}

    def load(self) -> Any:
        """The document as plain dicts, lists and scalars, or EMPTY; ConfigError on bad YAML."""
        head = f"{self.source}: " + (f"{dotted(self.base)}: " if self.base else "")
        try:
            node = self.get_single_node()
            if node is None:
                return EMPTY
            self.where.setdefault(self.base, self._where_of(node))
            return self._value(node, self.base)
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            line = f"line {mark.line + 1}: " if mark is not None and self.rank == 0 else ""
            # "but found another document" needs its context ("expected a single document")
            words = [exc.context] if exc.context and (exc.problem or "").startswith("but") else []
            problem = " ".join(words + [exc.problem or ""]).strip()
            problem = f" ({problem})" if problem else ""
            raise ConfigError(one_line(f"{head}{line}expected valid YAML, found a syntax "
                                        f"error{problem}")) from None
        except yaml.YAMLError as exc:
            raise ConfigError(one_line(f"{head}expected valid YAML, found {exc}")) from None
        except RecursionError:
            raise ConfigError(f"{head}expected YAML nested less deeply, "
                              "found too many levels") from None
        finally:
            self.dispose()

    def _where_of(self, node: yaml.Node) -> Where:
        return Where(self.source, node.start_mark.line + 1 if self.rank == 0 else None, self.rank)

    def _report(self, path: KeyPath, node: yaml.Node, problem: str, dropped: bool = False) -> None:
        """Record a problem; `dropped`: the value at path was dropped, so say nothing else of it."""
        if dropped:
            self.bad.add(path)
        self.issues.append(issue_text(path, self._where_of(node), problem))

    def _value(self, node: yaml.Node, path: KeyPath) -> Any:
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise ConfigError(f"{self.source}: expected at most {MAX_NODES} YAML values, "
                              "found more (aliases expanding?)")
        if isinstance(node, yaml.ScalarNode):
            plain = node.tag in self.yaml_constructors  # null, bool, int, float, str, timestamp...
        else:
            plain = node.tag == "tag:yaml.org,2002:" + (
                "map" if isinstance(node, yaml.MappingNode) else "seq")  # not !!set, !!omap...
        if not plain:
            tag = node.tag.replace("tag:yaml.org,2002:", "!!")
            self._report(path, node, f"expected plain YAML data, found the tag {tag}", dropped=True)
            return None
        if isinstance(node, yaml.ScalarNode):
            return self.construct_object(node, deep=True)
        if id(node) in self._open:
            self._report(path, node, "expected plain YAML data, found a recursive alias",
                         dropped=True)
            return None
        self._open.add(id(node))
        try:
            if isinstance(node, yaml.SequenceNode):
                out = []
                for i, item in enumerate(node.value):
                    self.where.setdefault(path + (i,), self._where_of(item))
                    out.append(self._value(item, path + (i,)))
                return out
            result = {}
            for key, key_node, value_node in self._pairs_of(node, path):
                self.where.setdefault(path + (key,), self._where_of(key_node))
                result[key] = self._value(value_node, path + (key,))
            return result
        finally:
            self._open.discard(id(node))

    def _pairs_of(self, node: yaml.MappingNode, path: KeyPath) -> list[tuple[str, Any, Any]]:
        """(key, key node, value node) of a mapping, each key once. A duplicate key is reported
        (the first value is kept); merge keys (<<) are expanded, an explicit key overriding a
        merged one and an earlier merged mapping a later one (YAML's merge rules). Cached by
        node, since an alias visits a node again."""
        if id(node) in self._pairs:
            return self._pairs[id(node)]
        merged: dict[str, tuple] = {}
        explicit: dict[str, tuple] = {}
        for key_node, value_node in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                sources = (value_node.value if isinstance(value_node, yaml.SequenceNode)
                           else [value_node])
                for src in sources:
                    if not isinstance(src, yaml.MappingNode):
                        self._report(path, src, "expected a mapping or a list of mappings after "
                                     f"<<, found {_node_kind(src)}")
                        continue
                    for key, k, v in self._pairs_of(src, path):
                        merged.setdefault(key, (k, v))
                continue
            scalar = isinstance(key_node, yaml.ScalarNode)
            key = self.construct_object(key_node, deep=True) if scalar else None
            if not isinstance(key, str):
                found = f"the key {show(key)}" if scalar else f"{_node_kind(key_node)} as a key"
                self._report(path, key_node, f"expected a key name, found {found}")
            elif key in explicit:
                first = explicit[key][0].start_mark.line + 1
                again = f" (first on line {first})" if self.rank == 0 else ""
                self._report(path + (key,), key_node,
                             f"expected each key once, found it again{again}")
            else:
                explicit[key] = (key_node, value_node)
        pairs = [(key, k, v) for key, (k, v) in (merged | explicit).items()]
        self._pairs[id(node)] = pairs
        return pairs


Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def _node_kind(node: yaml.Node) -> str:
    return {yaml.MappingNode: "a mapping", yaml.SequenceNode: "a list"}.get(type(node), "a scalar")
