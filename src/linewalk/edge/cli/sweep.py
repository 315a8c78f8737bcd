"""The sweep commands: ``linewalk sweep SWEEP.toml --out DIR`` and ``linewalk sweep-report DIR``
(see :mod:`linewalk.running.sweep`)."""

from __future__ import annotations

import argparse
import sys

from linewalk.edge.cli.common import EXIT_OK, DefaultsHelpFormatter

#: the shell's code for a command ended by Ctrl-C (128 + SIGINT)
EXIT_INTERRUPTED = 130


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a whole number of at least 1")
    return value


def add_sweep_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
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
        type=_positive_int,
        metavar="N",
        help="worker processes of the LocalCluster (default: one per core)",
    )
    p.add_argument(
        "--limit",
        type=_positive_int,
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
        from linewalk.edge.cli.common import _BadInput

        raise _BadInput("--workers applies to the LocalCluster; not with --scheduler")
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
