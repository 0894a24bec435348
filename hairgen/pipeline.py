"""build(config) -> Result: the stages of SPEC §1-§7 called in order, timed, checked, written.

Stages are plain functions; each gets only its config section and its own random stream
(SeedSequence(seed, spawn_key=(crc32(stage),)), so adding a stage never shifts another's draws).
Files are written into a staging folder beside the asset folder and renamed into place at the
end: an asset folder is complete or absent.

A LOD chain (`decimate.lods`, SPEC §4) is one mesh per level from the decimation on: the UV
stage fits one layout to every level, the exports write each level's files, the manifest lists
them under `lods`; the preview renders LOD0.
"""

from __future__ import annotations

import functools
import math
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from hairgen import __version__
from hairgen import hold
from hairgen.errors import BuildError, HairgenError
from hairgen.mesh import Mesh, disk_words, is_disk, to_export_frame, topology

# distributions whose versions the manifest records, by stage that uses them
_LIBRARIES = ["numpy", "numba", "scipy", "pydantic", "PyYAML", "fast-simplification",
              "pymeshlab", "xatlas", "usd-core", "pyrender2", "PyOpenGL", "OpenEXR"]


def stage_rng(seed: int, stage: str) -> np.random.Generator:
    """The random stream of one stage (STYLE: per-stage seeds, never the global RNG)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(zlib.crc32(stage.encode()),)))


@dataclass
class Result:
    folder: Path
    manifest: dict
    files: dict[str, bytes] = field(repr=False)
    mesh: Mesh = field(repr=False)  # LOD0 of a LOD chain
    levels: list[Mesh] | None = field(default=None, repr=False)  # a LOD chain's, LOD0 first


@dataclass
class Made:
    """A built asset in memory, not yet written: its files but the manifest, and the manifest's
    content (whose `seconds` is set when it is written, to time the writing too)."""

    name: str
    manifest: dict
    files: dict[str, bytes] = field(repr=False)
    mesh: Mesh = field(repr=False)
    started: float = field(repr=False)
    levels: list[Mesh] | None = field(default=None, repr=False)


# The config keys most likely behind a stage that breaks the disk (`_Timer.check`).
_CHECK_HINTS = {
    "weld": "the displacement folds it where the config check could not see: lower "
            "displacement.alpha, or widen seam.blend",
    "decimate": "decimate.target_faces (or ratio) asks for fewer faces than keep it whole",
    "uv": "try the other uv.method",
}


class _Timer:
    """Times stages, records mesh statistics after each and tells the progress callback."""

    def __init__(self, progress):
        self.stages: dict[str, dict] = {}
        self.progress = progress
        self.order: list[str] = []  # the stages in the order they started
        self.running: str | None = None

    def run(self, name: str, fn, *args, seconds: Callable[[], float] | None = None):
        """fn(*args) as stage `name`, timed; seconds(), if given, says afterwards what the stage
        took where that is not the time spent here (the preview, rendered in its worker)."""
        hold.at(name)  # a test's pause at the stage's start, where HAIRGEN_HOLD asks for one
        start = time.perf_counter()
        self.order.append(name)
        self.running = name
        if self.progress:
            self.progress(name, None)
        try:
            out = fn(*args)
        except HairgenError:
            raise
        except Exception as exc:  # a dependency failed: say which stage, keep the cause
            raise BuildError(f"{name} failed: {type(exc).__name__}: {exc}") from exc
        finally:
            self.running = None
        here = time.perf_counter() - start
        self.stages[name] = {"seconds": round(here, 4)}
        if seconds is not None:
            self.stages[name] = {"seconds": round(seconds(), 4), "waited": round(here, 4)}
        if self.progress:
            self.progress(name, self.stages[name]["seconds"])
        return out

    def mark(self) -> int:
        """Where in `order` the stage running now stands, else the next one to start: the
        stages from there on run beside whatever was started now."""
        return len(self.order) - (self.running is not None)

    def check_levels(self, name: str, levels: list[Mesh]) -> None:
        """`check` for a LOD chain: LOD0's statistics as the stage's mesh, every level's under
        `levels`; a level that breaks the disk fails the build."""
        stats = []
        for level in levels:
            self.check(name, level)
            stats.append(self.stages[name]["mesh"])
        self.stages[name]["mesh"] = stats[0]
        self.stages[name].setdefault("levels", [{} for _ in levels])
        for entry, st in zip(self.stages[name]["levels"], stats):
            entry["mesh"] = st

    def check(self, name: str, mesh: Mesh) -> None:
        """Record the mesh statistics after a stage; a stage that breaks the disk fails the build."""
        stats = topology(mesh)
        self.stages[name]["mesh"] = stats
        if not is_disk(stats):
            hint = f"; {_CHECK_HINTS[name]}" if name in _CHECK_HINTS else ""
            raise BuildError(f"{name}: the hair's surface is no longer one sheet (SPEC §3): "
                             f"{disk_words(stats)}{hint}")


def build(cfg, out: str | Path = "out", *, preview: bool = True,
          progress: Callable[[str, float | None], None] | None = None,
          worker=None, cores: int | None = None) -> Result:
    """Build one asset into `<out>/<name>/`, from a `config.Config`, a config file's path or a
    config's parsed YAML (a dict: validated like a file).

    progress(stage, seconds) is called when a stage starts (seconds None) and ends.
    worker: a started `preview.PreviewWorker` to render with, kept open for the caller's next
    builds (one pyrender import and GL context for many assets); else one is started for
    this build and closed after it.
    cores: how many cores the build may keep busy (None: all; 1: decimation's parts one after
    the other, as a batch running a build per core wants). The files are the same either way.
    Raises ConfigError for an invalid config, BuildError (or ExportError) with nothing left
    behind on failure.
    """
    return write(make(cfg, preview=preview, progress=progress, worker=worker, cores=cores), out)


def write(made: Made, out: str | Path = "out") -> Result:
    """Write a built asset as the folder `<out>/<name>/`, all or nothing, manifest last."""
    from hairgen.exporters import manifest, write_folder

    folder = Path(out) / made.name

    def manifest_file():
        made.manifest["seconds"] = round(time.perf_counter() - made.started, 4)
        return {"manifest.json": manifest.encode(made.manifest)}

    files = write_folder(folder, made.files, manifest_file)
    return Result(folder=folder, manifest=made.manifest, files=files, mesh=made.mesh,
                  levels=made.levels)


def make(cfg, *, preview: bool = True,
         progress: Callable[[str, float | None], None] | None = None, worker=None,
         cores: int | None = None) -> Made:
    """Build one asset in memory (`build` without the writing): what a process that does not
    write it returns (a Dask worker, SPEC §9). Its manifest's `seconds` is the build's so far."""
    from hairgen.config import as_config

    started = time.perf_counter()
    cfg, _ = as_config(cfg)
    timer = _Timer(progress)
    own = None
    if not (preview and cfg.preview.enabled):
        worker = None
    elif worker is None:
        from hairgen.preview import PreviewWorker

        # pyrender's import (~0.5 s) and its GL context happen in this worker, on the second
        # core, while the geometry is built here.
        worker = own = PreviewWorker(cfg.preview).start()
    try:
        return _make(cfg, timer, worker, started, parallel=cores is None or cores > 1)
    finally:
        if own is not None:
            own.close()


def _make(cfg, timer: "_Timer", worker, started: float, parallel: bool) -> Made:
    from hairgen import displace, surfaces, weld
    from hairgen.config import config_sha256, resolved_dict
    from hairgen.exporters import encode, encode_levels, manifest
    from hairgen.material import plastic as plastic_of

    seed = cfg.seed

    grid = timer.run("sample", surfaces.sample, cfg.shape, cfg.sampling)
    field_ = timer.run("displace", displace.displace, grid, cfg.displacement,
                       stage_rng(seed, "displace"))
    mesh, weld_report = timer.run("weld", weld.weld, grid, field_, cfg.seam)
    del grid, field_
    timer.check("weld", mesh)
    full_size = {"vertices": len(mesh.vertices), "faces": len(mesh.faces)}

    plastic = plastic_of(cfg.material)
    preview = _Preview(worker, plastic, cfg.preview, timer)

    decimate_report = {"method": "none"}
    levels = None  # a LOD chain's meshes, LOD0 first (SPEC §4); None: one mesh
    if cfg.decimate.lods is not None:
        levels, decimate_report = timer.run("decimate", _decimate_chain, mesh, cfg.decimate,
                                            cfg.shape, seed, preview, parallel)
        timer.check_levels("decimate", levels)
        mesh = levels[0]
    elif cfg.decimate.method != "none":
        from hairgen import decimate

        def decimate_stage(mesh, rng):
            # The preview needs only the final positions, faces and normals: it renders them
            # beside the rest of the decimation (the transfer and the deviation report), the
            # UV and the exports.
            geometry, simplified = decimate.simplify(mesh, cfg.decimate, rng,
                                                     parallel=parallel)
            preview.submit(geometry)
            return decimate.finish(simplified, cfg.shape, rng)

        mesh, decimate_report = timer.run("decimate", decimate_stage, mesh,
                                          stage_rng(seed, "decimate"))
        timer.check("decimate", mesh)
    preview.submit(mesh)  # where decimation did not

    uv_report = {"method": "none"}
    if cfg.uv.method != "none":
        from hairgen import uv

        if levels is not None:
            levels, uv_report = timer.run("uv", uv.unwrap_levels, levels, cfg.uv, cfg.shape)
            timer.check_levels("uv", levels)
            mesh = levels[0]
        else:
            mesh, uv_report = timer.run("uv", uv.unwrap, mesh, cfg.uv, cfg.shape)
            timer.check("uv", mesh)

    # every level in the export frame (SPEC §6), LOD0 first; one, named without _LOD, where
    # there is no LOD chain
    exported = [to_export_frame(m) for m in (levels if levels is not None else [mesh])]

    bake_report, baked, textured = None, [], [plastic] * len(exported)
    if cfg.bake.maps:
        release_freed_memory()  # the bake's peak is the build's: start it from what is in use
        baked, textured, bake_report = timer.run("bake", _bake, cfg, exported, uv_report,
                                                 plastic, levels is not None)

    def encode_all():
        files = {name: data for maps in baked for name, data in maps.items()}
        for fmt in cfg.export.formats:
            if levels is None:
                files.update(encode(fmt, exported[0], textured[0], cfg.name, cfg.export))
            else:
                files.update(encode_levels(fmt, exported, textured, cfg.name, cfg.export))
        return files

    files = timer.run("export", encode_all)
    png = preview.collect()
    if png is not None:
        files["preview.png"] = png

    doc = {
        "hairgen": __version__,
        "name": cfg.name,
        "seed": seed,
        "config": resolved_dict(cfg),
        "config_sha256": config_sha256(cfg),
        "libraries": library_versions(),
        "stages": timer.stages,
        "weld": weld_report,
        "decimate": decimate_report,
        "uv": uv_report,
        **({"bake": bake_report} if bake_report is not None else {}),
        "preview": preview.report,
        "full_resolution": full_size,
        "files": manifest.file_entries(files),
        "seconds": round(time.perf_counter() - started, 4),
    }
    if levels is not None:
        doc["lods"] = _lods_summary(cfg.name, levels, decimate_report, uv_report, files)
    return Made(name=cfg.name, manifest=doc, files=files, mesh=mesh, started=started,
                levels=levels)


def release_freed_memory() -> None:
    """Hand the heap's free pages back to the system (glibc's malloc_trim; nothing where the C
    library has none). glibc keeps what the stages before the bake freed: once an array of
    tens of MB has been freed it serves smaller big arrays from the heap (its dynamic mmap
    threshold), whose freed pages stay resident, and the bake's arrays, of other sizes, do not
    reuse them all. Before the bake this takes game-ready's peak from about 790 to 700 MiB
    (cold `hairgen build`, three runs each), in a few milliseconds."""
    import ctypes

    try:
        trim = ctypes.CDLL(None).malloc_trim  # the C library this process runs on
    except (OSError, AttributeError):  # none to be had, or not glibc (musl, macOS)
        return
    trim(0)


def _decimate_chain(mesh: Mesh, cfg, shape, seed: int, preview: "_Preview", parallel: bool
                    ) -> tuple[list[Mesh], dict]:
    """The LOD chain (SPEC §4): LOD0 decimated from the full-resolution mesh as a single mesh
    would be (the same stream, the same result; the preview starts on it), each later level
    from the one before, every level finished -- (part, u, v) carried over and unfolded in the
    flow chart's plane of `shape`, deviation measured -- against the full-resolution surface,
    with a random stream of its own. Returns the levels and the report: LOD0's
    `decimate.finish` report, lods, and under levels each level's with the seconds it took."""
    from hairgen import decimate

    levels, reports = [], []
    start = time.perf_counter()
    rng = stage_rng(seed, "decimate")
    geometry, work = decimate.simplify(mesh, cfg, rng, parallel=parallel)
    preview.submit(geometry)
    try:
        for k, budget in enumerate(cfg.lods):
            if k:
                rng = stage_rng(seed, f"decimate LOD{k}")
                _, work = decimate.simplify_next(work, budget, rng, parallel=parallel)
            # the helper (decimation's second core) stays open for the next level's deviation
            level, report = decimate.finish(work, shape, rng, keep_helper=k + 1 < len(cfg.lods))
            levels.append(level)
            reports.append({**report, "seconds": round(time.perf_counter() - start, 4)})
            start = time.perf_counter()
    finally:
        if work.helper is not None:
            work.helper.close()
    return levels, {**reports[0], "lods": list(cfg.lods), "levels": reports}


