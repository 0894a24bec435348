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


# What `hairgen config` reads, said after each refusal.
_WANTS = "hairgen config wants a built asset folder (with manifest.json)"


def asset_config(folder: str | os.PathLike) -> tuple[Config, dict]:
    """(Config, manifest) of an asset folder's manifest.json (or of that file itself).

    The manifest's config is validated like a config (a manifest of an older hairgen gets
    today's defaults for keys it lacks). Raises ConfigError, one line saying what was given and
    what is wanted, where the path is no asset folder: a config file, a batch's folder, a folder
    without manifest.json, a JSON file that is not hairgen's manifest."""
    from hairgen.config import validate_data

    path = Path(folder)
    if not path.exists():
        raise ConfigError(f"{path}: no such folder; {_WANTS}")
    if path.is_dir():
        manifest = path / "manifest.json"
        if not manifest.is_file():
            if (path / "batch.json").is_file():
                raise ConfigError(f"{path} is a batch's folder; {_WANTS}: one of its "
                                  f"variants', e.g. {path}/<name>-<id>")
            raise ConfigError(f"{path} has no manifest.json; {_WANTS}")
    elif path.suffix.lower() in (".yaml", ".yml"):
        raise ConfigError(f"{path} is a config file; {_WANTS}; to check a config: hairgen "
                          f"validate {path}")
    else:
        manifest = path
    try:
        doc = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        if _is_config_text(manifest):
            raise ConfigError(f"{path} is a config file; {_WANTS}; to check a config: hairgen "
                              f"validate {path}") from None
        found = (f"line {exc.lineno}: {exc.msg}" if isinstance(exc, json.JSONDecodeError)
                 else " ".join(str(exc).split()))
        raise ConfigError(f"{manifest}: not JSON ({found}); {_WANTS}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("config"), dict):
        raise ConfigError(f"{manifest}: not hairgen's manifest (no resolved config in it); "
                          f"{_WANTS}")
    return validate_data(doc["config"], f"{manifest}: config"), doc


def _is_config_text(path: Path) -> bool:
    """Whether `path` reads as a YAML mapping with a hairgen config's `name` key: a config file
    named otherwise than .yaml."""
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return False
    return isinstance(data, dict) and "name" in data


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
