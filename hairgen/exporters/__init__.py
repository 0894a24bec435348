"""Exporters (SPEC §6): each format module has a pure `encode(...) -> {filename: bytes}`.

The registry maps a config format name to the function that encodes it; modules are imported
only when their format is asked for. `write_folder` is the one place files reach the disk: an
asset folder appears complete, manifest last, or not at all.
"""

from __future__ import annotations

import importlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable

from hairgen.errors import BuildError

# config format name -> module under hairgen.exporters
FORMATS = {"obj": "obj", "glb": "gltf", "usd": "usd"}


def encode(fmt: str, mesh, plastic, name: str, export_cfg) -> dict[str, bytes]:
    """Encode one format of the asset; mesh is in the export frame (Y up)."""
    module = importlib.import_module(f"hairgen.exporters.{FORMATS[fmt]}")
    if fmt == "usd":
        return module.encode(mesh, plastic, name, usd_format=export_cfg.usd_format)
    return module.encode(mesh, plastic, name)


def write_folder(folder: Path, files: dict[str, bytes],
                 last: Callable[[], dict[str, bytes]]) -> dict[str, bytes]:
    """Write `files`, then the files `last()` returns (the manifest, which is written last and
    times the writing too), as the asset folder `folder`, all or nothing (SPEC §6): into a fresh
    staging folder beside it (same file system), renamed into place when complete. On any
    failure the staging folder is removed and an older asset folder stays as it was. Returns
    every file written; raises BuildError on OSError."""
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".partial",
                                        dir=folder.parent))
    except OSError as exc:
        raise BuildError(f"cannot write into {folder.parent}: {exc.strerror or exc}") from exc
    try:
        _write(staging, files)
        final = last()
        _write(staging, final)
        _publish(staging, folder)
    except BaseException as exc:
        shutil.rmtree(staging, ignore_errors=True)
        if isinstance(exc, OSError):
            raise BuildError(f"writing {folder}: {exc}") from exc
        raise
    return {**files, **final}


def _write(staging: Path, files: dict[str, bytes]) -> None:
    for filename, data in files.items():
        (staging / filename).write_bytes(data)


def _publish(staging: Path, folder: Path) -> None:
    """Move a complete staging folder into place, replacing an older asset folder if any.

    The asset folder is complete or absent at every moment a reader could look, except between
    the two renames when an older folder is being replaced.
    """
    os.chmod(staging, 0o755)
    if folder.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".old", dir=folder.parent))
        os.rename(folder, old / folder.name)
        os.rename(staging, folder)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(staging, folder)