def _lods_summary(name: str, levels: list[Mesh], decimate_report: dict, uv_report: dict,
                  files: dict[str, bytes]) -> list[dict]:
    """The manifest's `lods`: per level its name, faces, vertices, budget, deviation from the
    full-resolution surface, UV use and texel density, and the files that hold it (the USD
    file holds every level, in its variantSet LOD)."""
    out = []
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
                            or f in (f"{name}.usda", f"{name}.usdc", f"{name}.usdz")),
        })
    return out


def _bake(cfg, levels: list[Mesh], uv_report: dict, plastic, chain: bool):
    """SPEC §10: each level's maps ({file name: bytes} per level), each level's material with
    them referenced (`material.with_maps`), and the report (per level, by its files' names).
    levels: export frame, with the flow chart, LOD0 first; chain: they are a LOD chain's
    (files named `_LOD<n>`; else one level, named without). The surface is evaluated once per
    texel for all of them (`bake.Texels`)."""
    from concurrent.futures import ThreadPoolExecutor

    from hairgen import bake
    from hairgen.material import Texture, with_maps
    from hairgen.uv.layout import FlowLayout

    surface = bake.Surface(cfg.shape, cfg.displacement, cfg.seam, cfg.sampling,
                           stage_rng(cfg.seed, "displace"))
    layout = FlowLayout.of_report(uv_report["layout"], cfg.shape)
    texels = bake.Texels(surface, layout, cfg.shape, cfg.bake.resolution,
                         points="displacement" in cfg.bake.maps)

    def one(i: int, level: Mesh, held: list | None = None):
        lod = i if chain else None
        # the level's raster, made ahead (held: [its future]), let go of once used: a LOD
        # chain's three would otherwise stay till the last level is baked (50 MB each at 2048²)
        raster = held.pop().result() if held else None
        made = bake.maps(level, texels, cfg.bake, raster)
        del raster
        names = {m: bake.file_name(cfg.name, m, lod) for m in made.files}
        refs = {}
        if "normal" in made.files:
            refs["normal"] = Texture(names["normal"], made.files["normal"],
                                     green_down=cfg.bake.normal_convention == "directx",
                                     gltf_data=made.gltf_normal)
        if "displacement" in made.files:
            refs["displacement"] = Texture(names["displacement"], made.files["displacement"])
        report = {"files": sorted(names.values()), **made.report}
        return ({names[m]: data for m, data in made.files.items()}, with_maps(plastic, **refs),
                report)

    # Two levels at once: much of a level's bake runs on one core (the raster, the fill, numpy
    # between the kernels) while the parallel kernels take turns (`jit.parallel_launch`). The
    # later levels are rasterised while the first level's texels are located on the chart (one
    # core) and the surface is computed there for all of them; each then waits only for its own
    # raster, which was taken up before it (the queue is first in, first out). The bytes do not
    # depend on it.
    if len(levels) == 1:
        done = [one(0, levels[0])]
    else:
        with ThreadPoolExecutor(max_workers=2, thread_name_prefix="hairgen-bake") as pool:
            first = pool.submit(one, 0, levels[0])
            held = [[pool.submit(bake.rasterised, level, cfg.bake.resolution)]
                    for level in levels[1:]]
            rest = [pool.submit(one, i, level, h)
                    for i, (level, h) in enumerate(zip(levels[1:], held), 1)]
            del held
            done = [first.result()] + [f.result() for f in rest]
    files = [d[0] for d in done]
    materials = [d[1] for d in done]
    reports = {(f"LOD{i}" if chain else "level"): d[2] for i, d in enumerate(done)}
    return files, materials, reports


