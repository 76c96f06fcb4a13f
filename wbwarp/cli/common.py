"""What the commands share beyond their options: the output folder, the recording, and the
options as the library's :class:`~wbwarp.studies.inputs.RunInputs`.

The options themselves are declared in :mod:`wbwarp.cli.options`, their syntax parsed in
:mod:`wbwarp.cli.syntax`; what a value must satisfy is checked by the library that takes it.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ..output import OutputDir, OutputFile, is_wbwarp_recording, write_bytes_atomic

if TYPE_CHECKING:
    from ..studies.inputs import RunInputs


def output_dir(args: argparse.Namespace, command: str) -> OutputDir:
    """The ``--out`` folder, checked and claimed before the work.

    Without ``--out`` the default ``wbwarp-out/COMMAND-<date>-<time>`` is made unique
    (``-2``, ``-3``... when taken, also by a run started at the same second).
    """
    if args.out is None:
        return OutputDir(default_out(command), args.overwrite, unique=True)
    return OutputDir(args.out, args.overwrite)


def recording_claim(args: argparse.Namespace, dest: OutputDir) -> OutputFile | None:
    """Check ``--rrd`` before the work; claim it unless it lies inside the ``--out`` folder.

    A recording inside ``--out`` is written into the folder's temporary copy and
    published with it; one elsewhere follows the rules of :class:`~wbwarp.output.OutputFile`
    (refused if it exists, unless ``--overwrite`` and wbwarp wrote it).
    """
    if args.rrd is None:
        return None
    from ..extras import require

    require("viz", "--rrd", ("rerun",))
    if args.rrd.suffix != ".rrd":
        raise InputError(f"--rrd {args.rrd}: the file name must end in .rrd")
    if getattr(args, "rrd_max_cells", 1) < 1:
        raise InputError(f"--rrd-max-cells {args.rrd_max_cells}: must be >= 1")
    height_range(args)
    resolved = Path(os.path.realpath(args.rrd))
    if resolved == dest.path:
        raise InputError(f"--rrd {args.rrd}: is the --out folder itself; name a file inside or beside it")
    if resolved.is_relative_to(dest.path):
        return None
    return OutputFile(args.rrd, args.overwrite, option="--rrd", is_ours=is_wbwarp_recording)


def recording_writer(args: argparse.Namespace, dest: OutputDir, claim: OutputFile | None):
    """Writes a recording's bytes to ``--rrd`` (inside ``with dest``: through ``claim``, or whole into the
    folder's temporary copy), or None without one."""
    if args.rrd is None:
        return None
    return claim.write_bytes if claim is not None else lambda data: write_bytes_atomic(dest.inside(args.rrd), data)


def recording_path(args: argparse.Namespace) -> str | None:
    """``--rrd`` as the record stores it: absolute, links resolved (None without one)."""
    return None if args.rrd is None else os.path.realpath(args.rrd)


def recording(args: argparse.Namespace, dx_mm: float, start_lap: int, dest: OutputDir, claim: OutputFile | None,
              named: Callable[[str], None]) -> contextlib.AbstractContextManager[Any]:
    """The ``--rrd`` recorder for a block inside ``with dest`` (None without one): written when the block
    ends if the folder has its record, and then ``named(path)`` rewrites the record naming it; nothing is
    written for a folder that is not kept (:func:`wbwarp.viz.recorder.named_once_written`). The block's
    records leave it out."""
    if args.rrd is None:
        return contextlib.nullcontext()
    from ..viz.recorder import Recorder, named_once_written

    path = dest.inside(args.rrd) if claim is None else args.rrd
    recorder = Recorder(path, max_cells=args.rrd_max_cells, mesh=args.rrd_mesh, dx_mm=dx_mm, start_lap=start_lap,
                        claim=claim, command=getattr(args, "command", "simulate"), height_range=height_range(args))
    return named_once_written(recorder, lambda: dest.kept, lambda: named(recording_path(args)))


def height_range(args: argparse.Namespace) -> tuple[float, float] | None:
    """``--rrd-height-range LO:HI`` in mm (None without it)."""
    text = getattr(args, "rrd_height_range", None)
    if text is None:
        return None
    lo, sep, hi = str(text).partition(":")
    try:
        low, high = float(lo), float(hi)
    except ValueError:
        low = high = float("nan")
    if not sep or not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise InputError(f"--rrd-height-range {text}: expected LO:HI in mm with finite LO < HI (e.g. -5:5)")
    return low, high


def recorded_options(args: argparse.Namespace) -> dict:
    """Every parsed option, as a record's ``options`` stores them."""
    return {k: v for k, v in vars(args).items() if k != "func"}


def finish(done: str, interrupted: bool, before: tuple[str, ...] = (), after: tuple[str, ...] = ()) -> int:
    """Print a command's last words: ``before``, its done-line (on stderr when ``interrupted``), ``after``
    (on stdout); the exit status, 130 when interrupted, else 0."""
    for line in before:
        print(line)
    print(done, file=sys.stderr if interrupted else sys.stdout)
    for line in after:
        print(line)
    return 130 if interrupted else 0


def default_out(command: str) -> Path:
    """``wbwarp-out/COMMAND-<date>-<time>`` (see :func:`output_dir` for how it is made unique)."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("wbwarp-out") / f"{command}-{stamp}"


def inputs(args: argparse.Namespace) -> RunInputs:
    """The options as :class:`~wbwarp.studies.inputs.RunInputs` (``--target FILE@LAP`` and ``--band LO:HI``
    parsed)."""
    from ..studies.inputs import RunInputs
    from .syntax import parse_band, parse_target

    parsed = {"targets": tuple(parse_target(t) for t in getattr(args, "target", ())),
              "band": parse_band(getattr(args, "band", None))}
    return RunInputs.of(args, **parsed)
