"""The command line (SPEC §9): the only place that parses arguments, prints and sets exit codes.

Exit status: 0 success, 2 invalid config or usage (nothing written), 1 a failure while building.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from hairgen.version import __version__


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit status 2, like config errors."""

    def error(self, message):
        raise _UsageError(f"{self.prog}: {message}")


class _UsageError(Exception):
    pass


def parser() -> argparse.ArgumentParser:
    """The argument parser of the `hairgen` command line: its commands and their options."""
    p = _Parser(prog="hairgen", description="Procedural wave-hair assets (OBJ, glTF, USD) "
                "from a YAML config, after Kimoto's displaced hemisphere + half-cylinder.")
    p.add_argument("--version", action="version", version=f"hairgen {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def config_options(sp, several=False):
        sp.add_argument("config", nargs="+" if several else None, help="YAML config file")
        sp.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="override one config key, e.g. sampling.segments=64")
        sp.add_argument("--seed", type=int, default=None, help="override the config's seed")

    b = sub.add_parser("build", help="build one asset into OUT/<name>/")
    config_options(b)
    b.add_argument("--out", default="out", help="output root (default: out)")
    b.add_argument("--no-preview", action="store_true", help="skip preview.png")
    b.add_argument("--quiet", "-q", action="store_true", help="print nothing on success")

    bt = sub.add_parser("batch", help="build every variant of a config's variants: section "
                        "into OUT/<name>/")
    config_options(bt)
    bt.add_argument("--out", default="out", help="output root (default: out)")
    bt.add_argument("--workers", type=_positive, default=None, metavar="N",
                    help="local worker processes (default: the number of cores)")
    bt.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="build on the Dask cluster of this scheduler, e.g. tcp://host:8786")
    bt.add_argument("--force", action="store_true", help="rebuild variants already complete")
    bt.add_argument("--dry-run", action="store_true", help="list the variants, build nothing")
    bt.add_argument("--no-preview", action="store_true", help="skip the previews")
    bt.add_argument("--quiet", "-q", action="store_true", help="print nothing on success")

    v = sub.add_parser("validate", help="check configs, every variant of a batch as `batch "
                       "--dry-run` does, and exit (0 all valid, 2 any invalid)")
    config_options(v, several=True)

    sub.add_parser("schema", help="print the JSON Schema of the config")

    c = sub.add_parser("config", help="print the resolved config of a built asset (a batch "
                       "variant's folder) as YAML, ready to save and build")
    c.add_argument("folder", help="an asset folder (with manifest.json)")
    sub.add_parser("warm", help="compile (or load) every kernel now, so that the first build "
                   "does not wait (run it after installing, e.g. in a container image)")

    sv = sub.add_parser("serve", help="keep a warm process that `hairgen build` hands its builds "
                        "to (until Ctrl-C)")
    sv.add_argument("--socket", default=None, help="the socket's path (default: "
                    "$XDG_RUNTIME_DIR/hairgen-<uid>/serve.sock)")

    bn = sub.add_parser("bench", help="time every stage on this machine against the targets")
    bn.add_argument("config", nargs="?", default="configs/default.yaml",
                    help="YAML config (default: configs/default.yaml)")
    bn.add_argument("--repeat", type=int, default=3, help="builds to take medians of (default 3)")
    bn.add_argument("--scale", default="", metavar="K,K,...",
                    help="also build at about K times the vertices, e.g. 0.25,1,4")
    bn.add_argument("--json", action="store_true", help="print the report as JSON")
    bn.add_argument("--batch", type=_positive, default=None, metavar="N",
                    help="instead: variants per minute of a batch of N variants (local pool "
                    "with 1 and 2 workers, a 2-worker local Dask cluster)")
    bn.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override one config key")
    bn.add_argument("--configs", action="store_true",
                    help="also a cold build process of every build config in CONFIG's folder")
    bn.add_argument("--no-serve", action="store_true",
                    help="skip the builds handed to a `hairgen serve` started for them")
    bn.add_argument("--against", default=None, metavar="CONFIG",
                    help="also build CONFIG in-process between the builds, and give the ratio "
                    "of the two (e.g. configs/game-ready.yaml --against configs/default.yaml)")
    return p


def run() -> None:
    """The console entry point: `main`, or a running `hairgen serve`; exits with its status."""
    from hairgen import marks, serve

    marks.mark("main")
    code = serve.delegate(sys.argv[1:])  # a running `hairgen serve` builds it, if there is one
    if code is None:
        code = main(own_process=True)
    else:
        marks.mark("served")
    sys.stdout.flush()
    sys.stderr.flush()
    marks.mark("exit")
    # Every file is written and closed and the streams flushed: the interpreter's finalization
    # (its last collections, module teardown) has nothing left to do for this process, and no
    # public API skips it but ending the process here.
    os._exit(code)