class _Preview:
    """The preview job of one build (SPEC §7): submitted to the worker once, as soon as the final
    geometry exists, collected after the exports. Its manifest entry says whether preview.png was
    written or skipped (and why); its stage's seconds are the render's own, in the worker, with
    `waited` the time the build then still had to wait for it and `overlapped` the stages that
    ran beside it."""

    def __init__(self, worker, plastic, preview_cfg, timer: _Timer):
        self.worker, self.plastic, self.cfg, self.timer = worker, plastic, preview_cfg, timer
        self.report = {"status": "disabled"}
        self.submitted: int | None = None  # the timer's mark when the render was started

    def submit(self, mesh: Mesh) -> None:
        """Start the render of `mesh` (design frame) unless it was started already."""
        if self.worker is None or self.submitted is not None:
            return
        from hairgen.preview import PreviewUnavailable

        self.submitted = self.timer.mark()
        try:
            self.worker.submit(to_export_frame(mesh), self.plastic, self.cfg)
        except PreviewUnavailable as exc:
            self.report = {"status": "skipped", "reason": str(exc)}
            self.worker = None

    def collect(self) -> bytes | None:
        """The PNG, or None where the preview is disabled or was skipped."""
        if self.worker is None:
            return None
        from hairgen.preview import PreviewUnavailable

        overlapped = self.timer.order[self.submitted:]
        try:
            png = self.timer.run("preview", self.worker.result,
                                 seconds=lambda: self.worker.render_seconds)
        except PreviewUnavailable as exc:
            self.report = {"status": "skipped", "reason": str(exc)}
            return None
        self.timer.stages["preview"]["overlapped"] = overlapped
        self.report = {"status": "written", "file": "preview.png",
                       "platform": self.worker.info.get("platform", "in-process")}
        return png


