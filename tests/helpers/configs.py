"""The one-line message a bad config text gives, and the words the name rule is said in."""

from __future__ import annotations

import pytest

from hairgen.config import parse_config
from hairgen.errors import ConfigError

NAME = "a name of 1 to 64 letters, digits, '-', '_' or '.' (not only dots)"


def error_of(text: str, source: str = "bad.yaml", **kw) -> str:
    with pytest.raises(ConfigError) as info:
        parse_config(text, source, **kw)
    return str(info.value)
