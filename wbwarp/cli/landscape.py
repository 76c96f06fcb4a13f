"""``wbwarp landscape``: the fitting cost over a grid of two parameters, its basins and confidence region.

Writes ``landscape.npy`` (costs, shape (count of the first parameter, count of the
second)), the same costs as ``landscape.nc`` (a netCDF dataset with the parameters as
coordinates, with units: ``xarray.open_dataset`` reads it), ``basins.csv`` (the distinct local minima, best first), ``landscape.png``
(log-colour heatmap with the best point and the thesis's points marked),
``landscape.json`` (axes, best, basins, the ranges within ``--margin`` of the best,
the thesis points' costs, device, wall time) and, with ``--rrd``, a Rerun recording of
the heatmap. The grid is evaluated in chunks of ``--chunk`` grid points
(:func:`wbwarp.fit.landscape.chunk_costs`); Ctrl-C keeps the finished chunks.

With ``--replicas K`` > 1 (the default, 16) each point's cost is the expected cost over K
replicas (:mod:`wbwarp.fit.replicas`), the default grid is the expected cost's
(:data:`wbwarp.fit.strategy.REPLICA_STEP`: 20 cells of L0 x 2 cells/mm of b on CUDA, 100 x
10 on the CPU), and the listed basins' points are re-scored on ``--fresh-replicas`` fresh
replicas: ``region`` in landscape.json holds those within two combined standard errors of
the best (the 5 % margin region of a single-run landscape is only given with K = 1).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import interrupts
from ..errors import ClusterError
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


def _write_figures(args: argparse.Namespace, tmp: Path, outcome: LandscapeOutcome, dest, rrd_claim,
                   keep: Callable[[LandscapeOutcome, str | None], None]) -> None:
    """``landscape.png`` and, with ``--rrd``, the heatmap's recording (each whole or not at all), which
    ``keep`` then names in landscape.json (a recording not written is not named)."""
    from ..output import write_bytes_atomic, written_whole
    from ..report.fit_figures import landscape_figure
    from ..studies.landscape import recording

    with written_whole(tmp / "landscape.png") as part:
        landscape_figure(part, outcome.landscape, outcome.basins, outcome.thesis)
    if args.rrd is not None:
        data = recording(outcome.landscape)
        with interrupts.held():  # the recording and the record that names it
            if rrd_claim is not None:
                rrd_claim.write_bytes(data)
            else:
                write_bytes_atomic(dest.inside(args.rrd), data)
            keep(outcome, common.recording_path(args))


def run(args: argparse.Namespace) -> int:
    from ..extras import require

    require("viz", "wbwarp landscape (its figures)", ("matplotlib",))
    from ..progress import bar
    from ..studies.landscape import run_landscape

    address = cluster_address(args)  # checked first, and the cluster reached below before any folder is made
    setup = _setup(args)
    with cluster(address) as client:
        dest = common.output_dir(args, "landscape")
        rrd_claim = common.recording_claim(args, dest)
        with dest as tmp:
            # the costs first: a Ctrl-C from here keeps them; a recording is named once it is written
            def keep(outcome: LandscapeOutcome, rrd: str | None = None) -> None:
                dest.record("landscape.json", outcome.record(invocation=invocation(args, "landscape"),
                                                             rrd=rrd, scheduler=address))

            progress = bar(setup.grid.members, "landscape", "point", quiet=args.quiet)
            try:
                outcome = run_landscape(setup, tmp, client=client, progress=progress, on_record=keep)
            except ClusterError as exc:
                progress.close()
                raise ClusterError(f"--scheduler {address}: {exc}; the landscape was not written (it has no "
                                   "--resume): run the command again on a working cluster, or without "
                                   "--scheduler") from None
            if np.isfinite(outcome.landscape.costs).any() and not interrupts.requested():
                _write_figures(args, tmp, outcome, dest, rrd_claim, keep)
    print(outcome.summary_lines(dest.shown)[0], file=sys.stderr if outcome.interrupted else sys.stdout)
    return 130 if outcome.interrupted else 0
