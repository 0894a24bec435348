"""A built asset's config back as YAML (`hairgen config FOLDER`): the resolved config in its
manifest, every key in default.yaml's order, ready to save and build.

The asset's name is kept (a batch variant's is `<name>-<id>`), because the name is inside the
files (the OBJ's `o` line, the USD's prim): the saved config then builds the same bytes. Floats
are written as Python's shortest repr, which reads back as the same double.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import yaml

from hairgen.config.models import Config
from hairgen.errors import ConfigError


def asset_config(folder: str | os.PathLike) -> tuple[Config, dict]:
    """(Config, manifest) of an asset folder's manifest.json (or of that file itself).

    The manifest's config is validated like a config (a manifest of an older hairgen gets
    today's defaults for keys it lacks). Raises ConfigError, one line, where the path is no
    asset folder."""
    from hairgen.config import validate_data

    path = Path(folder)
    manifest = path / "manifest.json" if path.is_dir() else path
    if not manifest.is_file():
        found = "no such folder" if not path.exists() else "a folder without manifest.json"
        raise ConfigError(f"{path}: expected an asset folder (with manifest.json), found {found}")
    try:
        doc = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{manifest}: expected a hairgen manifest (JSON), found "
                          f"{type(exc).__name__}: {exc}".splitlines()[0]) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("config"), dict):
        raise ConfigError(f"{manifest}: expected a hairgen manifest with its resolved config, "
                          "found no config in it")
    return validate_data(doc["config"], f"{manifest}: config"), doc


class _Flow(list):
    """A list written in flow style: [obj, glb, usd]."""


class _FlowMap(dict):
    """A mapping written in flow style: a list item such as {freq: 7.0, amp: 0.1}."""


class _Dumper(yaml.SafeDumper):
    pass


_Dumper.add_representer(_Flow, lambda d, v: d.represent_sequence(
    "tag:yaml.org,2002:seq", v, flow_style=True))
_Dumper.add_representer(_FlowMap, lambda d, v: d.represent_mapping(
    "tag:yaml.org,2002:map", v.items(), flow_style=True))


def _styled(value, in_list: bool = False):
    """Sections as blocks (as default.yaml writes them), lists of scalars and list items flow."""
    if isinstance(value, dict):
        items = {k: _styled(v) for k, v in value.items()}
        return _FlowMap(items) if in_list else items
    if isinstance(value, list):
        if all(not isinstance(v, (dict, list)) for v in value):
            return _Flow(value)
        return [_styled(v, in_list=True) for v in value]
    return value


def config_yaml(cfg: Config, header: str = "") -> str:
    """The config as YAML text: every key, nested in the models' (default.yaml's) order,
    sections as blocks, lists of numbers and list items in flow style; `header` lines written
    first as comments."""
    # every key, a null head too (resolved_dict leaves that out of the manifest)
    body = yaml.dump(_styled(cfg.model_dump(mode="json")), Dumper=_Dumper, sort_keys=False,
                     allow_unicode=True, width=100)
    lines = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return lines + ("\n" if lines else "") + body


def asset_config_yaml(folder: str | os.PathLike) -> str:
    """`config_yaml` of an asset folder's resolved config, with a header naming the folder, the
    hairgen that built it and the config's SHA-256."""
    from hairgen.config import config_sha256

    cfg, doc = asset_config(folder)
    digest = config_sha256(cfg)
    header = (f"The resolved config of {Path(folder)}\n"
              f"(its manifest.json: hairgen {doc.get('hairgen', '?')}, config_sha256 "
              f"{digest[:16]}...).\n"
              f"`hairgen build` of this file rebuilds the asset {cfg.name}, byte for byte.")
    return config_yaml(cfg, header)
