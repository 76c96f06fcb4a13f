"""``wbwarp sweep``: the model over a grid (or one parameter at a time) of L0, b, D, Q and initial surfaces.

Members run as batched simulations of ``--chunk`` members. With ``--initial FILE
--target FILE@LAP`` each member is scored with the fitting objective; without targets
the sweep runs ``--steps`` laps and records profile metrics only. Results:
``sweep.csv`` (one row per member), ``sweep.json`` (options, grid, device, versions,
wall time) and ``cost.png`` / ``amplitude.png`` / ``wavelength.png``. An interrupted
sweep keeps its rows in ``DIR.partial/`` and continues with ``--resume`` (see
:mod:`wbwarp.studies.workfolder`).
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from .. import interrupts
from ..defaults import DEMO, THESIS
from ..errors import ClusterError, InputError
from ..output import OutputDir, write_record
from ..progress import bar
from ..records import SweepRecord, invocation
from ..studies.workfolder import ROWS, WorkFolder, work_path
from . import common, options
from .scheduler import cluster, cluster_address
from .syntax import parse_axis, parse_initials

if TYPE_CHECKING:
    from ..grid import Grid
    from ..studies.sweep import SweepSetup


HELP = "run the model over a grid of parameters and initial surfaces"

DESCRIPTION = """Vary L0, b, D, Q, c (a full grid, or one at a time around --L0 --b --D --Q --c) and the initial surface, as
batched simulations; score each member against --target profiles when given. Writes sweep.csv, sweep.json and
heatmaps (two varied parameters) or curves (one)."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = options.command(sub, "sweep", run, help=HELP, description=DESCRIPTION)
    options.add_scored_run_options(p, f"{options.MEASURED_INITIAL}; needed by --target and --vary-initial measured")
    g = p.add_argument_group("sweep")
    g.add_argument("--vary", action="append", default=[], metavar="NAME=LO:HI:COUNT",
                   help="vary L0, b, D, Q or c over COUNT values from LO to HI (linspace; repeatable, a full grid)")
    g.add_argument("--one-at-a-time", action="store_true",
                   help="vary each --vary parameter alone, the others at --L0 --b --D --Q --c, instead of a full grid")
    g.add_argument("--vary-initial", default=None, metavar="LIST",
                   help="initial surfaces, any of measured,flat,random (measured needs --initial; random is scaled "
                        "to its RMS); every parameter set runs from each")
    g.add_argument("--steps", type=int, default=None,
                   help=f"laps without --target (default {DEMO.steps}; {THESIS.steps} with --initial); with targets "
                        "they come from the targets")
    g.add_argument("--chunk", type=int, default=None,
                   help="members per batched simulation (default: as many as keep a batch under 5e7 cells)")
    g.add_argument("--resume", action="store_true",
                   help="continue the interrupted sweep in DIR.partial (run the same command again with --resume)")
    options.add_scheduler_options(p)
    options.add_output_options(p, "sweep")


def _setup(args: argparse.Namespace) -> tuple[SweepSetup, Grid, dict[str, str], int]:
    """The sweep of the options (:func:`~wbwarp.studies.sweep_study.sweep_setup`)."""
    from ..studies.sweep_study import sweep_setup

    initials = parse_initials(args.vary_initial) if args.vary_initial is not None else None
    return sweep_setup(common.inputs(args), tuple(parse_axis(v, "--vary") for v in args.vary), args.one_at_a_time, initials,
                       args.chunk)


def _definition(args: argparse.Namespace, setup: SweepSetup, grid: Grid) -> dict:
    """Every option that shapes the rows: a resumed sweep must match it."""
    from ..studies.sweep_study import digest

    return {
        "grid": setup.grid.as_dict(), "surface_grid": vars(grid), "steps": setup.steps, "start_lap": setup.start_lap,
        "cut_row": setup.cut_row, "options": setup.options.as_dict(), "device": setup.device, "seed": args.seed,
        "initial": None if args.initial is None else str(args.initial), "surface": args.surface,
        "amplitude_mm": args.amplitude_mm, "wavelength_mm": args.wavelength_mm, "noise_mm": args.noise_mm,
        "surfaces_sha256": {k: digest(v) for k, v in setup.surfaces.items()},
        "targets": list(args.target), "objective": args.objective if args.target else None,
        "band": args.band if args.target else None,
        "targets_sha256": [digest(t.profile) for t in setup.objective.targets] if setup.objective else [],
    }


def run(args: argparse.Namespace) -> int:
    from ..extras import require

    require("viz", "wbwarp sweep (its figures)", ("matplotlib",))
    from ..studies.sweep import CSV_HEADER, check_rows
    from ..studies.sweep_study import run_sweep

    address = cluster_address(args)  # checked first, and the cluster reached below before any folder is made
    if args.resume and args.out is None:
        raise InputError("--resume: give --out DIR, the folder of the interrupted sweep")
    setup, grid, sources, chunk = _setup(args)
    if args.resume:
        WorkFolder.check_resumable(args.out)
    members = setup.grid.members()
    with cluster(address) as client:
        dest = common.output_dir(args, "sweep")
        folder = WorkFolder.open(dest, CSV_HEADER, _definition(args, setup, grid), args.resume,
                                 lambda rows, path: check_rows(rows, members, setup.objective is not None, path))
        progress = bar(len(members), "sweep", "member", quiet=args.quiet)
        progress.update(len(folder.rows))

        def kept() -> str:
            return f"{len(folder.rows)} of {len(members)} members done, rows kept in {work_path(dest.shown) / ROWS}"

        try:
            chunk, cluster_record = run_sweep(setup, folder, chunk, client=client, asked=args.chunk, progress=progress)
        except KeyboardInterrupt:
            progress.close()
            print(f"wbwarp sweep interrupted: {kept()}; run the same command with --resume to continue",
                  file=sys.stderr)
            return 130
        except ClusterError as exc:
            progress.close()
            raise InputError(f"--scheduler {address}: {exc}; {kept()}; run the same "
                             "command with --resume to continue (on a working cluster, or without --scheduler)") from None
    progress.close()
    with interrupts.held():  # every row is done: the plots, the record and the publication come whole
        return _finish(args, setup, folder, dest, chunk, None if cluster_record is None else
                       {"scheduler": address, **cluster_record}, sources)


def _finish(args: argparse.Namespace, setup: SweepSetup, folder: WorkFolder, dest: OutputDir, chunk: int,
            cluster_record: dict | None, sources: dict[str, str]) -> int:
    """Plots and ``sweep.json`` of a finished sweep, then its folder published."""
    from ..report.sweep_figures import write_sweep_plots
    from ..studies.sweep_study import best_row, sweep_record
    from ..studies.sweep_table import read_table

    table = read_table(folder.path / ROWS)
    plots = write_sweep_plots(folder.path, setup.grid, table)
    best = best_row(table)
    record = sweep_record(setup, folder, chunk, cluster=cluster_record, sources=sources, best=best,
                          plots=[p.name for p in plots], options=common.recorded_options(args),
                          invocation=invocation(args, "sweep"))
    write_record(folder.path / SweepRecord.FILE, record.to_dict())
    folder.finish()
    summary = f"lowest cost {best['cost']:.6g} at member {best['member']}; " if best else ""
    print(f"wbwarp sweep done: {record.members} members in {folder.wall_s:.2f} s on {setup.device}; "
          f"{summary}results in {dest.shown}/")
    return 0
