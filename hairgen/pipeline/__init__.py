"""build(config) -> Result: the stages of SPEC §1-§7 called in order, timed, checked, written.

    values.py  Made (an asset in memory), Result (written), stage_rng
    stages.py  run_stages: the stages in order, from the sampled surfaces to the files
    files.py   encode_files: every format's files, each in its frame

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
from dataclasses import replace
from pathlib import Path
from typing import Callable

from hairgen.pipeline.values import Made, Result, stage_rng
from hairgen.timing import Timer

__all__ = ["Made", "Result", "build", "config_folder", "conform_character", "fit", "make",
           "read_character", "stage_rng", "write"]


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
    from hairgen.pipeline.stages import run_stages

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
        return run_stages(cfg, timer, worker, started, parallel=cores is None or cores > 1,
                          character=character, crate=crate)
    finally:
        if own is not None:
            own.close()
