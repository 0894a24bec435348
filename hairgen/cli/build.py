"""`hairgen build`, `warm` and `serve`: one asset, the kernels ahead of it, a warm process for them."""

from __future__ import annotations

import sys


# Said before a build on a cold kernel cache: about what the default build then takes on an idle
# machine (numba compiles on one core).
COLD_NOTICE = ("hairgen: compiling kernels once (~15 s, longer on a busy machine); `hairgen warm` "
               "does it ahead")


def build(cfg, args, first_worker=None, lent=None, origins=None, crate=None) -> int:
    from hairgen import jit, marks
    from hairgen.exporters import check_out
    from hairgen.pipeline import config_folder, make, write

    check_out(args.out, "--out")  # before the build's work, not after it
    # A build that bakes or fits a head, whose own memory is larger, keeps its workers' out of
    # the decimation's peak (and the bake's): its USD worker, with no job before the export,
    # is stopped now and started again once the decimation ends, and its preview worker's
    # renderer is made by its first render, not by a warm-up beside them.
    lean = bool(cfg.bake.maps) or cfg.head is not None
    if first_worker is not None:
        if cfg.preview.enabled and not args.no_preview:
            if not lean:
                first_worker.warm(cfg.preview)
        else:  # the config has no preview: the second core is the build's
            first_worker.close()
            first_worker = None

    if crate is not None and "usd" not in cfg.export.formats:
        crate.close()
        crate = None
    elif crate is not None and lean:
        crate.close()  # started again when the decimation ends (`progress`)

    marks.mark("build")
    cold = lent is None and jit.kernels_cold()  # a served build's server has warmed them
    if cold and not args.quiet:
        print(COLD_NOTICE, file=sys.stderr, flush=True)

    tty = sys.stderr.isatty() and not args.quiet

    def progress(stage, seconds):
        # the marks of `hairgen bench`'s breakdown of a cold process (hairgen/marks.py)
        marks.mark(f"stage {stage} {'begin' if seconds is None else 'end'}")
        if stage == "decimate" and seconds is not None and crate is not None:
            crate.start()  # where it runs already, nothing
        if not tty:
            return
        if seconds is None:
            print(f"  {stage:<10} ...", end="\r", file=sys.stderr, flush=True)
        else:
            print(f"  {stage:<10} {seconds:7.3f} s", file=sys.stderr, flush=True)

    def crate_once(layouts):
        # the asset's one set of layers written, the child's memory is given back before the
        # previews' renders reach their peak (a second set, rare, starts it again)
        try:
            return crate.usdc_files(layouts)
        finally:
            crate.close()

    # pipeline.build, with a mark between the build in memory and its writing
    # head.mesh is relative to the config file (SPEC §11)
    made = make(cfg, preview=not args.no_preview, progress=progress,
                worker=lent or first_worker,  # a served build's: the server's, lent
                folder=config_folder(args.config), source=args.config, origins=origins,
                crate=None if crate is None else crate_once)
    marks.mark("made")
    result = write(made, args.out)
    marks.mark("written")
    if cold:
        jit.remember_warm()
    preview = result.manifest["preview"]
    if preview["status"] == "skipped":
        print(f"hairgen: preview skipped: {preview['reason']}", file=sys.stderr)
    head = result.manifest.get("head")
    if head is not None and head["units_inferred"] and tty:
        print(f"hairgen: {head['file']}: units inferred: {head['units']}", file=sys.stderr)
    if not args.quiet:
        print(f"{result.folder}: {len(result.files)} files, {len(result.mesh.faces)} faces, "
              f"{result.manifest['seconds']:.2f} s")
    return 0


def warm() -> int:
    import time

    from hairgen.warm import warm

    start = time.perf_counter()
    folders = warm()
    where = ", ".join(folders) if folders else "memory only (no cache folder is writable)"
    print(f"hairgen: kernels ready in {time.perf_counter() - start:.1f} s, cached in {where}")
    return 0


def serve(args, command) -> int:
    """`hairgen serve`: runs `command` (the command line's `main`) for every build handed to it."""
    from hairgen.serve import server

    def say(message):  # the server's log, on its own stderr
        print(f"hairgen serve: {message}", file=sys.stderr, flush=True)

    try:
        return server.run(args.socket, command=command, say=say)
    except OSError as exc:
        print(f"hairgen: serve: {exc}", file=sys.stderr)
        return 1