def first_preview_worker(args, lent=None):
    """For a build in a process of its own (unless --no-preview, or a served build has the
    server's worker `lent`): the preview worker, started as soon as the command line is parsed,
    before the config is read, and told its size once it is (`_build`). Its import of pyrender
    then runs on the second core while this process reads the config and imports numba on the
    first, so that the preview renders beside the UV and export stages, not after them."""
    if args.command != "build" or args.no_preview or lent is not None:
        return None
    from hairgen import marks
    from hairgen.preview import PreviewWorker

    worker = PreviewWorker().start()
    marks.mark("preview worker")
    return worker


def main(argv: list[str] | None = None, own_process: bool = False,
         preview_worker=None) -> int:
    """Run one command; the exit status. own_process: this process is the command's alone (the
    console entry point, a served build's child), so a build's preview worker is started
    before its config is read. preview_worker: the one a build renders with instead (`hairgen
    serve` lends its own)."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        args = parser().parse_args(argv)
    except _UsageError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help / --version
        return int(exc.code or 0)
    worker = first_preview_worker(args, preview_worker) if own_process else None
    try:
        return _command(args, worker, preview_worker)
    finally:
        if worker is not None:
            worker.close(wait=False)  # a process of its own: it exits next


def _command(args, first_worker, lent=None) -> int:
    """`main`'s command, parsed: its exit status, every error one line."""
    from hairgen import marks
    from hairgen.errors import ConfigError, HairgenError

    try:
        if args.command == "schema":
            from hairgen.config import config_schema

            print(json.dumps(config_schema(), indent=2, sort_keys=True))
            return 0
        if args.command == "bench":
            return _bench(args)
        if args.command == "config":
            from hairgen.config.dump import asset_config_yaml

            print(asset_config_yaml(args.folder), end="")
            return 0
        if args.command == "serve":
            return _serve(args)
        if args.command == "warm":
            return _warm()
        if args.command == "validate":
            return _validate(args)
        from hairgen.config import load_config

        cfg = load_config(args.config, overrides=args.overrides, seed=args.seed)
        marks.mark("config")
        if args.command == "batch":
            return _batch(cfg, args)
        if cfg.variants is not None:  # a batch built as one asset would be none of its variants
            from hairgen.batch.variants import size

            raise ConfigError(f"{args.config}: {_a_batch_of(size(cfg, args.config))}: use "
                              "hairgen batch, or --set variants=null")
        return _build(cfg, args, first_worker, lent)
    except ConfigError as exc:
        print(f"hairgen: {exc}", file=sys.stderr)
        return 2
    except HairgenError as exc:
        print(f"hairgen: build failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("hairgen: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: one line, the traceback only on request
        if os.environ.get("HAIRGEN_DEBUG"):
            raise
        print(f"hairgen: internal error: {type(exc).__name__}: {exc} "
              "(set HAIRGEN_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1


def _validate(args) -> int:
    """Each config checked as `build` and `batch` check it (a batch: every variant, as
    `batch --dry-run` does), one line each; 2 if any is invalid."""
    from hairgen.batch.variants import expand
    from hairgen.config import load_config
    from hairgen.errors import ConfigError

    code = 0
    for path in args.config:
        try:
            cfg = load_config(path, overrides=args.overrides, seed=args.seed)
            if cfg.variants is None:
                line = f"{path}: valid ({cfg.name})"
            else:
                line = f"{path}: valid: {_a_batch_of(len(expand(cfg, path)))}"
            print(line, flush=True)
        except ConfigError as exc:  # each line names its file, an error of --set or --seed too
            text = str(exc) if str(exc).startswith(f"{path}:") else f"{path}: {exc}"
            print(f"hairgen: {text}", file=sys.stderr, flush=True)
            code = 2
    return code


def _a_batch_of(n: int) -> str:
    return f"a batch of {n} variant{'' if n == 1 else 's'}"


def _build(cfg, args, first_worker=None, lent=None) -> int:
    from hairgen import marks
    from hairgen.pipeline import make, write

    if first_worker is not None:
        if cfg.preview.enabled and not args.no_preview:
            first_worker.warm(cfg.preview)
        else:  # the config has no preview: the second core is the build's
            first_worker.close()
            first_worker = None

    marks.mark("build")

    tty = sys.stderr.isatty() and not args.quiet

    def progress(stage, seconds):
        # the marks of `hairgen bench`'s breakdown of a cold process (hairgen/marks.py)
        marks.mark(f"stage {stage} {'begin' if seconds is None else 'end'}")
        if not tty:
            return
        if seconds is None:
            print(f"  {stage:<10} ...", end="\r", file=sys.stderr, flush=True)
        else:
            print(f"  {stage:<10} {seconds:7.3f} s", file=sys.stderr, flush=True)

    # pipeline.build, with a mark between the build in memory and its writing
    made = make(cfg, preview=not args.no_preview, progress=progress,
                worker=lent or first_worker)  # a served build's: the server's, lent
    marks.mark("made")
    result = write(made, args.out)
    marks.mark("written")
    preview = result.manifest["preview"]
    if preview["status"] == "skipped":
        print(f"hairgen: preview skipped: {preview['reason']}", file=sys.stderr)
    if not args.quiet:
        print(f"{result.folder}: {len(result.files)} files, {len(result.mesh.faces)} faces, "
              f"{result.manifest['seconds']:.2f} s")
    return 0


def _warm() -> int:
    import time

    from hairgen.warm import warm

    start = time.perf_counter()
    folders = warm()
    where = ", ".join(folders) if folders else "memory only (no cache folder is writable)"
    print(f"hairgen: kernels ready in {time.perf_counter() - start:.1f} s, cached in {where}")
    return 0


def _serve(args) -> int:
    from hairgen.serve import server

    def say(message):  # the server's log, on its own stderr
        print(f"hairgen serve: {message}", file=sys.stderr, flush=True)

    try:
        return server.run(args.socket, command=main, say=say)
    except OSError as exc:
        print(f"hairgen: serve: {exc}", file=sys.stderr)
        return 1


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, found {text!r}")
    return n


def _batch(cfg, args) -> int:
    from hairgen.batch import build_batch, plan, variants as variant_words

    if args.dry_run:
        found, reusable = plan(cfg, args.config, args.force, args.out)
        keys = variant_words.varied_keys(cfg)
        rows = [["id", "seed", *keys, "status"]]
        rows += [[v.id, str(v.seed), *(variant_words.format_value(v.values[k]) for k in keys),
                  "complete" if m is not None else "to build"] for v, m in zip(found, reusable)]
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        for r in rows:
            print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
        print(f"{len(found)} variants, {sum(m is None for m in reusable)} to build "
              f"(dry run: nothing built)")
        return 0
    bar = _progress_bar(cfg, args) if sys.stderr.isatty() and not args.quiet else None
    try:
        records = build_batch(cfg, args.out, workers=args.workers, scheduler=args.scheduler,
                              force=args.force, preview=not args.no_preview,
                              progress=bar.update if bar else None, source=args.config)
    finally:
        if bar:
            bar.close()
    failed = [r for r in records if r["status"] == "failed"]
    for r in failed:
        print(f"hairgen: variant {r['id']} failed: {r['error']}", file=sys.stderr)
    if not args.quiet:
        built = sum(r["status"] == "built" for r in records)
        reused = sum(r["status"] == "reused" for r in records)
        print(f"{Path(args.out) / cfg.name}: {len(records)} variants, {built} built, "
              f"{reused} reused, {len(failed)} failed")
    return 1 if failed else 0


class _progress_bar:
    """The batch's progress bar on a terminal (tqdm): done, failed and remaining, rate, ETA."""

    def __init__(self, cfg, args):
        from tqdm import tqdm

        self.done = self.failed = 0
        self.bar = tqdm(total=0, unit="variant", file=sys.stderr, dynamic_ncols=True,
                        desc=cfg.name, leave=True)

    def update(self, record: dict, total: int) -> None:
        if self.bar.total != total:
            self.bar.total = total
        self.done += 1
        self.failed += record["status"] == "failed"
        self.bar.set_postfix_str(f"failed {self.failed}, remaining {total - self.done}",
                                 refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def _bench(args) -> int:
    from hairgen import bench

    try:
        scales = bench.parse_scales(args.scale) if args.scale else ()
    except ValueError as exc:
        print(f"hairgen: bench: --scale: {exc}", file=sys.stderr)
        return 2
    say = None
    if sys.stderr.isatty():
        def say(message):
            print(f"  {message} ...", file=sys.stderr, flush=True)
    if args.batch:
        report = bench.batch_rates(args.config, args.batch, args.overrides, progress=say)
        text = bench.format_batch_text
    else:
        report = bench.run(args.config, repeat=args.repeat, scales=scales,
                           overrides=args.overrides, progress=say, configs=args.configs,
                           serve=not args.no_serve, against=args.against)
        text = bench.format_text
    if args.json:
        print(json.dumps(report, indent=2, sort_keys=True))
    else:
        print(text(report), end="")
    return 0
