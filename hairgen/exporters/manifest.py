"""manifest.json (SPEC §6): what was built, from what, how long each stage took, what it weighs.

Written last, after every other file, so its presence means the asset is complete.
"""

from __future__ import annotations

import functools
import hashlib
import json


def file_entry(data: bytes) -> dict:
    """Size and SHA-256 of a file's bytes."""
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


# From this many bytes in all (a LOD chain with its maps), the files are hashed on two threads,
# since hashlib lets go of the GIL.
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


# distributions whose versions the manifest records, by stage that uses them
LIBRARIES = ("numpy", "numba", "scipy", "pydantic", "PyYAML", "fast-simplification",
             "pymeshlab", "xatlas", "usd-core", "pyrender2", "PyOpenGL", "OpenEXR")
# and, in a build fitted to a head (SPEC §11), those that read and measure it
HEAD_LIBRARIES = ("trimesh", "libigl", "embreex")
# ... and in a build with hair cards (SPEC §13), the renderer that measures them alpha-tested
CARDS_LIBRARIES = ("moderngl",)


def document(cfg, version: str, stages: dict, reports: dict, preview: dict,
             full_resolution: dict, files: dict[str, bytes], seconds: float,
             levels: list | None = None) -> dict:
    """The manifest's content (SPEC §6) of a build of `cfg` (`config.Config`) by hairgen
    `version`: its config resolved and hashed, the libraries' versions, each stage's seconds
    and mesh statistics (`stages`), the stages' reports ({"weld": ..., "decimate": ..., "uv":
    ..., and "bake" where it baked}), the preview's entry, the welded mesh's size, every file's
    size and hash, the seconds so far; and `lods` where `levels` (a LOD chain's meshes, LOD0
    first) are given."""
    from hairgen.config import config_sha256, resolved_dict

    doc = {
        "hairgen": version,
        "name": cfg.name,
        "seed": cfg.seed,
        "config": resolved_dict(cfg),
        "config_sha256": config_sha256(cfg),
        "libraries": library_versions(
            LIBRARIES + (HEAD_LIBRARIES if "head" in reports else ())
            + (CARDS_LIBRARIES if "cards" in reports else ())),
        "stages": stages,
        **reports,
        "preview": preview,
        "full_resolution": full_resolution,
        "files": file_entries(files),
        "seconds": seconds,
    }
    if levels is not None:
        doc["lods"] = lods_summary(cfg.name, levels, reports["decimate"], reports["uv"], files)
    return doc


def lods_summary(name: str, levels: list, decimate_report: dict, uv_report: dict,
                 files: dict[str, bytes]) -> list[dict]:
    """The manifest's `lods`: per level (a `Mesh`) its name, faces, vertices, budget, deviation
    from the full-resolution surface, UV use and texel density, and the files that hold it (the
    USD file holds every level, in its variantSet LOD)."""
    out = []
    # the USD asset holds every level: its interface and the layers under it (SPEC §6)
    usd_files = {f"{name}.usda", f"{name}.usdc", f"{name}.usdz", f"{name}_payload.usdc",
                 f"{name}_geo.usdc", f"{name}_mtl.usdc"}
    uv_levels = uv_report.get("levels") or [{} for _ in levels]
    for k, (level, dec, uv) in enumerate(zip(levels, decimate_report["levels"], uv_levels)):
        stem = f"{name}_LOD{k}"
        out.append({
            "level": k, "name": stem, "faces": len(level.faces), "vertices": len(level.vertices),
            "target_faces": dec["target_faces"],
            **{key: dec[key] for key in ("deviation_max_m", "deviation_rms_m",
                                          "deviation_max_fraction", "deviation_rms_fraction")},
            **{key: uv[key] for key in ("uv_utilization", "texel_density") if key in uv},
            "files": sorted(f for f in files
                            if f.startswith((stem + ".", stem + "_"))
                            or f in usd_files),
        })
    return out


def head_section(character, section, measured: dict) -> dict:
    """The manifest's `head` (SPEC §11) of a build fitted to `character`
    (`head.character.Character`) by the config's head `section`: the head file's name and
    SHA-256, its units (and whether inferred) and axes, the fit (R, shape.cap, the cap's centre
    in the file's frame and units), each format's 4x4 from the design frame to its file's
    frame, and the `measured` guarantees (`head.measure.measure`)."""
    import numpy as np

    fit, head = character.fit, character.fit.head
    centre = fit.to_file @ np.array([0.0, 0.0, 0.0, 1.0])
    return {
        "file": character.file,
        "sha256": character.sha256,
        "units": head.units,
        "units_inferred": head.inferred,
        "metres_per_unit": head.metres_per_unit,
        "up": head.up,
        "forward": head.forward,
        "clearance": section.clearance,
        "fit": {
            "radius": _rounded(fit.cap.radius),
            "cap": {"width": _rounded(fit.cap.width), "depth": _rounded(fit.cap.depth),
                    "height": _rounded(fit.cap.height)},
            "centre_in_file": [_rounded(c) for c in centre[:3]],
            "rim": section.rim,
            "scalp_faces": fit.cap.scalp,
        },
        "frames": {fmt: [[_rounded(x) for x in row] for row in matrix]
                   for fmt, matrix in character.frames().items()},
        **measured,
    }


def _rounded(x: float, digits: int = 9) -> float:
    """`x` to `digits` decimals, no negative zero: the same fit writes the same bytes."""
    return round(float(x), digits) + 0.0


def library_versions(dists=LIBRARIES) -> dict[str, str]:
    """{distribution: version} of the installed ones among `dists` (the manifest's list by
    default), looked up once per process."""
    return {dist: v for dist in dists if (v := installed_version(dist)) is not None}


@functools.cache
def installed_version(dist: str) -> str | None:
    """The installed version of distribution `dist`, or None."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return None
