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
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import interrupts
from ..defaults import BOUNDS_HELP, OBJECTIVES, THESIS, THESIS_TARGET_LAP, resolve_cut_row
from ..device import device_description
from ..errors import ClusterError, InputError
from ..output import written_whole
from ..profiles import load_profile
from ..progress import bar
from ..records import SpeedsRecord, invocation, versions
from . import common
from .fit import (
    add_expected_cost_options,
    add_strategy_options,
    budget_given,
    strategy_settings,
)
from .protocol import write_rows
from .scheduler import add_scheduler_option, cluster, cluster_address
from .score import parse_band, replicas_from_args

if TYPE_CHECKING:
    from ..studies.speeds import StudyResult, StudySetup

COLUMNS = ("speed", "speed_ms", "L0", "L0_mod_nx", "b", "D", "Q", "c", "cost", "amplitude_data_mm", "amplitude_model_mm",
           "amplitude_table_mm", "wavelength_data_mm", "wavelength_model_mm", "evaluations", "method", "regime",
           "clamp_fraction", "L0_mod_nx_equivalent", "cost_pure_creep", "pure_creep_within_5pct", "cost_thesis",
           "best_basin", "conf5_L0_lo", "conf5_L0_hi", "conf5_b_lo", "conf5_b_hi", "cost_neighbours_median",
           "cost_neighbours_q10", "cost_neighbours_q90")
"""Columns of ``speeds.csv`` (and :data:`wbwarp.studies.speeds.EXPECTED_COLUMNS` after them)."""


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
    from ..fit.pso import parse_pso_options
    from ..fit.space import ParameterSpace, parse_bounds, parse_names
    from ..studies.speeds import StudySetup, discover

    if args.start_lap < 0 or args.target_lap <= args.start_lap:
        raise InputError(f"--target-lap {args.target_lap}: must come after --start-lap {args.start_lap} (>= 0)")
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


def format_table(rows: list[dict]) -> str:
    """The table as aligned text, for the terminal."""
    if rows and rows[0].get("dynamics"):
        return _format_expected(rows)
    head = (f"{'speed':>7} {'L0':>9} {'L0 mod nx':>9} {'b':>7} {'cost':>10} {'b=0 cost':>9} {'thesis':>9} "
            f"{'regime':>8} {'clamped':>8} {'amp meas':>8} {'amp model':>9} {'amp thesis':>10}")
    lines = [head + "   (cells, cells/mm, mm; amp thesis = the growth table, a model run)"]
    for r in rows:
        lines.append(f"{r['speed']:>7} {r['L0']:9.2f} {r['L0_mod_nx']:9.2f} {r['b']:7.3f} {r['cost']:10.4g} "
                     f"{r['cost_pure_creep']:9.4g} {r['cost_thesis']:9.4g} {r['regime']:>8} {r['clamp_fraction']:8.2%} "
                     f"{r['amplitude_data_mm']:8.2f} {r['amplitude_model_mm']:9.2f} {r['amplitude_table_mm']:10.2f}")
    return "\n".join(lines)


def _format_expected(rows: list[dict]) -> str:
    """The expected-cost study's table: fresh expected cost +- SE, region, thesis on the same replicas, amplitudes."""
    def cost(mean: object, se: object) -> str:
        return f"{mean:.4g} +- {se:.2g}" if isinstance(mean, float) else "-"

    head = (f"{'speed':>7} {'dynamics':>8} {'L0':>9} {'b':>6} {'expected cost':>16} {'region L0':>15} {'region b':>11} "
            f"{'thesis (same)':>16} {'amp meas':>8} {'amp model 10-50-90 %':>22}")
    lines = [head + "   (cells, cells/mm, mm)"]
    for r in rows:
        region_l0 = f"{r['region_L0_lo']:.0f}-{r['region_L0_hi']:.0f}" if r["region_L0_lo"] != "" else "-"
        region_b = f"{r['region_b_lo']:.1f}-{r['region_b_hi']:.1f}" if r["region_b_lo"] != "" else "-"
        amp = (f"{r['amplitude_model_q10_mm']:.2f}-{r['amplitude_model_median_mm']:.2f}-"
               f"{r['amplitude_model_q90_mm']:.2f}") if r["amplitude_model_median_mm"] != "" else "-"
        lines.append(f"{r['speed']:>7} {r['dynamics']:>8} {r['L0']:9.2f} {r['b']:6.2f} "
                     f"{cost(r['expected_cost'], r['expected_se']):>16} {region_l0:>15} {region_b:>11} "
                     f"{cost(r['thesis_expected_cost'], r['thesis_expected_se']):>16} {r['amplitude_data_mm']:8.2f} "
                     f"{amp:>22}")
    return "\n".join(lines)


