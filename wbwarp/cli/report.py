"""``wbwarp report DIR``: figures and a self-contained HTML page of a simulate, fit or sweep folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..studies.report import build_report


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="figures and one HTML page (DIR/report/) of a simulate, fit or sweep folder",
                       description="Write DIR/report/: PNG figures (profiles against the measurement, spectra, "
                       "space-time diagram, amplitude against the thesis model's growth table; cost history and particles for "
                       "fits; heatmaps for sweeps) and report.html, which embeds them with the run's parameters. "
                       "An earlier report is replaced.")
    p.add_argument("folder", type=Path, metavar="DIR", help="output folder of wbwarp simulate, fit or sweep")
    p.add_argument("--device", default="auto", help="device of the short re-simulations (default auto)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    report = build_report(args.folder, args.device)
    names = ", ".join(name for name, _ in report.figures)
    print(f"wbwarp report ({report.kind}): {names} and report.html in {Path(args.folder) / 'report'}/")
    for note in report.notes:
        print(f"  note: {note}")
    return 0
