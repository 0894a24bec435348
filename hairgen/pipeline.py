"""build(config) -> Result: the stages of SPEC §1-§7 called in order, timed, checked, written.

Stages are plain functions; each gets only its config section and its own random stream
(SeedSequence(seed, spawn_key=(crc32(stage),)), so adding a stage never shifts another's draws).
Files are written into a staging folder beside the asset folder and renamed into place at the
end: an asset folder is complete or absent.

A LOD chain (`decimate.lods`, SPEC §4) is one mesh per level from the decimation on: the UV
stage fits one layout to every level, the exports write each level's files, the manifest lists
them under `lods`; the preview renders LOD0.

With `head` set (SPEC §11) the character's head is read and fitted first (`fit`), the shell is
built on the fitted shape, measured against the head (the manifest's `head` section), written in
the head file's frames (OBJ and USD in its axes and units, glTF in glTF's frame where the head
would be) and previewed on the head.
"""

from __future__ import annotations

import os
import time
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from hairgen import heap
from hairgen.version import __version__
from hairgen.mesh import EXPORT_FRAME, Mesh, to_export_frame, transformed
from hairgen.timing import PreviewJob, Timer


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


def config_folder(cfg) -> Path:
    """The folder a config's relative paths (`head.mesh`) are relative to: a config file's own,
    else (a Config or a dict made in Python) the current directory; absolute."""
    if isinstance(cfg, (str, os.PathLike)):
        return Path(cfg).resolve().parent
    return Path.cwd()


def fit(cfg, folder: str | Path, source: str = "config", origins: dict | None = None):
    """The character of `cfg.head` (a `head.character.Character`), its mesh relative to
    `folder`, fitted and conformed for `cfg`; None where the config has no head. ConfigError in
    one line that starts with `source` and names the head's key (SPEC §11: exit 2, nothing
    written), or the displacement key the fitted shape's budget refuses: the one the user
    changed where `origins` (`config.load_config_origins`') says which."""
    if cfg.head is None:
        return None
    return conform_character(cfg, read_character(cfg, folder, source), source, origins)


def read_character(cfg, folder: str | Path, source: str = "config"):
    """`cfg.head` read and the cap fitted to it (a Character with no lift yet): what every
    config dressing the same head with the same `head` section shares."""
    from hairgen.errors import ConfigError
    from hairgen.head.character import fit_character

    try:
        return fit_character(cfg.head, Path(folder))
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def conform_character(cfg, character, source: str = "config", origins: dict | None = None):
    """`character` (`read_character`'s) conformed for `cfg`, whose shape, displacement and seam
    decide the lift, after the displacement budget's checks on the fitted and the conformed
    shell (the budget, SPEC §8, holds for the shape that is built). origins: where each of
    cfg's values came from ({key path: Where}), so that a refusal names a key the user changed;
    None: the config as a whole."""
    from hairgen.config.budget import check_budget
    from hairgen.config.messages import Where, lookup
    from hairgen.errors import ConfigError
    from hairgen.head import fitted_shape
    from hairgen.head.bend import check_conformed
    from hairgen.head.conform import conform_config

    fitted = cfg.model_copy(update={"shape": fitted_shape(cfg.shape, character.fit)})
    fitted_to = f"fitted to {character.file}"
    where = ({(): Where(f"{source}: {fitted_to}", None)} if origins is None else
             {path: replace(w, source=f"{w.source}: {fitted_to}") for path, w in origins.items()})
    check_budget(fitted, where)
    # the conform is up-front work too: a displacement that would fold the conformed shell is
    # refused here, before any stage runs
    lift = conform_config(fitted, character.fit)
    try:
        check_conformed(fitted, lift)
    except ConfigError as exc:  # it names displacement.alpha: headed by where that came from
        raise ConfigError(f"{lookup(where, ('displacement', 'alpha')).source}: {exc}") from None
    return replace(character, lift=lift)


