"""Exporters (SPEC §6): each format module has a pure `encode(...) -> {filename: bytes}`.

The registry maps a config format name of the shell to the module that encodes it; modules are
imported only when their format is asked for. `abc` (alembic.py) encodes the strands (SPEC §12),
not the shell, so it is not in the registry; cards.py writes the hair cards' OBJ and GLB files
(SPEC §13), which USD holds in the shell's component. `write_folder` is the one place files reach the disk: an
asset folder appears complete, manifest last, or not at all.
"""

from __future__ import annotations

import errno
import importlib
import os
import re
import shutil
import socket
import tempfile
from pathlib import Path
from typing import Callable

from hairgen.errors import BuildError, OutputFolderError

# config format name -> module under hairgen.exporters, the shell's formats
FORMATS = {"obj": "obj", "glb": "gltf", "usd": "usd"}


def encode(fmt: str, mesh, plastic, name: str, export_cfg,
           usd_stage: tuple[str, float] = ("Y", 1.0), curves=None,
           usd_asset: dict | None = None, cards=None) -> dict[str, bytes]:
    """Encode one format of the asset; mesh is in the format's file frame (SPEC §6: Y up,
    metres; SPEC §11: a head file's). usd_stage: the USD layer's (upAxis, metersPerUnit);
    curves: the strands (SPEC §12, `strands.Strands` in the same frame), which USD holds;
    usd_asset: the USD interface's `version` and `thumbnail` (`usd.encode`'s keywords);
    cards: the hair cards (SPEC §13) as (levels [CardMesh] in the same frame, material), which
    USD holds (OBJ and GLB write them as files of their own: `cards.encode_cards`)."""
    module = importlib.import_module(f"hairgen.exporters.{FORMATS[fmt]}")
    if fmt == "usd":
        return module.encode(mesh, plastic, name, usd_format=export_cfg.usd_format,
                             stage=usd_stage, curves=curves, cards=cards, **(usd_asset or {}))
    return module.encode(mesh, plastic, name)


def encode_levels(fmt: str, levels: list, plastics: list, name: str, export_cfg,
                  usd_stage: tuple[str, float] = ("Y", 1.0), curves=None,
                  usd_asset: dict | None = None, cards=None) -> dict[str, bytes]:
    """Encode one format of a LOD chain (SPEC §4), levels in the export frame, LOD0 first, and
    each level's material (`plastics`; they differ only in the level's baked maps, SPEC §10):
    OBJ and GLB one file set per level named `<name>_LOD<n>` (Unreal's and Unity's suffix), USD
    one asset `<name>.<usd_format>` holding every level in its variantSet `LOD` (and the cards',
    `encode`'s, in its variantSet `cards`)."""
    module = importlib.import_module(f"hairgen.exporters.{FORMATS[fmt]}")
    if fmt == "usd":
        return module.encode_levels(levels, plastics, name, usd_format=export_cfg.usd_format,
                                    stage=usd_stage, curves=curves, cards=cards,
                                    **(usd_asset or {}))
    files = {}
    for k, (level, plastic) in enumerate(zip(levels, plastics, strict=True)):
        files.update(module.encode(level, plastic, f"{name}_LOD{k}"))
    return files


def check_out(out: str | os.PathLike, key: str = "out") -> None:
    """Raise OutputFolderError (one line naming `key` and the path) where `out` cannot hold asset
    folders: it or a parent of it is not a folder, or the nearest one that exists is not
    writable; before a build starts, so that it does not fail after its work. Creates nothing."""
    out = Path(out)
    found = out
    while not found.exists() and found.parent != found:
        found = found.parent
    which = "" if found == out else f"its parent {found} "
    if found.exists() and not found.is_dir():
        kind = "a file" if found.is_file() else "not a folder"
        raise OutputFolderError(f"{key} {out}: {which}is {kind}, expected a folder")
    if found.is_dir() and not os.access(found, os.W_OK | os.X_OK):
        raise OutputFolderError(f"{key} {out}: {which or 'the folder '}is not writable")


def write_folder(folder: Path, files: dict[str, bytes],
                 last: Callable[[], dict[str, bytes]]) -> dict[str, bytes]:
    """Write `files`, then the files `last()` returns (the manifest, which is written last and
    times the writing too), as the asset folder `folder`, all or nothing (SPEC §6): into a fresh
    staging folder beside it (same file system), renamed into place when complete. On any
    failure the staging folder is removed and an older asset folder stays as it was. Staging
    folders that a killed build left beside it are removed first. Returns every file written;
    raises BuildError on OSError."""
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_staging(folder.parent, folder.name)
        staging = Path(tempfile.mkdtemp(prefix=_prefix(folder.name), suffix=".partial",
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


# Staging and replaced folders are named `.<asset>.<pid>@<host>.<random>.partial|.old`, so that
# a later build can tell those of a build that was killed (its process gone from this host)
# from those of one still running beside it (SPEC §9: builds and batches run at once).
HOST = re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname().split(".")[0]) or "host"
_TEMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>[0-9]+)@(?P<host>[A-Za-z0-9-]+)\.[^.]+"
                   r"\.(?:partial|old)$")


def _prefix(name: str) -> str:
    return f".{name}.{os.getpid()}@{HOST}."


def remove_stale_staging(parent: Path, name: str | None = None) -> None:
    """Remove the staging and replaced folders in `parent` (of asset `name`, or of any) whose
    build's process is gone from this host."""
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return
    for entry in entries:
        m = _TEMP.match(entry.name)
        if not m or (name is not None and m["name"] != name) or m["host"] != HOST:
            continue
        if not _alive(int(m["pid"])):
            shutil.rmtree(entry.path, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process
    return True


_REPLACE_ATTEMPTS = 64


def _publish(staging: Path, folder: Path) -> None:
    """Move a complete staging folder into place, replacing an older asset folder if any.

    The asset folder is complete or absent at every moment a reader could look (absent only
    between moving an older one aside and renaming the new one in). Builds publishing the same
    folder at once each rename a whole folder in, so the last one wins and nothing is mixed.
    """
    os.chmod(staging, 0o755)
    for _ in range(_REPLACE_ATTEMPTS):
        try:
            os.rename(staging, folder)
            return
        except OSError as exc:
            if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOTDIR, errno.EISDIR):
                raise
        old = Path(tempfile.mkdtemp(prefix=_prefix(folder.name), suffix=".old",
                                    dir=folder.parent))
        try:
            os.rename(folder, old / folder.name)
        except FileNotFoundError:
            pass  # another build moved it aside first
        finally:
            shutil.rmtree(old, ignore_errors=True)
    raise BuildError(f"writing {folder}: other builds kept replacing it; "
                     f"{_REPLACE_ATTEMPTS} attempts to publish failed")
