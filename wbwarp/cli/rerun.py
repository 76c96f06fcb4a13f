"""``wbwarp rerun DIR``: repeat the run that produced DIR into a new folder.

The record in DIR (``run.json``, ``fit.json``, ``sweep.json``, ``speeds.json``, ``landscape.json``,
``validate.json``, ``joint.json`` or ``posterior.json``) holds
the command and every parsed option (:func:`wbwarp.records.invocation`); they are
replayed with a new ``--out``. The same seed on the same device gives the same bits.
A recording (``--rrd``) is not repeated (its file belongs to the first run), nor is a
sweep's ``--resume``; the first run's ``--overwrite`` is not either (``wbwarp rerun --overwrite``
says whether the new ``--out`` may be replaced).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError, excerpt
from ..records import RunRecord, load_record
from .options import command

HELP = "repeat the run that produced DIR into a new folder (same bits on the same device)"

DESCRIPTION = """Read the record of a simulate, fit, sweep, speeds, landscape, validate, joint or posterior folder and run the
same command with the same options into a new folder. The recording (--rrd) is not repeated."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = command(sub, "rerun", run, help=HELP, description=DESCRIPTION,
                folder="output folder of wbwarp simulate, fit, sweep, speeds, landscape, validate, joint or posterior")
    p.add_argument("--out", type=Path, default=None, help="new output folder (default DIR-rerun, DIR-rerun-2, ...)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out folder that wbwarp wrote")
    p.add_argument("--quiet", action="store_true", help="no progress (as the command itself takes it)")


def _default_out(folder: Path) -> Path:
    base = folder.with_name(folder.name + "-rerun")
    out, k = base, 1
    while out.exists():
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out


def replay_args(record: RunRecord, folder: Path, out: Path, quiet: bool, overwrite: bool = False) -> argparse.Namespace:
    """The parsed options of the recorded run, writing to ``out`` (replacing a wbwarp folder there with
    ``overwrite``; options added since take their defaults)."""
    from .main import build_parser

    where = folder / record.FILE
    inv = record.invocation
    if not inv:
        raise InputError(f"{where}: the record does not say how the run was invoked (written before "
                         "record schema 1); repeat the command by hand")
    # validated on reading (wbwarp.records): the command is the folder's own kind, never e.g. view or bench
    command, options, paths = inv["command"], inv["options"], inv["path_options"]
    sub = build_parser().commands[command]
    actions = {a.dest: a for a in sub._actions if a.dest != "help"}
    values = {dest: a.default for dest, a in actions.items()}
    values.update(sub._defaults)
    for key, value in options.items():
        if key not in actions and key in sub._defaults:  # fixed by the command (set_defaults), not an option
            if value != sub._defaults[key]:
                raise InputError(f"{where}: the invocation sets {excerpt(key, quote=True)}, which wbwarp {command} "
                                 f"fixes (the record was edited?)")
            continue
        _check_option(where, command, actions, key, value, key in paths)
    values.update(options)
    for key in paths:
        if values.get(key) is not None:
            values[key] = Path(values[key])
    values.update(command=command, out=out, overwrite=overwrite, quiet=quiet)
    values.update({k: v for k, v in (("rrd", None), ("resume", False)) if k in values})
    if values.get("fields") is not None:  # the first run's store stays: the rerun writes its own beside --out
        values["fields"] = out.with_name(out.name + ".zarr")
    return argparse.Namespace(**values)


def _check_option(where: Path, command: str, actions: dict[str, argparse.Action], key: str, value: object, is_path: bool) -> None:
    """Refuse a recorded option the command does not have, or a value its parser could not have given."""
    action = actions.get(key)
    if action is None:
        raise InputError(f"{where}: the invocation has an option {excerpt(key, quote=True)} that "
                         f"wbwarp {command} does not take (the record was edited?)")
    if value is None or value == action.default:
        return
    kind = action.type
    if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
        ok = isinstance(value, bool)
    elif isinstance(action, argparse._AppendAction):
        ok = isinstance(value, list) and all(isinstance(v, str) for v in value)
    elif is_path or kind is Path:
        ok = isinstance(value, str) and is_path
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    else:
        ok = isinstance(value, str)
    if ok and action.choices is not None and not isinstance(value, list):
        ok = value in action.choices
    if not ok:
        raise InputError(f"{where}: option {key} is {excerpt(repr(value))}, which {action.option_strings[0]} "
                         "cannot be (the record was edited?)")


def run(args: argparse.Namespace) -> int:
    folder = Path(args.folder)
    record = load_record(folder)
    out = args.out or _default_out(folder)
    replay = replay_args(record, folder, out, args.quiet, args.overwrite)
    return int(replay.func(replay) or 0)
