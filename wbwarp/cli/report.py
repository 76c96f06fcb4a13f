"""``wbwarp report DIR``: figures and a self-contained HTML page of a simulate, fit, sweep, validate or joint folder."""

from __future__ import annotations

import argparse
from pathlib import Path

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
    from ..report.build import build_report

    report = build_report(args.folder, args.device, args.fields, args.window, args.rrd)
    names = ", ".join(name for name, _ in report.figures)
    print(f"wbwarp report ({report.kind}): {names} and report.html in {Path(args.folder) / 'report'}/")
    for note in report.notes:
        print(f"  note: {note}")
    if report.recording is not None:
        print(f"  recording: {report.recording}")
    return 0
