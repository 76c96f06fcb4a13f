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
from ..progress import bar
from ..records import invocation
from ..studies.workfolder import ROWS, WorkFolder, work_path
from . import common, options
from .scheduler import cluster, cluster_address
from .syntax import parse_axis, parse_initials

if TYPE_CHECKING:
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


def _setup(args: argparse.Namespace) -> tuple[SweepSetup, dict[str, str], int, dict]:
    """The sweep of the options (:func:`~wbwarp.studies.sweep_study.sweep_setup`, less its surface grid) and its
    definition (:func:`~wbwarp.studies.sweep_study.sweep_definition`, ``--target`` and ``--band`` as written)."""
    from ..studies.sweep_study import sweep_definition, sweep_setup

    inputs = common.inputs(args)
    initials = parse_initials(args.vary_initial) if args.vary_initial is not None else None
    vary = tuple(parse_axis(v, "--vary") for v in args.vary)
    setup, grid, sources, chunk = sweep_setup(inputs, vary, args.one_at_a_time, initials, args.chunk)
    return setup, sources, chunk, sweep_definition(setup, inputs, grid, targets=args.target, band=args.band)


def run(args: argparse.Namespace) -> int:
    from ..extras import require

    require("viz", "wbwarp sweep (its figures)", ("matplotlib",))
    from ..report.sweep_figures import write_sweep_plots
    from ..studies.sweep import CSV_HEADER, check_rows
    from ..studies.sweep_study import finish_sweep, run_sweep

    address = cluster_address(args)  # checked first, and the cluster reached below before any folder is made
    if args.resume and args.out is None:
        raise InputError("--resume: give --out DIR, the folder of the interrupted sweep")
    setup, sources, chunk, definition = _setup(args)
    if args.resume:
        WorkFolder.check_resumable(args.out)
    members = setup.grid.members()
    with cluster(address) as client:
        dest = common.output_dir(args, "sweep")
        folder = WorkFolder.open(dest, CSV_HEADER, definition, args.resume,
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
    with interrupts.held():  # every row is done: the plots, the record, the publication and its line come whole
        record, best = finish_sweep(setup, folder, chunk, sources=sources, draw=write_sweep_plots,
                                    cluster=None if cluster_record is None else {"scheduler": address, **cluster_record},
                                    options=common.recorded_options(args), invocation=invocation(args, "sweep"))
        summary = f"lowest cost {best['cost']:.6g} at member {best['member']}; " if best else ""
        print(f"wbwarp sweep done: {record.members} members in {folder.wall_s:.2f} s on {setup.device}; "
              f"{summary}results in {dest.shown}/")
    return 0
