"""``wbwarp landscape``: parse the options -> :class:`~wbwarp.studies.landscape.LandscapeSetup` -> the driver -> write.

The driver (:func:`wbwarp.studies.landscape.run_landscape`) writes the costs (``landscape.npy``,
``landscape.nc``) and ``basins.csv``; this module adds ``landscape.json`` (the record, the costs'
first), ``landscape.png`` and, with ``--rrd``, the heatmap's recording
(:mod:`wbwarp.report.landscape_outputs`). Ctrl-C keeps the finished chunks.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import interrupts
from ..records import invocation
from . import common, options
from .scheduler import cluster, cluster_address
from .syntax import parse_axis

if TYPE_CHECKING:
    from ..studies.landscape import LandscapeOutcome, LandscapeSetup


HELP = "the fitting cost over a grid of two parameters: basins, confidence region, heatmap"

DESCRIPTION = """Evaluate the objective on a grid of two parameters over the default fit bounds (L0 -nx/4 to 1.6 nx, b 0 to
100), in batched chunks. With --replicas K > 1 (default 16) each point is the expected cost over K replicas,
on a grid of 20 cells of L0 x 2 cells/mm of b on CUDA (100 x 10 on the CPU), and the basins are re-scored on
fresh replicas: their statistical region is reported. With --replicas 1: the plain cost at one cell of L0 x 1
cell/mm of b on CUDA (831 500 runs), every 50 cells x 5 cells/mm on the CPU (166 x 21), and the ranges within
--margin of the best."""

LOST = ("the landscape was not written (it has no --resume): run the command again on a working cluster, or "
        "without --scheduler")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = options.command(sub, "landscape", run, help=HELP, description=DESCRIPTION)
    options.add_scored_run_options(p)
    g = p.add_argument_group("landscape")
    g.add_argument("--x", default=None, metavar="NAME=LO:HI:COUNT",
                   help="first parameter (default L0 over -nx/4:1.6nx: with replicas every 20 cells on CUDA, 100 on "
                        "the CPU; with --replicas 1 every cell on CUDA, 50 on the CPU)")
    g.add_argument("--y", default=None, metavar="NAME=LO:HI:COUNT",
                   help="second parameter (default b over 0:100: with replicas every 2 on CUDA, 10 on the CPU; with "
                        "--replicas 1 every 1 on CUDA, 5 on the CPU)")
    g.add_argument("--chunk", type=int, default=None,
                   help="grid points per batched simulation (default: 5e7 cells a batch, at most 8192 members on CUDA, "
                        "256 on the CPU, a point being K members, so the bar moves and Ctrl-C keeps finished chunks)")
    g.add_argument("--basins", type=int, default=10, help="distinct local minima listed (default 10)")
    g.add_argument("--separation", type=int, default=2, help="grid steps between two distinct minima (default 2)")
    g.add_argument("--margin", type=float, default=0.05, help="confidence region: relative cost margin (default 0.05)")
    from ..fit.replicas import SEARCH_REPLICAS

    r = options.add_replica_options(p, SEARCH_REPLICAS)
    options.add_fresh_replicas(r, "fresh replicas on which the basins are re-scored for the region")
    options.add_scheduler_options(p)
    options.add_output_options(p, "landscape")
    g2 = p.add_argument_group("Rerun recording")
    g2.add_argument("--rrd", type=Path, default=None, metavar="FILE", help="also write the heatmap as a Rerun recording")


def _setup(args: argparse.Namespace) -> LandscapeSetup:
    """The options as a :class:`~wbwarp.studies.landscape.LandscapeSetup`, its size checked before the work."""
    from ..studies.landscape import landscape_setup

    return landscape_setup(common.inputs(args), parse_axis(args.x, "--x") if args.x else None,
                           parse_axis(args.y, "--y") if args.y else None, args.chunk, args.basins, args.separation,
                           args.margin, args.fresh_replicas)


def run(args: argparse.Namespace) -> int:
    from ..extras import require

    require("viz", "wbwarp landscape (its figures)", ("matplotlib",))
    from ..progress import bar
    from ..report.landscape_outputs import write_landscape_outputs
    from ..studies.landscape import run_landscape

    address = cluster_address(args)  # checked first, and the cluster reached below before any folder is made
    setup = _setup(args)
    with cluster(address, LOST) as client:
        dest = common.output_dir(args, "landscape")
        rrd_claim = common.recording_claim(args, dest)
        with dest as tmp:
            named: list[str] = []  # the recording, once written

            def keep(outcome: LandscapeOutcome) -> None:  # the costs first: a Ctrl-C from here keeps them
                dest.record("landscape.json", outcome.record(invocation=invocation(args, "landscape"),
                                                             rrd=named[0] if named else None, scheduler=address))

            def recorded() -> None:
                named.append(common.recording_path(args))
                keep(outcome)

            with bar(setup.grid.members, "landscape", "point", quiet=args.quiet) as progress:  # closed on an error
                outcome = run_landscape(setup, tmp, client=client, progress=progress, on_record=keep)
            try:
                if np.isfinite(outcome.landscape.costs).any() and not interrupts.requested():
                    write_landscape_outputs(tmp, outcome, common.recording_writer(args, dest, rrd_claim), recorded)
            except KeyboardInterrupt:  # the figures are left out, and the record says so
                outcome.stopped = True
                keep(outcome)
    return common.finish(outcome.summary_lines(dest.shown)[0], outcome.interrupted)
