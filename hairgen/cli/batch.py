"""`hairgen batch`: every variant of a config, its dry run and its progress bar."""

from __future__ import annotations

import sys
from pathlib import Path


def batch(cfg, args) -> int:
    from hairgen.batch import build_batch, plan, variants as variant_words
    from hairgen.cli.validate import warn_unusual
    from hairgen.errors import SchedulerUnreachable
    from hairgen.exporters import check_out
    from hairgen.pipeline import config_folder

    check_out(args.out, "--out")
    folder = config_folder(args.config)  # head.mesh is relative to the batch config (SPEC §11)
    found, reusable = plan(cfg, args.config, args.force, args.out, folder)
    warn_unusual(*(v.config for v in found))

    if args.dry_run:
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
                              progress=bar.update if bar else None, source=args.config,
                              folder=folder, planned=(found, reusable))
    except KeyboardInterrupt:
        if bar:
            bar.close()
            bar = None
        print(f"hairgen: interrupted: {_how_far(cfg, args)}", file=sys.stderr)
        return 130
    except SchedulerUnreachable as exc:  # not a build that failed: none started
        print(f"hairgen: --scheduler: {exc.words()} (is `dask scheduler` running there?)",
              file=sys.stderr)
        return 1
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


def _how_far(cfg, args) -> str:
    """How far an interrupted batch got and how to go on: its variants whose folder is complete
    (built by this run or reused), the ones a rerun reuses."""
    from hairgen.batch import plan

    found, reusable = plan(cfg, args.config, False, args.out)
    done = sum(m is not None for m in reusable)
    how = "rerun without --force to resume" if args.force else "rerun to resume"
    return f"{done} of {len(found)} variants done; {how}"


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
