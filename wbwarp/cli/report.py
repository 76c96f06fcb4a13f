"""``wbwarp report DIR``: figures and a self-contained HTML page of a simulate, fit, sweep, validate or joint folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError, excerpt
from .options import command

HELP = "figures and one HTML page (DIR/report/) of a simulate, fit, sweep, validate or joint folder"

DESCRIPTION = """Write DIR/report/: PNG figures (profiles against the measurement, spectra, space-time diagram, amplitude
against the thesis model's growth table; cost history and particles for fits; heatmaps for sweeps; tables for
validate and joint) and report.html, which embeds them with the run's parameters. An earlier report is
replaced. speeds and landscape folders hold their figures already and have no report."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = command(sub, "report", run, help=HELP, description=DESCRIPTION,
                folder="output folder of wbwarp simulate, fit, sweep, validate or joint")
    p.add_argument("--device", default="auto", help="device of the short re-simulations (default auto)")
    f = p.add_argument_group("stored fields (simulate --fields)")
    f.add_argument("--fields", type=Path, default=None, metavar="DIR.zarr",
                   help="fields store to draw fields.png from (default: the one the run wrote, if still there)")
    f.add_argument("--window", default=None, metavar="x=LO:HI,y=LO:HI",
                   help="part of the field shown and recorded, in mm (default: the whole field)")
    f.add_argument("--rrd", type=Path, default=None, metavar="FILE.rrd",
                   help="also write a Rerun recording of the stored fields in --window at full resolution")


def run(args: argparse.Namespace) -> int:
    from ..extras import require

    require("viz", "wbwarp report (its figures)", ("matplotlib",))
    if args.rrd is not None:
        require("viz", "--rrd", ("rerun",))
        if args.rrd.suffix != ".rrd":
            raise InputError(f"--rrd {args.rrd}: the file name must end in .rrd")
        if args.rrd.exists() or args.rrd.is_symlink():
            raise InputError(f"--rrd {args.rrd}: exists (wbwarp report does not replace it)")
        if not args.rrd.parent.is_dir():
            raise InputError(f"--rrd {args.rrd}: the folder {args.rrd.parent} does not exist")
    from ..report.build import build_report
    from ..report.fields_view import write_recording
    from ..report.sources import fields_store

    try:
        report = build_report(args.folder, args.device, args.fields, args.window)
    except InputError:
        raise
    except (ValueError, KeyError, TypeError, IndexError, RuntimeError, UnicodeError) as exc:  # a tampered file
        raise InputError(f"{args.folder}: a file in it is not as wbwarp wrote it, the report cannot be drawn "
                         f"({type(exc).__name__}: {excerpt(exc, 100)})") from None
    store = fields_store(report.record, args.fields) if report.kind == "simulate" else None
    if args.rrd is not None and store is None:
        raise InputError("--rrd: needs a fields store (run simulate with --fields, or give --fields DIR.zarr)")
    names = ", ".join(name for name, _ in report.figures)
    print(f"wbwarp report ({report.kind}): {names} and report.html in {Path(args.folder) / 'report'}/")
    for note in report.notes:
        print(f"  note: {note}")
    if args.rrd is not None:
        print(f"  recording: {write_recording(store, args.window, args.rrd, getattr(report.record, 'cut_row', None))}")
    return 0
