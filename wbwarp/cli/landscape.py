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
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import interrupts
from ..errors import ClusterError, InputError, excerpt
from ..memory import check_host_memory
from ..params import PARAM_NAMES, ModelParams
from ..records import invocation
from . import common
from .scheduler import add_scheduler_option, cluster, cluster_address
from .score import add_replica_options, add_target_options, build_problem

if TYPE_CHECKING:
    from ..fit.landscape import LandscapeAxes as LandscapeGrid
    from ..studies.landscape import LandscapeOutcome, LandscapeSetup

MAX_AXIS = 10_000_000
"""Most values on one axis (the whole grid is checked against memory and time as well)."""
LANDSCAPE_BYTES = 64
"""Host bytes per landscape point: its cost, and the basin search's temporaries over the grid."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("landscape", help="the fitting cost over a grid of two parameters: basins, confidence region, heatmap",
                       description="Evaluate the objective on a grid of two parameters over the default fit bounds "
                       "(L0 -nx/4 to 1.6 nx, b 0 to 100), in batched chunks. With --replicas K > 1 (default 16) each "
                       "point is the expected cost over K replicas, on a grid of 20 cells of L0 x 2 cells/mm of b on "
                       "CUDA (100 x 10 on the CPU), and the basins are re-scored on fresh replicas: their statistical "
                       "region is reported. With --replicas 1: the plain cost at one cell of L0 x 1 cell/mm of b on "
                       "CUDA (831 500 runs), every 50 cells x 5 cells/mm on the CPU (166 x 21), and the ranges within "
                       "--margin of the best.")
    common.add_surface_options(p, "measured initial profile (the lap --start-lap surface)")
    common.add_model_options(p)
    add_target_options(p)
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
    from ..fit.replicas import FRESH_REPLICAS, SEARCH_REPLICAS

    r = add_replica_options(p, SEARCH_REPLICAS)
    r.add_argument("--fresh-replicas", type=int, default=FRESH_REPLICAS,
                   help=f"fresh replicas on which the basins are re-scored for the region (default {FRESH_REPLICAS})")
    add_scheduler_option(p)
    common.add_output_options(p, "landscape")
    g2 = p.add_argument_group("Rerun recording")
    g2.add_argument("--rrd", type=Path, default=None, metavar="FILE", help="also write the heatmap as a Rerun recording")
    p.set_defaults(func=run)


def parse_axis(text: str, option: str) -> tuple[str, np.ndarray]:
    """``NAME=LO:HI:COUNT`` -> (name, linspace values)."""
    name, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or len(parts) != 3:
        raise InputError(f"{option} {text}: expected NAME=LO:HI:COUNT (e.g. L0=-1000:7000:801)")
    if name not in PARAM_NAMES:
        raise InputError(f"{option} {text}: unknown parameter {name!r} (choose from {', '.join(PARAM_NAMES)})")
    try:
        lo, hi, count = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise InputError(f"{option} {text}: LO and HI must be numbers and COUNT an integer") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi and np.isfinite(hi - lo)) or count < 2:
        raise InputError(f"{option} {excerpt(text)}: need finite LO < HI (HI - LO finite too) and COUNT >= 2")
    if count > MAX_AXIS:
        raise InputError(f"{option} {excerpt(text)}: COUNT {count} is more than {MAX_AXIS} values on one axis")
    return name, np.linspace(lo, hi, count)


def _grid(args: argparse.Namespace, nx: int, fixed: dict[str, float]) -> LandscapeGrid:
    from ..fit.landscape import LandscapeAxes as LandscapeGrid
    from ..studies.landscape import default_axes

    dx, dy = default_axes(nx, args.replicas, args.device)
    x = parse_axis(args.x, "--x") if args.x else dx
    y = parse_axis(args.y, "--y") if args.y else dy
    if x[0] == y[0]:
        raise InputError(f"--x/--y: both name {x[0]}; choose two different parameters")
    members = x[1].size * y[1].size
    check_host_memory(members * LANDSCAPE_BYTES, f"--x/--y ({x[1].size} x {y[1].size} points)")
    rest = {k: v for k, v in fixed.items() if k not in (x[0], y[0])}
    ModelParams.broadcast(1, **rest, **{x[0]: x[1][0], y[0]: y[1][0]})
    return LandscapeGrid((x[0], y[0]), (x[1], y[1]), rest)


def _setup(args: argparse.Namespace) -> LandscapeSetup:
    """The options as a :class:`~wbwarp.studies.landscape.LandscapeSetup`, its size checked before the work."""
    from ..studies.amplitude_growth import speed_of
    from ..studies.landscape import LandscapeSetup

    if not args.target or args.initial is None:
        raise InputError("--initial FILE and --target FILE@LAP are required")
    if args.basins < 1 or args.separation < 0 or not (0 < args.margin < 1):
        raise InputError("--basins must be >= 1, --separation >= 0 and --margin in (0, 1)")
    problem = build_problem(args)
    fixed = {"L0": common.lab_or_demo(args, "L0"), "b": common.lab_or_demo(args, "b"), "D": args.D, "Q": args.Q}
    grid = _grid(args, problem.grid.nx, fixed)
    setup = LandscapeSetup(problem, grid, args.chunk, args.basins, args.separation, args.margin, args.fresh_replicas,
                           args.seed, args.device, speed_of(args.initial))
    common.check_run_size(args, problem.grid, min(setup.chunk_size, grid.members))
    common.check_laps_time(args, problem.grid, grid.members, problem.steps, "--x/--y")
    return setup


def _write_figures(args: argparse.Namespace, tmp: Path, outcome: LandscapeOutcome, dest, rrd_claim) -> None:
    """``landscape.png`` and, with ``--rrd``, the heatmap's recording (each whole or not at all)."""
    from ..report.fit_figures import landscape_figure
    from ..output import write_bytes_atomic, written_whole
    from ..studies.landscape import recording

    with written_whole(tmp / "landscape.png") as part:
        landscape_figure(part, outcome.landscape, outcome.basins, outcome.thesis)
    if args.rrd is not None:
        data = recording(outcome.landscape)
        if rrd_claim is not None:
            rrd_claim.write_bytes(data)
        else:
            write_bytes_atomic(dest.inside(args.rrd), data)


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
            def keep(outcome: LandscapeOutcome) -> None:  # the costs first: a Ctrl-C from here keeps them
                dest.record("landscape.json", outcome.record(invocation=invocation(args, "landscape"),
                                                             rrd=common.recording_path(args), scheduler=address))

            progress = bar(setup.grid.members, "landscape", "point", quiet=args.quiet)
            try:
                outcome = run_landscape(setup, tmp, client=client, progress=progress, on_record=keep)
            except ClusterError as exc:
                progress.close()
                raise ClusterError(f"--scheduler {address}: {exc}; the landscape was not written (it has no "
                                   "--resume): run the command again on a working cluster, or without "
                                   "--scheduler") from None
            if np.isfinite(outcome.landscape.costs).any() and not interrupts.requested():
                _write_figures(args, tmp, outcome, dest, rrd_claim)
    basins, state = outcome.basins, "interrupted" if outcome.interrupted else "done"
    best = f"best cost {basins[0]['cost']:.6g} at " + ", ".join(f"{n}={basins[0][n]:.6g}" for n in setup.grid.names) \
        if basins else "no cost"
    print(f"wbwarp landscape {state}: {outcome.landscape.evaluations} of {setup.grid.members} runs, {best}; results "
          f"in {dest.shown}/", file=sys.stderr if outcome.interrupted else sys.stdout)
    return 130 if outcome.interrupted else 0
