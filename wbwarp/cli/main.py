"""Entry point of the ``wbwarp`` command.

Each command lives in its own module exposing ``add_parser(subparsers)`` and
``run(args) -> int``. User errors (:class:`wbwarp.errors.InputError`) become one line
on stderr and exit status 2; Ctrl-C exits with 130; no tracebacks for either.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from ..errors import InputError

COMMANDS = ["simulate", "score", "fit", "landscape", "sweep", "speeds", "validate", "joint", "report", "view",
            "bench"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wbwarp",
        description="Simulate and fit washboard ripples (saltation + creep lattice model) with Warp.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"wbwarp.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"wbwarp.cli.{name}":
                continue
            raise
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("RERUN_TELEMETRY_ENABLED", "false")
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    if not argv:
        argv = ["simulate"]
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"wbwarp: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("wbwarp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
