"""The sweep commands: ``linewalk sweep SWEEP.toml --out DIR`` and ``linewalk sweep-report DIR``
(see :mod:`linewalk.running.sweep`)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from linewalk.edge.cli.common import EXIT_OK, BadInput, DefaultsHelpFormatter, count

#: the shell's code for a command ended by Ctrl-C (128 + SIGINT)
EXIT_INTERRUPTED = 130


def add_sweep_commands(sub: Any) -> None:
    """The ``sweep`` and ``sweep-report`` commands' parsers (on the command line's subparsers)."""
    p = sub.add_parser(
        "sweep",
        help="run a sweep of scenarios on Dask (a LocalCluster, or --scheduler)",
        formatter_class=DefaultsHelpFormatter,
    )
    p.add_argument("sweep", metavar="SWEEP.toml", help="the sweep file")
    p.add_argument("--out", required=True, metavar="DIR", help="the sweep's Parquet dataset")
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://host:8786"
    )
    p.add_argument(
        "--workers",
        type=count,
        metavar="N",
        help="worker processes of the LocalCluster (default: one per core)",
    )
    p.add_argument(
        "--limit",
        type=count,
        metavar="N",
        help="run at most N of the scenarios not yet done (the rest on a later run)",
    )
    p.add_argument(
        "--retry-errors", action="store_true", help="run the scenarios that failed again"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_cmd_sweep)

    p = sub.add_parser(
        "sweep-report",
        help="the heat maps, stop positions, energy-time front and summary of a sweep",
        formatter_class=DefaultsHelpFormatter,
    )
    p.add_argument("out", metavar="DIR", help="a sweep's dataset (linewalk sweep --out)")
    p.add_argument("--no-plots", action="store_true", help="the summary only")
    p.set_defaults(handler=_cmd_sweep_report)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from linewalk.running.sweep.cluster import describe, run_sweep

    if args.scheduler is not None and args.workers is not None:
        raise BadInput("--workers applies to the LocalCluster; not with --scheduler")
    try:
        run = run_sweep(
            args.sweep,
            args.out,
            scheduler=args.scheduler,
            workers=args.workers,
            limit=args.limit,
            retry_errors=args.retry_errors,
            progress=not args.no_progress,
        )
    except KeyboardInterrupt:
        print(
            f"linewalk sweep: interrupted; what finished is in {args.out} "
            "(run the same command again to resume)",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    print(describe(run))
    print(f"written to {args.out}")
    return EXIT_OK


def _cmd_sweep_report(args: argparse.Namespace) -> int:
    from linewalk.edge.io.sweep_report import write_sweep_report

    for path in write_sweep_report(args.out, plots=not args.no_plots):
        print(f"written to {path}")
    return EXIT_OK
