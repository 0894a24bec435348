"""The memory a stage freed, handed back to the system (`trim`).

glibc's malloc keeps what is freed in its heaps for the next allocation: after a stage whose
temporaries were many and large (the bake's maps), the build process keeps their pages
resident while the later stages and the workers beside it (the preview's render, the USD
writer) reach their own peaks. `trim` returns the free pages (glibc's public `malloc_trim`, as
dask.distributed's workers do); where the C library has none (macOS, Windows, musl) it does
nothing. The values computed are the same either way.
"""

from __future__ import annotations

import ctypes
import sys
import threading

_lock = threading.Lock()
_trim = []  # [glibc's malloc_trim, or None], found on first use


def trim() -> bool:
    """Return the free pages of this process's malloc heaps to the system; True where some
    were."""
    with _lock:
        if not _trim:
            _trim.append(_malloc_trim())
        found = _trim[0]
    return found is not None and bool(found(0))


def _malloc_trim():
    if not sys.platform.startswith("linux"):
        return None
    try:
        found = ctypes.CDLL(None).malloc_trim  # the C library the interpreter runs on
    except (OSError, AttributeError):
        return None
    found.argtypes, found.restype = [ctypes.c_size_t], ctypes.c_int
    return found
