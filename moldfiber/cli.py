"""Command line: ``moldfiber demo``, ``moldfiber run CASE.toml --out DIR``."""

import argparse
import logging
import sys


def _demo(args) -> int:
    from .demo import run_demo

    paths = run_demo(args.out)
    for p in paths:
        print(p)
    return 0


def _run(args) -> int:
    from .case import run_case

    summary = run_case(args.case, args.out, progress=not args.no_progress)
    print(f"wrote {args.out}/summary.json (wall time {summary.get('wall_time_s', float('nan')):.1f} s)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="moldfiber", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="flow-dependent model in shear, planar elongation and a mixed flow")
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.set_defaults(func=_demo)

    p = sub.add_parser("run", help="run a case file")
    p.add_argument("case", help="case TOML file")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_run)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"moldfiber: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
