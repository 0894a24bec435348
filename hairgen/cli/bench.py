"""`hairgen bench`: the stage timings and rates, as text or JSON."""

from __future__ import annotations

import json
import sys


def bench(args) -> int:
    from hairgen import bench

    try:
        scales = bench.parse_scales(args.scale) if args.scale else ()
    except ValueError as exc:
        print(f"hairgen: bench: --scale: {exc}", file=sys.stderr)
        return 2
    sizes = None
    if args.strands is not None:
        try:
            sizes = bench.parse_sizes(args.strands) if args.strands else None
        except ValueError as exc:
            print(f"hairgen: bench: --strands: {exc}", file=sys.stderr)
            return 2
    say = None
    if sys.stderr.isatty():
        def say(message):
            print(f"  {message} ...", file=sys.stderr, flush=True)
    if args.large_head and not args.head:
        print("hairgen: bench: --large-head: expected --head PATH with it", file=sys.stderr)
        return 2
    if args.head:
        report = bench.head_rates(args.config or bench.HEAD_CONFIG, args.head,
                                  repeat=args.repeat, overrides=args.overrides, progress=say,
                                  large=args.large_head)
        text = bench.format_head_text
    elif args.cards:
        report = bench.cards_rates(args.config or bench.CARDS_CONFIG, args.overrides,
                                   repeat=args.repeat, progress=say)
        text = bench.format_cards_text
    elif args.strands is not None:
        report = bench.strands_rates(args.config or bench.DEFAULT_CONFIG, args.overrides,
                                     **({} if sizes is None else {"sizes": sizes}),
                                     repeat=args.repeat, progress=say)
        text = bench.format_strands_text
    elif args.batch:
        report = bench.batch_rates(args.config or bench.DEFAULT_CONFIG, args.batch,
                                   args.overrides, progress=say)
        text = bench.format_batch_text
    else:
        report = bench.run(args.config or bench.DEFAULT_CONFIG, repeat=args.repeat, scales=scales,
                           overrides=args.overrides, progress=say, configs=args.configs,
                           serve=not args.no_serve, against=args.against)
        text = bench.format_text
    if args.json:
        print(json.dumps(report, indent=2, sort_keys=True))
    else:
        print(text(report), end="")
    return 0
