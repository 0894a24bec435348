"""The `hairgen` command line's arguments: its commands and their options."""

from __future__ import annotations

import argparse

from hairgen.version import __version__


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit status 2, like config errors."""

    def error(self, message):
        raise UsageError(f"{self.prog}: {message}")


class UsageError(Exception):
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
    bt.add_argument("--workers", type=positive, default=None, metavar="N",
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
    v.add_argument("--explain", action="store_true", help="also print each config's "
                   "displacement budget: its terms, bound and margin, each key's range, and "
                   "for a refused config the derivation")

    sub.add_parser("schema", help="print the JSON Schema of the config")

    c = sub.add_parser("config", help="print the resolved config of a built asset (a batch "
                       "variant's folder) as YAML, ready to save and build")
    c.add_argument("folder", help="an asset folder (with manifest.json)")
    i = sub.add_parser("init", help="write a shipped look's config to start from (--list: "
                       "the looks)")
    i.add_argument("look", nargs="?", default="default", help="the look (default: default)")
    i.add_argument("path", nargs="?", default=None,
                   help="the file to write (default: ./LOOK.yaml; a folder: LOOK.yaml in it)")
    i.add_argument("--list", action="store_true", help="list the looks, one line each")
    sub.add_parser("warm", help="compile (or load) every kernel now, so that the first build "
                   "does not wait (run it after installing, e.g. in a container image)")

    sv = sub.add_parser("serve", help="keep a warm process that `hairgen build` hands its builds "
                        "to (until Ctrl-C)")
    sv.add_argument("--socket", default=None, help="the socket's path (default: "
                    "$XDG_RUNTIME_DIR/hairgen-<uid>/serve.sock)")

    bn = sub.add_parser("bench", help="time every stage on this machine against the targets")
    bn.add_argument("config", nargs="?", default=None,
                    help="YAML config (default: configs/default.yaml; with --head: "
                    "configs/fitted.yaml, whose head section fits the head)")
    bn.add_argument("--repeat", type=int, default=3, help="builds to take medians of (default 3)")
    bn.add_argument("--scale", default="", metavar="K,K,...",
                    help="also build at about K times the vertices, e.g. 0.25,1,4")
    bn.add_argument("--json", action="store_true", help="print the report as JSON")
    bn.add_argument("--batch", type=positive, default=None, metavar="N",
                    help="instead: variants per minute of a batch of N variants (local pool "
                    "with 1 and 2 workers, a 2-worker local Dask cluster)")
    bn.add_argument("--strands", nargs="?", const="", default=None, metavar="NxK,...",
                    help="instead: strands grown and written (USD, Alembic) in-process at N "
                    "strands x K points each (default 5000x32,20000x16,20000x32,200000x32), "
                    "with the exponent of time in N x K")
    bn.add_argument("--cards", action="store_true",
                    help="instead: the config's hair cards made in-process by part, with "
                    "their measures and memory (default config: configs/game-cards.yaml)")
    bn.add_argument("--head", default=None, metavar="PATH",
                    help="instead: the head at PATH read, fitted, conformed and measured "
                    "in-process, as given and subdivided to about 50k vertices (SPEC §11)")
    bn.add_argument("--large-head", action="store_true",
                    help="with --head: also the head subdivided to about 1M vertices and a "
                    "build process on it, with its peak memory (over a minute)")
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


def positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, found {text!r}")
    return n