def warm() -> list[str]:
    """Compile, or load from numba's disk cache, every kernel a build uses, by builds in memory
    (every stage, every format, no preview): one small mesh, a small LOD chain on the packed
    layout (its two charts' gap) with both baked maps (SPEC §4, §10: the bake's kernels, and a
    coarse level's deviation), and a LOD chain big enough to be decimated on two cores; the
    folders the kernels are cached in."""
    from hairgen import jit
    from hairgen.config import parse_config
    from hairgen.decimate.two_cores import FROM_FACES

    grid = "sampling: {segments: 32, cap_rings: 8, back_rings: 12}\n"
    # segments s, cap_rings s/4, back_rings s/2: about s² faces, from FROM_FACES on. There the
    # forked helper searches closest points and a coarse level's nearest vertices on arrays it
    # unpickled, writable where this process's are a frozen Mesh's (the searches take
    # read-only views, `jit.read_only`, so that their signatures are the same); whatever of
    # that path is left to compile is compiled here, not in a build (a fresh clone's first
    # default build once spent 1.4 s so)
    s = 8 * math.ceil(math.sqrt(FROM_FACES) / 8) + 8
    two_cores = f"sampling: {{segments: {s}, cap_rings: {s // 4}, back_rings: {s // 2}}}\n"
    for extra in (grid + "decimate: {target_faces: 400}\n",
                  grid + "decimate: {lods: [400, 100]}\nuv: {layout: packed}\n"
                  "bake: {resolution: 32, maps: [normal, displacement]}\n",
                  two_cores + "decimate: {lods: [2000, 500]}\nexport: {formats: [obj]}\n"):
        make(parse_config("name: warm-up\n" + extra, "warm-up"), preview=False)
    # a coarse level's deviation starts from the nearest full vertex only where the full mesh
    # has over 64 vertices to its every one (decimate.deviation), which so small a chain has not
    from hairgen.decimate.grid import VertexGrid

    VertexGrid(np.zeros((1, 3)), 1.0).nearest(np.zeros((1, 3)))
    return jit.cache_folders()


def library_versions(dists=_LIBRARIES) -> dict[str, str]:
    """{distribution: version} of the installed ones among `dists` (the manifest's list by
    default), looked up once per process."""
    return {dist: v for dist in dists if (v := _version(dist)) is not None}


@functools.cache
def _version(dist: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return None
