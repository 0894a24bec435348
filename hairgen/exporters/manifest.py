"""manifest.json (SPEC §6): what was built, from what, how long each stage took, what it weighs.

Written last, after every other file, so its presence means the asset is complete.
"""

from __future__ import annotations

import hashlib
import json


def file_entry(data: bytes) -> dict:
    """Size and SHA-256 of a file's bytes."""
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


# From this many bytes in all, the files are hashed on two threads (hashlib lets go of the GIL):
# a LOD chain with its maps is ~100 MB, 0.08 s of SHA-256 on one core
THREADED_FROM = 16 * 2**20


def file_entries(files: dict[str, bytes]) -> dict[str, dict]:
    """`file_entry` of every file, by name, sorted."""
    names = sorted(files)
    if sum(len(files[name]) for name in names) < THREADED_FROM:
        return {name: file_entry(files[name]) for name in names}
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=2, thread_name_prefix="hairgen-hash") as pool:
        return dict(zip(names, pool.map(file_entry, [files[name] for name in names])))


def encode(manifest: dict) -> bytes:
    """Stable JSON: sorted keys, two-space indent, a final newline."""
    return (json.dumps(manifest, indent=2, sort_keys=True, allow_nan=False) + "\n").encode()
