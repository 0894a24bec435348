"""A build held at the start of a named stage, so that a test can stop it mid-way for certain.

With HAIRGEN_HOLD=<stage>:<path> in a build's environment, a build that starts <stage> while the
file <path> exists takes it (renames it to <path>.held, so one build of many is held) and waits
until <path>.held is removed; a signal meanwhile lands in the wait, as it would in the stage.
Without <path>, or without the variable, a stage starts at once.
"""

from __future__ import annotations

import os
import time

HOLD_ENV = "HAIRGEN_HOLD"


def at(stage: str) -> None:
    """Wait here if HAIRGEN_HOLD names `stage` and its file is there to take."""
    held, _, path = os.environ.get(HOLD_ENV, "").partition(":")
    if held != stage or not path:
        return
    try:
        os.rename(path, f"{path}.held")  # atomic: of builds racing for it, one takes it
    except FileNotFoundError:
        return
    while os.path.exists(f"{path}.held"):
        time.sleep(0.01)