def _members_per_iteration(args: argparse.Namespace, setup: StudySetup, method: str) -> int:
    """Members of one batched step: every speed's swarm (pso), or every speed's refinement swarms
    (the plain global method); 0 for the expected-cost path (its stages batch differently)."""
    if method == "pso":
        return len(setup.runs) * args.particles
    if args.replicas == 1:
        settings = strategy_settings(args, setup.space.dims)
        return len(setup.runs) * settings.basins * settings.particles
    return 0


def _record(args: argparse.Namespace, setup: StudySetup, result: StudyResult, rows: list[dict],
            cluster_record: dict | None) -> SpeedsRecord:
    from ..studies.speeds import summary

    return SpeedsRecord(
        interrupted=result.interrupted,
        cluster=cluster_record,
        options={k: v for k, v in vars(args).items() if k != "func"},
        speeds=[{**row, "initial": r.run.initial, "target": r.run.target, "cost_history": r.fit.cost_history,
                 "final_positions": r.fit.last_positions, "final_costs": r.fit.last_costs, "clamp": r.clamp,
                 "thesis_costs": r.thesis_costs, "expected": r.expected, **_global_details(r)}
                for row, r in zip(rows, result.results)],
        summary=summary(rows),
        fitted=list(setup.space.names),
        bounds={n: [float(lo), float(hi)] for n, lo, hi in zip(setup.space.names, setup.space.lower, setup.space.upper)},
        fixed=setup.space.fixed,
        start_lap=setup.start_lap,
        target_lap=setup.target_lap,
        grid={"nx": setup.nx, "ny": setup.ny, "dx_mm": setup.dx_mm},
        model_options=setup.options.as_dict(),
        device=device_description(result.device),
        versions=versions(cluster=cluster_record is not None),
        members_per_iteration=_members_per_iteration(args, setup, result.method),
        evaluations=result.evaluations,
        wall_s=result.wall_s,
        evaluations_per_s=result.evaluations / result.wall_s if result.wall_s > 0 else None,
        timings_s={"simulate": result.timings.simulate_s, "transfer": result.timings.transfer_s,
                   "objective": result.timings.objective_s},
        invocation=invocation(args, "speeds"),
        method=result.method,
        amplitude_metric="thesis crest-to-trough per speed (cutoff 0.2 cycles/mm, 0.02 at 0.78 m/s; crests 200 mm "
                         "apart); amplitude_data_mm: measured lab profile; amplitude_model_mm: fitted model; "
                         "amplitude_table_mm: the thesis model's growth table (row target_lap - 5), not a measurement",
    )


def _global_details(r) -> dict:
    g = r.global_fit
    if g is None:
        return {}
    return {"stage_evaluations": g.stage_evaluations, "stage_wall_s": g.stage_wall_s,
            "basins": [{"rank": b.rank, **b.position, "cost": b.cost} for b in g.basins],
            "refined": [{"basin": b.rank, "best_cost": f.best_cost, "best": f.best} for b, f in zip(g.basins, g.refinements)],
            "confidence_region_5pct": g.landscape.confidence_region()}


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


