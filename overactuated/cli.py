"""The ``overactuated`` command.

Usage::

    overactuated list
    overactuated reproduce NAME|all [NAME ...] --out DIR [--quick] [--resume] [--quiet]
                 [--scheduler threads|processes|ADDRESS | --workers N]
    overactuated --version

Studies' Dask chunks run on the local threaded scheduler unless ``--scheduler``
names another (``processes``, or the address of a ``dask.distributed`` scheduler),
``--workers N`` starts a LocalCluster of N worker processes on 127.0.0.1, or the
environment variable OVERACTUATED_DASK_ADDRESS names a scheduler.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer; got {text!r}")
    return value


def _format_seconds(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    if seconds < 60:
        return f"~{seconds:.0f} s" if seconds >= 1 else "<1 s"
    return f"~{seconds / 60:.0f} min"


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(prog="overactuated", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the studies: name, expected run time, description")
    rep = sub.add_parser("reproduce", help="run studies and write figures, JSON and report.md")
    rep.add_argument("names", nargs="+", help="study names, or 'all'")
    rep.add_argument("--out", required=True, type=Path, help="output folder")
    rep.add_argument("--quick", action="store_true", help="reduced sizes (for smoke tests)")
    rep.add_argument("--resume", action="store_true",
                     help="reuse the chunks an interrupted run of the same studies wrote to --out")
    rep.add_argument("--quiet", action="store_true", help="no progress bars or progress lines")
    where = rep.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="threads|processes|ADDRESS",
                       help="Dask scheduler for the studies' chunks (default: threads, or "
                            "OVERACTUATED_DASK_ADDRESS when set)")
    where.add_argument("--workers", type=_positive_int, metavar="N",
                       help="run the chunks on a LocalCluster of N worker processes on 127.0.0.1")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the ``overactuated`` command (the console script's entry point).

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name; ``sys.argv[1:]`` if omitted.

    Returns
    -------
    int
        The exit status: 0 on success, 2 for bad arguments or an unknown study.

    Examples
    --------
    >>> main(["list"])                                 # doctest: +ELLIPSIS
    esa-2d  ...
    0
    >>> main(["reproduce", "no-such-study", "--out", "/nonexistent", "--quiet"])
    2
    """
    args = _parser().parse_args(argv)

    from .errors import InputError
    from .studies import catalogue, run_studies

    if args.command == "list":
        studies = catalogue()
        width = max((len(s.name) for s in studies), default=0)
        for s in studies:
            print(f"{s.name:<{width}}  {_format_seconds(s.seconds):>7}  {s.title}")
        return 0
    echo = (lambda *a, **k: None) if args.quiet else print
    try:
        run_studies(args.names, args.out, quick=args.quick, echo=echo, scheduler=args.scheduler,
                    workers=args.workers, resume=args.resume, progress=not args.quiet)
    except InputError as exc:
        print(f"overactuated: error: {exc}", file=sys.stderr)
        return 2
    echo(f"report written to {args.out / 'report.md'}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