def build(cfg, out: str | Path = "out", *, preview: bool = True,
          progress: Callable[[str, float | None], None] | None = None,
          worker=None, cores: int | None = None, character=None,
          folder: str | Path | None = None, source: str | None = None) -> Result:
    """Build one asset into `<out>/<name>/`, from a `config.Config`, a config file's path or a
    config's parsed YAML (a dict: validated like a file).

    progress(stage, seconds) is called when a stage starts (seconds None) and ends.
    worker: a started `preview.PreviewWorker` to render with, kept open for the caller's next
    builds (one pyrender import and GL context for many assets); else one is started for
    this build and closed after it.
    cores: how many cores the build may keep busy (None: all; 1: decimation's parts one after
    the other, as a batch running a build per core wants). The files are the same either way.
    character: the config's head already fitted (`fit`), as a batch's client hands it over;
    else, with `head` set, it is fitted here, `head.mesh` relative to `folder` (default
    `config_folder(cfg)`); source: how messages name the config (default: its path, or
    "config").
    Raises ConfigError for an invalid config or head, OutputFolderError (a ConfigError, before
    any work) where `out` cannot hold the asset folder, BuildError (or ExportError) with nothing
    left behind on failure.
    """
    from hairgen.exporters import check_out

    check_out(out)
    return write(make(cfg, preview=preview, progress=progress, worker=worker, cores=cores,
                      character=character, folder=folder, source=source), out)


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
         cores: int | None = None, character=None, folder: str | Path | None = None,
         source: str | None = None, origins: dict | None = None, crate=None) -> Made:
    """Build one asset in memory (`build` without the writing): what a process that does not
    write it returns (a Dask worker, SPEC §9). Its manifest's `seconds` is the build's so far.
    origins: where cfg's values came from (`config.load_config_origins`'), for `fit`.
    crate: what writes the USD asset's crate layers (`usd.encode`'s; None: pxr in this
    process; `hairgen build` hands them to its `CrateWorker`)."""
    from hairgen.config import as_config

    started = time.perf_counter()
    folder = config_folder(cfg) if folder is None else folder
    cfg, source = as_config(cfg, source)
    timer = Timer(progress)
    own = None
    if not (preview and cfg.preview.enabled):
        worker = None
    elif worker is None:
        from hairgen.preview import PreviewWorker

        # pyrender's import and its GL context happen in this worker, on another core, while
        # the geometry is built here.
        worker = own = PreviewWorker(cfg.preview).start()
    try:
        if cfg.head is not None and character is None:
            # first: a bad head is refused before any geometry is made (SPEC §11)
            character = timer.run("fit", fit, cfg, folder, source, origins)
        return _make(cfg, timer, worker, started, parallel=cores is None or cores > 1,
                     character=character, crate=crate)
    finally:
        if own is not None:
            own.close()


