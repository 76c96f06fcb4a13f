"""``wbwarp speeds DIR``: fit every wheel speed of a lab folder.

By default each speed is fitted by the expected-cost protocol of ``wbwarp fit`` (K = 16
replicas, fresh re-scoring, region; :func:`wbwarp.studies.speeds.run_expected_study`);
with ``--replicas 1`` all speeds' swarms are members of one batched simulation per
iteration on the plain cost (see :mod:`wbwarp.studies.speeds`). Writes ``speeds.csv`` (one row per speed), ``speeds.json``
(options, per-speed fits and histories, summary, device, versions, wall time of the
batched job) and ``speeds.png``, and prints the table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import interrupts
from ..defaults import BOUNDS_HELP, OBJECTIVES, THESIS, THESIS_TARGET_LAP, check_target_lap, resolve_cut_row
from ..errors import ClusterError, InputError
from ..output import written_whole
from ..profiles import load_profile
from ..progress import bar
from ..records import SpeedsRecord, invocation
from ..tables import write_rows
from . import common
from .fit import (
    add_expected_cost_options,
    add_strategy_options,
    budget_given,
    strategy_settings,
)
from .scheduler import add_scheduler_option, cluster, cluster_address
from .score import parse_band, replicas_from_args

if TYPE_CHECKING:
    from ..studies.speeds import StudySetup
    from ..studies.speeds_study import SpeedsSearch


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("speeds", help="fit L0, b for every wheel speed of a lab folder (expected cost over replicas)",
                       description="Fit the model to each wheel speed's run (DIR/<speed>ms/lapSS.txt -> lapTT.txt) "
                       "as `wbwarp fit` does: the expected cost over --replicas replicas where the speed is chaotic, "
                       "re-scored on fresh replicas beside the thesis's sets. With --replicas 1 the plain cost, all "
                       "speeds' swarms batched into one simulation per iteration. Does L0 track the speed, and "
                       "does the model reproduce the washboard onset between 1.03 and 1.29 m/s?")
    p.add_argument("folder", type=Path, metavar="DIR", help="lab folder with <speed>ms/ subfolders")
    g = p.add_argument_group("speeds and grid")
    g.add_argument("--speeds", default=None, metavar="LIST",
                   help="speeds to fit, e.g. 1.03,1.29 (default: every <speed>ms/)")
    g.add_argument("--start-lap", type=int, default=THESIS.start_lap,
                   help=f"lap of the initial surface lapSS.txt (default {THESIS.start_lap})")
    g.add_argument("--target-lap", type=int, default=THESIS_TARGET_LAP,
                   help=f"lap of the target lapTT.txt (default {THESIS_TARGET_LAP})")
    g.add_argument("--nx", type=int, default=THESIS.nx, help=f"cells along the track (default {THESIS.nx})")
    g.add_argument("--ny", type=int, default=THESIS.ny, help=f"cells across (default {THESIS.ny})")
    g.add_argument("--dx-mm", type=float, default=THESIS.dx_mm, help=f"cell width, mm (default {THESIS.dx_mm:g})")
    g.add_argument("--cut-row", type=int, default=None, help="row of the simulated profile (default ny // 2)")
    common.add_model_options(p, lab_only=True)
    f = p.add_argument_group("fit")
    f.add_argument("--objective", choices=sorted(OBJECTIVES), default="direct", help="cost function (default direct)")
    f.add_argument("--band", default=None, metavar="LO:HI", help="wavelength band in mm for band/logpsd")
    f.add_argument("--fit", default="L0,b", help="parameters to fit (default L0,b; the others stay at --L0 ... --c)")
    f.add_argument("--bounds", default=None, help=f"NAME=lo:hi,... (default {BOUNDS_HELP})")
    add_strategy_options(f)
    f.add_argument("--seed", type=int, default=0,
                   help="seed of every swarm and replica (default 0: each speed as `wbwarp fit --seed 0`)")
    add_expected_cost_options(p)
    add_scheduler_option(p)
    common.add_output_options(p, "speeds")
    p.set_defaults(func=run)


def _setup(args: argparse.Namespace) -> tuple[StudySetup, dict[str, float]]:
    from ..fit.space import ParameterSpace
    from .syntax import parse_bounds, parse_names, parse_pso_options
    from ..studies.speeds import StudySetup, discover

    check_target_lap(args.target_lap, args.start_lap)
    common.check_seed(args.seed, pso=True)
    pso = parse_pso_options(args.pso)
    names = common.speed_names(args.speeds)
    grid = common.grid_from_args(args, max(args.particles, 1))
    runs = discover(args.folder, args.start_lap, args.target_lap, names)
    common.check_run_size(args, grid, max(args.particles, 1) * len(runs))
    fitted = parse_names(args.fit)
    fixed = {"L0": THESIS.L0 if args.L0 is None else args.L0, "b": THESIS.b if args.b is None else args.b,
             "D": args.D, "Q": args.Q, "c": args.c}
    space = ParameterSpace.build(fitted, parse_bounds(args.bounds), {k: v for k, v in fixed.items() if k not in fitted},
                                 grid.nx)
    initials = np.stack([load_profile(r.initial, grid.nx, grid.dx_mm) for r in runs])
    common.check_params(space.to_params(np.stack([space.lower, space.upper])), args, initials,
                        args.target_lap - args.start_lap, {n: f"--bounds {n}" for n in space.names})
    resolve_cut_row(args.cut_row, grid.ny)
    return StudySetup(runs, grid.nx, grid.ny, grid.dx_mm, args.start_lap, args.target_lap, space,
                      common.options_from_args(args), args.objective, parse_band(args.band), args.device,
                      args.cut_row, replicas_from_args(args)), pso


def _method(args: argparse.Namespace, setup: StudySetup) -> str:
    """``--method``, or its default; ``--scheduler`` only with pso (and not the expected-cost path)."""
    method = args.method or ("global" if setup.space.dims <= 2 else "pso")
    on_cluster = args.scheduler is not None or args.scheduler_file is not None
    if on_cluster and method == "global" and args.replicas > 1:
        raise InputError("--scheduler: runs the lockstep swarms of --method pso --replicas 1 on a cluster; the "
                         "expected-cost fits run here (drop --scheduler)")
    if on_cluster and method != "pso":
        raise InputError("--scheduler: runs the lockstep swarms of --method pso on a cluster; the global method "
                         "runs here (drop --scheduler, or add --method pso)")
    return method


def _search(args: argparse.Namespace, study: StudySetup, pso: dict[str, float]) -> SpeedsSearch:
    """The options' search: ``--method`` (or its default), the global strategy's budget where given."""
    from ..studies.speeds_study import SpeedsSearch

    method = _method(args, study)
    plain = args.replicas == 1
    settings = strategy_settings(args, study.space.dims, args.replicas) \
        if method == "global" and (plain or budget_given(args)) else None
    return SpeedsSearch(method, settings, args.particles, args.iters, pso, args.seed, args.regime, args.fresh_replicas)


def run(args: argparse.Namespace) -> int:
    from ..extras import require

    require("viz", "wbwarp speeds (its figures)", ("matplotlib",))
    from ..studies.speeds import EXPECTED_COLUMNS
    from ..report.speeds_figures import speeds_figure
    from ..studies.speeds_study import COLUMNS, format_table, run_speeds

    address = cluster_address(args)  # checked first, and the cluster reached below before any folder is made
    study, pso = _setup(args)
    if args.particles < 1:
        raise InputError(f"--particles {args.particles}: must be >= 1")
    search = _search(args, study, pso)
    with cluster(address) as client:  # checked and reached before any folder is made
        dest = common.output_dir(args, "speeds")
        with dest as tmp:
            try:
                outcome = run_speeds(study, search, client=client,
                                     bar=lambda total, desc, unit: bar(total, desc, unit, quiet=args.quiet))
            except ClusterError as exc:
                raise ClusterError(f"--scheduler {address}: {exc}; the study was not written (it has no --resume): "
                                   "run the command again on a working cluster, or without --scheduler") from None
            rows, result = outcome.rows, outcome.result
            write_rows(tmp / "speeds.csv", rows, COLUMNS + EXPECTED_COLUMNS)  # a missing value empty, as in sweep.csv
            record = outcome.record(options={k: v for k, v in vars(args).items() if k != "func"},
                                    invocation=invocation(args, "speeds"), scheduler=address)
            dest.record(SpeedsRecord.FILE, record.to_dict())
            if all(np.isfinite(r["cost"]) for r in rows) and not interrupts.requested():
                with written_whole(tmp / "speeds.png") as part:
                    speeds_figure(rows, study.nx, study.target_lap, result.wall_s).savefig(part)
    print(format_table(rows))
    state = "interrupted" if result.interrupted else "done"
    print(f"wbwarp speeds {state} ({result.method}): {len(rows)} speeds, {result.evaluations} evaluations "
          f"in {result.wall_s:.1f} s on {result.device}; results in {dest.shown}/",
          file=sys.stderr if result.interrupted else sys.stdout)
    return 130 if result.interrupted else 0
