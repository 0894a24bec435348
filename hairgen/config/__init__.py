"""YAML -> validated, frozen config objects (SPEC §8).

    models.py     the keys: one frozen pydantic model per section, defaults of default.yaml
    bake.py       the bake section's keys (SPEC §10)
    material.py   the material section's keys, the colour map's among them (SPEC §7, §10)
    head.py       the head section's keys (SPEC §11)
    strands.py    the strands section's keys (SPEC §12)
    cards.py      the cards section's keys (SPEC §13), the atlas's padding
    loader.py     YAML safe-loading that keeps every key's line and rejects duplicate keys
    overrides.py  key paths (`displacement.waves[0].freq`, `...waves.0.freq`) and `--set`
    schema.py     the JSON Schema for editors, and the "expected ..." words of every message
    messages.py   the one-line messages, "did you mean"
    folds.py      the fold check: a shape the displacement would fold is refused up front
    budget.py     the displacement budget: a displacement that would fold the shell, or that
                  float64 cannot place at the grid's spacing, is refused up front, naming the
                  key to change and the largest value that builds
    reach.py      the budget's limits: how far each term can move a point, where the shell folds
    limits.py     the size check: a config too big for the machine is refused up front; and
                  the strands' thickness, refused where the scalp would fold; and cards
                  without strands enough
    extras.py     the extras check: a format whose optional extra is missing is refused up front
    grid.py       the budget's grid check: float64 at the grid's spacing
    explain.py    the budget spelt out, for `hairgen validate --explain`
    ranges.py     where the shipped looks live: values outside are legal, and warned of
    variants.py   a batch variant's config: a base config with key paths set (SPEC §9)
    dump.py       a built asset's resolved config back as YAML (`hairgen config FOLDER`)

Loading (`load_config` / `parse_config`) is YAML safe-loading with duplicate keys rejected and the
line of every key kept, then `--set` overrides and `--seed`, then the models, then the size
check and the displacement budget (with the fold check).
Every failure is one `ConfigError` line:

    <file>: <dotted.key.path> (line N): expected <what>, found <what was found>

The first problem in file order is reported, followed by ` (and N more)` when there are others.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from pydantic import ValidationError

from hairgen.config.budget import check_budget
from hairgen.config.cards import Alpha, Atlas, Cards
from hairgen.config.extras import check_extras
from hairgen.config.head import Head
from hairgen.config.limits import (BYTES_PER_VERTEX, check_cards, check_size, check_thickness,
                                   estimate_vertices)
from hairgen.config.loader import EMPTY, Loader
from hairgen.config.material import COLOR_MAP_KEYS, Variation
from hairgen.config.messages import Where, show, validation_issue
from hairgen.config.models import (NAME_PATTERN, UV, Back, Cap, Config, Decimate, Displacement,
                                   Export, Limits, Lock, Material, Noise, Preview, Sampling, Seam,
                                   Shape, Term, Variants)
from hairgen.config.overrides import apply_override, replace, split_path, walk_path
from hairgen.config.ranges import RANGES, Unusual, unusual_values
from hairgen.config.schema import KeyPath, config_schema
from hairgen.config.strands import Strands, Width
from hairgen.errors import ConfigError

# The validation context of every config: the variants keys' check (`models.Variants`) walks
# the JSON Schema of the models themselves, which models.py cannot import without a cycle.
KEY_PATHS = {"key_paths": (split_path, walk_path)}

__all__ = [
    "BYTES_PER_VERTEX", "NAME_PATTERN", "UV", "Alpha", "Atlas", "Back", "Cap", "Cards", "Config", "Decimate", "Displacement", "Export",
    "Head", "Limits", "Lock", "Material", "Noise", "Preview", "RANGES", "Sampling", "Seam",
    "Shape", "Strands", "Term", "Unusual", "Variants", "Variation", "Width", "as_config", "config_schema", "config_sha256",
    "estimate_vertices", "explain_config", "load_config", "load_config_origins", "parse_config",
    "resolved_dict",
    "unusual_values", "validate_data",
]


def load_config(path: str | os.PathLike, overrides: list[str] | tuple[str, ...] = (),
                seed: int | None = None) -> Config:
    """Read, validate and size-check the config file at `path` (SPEC §8).

    `overrides` are `--set` arguments `KEY.PATH=VALUE` (VALUE a YAML scalar or flow value),
    applied in order; `seed`, when given, replaces the file's seed (`--seed`). Raises ConfigError
    with a one-line message naming the file, key path and line."""
    return load_config_origins(path, overrides, seed)[0]


def load_config_origins(path: str | os.PathLike, overrides: list[str] | tuple[str, ...] = (),
                        seed: int | None = None) -> tuple[Config, dict]:
    """`load_config`, and where each value came from ({key path: `messages.Where`}: the file's
    line, the rank-th --set, --seed): what a later check of the config (a fitted head's
    budget, `pipeline.fit`) needs to name the key the user changed."""
    cfg, where = _validated(_read(path), str(path), overrides, seed)
    check_budget(cfg, where)
    return cfg, where


def explain_config(path: str | os.PathLike, overrides: list[str] | tuple[str, ...] = (),
                   seed: int | None = None) -> str:
    """The displacement budget of the config file at `path` (`hairgen validate --explain`):
    its terms, bound and margin, each check and each displacement key's range, and for a
    config outside the budget the refusal and its derivation; lines of text. Raises
    ConfigError as `load_config` does for every other problem."""
    from hairgen.config.explain import explain

    cfg, where = _validated(_read(path), str(path), overrides, seed)
    return explain(cfg, where, str(path))


def _read(path: str | os.PathLike) -> str:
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
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{source}: expected UTF-8 text, found the byte "
                          f"0x{raw[exc.start]:02x} at offset {exc.start}") from None


def parse_config(text: str, source: str, overrides: list[str] | tuple[str, ...] = (),
                 seed: int | None = None) -> Config:
    """Like `load_config` on YAML `text`; `source` names it in messages (e.g. the file path).

    This is also how to apply overrides to a config held in memory (a batch variant, SPEC §9):
    `parse_config(text, source, overrides=[f"{key}={json.dumps(value)}", ...])`, each key a
    key path as `variants` and `--set` write them (`displacement.waves.0.freq` or
    `displacement.waves[0].freq`), each value YAML (JSON is YAML). Later overrides win; the
    result is validated and size-checked as a whole, and a bad override is reported as
    `--set: <key path>: ...`."""
    cfg, where = _validated(text, source, overrides, seed)
    check_budget(cfg, where)
    return cfg


def _validated(text: str, source: str, overrides, seed) -> tuple[Config, dict]:
    """The config of YAML `text` with its overrides, validated and size-checked but not yet
    checked against the displacement budget, and where each of its values came from."""
    loader = Loader(text, source, rank=0)
    data = loader.load()
    if data is EMPTY:
        raise ConfigError(f"{source}: expected a mapping of config keys, found an empty file")
    if not isinstance(data, dict):
        found = "a list" if isinstance(data, list) else show(data, strings=False)
        raise ConfigError(f"{source}: line {loader.where[()].line}: expected a mapping of config "
                          f"keys, found {found}")
    issues, where, bad = loader.issues, loader.where, loader.bad
    for rank, arg in enumerate(overrides, start=1):
        apply_override(data, where, issues, bad, arg, rank)
    if seed is not None:
        replace(where, ("seed",), Where("--seed", None, len(overrides) + 1))
        data["seed"] = seed
    try:
        cfg = Config.model_validate(data, context=KEY_PATHS)
    except ValidationError as exc:
        cfg = None
        issues += [i for err in exc.errors(include_url=False)
                   if (i := validation_issue(err, where, bad))]
    if issues:
        issues.sort(key=lambda i: i.order)
        more = f" (and {len(issues) - 1} more)" if len(issues) > 1 else ""
        raise ConfigError(issues[0].text + more)
    check_size(cfg, where)
    check_extras(cfg, where)
    check_thickness(cfg, where)
    check_cards(cfg, where)
    return cfg, where


def validate_data(data, source: str, varied: tuple[KeyPath, ...] = ()) -> Config:
    """A config from plain data (a config's parsed YAML), validated and size-checked like a
    file; messages start with `source` and name the key path (no lines: there is no text).
    `varied`: the key paths set on a base config (a batch variant's), which a refusal of the
    displacement budget names first, as the keys the user changed."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping of config keys, found "
                          f"{show(data, strings=False)}")
    where = {(): Where(source, None)} | {path: Where(source, None, 1) for path in varied}
    try:
        cfg = Config.model_validate(data, context=KEY_PATHS)
    except ValidationError as exc:
        issues = [i for err in exc.errors(include_url=False)
                  if (i := validation_issue(err, where, set()))]
        issues.sort(key=lambda i: i.order)
        more = f" (and {len(issues) - 1} more)" if len(issues) > 1 else ""
        raise ConfigError(issues[0].text + more) from None
    check_size(cfg, where)
    check_extras(cfg, where)
    check_thickness(cfg, where)
    check_cards(cfg, where)
    check_budget(cfg, where)
    return cfg


def as_config(cfg, source: str | None = None) -> tuple[Config, str]:
    """(Config, how messages name it) of a Config, a config file's path, or a config's parsed
    YAML (a dict): what the public `build` and `batch` accept."""
    if isinstance(cfg, Config):
        return cfg, source or "config"
    if isinstance(cfg, (str, os.PathLike)):
        return load_config(cfg), source or str(cfg)
    return validate_data(cfg, source or "config"), source or "config"


def resolved_dict(cfg: Config) -> dict:
    """The fully resolved config as JSON-ready plain data (tuples as lists), for the manifest.
    `Config.model_validate(resolved_dict(cfg)) == cfg`. A null `head` and a default `strands`
    (none) are left out, so a config without them has the data, digest and batch ids it had
    before those sections (SPEC §11: "exactly as before")."""
    left_out: dict = {"head": True} if cfg.head is None else {}
    if cfg.cards is None:
        left_out["cards"] = True
    if cfg.strands == Strands():
        left_out["strands"] = True
    # the colour map's keys at their defaults, likewise (SPEC §10)
    plain = {k: True for k in COLOR_MAP_KEYS
             if getattr(cfg.material, k) == Material.model_fields[k].default}
    if plain:
        left_out["material"] = plain
    return cfg.model_dump(mode="json", exclude=left_out or None)


def config_sha256(cfg: Config) -> str:
    """SHA-256 (hex) of the canonical JSON of `resolved_dict(cfg)`: sorted keys, compact
    separators, ASCII. The same resolved config gives the same digest however it was written."""
    canonical = json.dumps(resolved_dict(cfg), sort_keys=True, separators=(",", ":"),
                           allow_nan=False)
    return hashlib.sha256(canonical.encode("ascii")).hexdigest()
