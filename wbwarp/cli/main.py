"""Entry point of the ``wbwarp`` command.

Each command lives in its own module exposing ``add_parser(subparsers)`` and
``run(args) -> int``; a command module imports only the standard library, numpy and
wbwarp's light modules at import time, and what its work needs (Warp, pyswarms,
matplotlib, rerun) inside ``run``, so ``wbwarp --help`` and ``wbwarp CMD --help`` stay
fast. User errors (:class:`wbwarp.errors.InputError`) become one line on stderr and
exit status 2 (a :class:`~wbwarp.errors.FieldError` names the option of its field);
Ctrl-C exits with 130 and one line, also while the modules are still being imported.
"""

from __future__ import annotations

import sys

COMMANDS = ["simulate", "score", "fit", "landscape", "sweep", "speeds", "validate", "joint", "report", "rerun", "view",
            "bench"]
DEFAULT_COMMAND = "simulate"
TOP_LEVEL_OPTIONS = ("-h", "--help", "-V", "--version")
"""Options of ``wbwarp`` itself (not passed on to the default command)."""

FLAGS: dict[str, str] = {}
"""Library field -> option, where the option is not ``--`` + the field with ``-`` for ``_``."""


def flag(field: str) -> str:
    """The command-line option of a library field: ``cut_row`` -> ``--cut-row``."""
    return FLAGS.get(field, "--" + field.replace("_", "-"))


def build_parser():
    """The ``wbwarp`` parser; each command's subparser is in ``parser.commands``."""
    import argparse
    import importlib

    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="wbwarp",
        description="Simulate and fit washboard ripples (saltation + creep lattice model) with Warp. "
        f"Without a command (or with only options) it runs `wbwarp {DEFAULT_COMMAND}`.",
    )
    parser.add_argument("-V", "--version", action="version", version=f"wbwarp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"wbwarp.cli.{name}").add_parser(sub)
    parser.commands = dict(sub.choices)  # type: ignore[attr-defined]
    return parser


def with_default_command(argv: list[str]) -> list[str]:
    """Bare ``wbwarp`` and ``wbwarp --out X ...`` (options only) run the default command;
    ``-h``/``--help`` and ``-V``/``--version`` belong to ``wbwarp`` itself."""
    if not argv or (argv[0].startswith("-") and argv[0] not in TOP_LEVEL_OPTIONS):
        return [DEFAULT_COMMAND, *argv]
    return argv


def parse(argv: list[str]):
    """Parse ``argv``; an unknown option is reported with the usage of its command."""
    parser = build_parser()
    args, extra = parser.parse_known_args(with_default_command(argv))
    if extra:
        (parser.commands.get(args.command) or parser).error(f"unrecognized arguments: {' '.join(extra)}")
    if args.command is None:
        parser.print_help()
        raise SystemExit(2)
    return args


def run_command(args) -> int:
    """Run parsed arguments; user errors -> one line and 2."""
    from ..errors import FieldError, InputError

    try:
        return int(args.func(args) or 0)
    except FieldError as exc:
        print(f"wbwarp: error: {exc.message(flag(exc.field))}", file=sys.stderr)
        return 2
    except InputError as exc:
        print(f"wbwarp: error: {exc}", file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    try:
        import os

        os.environ.setdefault("RERUN_TELEMETRY_ENABLED", "false")
        args = parse(sys.argv[1:] if argv is None else list(argv))
        return run_command(args)
    except KeyboardInterrupt:
        print("wbwarp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
