"""One variant's build, wherever it runs, and the record a batch keeps of it (SPEC §9).

A record is small plain data (no file bytes), so a batch's memory stays flat as it grows:

    id, name, seed, draw, values   what the variant is (variants.Variant)
    status                         "built", "reused" (its folder was complete for the same
                                   resolved config) or "failed"
    error                          one line, for a failed variant
    seconds, faces                 the build's manifest seconds and final face count
    files                          {file name: {bytes, sha256}} of every file but manifest.json
                                   (whose timings differ from build to build)
"""

from __future__ import annotations

import json
from pathlib import Path

from hairgen.config import config_sha256
from hairgen.errors import HairgenError

MANIFEST = "manifest.json"


def record(variant, status: str, *, error: str | None = None, manifest: dict | None = None,
           faces: int | None = None) -> dict:
    """The batch's record of a variant; a manifest gives its seconds, faces and files."""
    files = {}
    seconds = None
    if manifest is not None:
        files = {name: entry for name, entry in sorted(manifest["files"].items())
                 if name != MANIFEST}
        seconds = manifest.get("seconds")
        faces = faces if faces is not None else final_faces(manifest)
    return {"id": variant.id, "name": variant.name, "seed": variant.seed, "draw": variant.draw,
            "values": dict(variant.values), "status": status, "error": error,
            "seconds": seconds, "faces": faces, "files": files}


def final_faces(manifest: dict) -> int | None:
    """The asset's face count: the mesh after the last stage that recorded one."""
    faces = None
    for stage in manifest.get("stages", {}).values():
        if isinstance(stage, dict) and "mesh" in stage:
            faces = stage["mesh"]["faces"]
    return faces


def complete(folder: Path, variant) -> dict | None:
    """The manifest of `folder` where it is a complete build of this variant's resolved config
    (manifest present, same config SHA-256 and head file SHA-256, every listed file there at its
    size), else None."""
    try:
        manifest = json.loads((folder / MANIFEST).read_text())
        if manifest.get("config_sha256") != config_sha256(variant.config):
            return None
        if variant.character is not None and (
                manifest["head"]["sha256"] != variant.character.sha256):
            return None  # the head file at that path changed
        for name, entry in manifest["files"].items():
            if (folder / name).stat().st_size != entry["bytes"]:
                return None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return manifest


def failure_text(exc: BaseException) -> str:
    """One line saying why a variant failed."""
    if isinstance(exc, HairgenError):
        text = str(exc)
    else:  # a bug: still one line, and the batch goes on
        text = f"internal error: {type(exc).__name__}: {exc}"
    return " ".join(text.split())


def build_into(variant, batch_dir: Path, worker, cores: int | None = None) -> dict:
    """Build a variant into `batch_dir/<name>-<id>/` here, with the given preview worker (or
    None: no preview) on `cores` cores; its record, "failed" with the error where the build
    failed."""
    from hairgen.pipeline import build

    try:
        result = build(variant.config, batch_dir, preview=worker is not None, worker=worker,
                       cores=cores, character=variant.character)
    except Exception as exc:  # one variant's failure never stops the batch
        return record(variant, "failed", error=failure_text(exc))
    return record(variant, "built", manifest=result.manifest, faces=len(result.mesh.faces))


def build_files(variant, worker, cores: int | None = None
                ) -> tuple[dict, dict[str, bytes] | None, dict | None]:
    """Build a variant in memory: (record, files, manifest) for another process to write
    (a Dask worker's answer); files and manifest are None where it failed."""
    from hairgen.pipeline import make

    try:
        made = make(variant.config, preview=worker is not None, worker=worker, cores=cores,
                    character=variant.character)
    except Exception as exc:
        return record(variant, "failed", error=failure_text(exc)), None, None
    return (record(variant, "built", manifest=made.manifest, faces=len(made.mesh.faces)),
            made.files, made.manifest)
