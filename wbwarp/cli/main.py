"""Entry point of the ``wbwarp`` command.

Each command lives in its own module exposing ``add_parser(subparsers)`` and
``run(args) -> int``; a command module imports only the standard library, numpy and
wbwarp's light modules at import time, and what its work needs (Warp, pyswarms,
matplotlib, rerun) inside ``run``, so ``wbwarp --help`` and ``wbwarp CMD --help`` stay
fast. User errors (:class:`wbwarp.errors.InputError`) become one line on stderr and
exit status 2 (the settings they name are said as options: :mod:`wbwarp.cli.flags`), as do
a :class:`MemoryError` and a full disk, quota, file size limit or over-long name
(:data:`RESOURCE_ERRNOS`) that no check caught before the work.

Ctrl-C follows :mod:`wbwarp.interrupts` (installed first thing): the first stops the
work, later ones are ignored until the finished work is saved; a command that stops
early exits with 130 and one line saying what it kept (an interrupt that reaches this
entry point says which folders were published, see :func:`wbwarp.interrupts.published`),
also while the modules are still being imported.
"""

from __future__ import annotations

import errno
import sys

from .flags import flag

COMMANDS = ["simulate", "score", "fit", "landscape", "sweep", "speeds", "validate", "joint", "posterior", "report",
            "rerun", "view", "bench"]
DEFAULT_COMMAND = "simulate"
TOP_LEVEL_OPTIONS = ("-h", "--help", "-V", "--version")
"""Options of ``wbwarp`` itself (not passed on to the default command)."""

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


#: Errors of the system that are the run's size or place, not a bug: one line, exit 2.
RESOURCE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.ENAMETOOLONG})


def run_command(args) -> int:
    """Run parsed arguments; user errors, exhausted memory and a full disk -> one line and 2."""
    from ..errors import InputError, excerpt

    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"wbwarp: error: {exc.message(flag)}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"wbwarp: error: wbwarp {args.command}: ran out of memory; use a smaller size (fewer cells, "
              "members or grid points)", file=sys.stderr)
        return 2
    except OSError as exc:
        if exc.errno not in RESOURCE_ERRNOS:
            raise
        where = f"{excerpt(exc.filename, 120)}: " if exc.filename else ""
        print(f"wbwarp: error: {where}{exc.strerror}", file=sys.stderr)
        return 2


def interrupted_line() -> str:
    """The line printed when a Ctrl-C ends a command: what was kept, if anything."""
    from .. import interrupts

    kept = interrupts.published()
    if not kept:
        return "wbwarp: interrupted; nothing was finished, nothing kept"
    import os

    return "wbwarp: interrupted; the finished work is kept in " + ", ".join(
        f"{p}/" if os.path.isdir(p) else f"{p}" for p in kept)


def main(argv: list[str] | None = None) -> int:
    """Run ``wbwarp ARGV`` (default ``sys.argv[1:]``); the exit status.

    A Ctrl-C that came while the command ran ends it with 130 and :func:`interrupted_line`,
    even where the command finished its work first. Run as the program (``argv`` None),
    Ctrl-C is ignored once the command has returned, so the interpreter's shutdown cannot
    be killed by it; called from Python, the caller's SIGINT handler is put back.
    """
    import signal

    previous = signal.getsignal(signal.SIGINT)
    try:
        from .. import interrupts

        interrupts.install()
        import os

        os.environ.setdefault("RERUN_TELEMETRY_ENABLED", "false")
        args = parse(sys.argv[1:] if argv is None else list(argv))
        status = run_command(args)
        if interrupts.requested() and status == 0:
            print(interrupted_line(), file=sys.stderr)
            return 130
        return status
    except Exception:
        if "wbwarp.interrupts" not in sys.modules or not sys.modules["wbwarp.interrupts"].requested():
            raise
        # a Ctrl-C that an extension turned into another error (an import cut short: ImportError)
        return _interrupted(argv is None, previous)
    except KeyboardInterrupt:
        return _interrupted(argv is None, previous)
    finally:
        _after_command(argv is None, previous)


def _interrupted(program: bool, previous) -> int:
    """The end of an interrupted command: Ctrl-C ignored from here, one line, 130."""
    try:
        _after_command(program, previous)  # (before install(), Python's own handler is in place)
        print(interrupted_line(), file=sys.stderr)
    except KeyboardInterrupt:
        pass
    return 130


def _after_command(program: bool, previous) -> None:
    """SIGINT once the command is over: ignored by the program, the caller's handler back in Python."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN if program else previous)


if __name__ == "__main__":
    sys.exit(main())
