"""The extras check: a config that asks for what an optional extra installs, on a machine without
it, is refused up front with the one line that installs it, before any work is done."""

from __future__ import annotations

import importlib.util

from hairgen.config.messages import issue_text, lookup
from hairgen.config.models import Config
from hairgen.errors import ConfigError

# format -> (the module its extra installs, the extra's name)
EXTRAS = {"abc": ("alembic3d", "alembic")}


def needs(fmt: str) -> str:
    """What format `fmt` needs and the command that installs it, in words."""
    extra = EXTRAS[fmt][1]
    return (f"{fmt} needs the {extra} extra: pip install 'hairgen[{extra}]' "
            f"(in a clone: pip install '.[{extra}]')")


def check_extras(cfg: Config, where: dict) -> None:
    """Raise ConfigError where `export.formats` names a format whose extra is not installed, or
    abc (the strands' file) with no strands to write. `where`: key path -> Where of the loaded
    config."""
    for fmt in cfg.export.formats:
        if fmt not in EXTRAS:
            continue
        if fmt == "abc" and cfg.strands.count == 0:
            path = ("export", "formats")
            raise ConfigError(issue_text(path, lookup(where, path),
                                         "abc needs strands (strands.count > 0)").text)
        if importlib.util.find_spec(EXTRAS[fmt][0]) is None:
            path = ("export", "formats")
            raise ConfigError(issue_text(path, lookup(where, path), needs(fmt)).text)