def _run(args: argparse.Namespace, setup: StudySetup, client, address: str | None) -> tuple[StudyResult, dict | None]:
    """The study, its pso swarms on ``client``'s cluster (at ``address``) when given, and what
    the cluster did (workers at the start, seen and lost; None without one)."""
    from ..fit.pso import parse_pso_options
    from ..studies.speeds import run_global_study, run_study

    pso = parse_pso_options(args.pso)
    method = _method(args, setup)
    if method == "global" and args.replicas > 1:
        return _run_expected(args, setup), None
    if method == "pso":
        progress = bar(args.iters, "speeds", "iter", quiet=args.quiet)

        def on_iteration(i: int, best: list[float]) -> None:
            progress.set_postfix(best=f"{min(best):.4g}", refresh=False)
            progress.update(1)

        swarm_costs = None
        if client is not None:
            from ..distributed import ClusterSwarmObjective, WorkerWatch

            watch = WorkerWatch(client)
            workers = max(1, watch.started)
            progress.set_description(f"speeds on {workers} Dask worker{'s' if workers > 1 else ''}")

            def swarm_costs(problems):
                return ClusterSwarmObjective(client, problems, setup.space, args.device, min(workers, len(problems)),
                                             watch)

        try:
            result = run_study(setup, args.particles, args.iters, pso, args.seed, on_iteration, swarm_costs)
        except ClusterError as exc:
            progress.close()
            raise ClusterError(f"--scheduler {address}: {exc}; the study was not written (it has no "
                               "--resume): run the command again on a working cluster, or without --scheduler") from None
        progress.close()
        return result, (None if client is None else {"scheduler": address, **watch.as_dict()})
    settings = strategy_settings(args, setup.space.dims)
    budget = settings.evaluations(setup.space)
    total = len(setup.runs) * (budget["landscape"] + budget["refine"])
    progress = bar(total, "speeds (global)", "eval", quiet=args.quiet)
    seen = {"landscape": 0, "refine": 0}

    def on_progress(stage: str, done: int, of: int) -> None:
        now = round(len(setup.runs) * budget[stage] * done / of)
        progress.update(now - seen[stage])
        seen[stage] = now
        progress.set_postfix(stage=stage, refresh=False)

    result = run_global_study(setup, settings, args.seed, on_progress)
    progress.close()
    return result, None


def _run_expected(args: argparse.Namespace, setup: StudySetup) -> StudyResult:
    """Every speed by the expected-cost protocol, one bar over every speed's stages."""
    from ..studies.fitting import FitSetup
    from ..studies.speeds import build_problems, run_expected_study

    settings = strategy_settings(args, setup.space.dims, args.replicas) if budget_given(args) else None
    problem = build_problems(replace(setup, runs=setup.runs[:1]))[0]
    budget = FitSetup(problem, setup.space, "global", settings, seed=args.seed, device=setup.device,
                      regime=args.regime, fresh_replicas=args.fresh_replicas).budget()
    per_speed = sum(budget.values())
    progress = bar(len(setup.runs) * per_speed, "speeds (expected cost)", "run", quiet=args.quiet)
    seen: dict[tuple[int, str], int] = {}

    def on_progress(speed: int, stage: str, done: int, total: int) -> None:
        now = round(budget.get(stage, total) * done / max(total, 1))
        progress.update(max(0, now - seen.get((speed, stage), 0)))
        seen[(speed, stage)] = max(now, seen.get((speed, stage), 0))
        progress.set_postfix(speed=setup.runs[speed].name, stage=stage, refresh=False)

    result = run_expected_study(setup, args.seed, args.fresh_replicas, args.regime, settings, on_progress)
    progress.close()
    return result


def run(args: argparse.Namespace) -> int:
    from ..extras import require

    require("viz", "wbwarp speeds (its figures)", ("matplotlib",))
    from ..studies.speeds import EXPECTED_COLUMNS, result_rows
    from ..studies.speeds_plots import speeds_figure

    address = cluster_address(args)  # checked first, and the cluster reached below before any folder is made
    setup, _ = _setup(args)
    if args.particles < 1:
        raise InputError(f"--particles {args.particles}: must be >= 1")
    _method(args, setup)
    with cluster(address) as client:  # checked and reached before any folder is made
        dest = common.output_dir(args, "speeds")
        with dest as tmp:
            result, cluster_record = _run(args, setup, client, address)
            rows = result_rows(result, setup.nx)
            write_rows(tmp / "speeds.csv", rows, COLUMNS + EXPECTED_COLUMNS)  # a missing value empty, as in sweep.csv
            dest.record(SpeedsRecord.FILE, _record(args, setup, result, rows, cluster_record).to_dict())
            if all(np.isfinite(r["cost"]) for r in rows) and not interrupts.requested():
                with written_whole(tmp / "speeds.png") as part:
                    speeds_figure(rows, setup.nx, setup.target_lap, result.wall_s).savefig(part)
    print(format_table(rows))
    state = "interrupted" if result.interrupted else "done"
    print(f"wbwarp speeds {state} ({result.method}): {len(rows)} speeds, {result.evaluations} evaluations "
          f"in {result.wall_s:.1f} s on {result.device}; results in {dest.shown}/",
          file=sys.stderr if result.interrupted else sys.stdout)
    return 130 if result.interrupted else 0
