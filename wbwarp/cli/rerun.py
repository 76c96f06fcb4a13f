"""``wbwarp rerun DIR``: repeat the run that produced DIR into a new folder.

The record in DIR (``run.json``, ``fit.json``, ``sweep.json``, ``speeds.json``, ``landscape.json``,
``validate.json`` or ``joint.json``) holds
the command and every parsed option (:func:`wbwarp.records.invocation`); they are
replayed with a new ``--out``. The same seed on the same device gives the same bits.
A recording (``--rrd``) is not repeated (its file belongs to the first run), nor is
``--overwrite`` or a sweep's ``--resume``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from ..records import RunRecord, load_record


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("rerun", help="repeat the run that produced DIR into a new folder (same bits on the same device)",
                       description="Read the record of a simulate, fit, sweep, speeds, landscape, validate or joint folder and run the same command "
                       "with the same options into a new folder. The recording (--rrd) is not repeated.")
    p.add_argument("folder", type=Path, metavar="DIR", help="output folder of wbwarp simulate, fit, sweep, speeds, landscape, validate or joint")
    p.add_argument("--out", type=Path, default=None, help="new output folder (default DIR-rerun, DIR-rerun-2, ...)")
    p.add_argument("--quiet", action="store_true", help="no progress (as the command itself takes it)")
    p.set_defaults(func=run)


def _default_out(folder: Path) -> Path:
    base = folder.with_name(folder.name + "-rerun")
    out, k = base, 1
    while out.exists():
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out


def replay_args(record: RunRecord, folder: Path, out: Path, quiet: bool) -> argparse.Namespace:
    """The parsed options of the recorded run, writing to ``out`` (options added since take their defaults)."""
    from .main import build_parser

    inv = record.invocation
    if not inv:
        raise InputError(f"{folder / record.FILE}: the record does not say how the run was invoked (written before "
                         "record schema 1); repeat the command by hand")
    command = inv.get("command")
    parser = build_parser()
    if command not in parser.commands or command == "rerun":
        raise InputError(f"{folder / record.FILE}: unknown command {command!r} in the record's invocation")
    sub = parser.commands[command]
    values = {a.dest: a.default for a in sub._actions if a.dest != "help"}
    values.update(sub._defaults)
    values.update(inv.get("options", {}))
    for key in inv.get("path_options", []):
        if values.get(key) is not None:
            values[key] = Path(values[key])
    values.update(command=command, out=out, overwrite=False, quiet=quiet)
    values.update({k: v for k, v in (("rrd", None), ("resume", False)) if k in values})
    return argparse.Namespace(**values)


def run(args: argparse.Namespace) -> int:
    folder = Path(args.folder)
    record = load_record(folder)
    out = args.out or _default_out(folder)
    replay = replay_args(record, folder, out, args.quiet)
    return int(replay.func(replay) or 0)
