"""YAML -> validated, frozen config objects (SPEC §8).

The models below are the contract: every key SPEC §8 names keeps its name and meaning. Their
defaults are the values of configs/default.yaml (SPEC §8: "defaults in configs/default.yaml"),
which spells every key out, so a config that leaves a key out gets default.yaml's value.

Loading (`load_config` / `parse_config`) is YAML safe-loading with duplicate keys rejected and the
line of every key kept, then `--set` overrides and `--seed`, then the models, then the size check
(SPEC §8: a config too big for the machine is refused up front). Every failure is one
`ConfigError` line:

    <file>: <dotted.key.path> (line N): expected <what>, found <what was found>

The first problem in file order is reported, followed by ` (and N more)` when there are others.
The "expected" wording is derived from the same JSON Schema `config_schema()` gives editors, so
the two never disagree.
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (AfterValidator, BaseModel, ConfigDict, Field, ValidationError,
                      ValidationInfo, WithJsonSchema, field_validator)
from pydantic_core import PydanticCustomError

from hairgen.errors import ConfigError

NAME_PATTERN = r"^[A-Za-z0-9._-]{1,64}$"
NAME_WORDS = "a name of 1 to 64 letters, digits, '-', '_' or '.' (not only dots)"

# Peak memory of a build per vertex of the full-resolution mesh, bytes (SPEC §8 size check).
# Per vertex: positions, dPdu, dPdv, N and the displaced copy (5 x 24 B), normals and tangents
# (48 B), u, v, part (17 B), ~2 faces of 3 int64 (48 B) with their normals and areas (~64 B):
# ~300 B, doubled for the transient copies of the weld, the decimator and the exporters.
BYTES_PER_VERTEX = 600


def _invalid(expected: str, **ctx: Any) -> PydanticCustomError:
    """A validation error in our own words: the formatter prints ctx['expected'] as is."""
    return PydanticCustomError("hairgen", "expected {expected}", {"expected": expected, **ctx})


class _Model(BaseModel):
    # strict: a bool is not a number and the string "0.1" is not a float; the tuple fields below
    # relax only the container (a YAML list is fine), never their items.
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


Finite = Annotated[float, Field(allow_inf_nan=False)]
Unit = Annotated[float, Field(ge=0, le=1)]
_List = Field(strict=False)  # a YAML list (or a tuple) where the model holds a tuple


class Shape(_Model):
    """SPEC §1: one radius R = Rs = Rc and one height H = Hc, metres."""

    radius: float = Field(0.1, gt=0, le=100, description="R: radius of the cap and the back, m")
    height: float = Field(0.3, gt=0, le=1000, description="H: length of the back, metres")


class Sampling(_Model):
    """SPEC §1: intervals of the uniform (u, v) grid. No upper bounds here: the size check
    (SPEC §8, `limits`) is what refuses a grid too big."""

    segments: int = Field(1024, ge=8, multiple_of=2, description=(
        "intervals around a full turn of the cap; even, the back gets segments/2"))
    cap_rings: int = Field(256, ge=2, description="intervals in v on the cap, crown to rim")
    back_rings: int = Field(512, ge=1, description="intervals in v on the back, joint to tips")


class Term(_Model):
    """One sine term of V_w: sin(2π·freq·t)·amp (waves: a_i, b_i; sway: e_k, f_k)."""

    freq: Finite = Field(description="cycles over v = 0..1 (a_i or e_k)")
    amp: Finite = Field(description="b_i of α·N (waves) or f_k of α·dPdu (sway)")


class Lock(_Model):
    """A lock groove N·sin(2πu·c_j)·d_j: freq is whole so the grooves close at u = 0 = 1."""

    freq: Finite = Field(multiple_of=1, description="c_j: grooves around a full turn, whole")
    amp: Finite = Field(description="d_j: depth of the grooves, of α·N")


class Noise(_Model):
    """SPEC §2: noise_1/f = amp · Σ_o noise(freq·2^o·P/R + offset_o) / 2^o."""

    amp: Finite = Field(0.1, description="amplitude of the 1/f noise")
    freq: float = Field(2.0, gt=0, le=1e4, description="base frequency, cycles per R")
    octaves: int = Field(5, ge=1, le=16, description="number of octaves o")
    signed: bool = Field(True, description="use 2·noise − 1 (zero mean) instead of noise")
    turbulence: bool = Field(False, description="use |2·noise − 1| (RenderMan's dented look)")


class Displacement(_Model):
    """SPEC §2: P_v = P + α·(dPdv + V_w + N·noise_1/f(P))."""

    alpha: Finite = Field(0.02, description="α: scale of the whole displacement")
    flow: bool = Field(True, description="keep the α·dPdv term of the paper")
    waves: tuple[Term, ...] = Field((Term(freq=2.75, amp=-0.25),), strict=False, description=(
        "a_i, b_i: N·sin(2πv·a_i)·b_i, crests across the strands"))
    locks: tuple[Lock, ...] = Field(
        (Lock(freq=7.0, amp=0.1), Lock(freq=20.0, amp=0.035), Lock(freq=64.0, amp=0.01)),
        strict=False, description="c_j, d_j: N·sin(2πu·c_j)·d_j, grooves along the strands")
    sway: tuple[Term, ...] = Field((Term(freq=1.0, amp=1.3),), strict=False, description=(
        "e_k, f_k: dPdu·sin(2πv·e_k)·f_k, strands swung sideways"))
    noise: Noise = Noise()


class Seam(_Model):
    """SPEC §3: width of the C¹ blend band on each side of the joint, as a fraction of v."""

    blend: float = Field(0.15, ge=0, le=0.5, description="0 gives a plain C0 weld")


class Decimate(_Model):
    """SPEC §4: target_faces or ratio (of the welded mesh's faces), not both."""

    model_config = ConfigDict(json_schema_extra={"not": {
        "required": ["target_faces", "ratio"],
        "properties": {"target_faces": {"type": "integer"}, "ratio": {"type": "number"}}}})

    method: Literal["fast-simplification", "pymeshlab", "none"] = "fast-simplification"
    target_faces: Annotated[int, Field(ge=100)] | None = Field(
        None, description="faces to keep (null and no ratio: 50000)")
    ratio: Annotated[float, Field(gt=0, le=1)] | None = Field(
        None, description="fraction of the welded mesh's faces to keep")

    @field_validator("ratio")
    @classmethod
    def _one_target(cls, ratio: float | None, info: ValidationInfo) -> float | None:
        # On ratio rather than the model, so that the message cites ratio's line.
        if ratio is not None and info.data.get("target_faces") is not None:
            raise _invalid("target_faces or ratio, not both", found="both")
        return ratio

    def faces_for(self, full_faces: int) -> int:
        """The face count to decimate to, from a full-resolution face count."""
        if self.ratio is not None:
            return max(100, round(full_faces * self.ratio))
        return self.target_faces if self.target_faces is not None else 50_000


class UV(_Model):
    """SPEC §5."""

    method: Literal["flow", "xatlas", "none"] = "flow"
    resolution: int = Field(2048, ge=64, le=16384, description="texels along a side")
    padding: int = Field(4, ge=0, le=64, description="texels between charts")


# "An array of 3 numbers" rather than pydantic's prefixItems, which editors on draft 7 ignore.
_COLOR_SCHEMA = {"type": "array", "items": {"type": "number", "minimum": 0, "maximum": 1},
                 "minItems": 3, "maxItems": 3,
                 "description": "Cs: linear RGB of the hair, each in 0..1"}


class Material(_Model):
    """The paper's RenderMan plastic (§4): Ka, Kd, Ks, roughness and the hair colour Cs."""

    color: Annotated[tuple[Unit, Unit, Unit], WithJsonSchema(_COLOR_SCHEMA)] = Field(
        (0.20, 0.10, 0.04), strict=False)
    roughness: float = Field(0.1, gt=0, le=1, description="RenderMan roughness")
    specular: Unit = Field(0.5, description="Ks")
    diffuse: Unit = Field(0.5, description="Kd")
    ambient: Unit = Field(1.0, description="Ka")


class Export(_Model):
    """SPEC §6."""

    formats: tuple[Literal["obj", "glb", "usd"], ...] = Field(
        ("obj", "glb", "usd"), strict=False, json_schema_extra={"uniqueItems": True})
    usd_format: Literal["usda", "usdc", "usdz"] = "usda"

    @field_validator("formats")
    @classmethod
    def _unique(cls, formats: tuple[str, ...]) -> tuple[str, ...]:
        if len(set(formats)) != len(formats):
            raise _invalid("a list of obj, glb, usd, each at most once")
        return formats


class Preview(_Model):
    """SPEC §7."""

    enabled: bool = True
    width: int = Field(1024, ge=16, le=8192, description="pixels")
    height: int = Field(1024, ge=16, le=8192, description="pixels")
    view: Literal["three-quarter-back", "back", "side", "front"] = "three-quarter-back"


class Limits(_Model):
    """SPEC §8: refuse configs whose estimated size exceeds the machine, up front."""

    max_vertices: int = Field(40_000_000, ge=1, description=(
        "refuse a config whose full-resolution mesh would have more vertices"))


def _variant_key(key: str) -> str:
    """A variants key names a config value by the --set syntax (SPEC §9)."""
    parts = _split_path(key)
    if parts is None:
        raise _invalid("a dotted key path like sampling.segments")
    if parts[0] == "variants":
        raise _invalid("a config key path outside variants")
    problem = _walk_path(parts, full=True)[1]
    if problem is not None:
        raise PydanticCustomError("hairgen_path", "unknown key path", {"problem": problem[1]})
    return key


def _one_draw(draw: dict[str, tuple]) -> dict[str, tuple]:
    """{uniform: [lo, hi]} (finite numbers, lo <= hi) or {choice: [value, ...]} (SPEC §9)."""
    (kind, values), = draw.items() if len(draw) == 1 else [(None, ())]
    if kind == "choice" and values:
        return draw
    if kind == "uniform" and len(values) == 2 and values[0] <= values[1] and all(
            type(x) in (int, float) and math.isfinite(x) for x in values):
        return draw
    raise _invalid("{uniform: [lo, hi]} with lo <= hi, or {choice: [value, ...]}")


VariantKey = Annotated[str, AfterValidator(_variant_key)]
Draw = Annotated[dict[Literal["uniform", "choice"], Annotated[tuple, _List]],
                 AfterValidator(_one_draw),
                 Field(json_schema_extra={"minProperties": 1, "maxProperties": 1})]


class Variants(_Model):
    """SPEC §9 (batch only): a grid and/or random draws over dotted config keys."""

    grid: dict[VariantKey, Annotated[tuple, _List, Field(min_length=1)]] = Field(
        {}, description="dotted.key: [values]; every combination is a variant")
    count: int = Field(0, ge=0, description="number of random draws")
    random: dict[VariantKey, Draw] = Field(
        {}, description="dotted.key: {uniform: [lo, hi]} or {choice: [values]}")


def _name(name: str) -> str:
    if name.strip(".") == "":
        raise _invalid(NAME_WORDS)  # "." and ".." would name the output folder's parents
    return name


class Config(_Model):
    """A hairgen config (SPEC §8): one wave-hair asset, the paper's displaced hemisphere and
    half-cylinder. Keys left out take the defaults shown here, the values of
    configs/default.yaml."""

    name: Annotated[str, AfterValidator(_name)] = Field(
        "wavy-hair", pattern=NAME_PATTERN, json_schema_extra={"not": {"pattern": r"^\.+$"}},
        description="asset name, also the output folder and file names")
    seed: int = Field(7, ge=0, lt=2**63, description="seed of every random draw")
    shape: Shape = Shape()
    sampling: Sampling = Sampling()
    displacement: Displacement = Displacement()
    seam: Seam = Seam()
    decimate: Decimate = Decimate()
    uv: UV = UV()
    material: Material = Material()
    export: Export = Export()
    preview: Preview = Preview()
    limits: Limits = Limits()
    variants: Variants | None = Field(None, description="batch only (SPEC §9)")


# --------------------------------------------------------------------------------------------
# Public functions


def load_config(path: str | os.PathLike, overrides: list[str] | tuple[str, ...] = (),
                seed: int | None = None) -> Config:
    """Read, validate and size-check the config file at `path` (SPEC §8).

    `overrides` are `--set` arguments `KEY.PATH=VALUE` (VALUE a YAML scalar or flow value),
    applied in order; `seed`, when given, replaces the file's seed (`--seed`). Raises ConfigError
    with a one-line message naming the file, key path and line."""
    source = str(path)
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{source}: expected a config file, found no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{source}: expected a config file, found a directory") from None
    except OSError as exc:
        raise ConfigError(f"{source}: expected a readable config file, "
                          f"found {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{source}: expected UTF-8 text, found the byte "
                          f"0x{raw[exc.start]:02x} at offset {exc.start}") from None
    return parse_config(text, source, overrides, seed)


def parse_config(text: str, source: str, overrides: list[str] | tuple[str, ...] = (),
                 seed: int | None = None) -> Config:
    """Like `load_config` on YAML `text`; `source` names it in messages (e.g. the file path)."""
    loader = _Loader(text, source, rank=0)
    data = loader.load()
    if data is _EMPTY:
        raise ConfigError(f"{source}: expected a mapping of config keys, found an empty file")
    if not isinstance(data, dict):
        found = "a list" if isinstance(data, list) else _show(data, strings=False)
        raise ConfigError(f"{source}: line {loader.where[()].line}: expected a mapping of config "
                          f"keys, found {found}")
    issues, where, bad = loader.issues, loader.where, loader.bad
    for rank, arg in enumerate(overrides, start=1):
        _apply_override(data, where, issues, bad, arg, rank)
    if seed is not None:
        _replace(where, ("seed",), _Where("--seed", None, len(overrides) + 1))
        data["seed"] = seed
    try:
        cfg = Config.model_validate(data)
    except ValidationError as exc:
        cfg = None
        issues += [i for err in exc.errors(include_url=False) if (i := _issue(err, where, bad))]
    if issues:
        issues.sort(key=lambda i: i.order)
        more = f" (and {len(issues) - 1} more)" if len(issues) > 1 else ""
        raise ConfigError(issues[0].text + more)
    _check_size(cfg, where)
    return cfg


def config_schema() -> dict:
    """JSON Schema (draft 2020-12) of a config file, for editors and `hairgen schema`."""
    return json.loads(json.dumps(_schema()))


def resolved_dict(cfg: Config) -> dict:
    """The fully resolved config as JSON-ready plain data (tuples as lists), for the manifest.
    `Config.model_validate(resolved_dict(cfg)) == cfg`."""
    return cfg.model_dump(mode="json")


def config_sha256(cfg: Config) -> str:
    """SHA-256 (hex) of the canonical JSON of `resolved_dict(cfg)`: sorted keys, compact
    separators, ASCII. The same resolved config gives the same digest however it was written."""
    canonical = json.dumps(resolved_dict(cfg), sort_keys=True, separators=(",", ":"),
                           allow_nan=False)
    return hashlib.sha256(canonical.encode("ascii")).hexdigest()


def estimate_vertices(cfg: Config) -> int:
    """Vertices of the full-resolution welded mesh (SPEC §1, §3): the pole, cap_rings rings of
    `segments` on the cap (the meridian shared), back_rings rows of segments/2 + 1 on the back
    (its top row is the cap's rim)."""
    s = cfg.sampling
    return 1 + s.cap_rings * s.segments + s.back_rings * (s.segments // 2 + 1)


# --------------------------------------------------------------------------------------------
# YAML with positions

_EMPTY = object()
_Path = tuple[str | int, ...]
_MAX_NODES = 100_000  # a config has a few hundred; this stops alias bombs


@dataclass(frozen=True)
class _Where:
    """Where a value came from: the file (rank 0), the rank-th --set, or --seed (last)."""

    source: str
    line: int | None  # 1-based; None for --set / --seed
    rank: int = 0


@dataclass(frozen=True)
class _Issue:
    order: tuple[int, int]  # (rank, line): file order, then --set in argument order, then --seed
    text: str


class _Loader(yaml.SafeLoader):
    """yaml.SafeLoader that rejects duplicate and non-string keys, records where every key and
    list item stands (`where`, by key path), and reads YAML 1.2 floats such as 1e-3 as numbers
    (YAML 1.1 wants 1.0e-3, so 1e-3 would silently be a string).

    `base` is the key path the document is put at (a --set value); `rank` orders sources."""

    def __init__(self, text: str, source: str, rank: int = 0, base: _Path = ()):
        super().__init__(text)
        self.source, self.rank, self.base = source, rank, base
        self.where: dict[_Path, _Where] = {}
        self.issues: list[_Issue] = []
        self.bad: set[_Path] = set()  # paths already reported: no second message at or below
        self._nodes = 0
        self._open: set[int] = set()
        self._pairs: dict[int, list] = {}

    def load(self) -> Any:
        """The document as plain dicts, lists and scalars, or _EMPTY; ConfigError on bad YAML."""
        head = f"{self.source}: " + (f"{_dotted(self.base)}: " if self.base else "")
        try:
            node = self.get_single_node()
            if node is None:
                return _EMPTY
            self.where.setdefault(self.base, self._where_of(node))
            return self._value(node, self.base)
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            line = f"line {mark.line + 1}: " if mark is not None and self.rank == 0 else ""
            # "but found another document" needs its context ("expected a single document")
            words = [exc.context] if exc.context and (exc.problem or "").startswith("but") else []
            problem = " ".join(words + [exc.problem or ""]).strip()
            problem = f" ({problem})" if problem else ""
            raise ConfigError(_one_line(f"{head}{line}expected valid YAML, found a syntax "
                                        f"error{problem}")) from None
        except yaml.YAMLError as exc:
            raise ConfigError(_one_line(f"{head}expected valid YAML, found {exc}")) from None
        except RecursionError:
            raise ConfigError(f"{head}expected YAML nested less deeply, "
                              "found too many levels") from None
        finally:
            self.dispose()

    def _where_of(self, node: yaml.Node) -> _Where:
        return _Where(self.source, node.start_mark.line + 1 if self.rank == 0 else None, self.rank)

    def _report(self, path: _Path, node: yaml.Node, problem: str, dropped: bool = False) -> None:
        """Record a problem; `dropped`: the value at path was dropped, so say nothing else of it."""
        if dropped:
            self.bad.add(path)
        self.issues.append(_issue_text(path, self._where_of(node), problem))

    def _value(self, node: yaml.Node, path: _Path) -> Any:
        self._nodes += 1
        if self._nodes > _MAX_NODES:
            raise ConfigError(f"{self.source}: expected at most {_MAX_NODES} YAML values, "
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

    def _pairs_of(self, node: yaml.MappingNode, path: _Path) -> list[tuple[str, Any, Any]]:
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
                found = f"the key {_show(key)}" if scalar else f"{_node_kind(key_node)} as a key"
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


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def _node_kind(node: yaml.Node) -> str:
    return {yaml.MappingNode: "a mapping", yaml.SequenceNode: "a list"}.get(type(node), "a scalar")


# --------------------------------------------------------------------------------------------
# --set and --seed

_KEY = r"[^.\[\]\s=]+"
_KEY_PATH = re.compile(rf"{_KEY}(?:\.{_KEY}|\[[0-9]+\])*")
_KEY_PART = re.compile(rf"({_KEY})|\[([0-9]+)\]")


def _split_path(text: str) -> _Path | None:
    """'displacement.locks[1].freq' -> ('displacement', 'locks', 1, 'freq'); None if malformed."""
    if not _KEY_PATH.fullmatch(text):
        return None
    return tuple(name if name else int(index) for name, index in _KEY_PART.findall(text))


def _join(parts: _Path) -> str:
    """The inverse of _split_path."""
    return "".join(f"[{p}]" if isinstance(p, int) else ("." if i else "") + p
                   for i, p in enumerate(parts))


def _walk_path(parts: _Path, full: bool = False) -> tuple[_Path, tuple[_Path, str] | None]:
    """Check a key path against the schema. Returns (path, None), with the part after a free
    mapping (variants.grid) joined into one key, or (_, (bad path, problem text)). `full`: the
    did-you-mean names the whole path rather than the sibling key."""
    node, path = _schema(), ()
    for i, part in enumerate(parts):
        node = _nonnull(node)
        if isinstance(part, int):
            if node.get("type") != "array":
                return path, (path + (part,), f"expected a key name, found the index [{part}]")
            node = node["items"]
        elif "properties" in node:
            if part not in node["properties"]:
                return path, (path + (part,), _unknown_key(part, list(node["properties"]),
                                                           path if full else None))
            node = node["properties"][part]
        elif isinstance(node.get("additionalProperties"), dict):
            return path + (_join(parts[i:]),), None
        elif node.get("type") == "array":
            return path, (path + (part,), f"expected an index such as {_dotted(path)}[0], "
                                          f"found the key {part!r}")
        else:
            return path, (path + (part,), f"expected nothing below {_dotted(path)}, "
                                          f"found the key {part!r}")
        path += (part,)
    return path, None


def _apply_override(data: dict, where: dict, issues: list, bad: set, arg: str, rank: int) -> None:
    """Apply one --set KEY.PATH=VALUE to the loaded data (SPEC §9), recording problems."""
    key, eq, text = arg.partition("=")
    parts = _split_path(key.strip()) if eq else None
    if parts is None:
        issues.append(_Issue((rank, 0), _one_line(f"--set {arg}: expected KEY=VALUE")))
        return
    here = _Where("--set", None, rank)
    path, problem = _walk_path(parts)
    if problem is not None:
        issues.append(_issue_text(problem[0], here, problem[1]))
        return
    loader = _Loader(text, "--set", rank, base=path)
    value = loader.load()
    value = None if value is _EMPTY else value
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
            issues.append(_issue_text(path[:i + 2], here, f"expected an existing item (the "
                                      f"list has {len(child)}), found index {index}"))
            return
        parent = child
    parent[path[-1]] = value
    _replace(where, path, here)
    where.update(loader.where)
    issues.extend(loader.issues)
    bad.update(loader.bad)


def _default_at(path: _Path) -> list:
    """A copy of the default list at `path` (a key path of mappings), or []."""
    value: Any = resolved_dict(Config())
    for part in path:
        value = value.get(part) if isinstance(value, dict) else None
    return list(value) if isinstance(value, list) else []


def _replace(where: dict, path: _Path, source: _Where) -> None:
    """The value at `path` now comes from `source`: forget the file's lines at and below it."""
    for p in [p for p in where if p[:len(path)] == path]:
        del where[p]
    where[path] = source


# --------------------------------------------------------------------------------------------
# Messages

_PLAIN_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _dotted(path: _Path) -> str:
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


def _one_line(text: str) -> str:
    return " ".join(text.splitlines())


def _issue_text(path: _Path, where: _Where, problem: str) -> _Issue:
    loc = _dotted(path)
    line = f"line {where.line}" if where.line is not None else ""
    if loc:
        head = f"{where.source}: {loc}" + (f" ({line})" if line else "")
    else:
        head = f"{where.source}" + (f": {line}" if line else "")
    return _Issue((where.rank, where.line or 0), _one_line(f"{head}: {problem}"))


def _lookup(where: dict, path: _Path) -> _Where:
    """Where the value at `path` came from: the nearest recorded key at or above it."""
    for n in range(len(path), -1, -1):
        if path[:n] in where:
            return where[path[:n]]
    return _Where("config", None)


_WORDS = {"int_type": "an integer", "int_from_float": "an integer", "float_type": "a number",
          "bool_type": "true or false", "string_type": "a string", "model_type": "a mapping",
          "dict_type": "a mapping", "tuple_type": "a list", "list_type": "a list"}


def _issue(err: dict, where: dict, bad: set) -> _Issue | None:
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
    node = _schema_at(loc)
    if kind == "extra_forbidden" or (key_error and kind == "literal_error"):
        parent = _nonnull(_schema_at(loc[:-1]) or {})
        names = list(parent.get("properties") or parent.get("propertyNames", {}).get("enum", ()))
        problem = _unknown_key(loc[-1], names)
    elif kind == "hairgen_path":
        problem = ctx["problem"]
    else:
        if kind == "hairgen":
            expected = ctx["expected"]
        elif node is not None:
            expected = _describe(node, finite=kind == "finite_number")
        else:
            expected = _WORDS.get(kind, "a valid value")
        if "found" in ctx:
            found = ctx["found"]
        elif kind == "missing":
            found = "nothing (the key is missing)"
        else:
            found = _show(value, strings=key_error or (node is not None and _wants_string(node)))
        problem = f"expected {expected}, found {found}"
        if kind == "literal_error" and isinstance(value, str) and node is not None:
            close = _close(value, [str(v) for v in _nonnull(node).get("enum", ())], cutoff=0.5)
            problem += f"; did you mean {close!r}?" if close else ""
    return _issue_text(loc, _lookup(where, loc), problem)


def _close(word: str, choices: list[str], cutoff: float) -> str | None:
    """The choice most like `word` (ignoring case), if any is close enough."""
    lowered = {c.lower(): c for c in choices}
    found = difflib.get_close_matches(word.lower(), list(lowered), n=1, cutoff=cutoff)
    return lowered[found[0]] if found else None


def _unknown_key(key: Any, siblings: list[str], prefix: _Path | None = None) -> str:
    """'unknown key; did you mean ...?': the same key in another section if there is exactly one,
    else the closest sibling key (difflib). With `prefix`, the suggestion is the whole path."""
    elsewhere = [p for p in _key_paths() if p.rsplit(".", 1)[-1] == key]
    if len(elsewhere) == 1:  # the right key in the wrong section
        return f"unknown key here; did you mean {elsewhere[0]!r}?"
    close = _close(str(key), siblings, cutoff=0.6)
    if close:
        hint = _dotted(prefix + (close,)) if prefix is not None else close
        return f"unknown key; did you mean {hint!r}?"
    return "unknown key; expected one of " + ", ".join(siblings)


def _show(value: Any, strings: bool = True, limit: int = 80) -> str:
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
        text = "[" + ", ".join(_show(v, limit=limit) for v in value) + "]"
    elif isinstance(value, dict):
        text = "{" + ", ".join(f"{k}: {_show(v, limit=limit)}" for k, v in value.items()) + "}"
    else:
        text = str(value)
    text = _one_line(text)
    return text if len(text) <= limit else text[:limit - 3] + "..."


# --------------------------------------------------------------------------------------------
# The JSON Schema: editors' view of the config, and the source of the "expected" wording


@functools.cache
def _schema() -> dict:
    schema = Config.model_json_schema()
    schema.pop("title", None)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "hairgen config", **schema}


@functools.cache
def _key_paths() -> tuple[str, ...]:
    """Every dotted key path of mappings (not inside lists, not variants), for 'did you mean'."""
    out = []

    def walk(node: dict, path: _Path) -> None:
        for name, child in (_nonnull(node).get("properties") or {}).items():
            if path + (name,) != ("variants",):
                out.append(_dotted(path + (name,)))
                walk(child, path + (name,))
    walk(_schema(), ())
    return tuple(out)


def _deref(node: dict) -> dict:
    while "$ref" in node:
        node = _schema()["$defs"][node["$ref"].rsplit("/", 1)[-1]]
    return node


def _nonnull(node: dict) -> dict:
    """The node itself, or the non-null branch of an optional value."""
    node = _deref(node)
    for branch in node.get("anyOf", ()):
        if _deref(branch).get("type") != "null":
            return _deref(branch)
    return node


def _schema_at(path: _Path) -> dict | None:
    node = _schema()
    for part in path:
        node = _nonnull(node)
        if isinstance(part, int):
            node = node.get("items")
        elif "properties" in node:
            node = node["properties"].get(part)
        else:
            node = node.get("additionalProperties")
        if not isinstance(node, dict):
            return None
    return node


def _wants_string(node: dict) -> bool:
    node = _deref(node)
    return (node.get("type") == "string" or "enum" in node
            or any(_wants_string(b) for b in node.get("anyOf", ())))


def _num(x: float) -> str:
    if isinstance(x, float) and x.is_integer():
        x = int(x)
    if isinstance(x, int) and x >= 2**32 and x & (x - 1) == 0:
        return f"2^{x.bit_length() - 1}"
    return str(x)


def _describe(node: dict, finite: bool = False) -> str:
    """What a schema node accepts, in words: 'an even integer >= 8', 'one of usda, usdc, usdz'."""
    node = _deref(node)
    if "anyOf" in node:
        return " or ".join(_describe(b, finite) for b in node["anyOf"])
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
        bounds = [f"{op} {_num(node[k])}" for k, op in ops if k in node]
        return " ".join([words, " and ".join(bounds)]).strip()
    if kind == "string":
        return NAME_WORDS if node.get("pattern") == NAME_PATTERN else "a string"
    if kind == "boolean":
        return "true or false"
    if kind == "null":
        return "null"
    if kind == "array":
        items = _deref(node.get("items") or {})
        if "enum" in items:
            return ("a list of " + ", ".join(map(str, items["enum"]))
                    + (", each at most once" if node.get("uniqueItems") else ""))
        size = node.get("minItems")
        if items and size is not None and size == node.get("maxItems"):
            return f"a list of {size} items, each {_describe(items)}"
        if items:
            return f"a list, each item {_describe(items)}"
        return "a non-empty list" if size else "a list"
    if kind == "object":
        names = list(node.get("properties") or ())
        return "a mapping with keys " + ", ".join(names) if names else "a mapping"
    return "a valid value"


# --------------------------------------------------------------------------------------------
# Size check (SPEC §8)


def _machine_memory() -> int | None:
    """Bytes of memory this process can have: physical memory, or a smaller cgroup limit;
    None where the platform does not say."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        total = None
    for limit_file in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            limit = int(Path(limit_file).read_text().strip())
        except (OSError, ValueError):
            continue  # absent, or "max"
        total = limit if total is None else min(total, limit)
    return total


def _gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB"


def _check_size(cfg: Config, where: dict) -> None:
    """Refuse a mesh bigger than limits.max_vertices or the machine's memory (SPEC §8)."""
    n = estimate_vertices(cfg)
    # Cite the last source that touched sampling: its --set, or the file's sampling line.
    touched = [w for p, w in where.items() if p[:1] == ("sampling",)]
    at = max(touched, key=lambda w: w.rank) if touched else _Where(where[()].source, None)
    if at.rank == 0 and ("sampling",) in where:
        at = where[("sampling",)]
    if n > cfg.limits.max_vertices:
        raise ConfigError(_issue_text(("sampling",), at, (
            f"expected at most {cfg.limits.max_vertices} vertices (limits.max_vertices), found "
            f"an estimated {n} (1 + cap_rings*segments + back_rings*(segments/2 + 1))")).text)
    memory = _machine_memory()
    if memory is not None and n * BYTES_PER_VERTEX > memory:
        raise ConfigError(_issue_text(("sampling",), at, (
            f"expected a mesh that fits in this machine's {_gib(memory)} of memory, found an "
            f"estimated {n} vertices needing ~{_gib(n * BYTES_PER_VERTEX)} "
            f"(~{BYTES_PER_VERTEX} bytes each)")).text)


# --------------------------------------------------------------------------------------------
# Batch variants (SPEC §9)


def config_schema_at(key: str) -> dict | None:
    """The JSON Schema node of a dotted config key (list items by `.0.` or `[0]`), or None."""
    parts = _split_path(key)
    if parts is None:
        return None
    node = _schema_at(tuple(0 if isinstance(p, str) and p.isdigit() else p for p in parts))
    return None if node is None else _nonnull(node)


def variant_config(base: Config, values: dict[str, Any], source: str, label: str) -> Config:
    """`base` with each dotted key of `values` set to its value, validated and size-checked like
    a config. ConfigError messages name the variant: `<source>: variant <label>: <key>: ...`."""
    data = resolved_dict(base)
    here = _Where(f"{source}: variant {label}", None)
    for key, value in values.items():
        parts = _split_path(key)
        if parts is None:
            raise ConfigError(_issue_text((), here, f"expected a dotted key path, found {key!r}")
                              .text)
        node, path = data, ()
        for i, part in enumerate(parts):
            if isinstance(node, list) and isinstance(part, str) and part.isdigit():
                part = int(part)
            last = i == len(parts) - 1
            if isinstance(node, list) and isinstance(part, int):
                if part >= len(node):
                    raise ConfigError(_issue_text(path + (part,), here, (
                        f"expected an existing item (the list has {len(node)}), found index "
                        f"{part}")).text)
            elif not isinstance(node, dict):
                raise ConfigError(_issue_text(path, here, f"expected a mapping, found "
                                              f"{_show(node)}").text)
            path += (part,)
            if last:
                node[part] = value
            else:
                if isinstance(node, dict) and node.get(part) is None:
                    node[part] = {}
                node = node[part]
    return validate_data(data, here.source)


def validate_data(data: Any, source: str) -> Config:
    """A config from plain data (a parsed YAML mapping), validated and size-checked like a
    file; ConfigError messages start with `source` and name the key path."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping of config keys, found "
                          f"{_show(data, strings=False)}")
    where = {(): _Where(source, None)}
    try:
        cfg = Config.model_validate(data)
    except ValidationError as exc:
        issues = [i for err in exc.errors(include_url=False) if (i := _issue(err, where, set()))]
        issues.sort(key=lambda i: i.order)
        more = f" (and {len(issues) - 1} more)" if len(issues) > 1 else ""
        raise ConfigError(issues[0].text + more) from None
    _check_size(cfg, where)
    return cfg


def as_config(cfg: Any, source: str | None = None) -> tuple[Config, str]:
    """(Config, how messages name it) of a Config, a config file's path, or a config's parsed
    YAML (a dict): what the public `build` and `batch` accept."""
    if isinstance(cfg, Config):
        return cfg, source or "config"
    if isinstance(cfg, (str, os.PathLike)):
        return load_config(cfg), source or str(cfg)
    return validate_data(cfg, source or "config"), source or "config"
