"""The ``overactuated`` command.

    overactuated list
    overactuated reproduce NAME|all [NAME ...] --out DIR [--quick]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="overactuated", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the studies")
    rep = sub.add_parser("reproduce", help="run studies and write figures, JSON and report.md")
    rep.add_argument("names", nargs="+", help="study names, or 'all'")
    rep.add_argument("--out", required=True, type=Path, help="output folder")
    rep.add_argument("--quick", action="store_true", help="reduced sizes (for smoke tests)")
    args = parser.parse_args(argv)

    from .errors import InputError
    from .studies import available, run_studies

    if args.command == "list":
        for name in available():
            print(name)
        return 0
    try:
        run_studies(args.names, args.out, quick=args.quick)
    except InputError as exc:
        print(f"overactuated: error: {exc}", file=sys.stderr)
        return 2
    print(f"report written to {args.out / 'report.md'}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