def _make(cfg, timer: Timer, worker, started: float, parallel: bool, character=None,
          crate=None) -> Made:
    from hairgen import displace, surfaces, weld
    from hairgen.exporters import FORMATS, encode, encode_levels, manifest
    from hairgen.material import plastic as plastic_of

    seed = cfg.seed
    shape = cfg.shape
    if character is not None:
        from hairgen.head import fitted_shape

        shape = fitted_shape(cfg.shape, character.fit)

    grid = timer.run("sample", surfaces.sample, shape, cfg.sampling)
    if character is not None:  # SPEC §11: pushed off the head before it is displaced
        from hairgen.head.conform import conformed_grid

        grid = timer.run("conform", conformed_grid, grid, character.lift)
    field_ = timer.run("displace", displace.displace, grid, cfg.displacement,
                       stage_rng(seed, "displace"))
    mesh, weld_report = timer.run("weld", weld.weld, grid, field_, cfg.seam)
    del grid, field_
    timer.check("weld", mesh)
    grown = strands_report = None
    if cfg.strands.count:
        # SPEC §12: grown through the hair of the full-resolution shell and measured against it
        from hairgen.strands import grow_strands
        from hairgen.strands.checks import measure as measure_strands

        head = None if character is None else (character.fit.vertices,
                                                character.fit.head.faces)
        grown = timer.run("strands", grow_strands, cfg, shape, seed,
                          None if character is None else character.lift, head)
        strands_report = timer.run("strands check", measure_strands, grown, mesh, cfg.strands,
                                   cfg.sampling, head)
    full_size = {"vertices": len(mesh.vertices), "faces": len(mesh.faces)}

    plastic = plastic_of(cfg.material)
    preview = PreviewJob(worker, plastic, cfg.preview, timer,
                         head=None if character is None else
                         Mesh(vertices=character.fit.vertices, faces=character.fit.head.faces),
                         color_map="color" in cfg.bake.maps)

    decimate_report = {"method": "none"}
    levels = None  # a LOD chain's meshes, LOD0 first (SPEC §4); None: one mesh
    if cfg.decimate.lods is not None:
        from hairgen import decimate

        # each level its own stream, LOD0 the one a single mesh would have
        rngs = [stage_rng(seed, f"decimate LOD{k}" if k else "decimate")
                for k in range(len(cfg.decimate.lods))]
        levels, decimate_report = timer.run("decimate", decimate.chain, mesh, cfg.decimate,
                                            shape, rngs, preview.submit, parallel)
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
            return decimate.finish(simplified, shape, rng)

        mesh, decimate_report = timer.run("decimate", decimate_stage, mesh,
                                          stage_rng(seed, "decimate"))
        timer.check("decimate", mesh)
    preview.submit(mesh)  # where decimation did not

    uv_report = {"method": "none"}
    if cfg.uv.method != "none":
        from hairgen import uv

        if levels is not None:
            levels, uv_report = timer.run("uv", uv.unwrap_levels, levels, cfg.uv, shape)
            timer.check_levels("uv", levels)
            mesh = levels[0]
        else:
            mesh, uv_report = timer.run("uv", uv.unwrap, mesh, cfg.uv, shape)
            timer.check("uv", mesh)

    # every level in the export frame (SPEC §6), LOD0 first; one, named without _LOD, where
    # there is no LOD chain
    designed = levels if levels is not None else [mesh]
    exported = [to_export_frame(m) for m in designed]

    head_report = None
    if character is not None:
        from hairgen.head.measure import check_guarantees, measure_levels

        head_report = timer.run("measure", measure_levels, designed, character.fit.vertices,
                                character.fit.head.faces, character.fit.distance)
        check_guarantees(head_report, cfg.head.clearance)

    bake_report, baked, textured = None, [], [plastic] * len(exported)
    if cfg.bake.maps:
        from hairgen.bake.levels import bake_levels

        built = cfg if character is None else cfg.model_copy(update={"shape": shape})
        baked, textured, bake_report = timer.run("bake", bake_levels, built, exported,
                                                 uv_report, plastic, levels is not None,
                                                 stage_rng(seed, "displace"),
                                                 None if character is None else character.lift)
        preview.submit(designed[0], textured[0])  # with its colour map, where one is baked
        # the maps' temporaries, freed, go back to the system before the preview worker
        # renders with the colour map and the exports are encoded
        heap.trim()

    curves = None
    if grown is not None:
        from hairgen.strands import place_st

        curves = place_st(grown.strands, uv_report, shape)
    del grown

    from hairgen.config import config_sha256

    # the USD interface's assetInfo version and its thumbnail, where a preview is on its way
    usd_asset = {"version": f"{__version__}+sha256.{config_sha256(cfg)}",
                 "thumbnail": "./preview.png" if preview.worker is not None
                 and cfg.export.usd_format != "usdz" else None,
                 **({} if crate is None else {"crate": crate})}

    def encode_all(formats, usd_asset):
        files = {name: data for maps in baked for name, data in maps.items()}
        # the shell's formats; abc holds the strands (SPEC §12), not the shell
        for fmt in (f for f in formats if f in FORMATS):
            # with a head, each format in its file's frame (SPEC §11); else SPEC §6's for all
            meshes, stage = exported, {}
            frame = EXPORT_FRAME if character is None else character.frames()[fmt]
            if character is not None:
                meshes = [transformed(m, frame) for m in designed]
                stage = {"usd_stage": character.usd_stage()} if fmt == "usd" else {}
            if curves is not None and fmt == "usd":  # glTF and OBJ have no curves (SPEC §12)
                from hairgen.strands import transformed_strands

                stage["curves"] = transformed_strands(curves, frame)
            if fmt == "usd":
                stage["usd_asset"] = usd_asset
            if levels is None:
                files.update(encode(fmt, meshes[0], textured[0], cfg.name, cfg.export, **stage))
            else:
                files.update(encode_levels(fmt, meshes, textured, cfg.name, cfg.export,
                                           **stage))
        if curves is not None and "abc" in formats:
            from hairgen.exporters import alembic
            from hairgen.strands import transformed_strands

            # Unreal's groom: Y up, where the glTF export of the head lies (metres, written
            # as centimetres)
            frame = EXPORT_FRAME if character is None else character.frames()["glb"]
            grown = transformed_strands(curves, frame)
            files.update(alembic.encode(cfg.name, grown.counts, grown.points, grown.widths,
                                        grown.root_st, np.arange(len(grown.counts))))
        return files

    files = timer.run("export", encode_all, cfg.export.formats, usd_asset)
    png = preview.collect()
    if png is None and usd_asset["thumbnail"] is not None and "usd" in cfg.export.formats:
        # the preview was skipped: no thumbnail names a file the folder does not hold
        files.update(encode_all(("usd",), {**usd_asset, "thumbnail": None}))
    if png is not None:
        files["preview.png"] = png
        if curves is not None:
            strands_png = preview.strands(mesh, curves)
            if strands_png is not None:
                files["preview_strands.png"] = strands_png

    reports = {"weld": weld_report, "decimate": decimate_report, "uv": uv_report,
               **({"bake": bake_report} if bake_report is not None else {})}
    if character is not None:
        reports["head"] = manifest.head_section(character, cfg.head, head_report)
    if strands_report is not None:
        reports["strands"] = strands_report
    doc = manifest.document(cfg, __version__, timer.stages, reports, preview.report, full_size,
                            files, round(time.perf_counter() - started, 4), levels)
    return Made(name=cfg.name, manifest=doc, files=files, mesh=mesh, started=started,
                levels=levels)
