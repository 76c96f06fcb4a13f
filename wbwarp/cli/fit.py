"""``wbwarp fit``: batched PSO of the model's parameters to measured (or synthetic) profiles."""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from dataclasses import replace

import numpy as np

from ..device import device_description
from ..errors import InputError
from ..fit.evaluator import Evaluator
from ..fit.plots import cost_figure, profile_figure, spectrum_figure
from ..fit.problem import Problem
from ..fit.pso import FitResult, IterationRecord, SwarmObjective, parse_pso_options, run_pso
from ..fit.clamp import clamp_report
from ..fit.space import ParameterSpace, parse_bounds, parse_names
from ..fit.strategy import GlobalFit, GlobalSettings, global_fit
from ..metrics.objectives import default_band
from ..output import atomic_output_dir, write_json
from ..params import ModelParams
from ..progress import bar
from ..simulation import Simulation, run_with_snapshots
from . import common
from .score import add_target_options, build_problem, parse_band

#: The built-in synthetic self-check: known parameters, a 512-cell random track, 100 laps.
SYNTHETIC = {"L0": 40.0, "b": 5.0, "nx": 512, "steps": 100, "noise_mm": 0.02, "bounds": {"L0": (10.0, 100.0), "b": (1.0, 10.0)}}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit", help="fit L0, b (and optionally D, Q) by batched particle swarm optimisation",
                       description="Fit the model to measured profiles with PSO, the whole swarm as one batched "
                       "simulation. Without --initial/--target: a synthetic self-check with known parameters.")
    common.add_surface_options(p, "measured initial profile (the lap --start-lap surface)")
    common.add_model_options(p)
    add_target_options(p)
    g = p.add_argument_group("fit")
    g.add_argument("--steps", type=int, default=None, help="laps of the synthetic case (with --target the laps come from the targets)")
    g.add_argument("--fit", default="L0,b", help="parameters to fit, any of L0,b,D,Q,c (default L0,b; the others stay at --L0 ... --c)")
    g.add_argument("--bounds", default=None, help=BOUNDS_HELP)
    add_strategy_options(g)
    common.add_output_options(p, "fit")
    common.add_recording_options(p)
    p.set_defaults(func=run)


BOUNDS_HELP = ("NAME=lo:hi,... (default L0=-nx/4:1.6nx, i.e. -1112.5:7120 on the 4450-cell track, b=0:100, D=0:1.49, "
               "Q=0:1, c=-nx:nx; they contain every published thesis set, L0 -70.89..6794.85, b 10..68.99)")


def add_strategy_options(g: argparse._ArgumentGroup) -> None:
    """``--method`` and the budgets of the global strategy and of plain PSO."""
    d = GlobalSettings()
    g.add_argument("--method", choices=("global", "pso"), default=None,
                   help="global: a coarse landscape over the bounds, then PSO swarms in its best basins (default with "
                        "measured targets); pso: one GlobalBestPSO over the bounds, the thesis's method (default of the "
                        "synthetic self-check)")
    g.add_argument("--coarse", default=None, metavar="NxM",
                   help="global: landscape points per fitted parameter, e.g. 166x21 (default one per 50 cells of L0, "
                        "5 cells/mm of b, 0.15 of D, 0.1 mm of Q: 166x21 for L0,b on the lab track)")
    g.add_argument("--basins", type=int, default=d.basins, help=f"global: basins refined (default {d.basins})")
    g.add_argument("--box", type=float, default=d.box,
                   help=f"global: half-width of a basin's swarm bounds, in landscape steps (default {d.box:g})")
    g.add_argument("--refine-particles", type=int, default=d.particles,
                   help=f"global: particles per basin swarm (default {d.particles})")
    g.add_argument("--refine-iters", type=int, default=d.iters, help=f"global: PSO iterations per basin (default {d.iters})")
    g.add_argument("--particles", type=int, default=10, help="pso: swarm size (default 10, the thesis's)")
    g.add_argument("--iters", type=int, default=100, help="pso: iterations (default 100, the thesis's)")
    g.add_argument("--pso", default=None, help="c1=..,c2=..,w=.. of every swarm (default c1=0.5,c2=0.3,w=0.9, the thesis's)")


def strategy_settings(args: argparse.Namespace, dims: int) -> GlobalSettings:
    """The global strategy's settings from the options."""
    coarse = None
    if args.coarse is not None:
        try:
            coarse = tuple(int(v) for v in args.coarse.lower().split("x"))
        except ValueError:
            raise InputError(f"--coarse {args.coarse}: expected counts like 166x21") from None
        if len(coarse) != dims:
            raise InputError(f"--coarse {args.coarse}: give one count per fitted parameter ({dims})")
    settings = GlobalSettings(coarse, args.basins, GlobalSettings().separation, args.box, args.refine_particles,
                              args.refine_iters, parse_pso_options(args.pso))
    settings.check()
    return settings


def _synthetic_problem(args: argparse.Namespace) -> tuple[Problem, dict[str, float]]:
    """A 'measurement' simulated from known parameters plus seeded noise."""
    if args.nx is None:
        args.nx = SYNTHETIC["nx"]
    if args.ny is None:
        args.ny = 1
    grid = common.grid_from_args(args)
    initial, source = common.initial_surface(args, grid)
    steps = common.check_steps(args.steps if args.steps is not None else int(SYNTHETIC["steps"]))
    if steps < 1:
        raise InputError("--steps: the synthetic case needs at least 1 lap")
    known = {"L0": SYNTHETIC["L0"] if args.L0 is None else args.L0, "b": SYNTHETIC["b"] if args.b is None else args.b,
             "D": args.D, "Q": args.Q, "c": args.c}
    problem = Problem.synthetic(initial, known, [args.start_lap + steps], start_lap=args.start_lap,
                                noise_mm=SYNTHETIC["noise_mm"], seed=args.seed, dx_mm=grid.dx_mm, objective=args.objective,
                                band=parse_band(args.band), options=common.options_from_args(args), cut_row=args.cut_row,
                                device=args.device)
    return replace(problem, initial_source=source), known


def _band_for_plot(objective: str, measured: np.ndarray, dx_mm: float, band: tuple[float, float] | None) -> tuple[float, float] | None:
    if objective in ("band", "logpsd"):
        return band or default_band(measured, dx_mm)
    if objective == "weighted":
        nx = measured.size
        k = int(np.argmax(np.abs(np.fft.fft(measured))))
        k = min(k, nx - k) or 1
        margin = int(0.1 * nx)
        return nx * dx_mm / (k + margin), nx * dx_mm / max(k - margin, 1)
    return None


def _write_plots(tmp, problem: Problem, evaluator: Evaluator, result: FitResult, args: argparse.Namespace) -> None:
    best = ModelParams.broadcast(1, **result.best)
    profiles = evaluator.profiles(best)
    x_mm = np.arange(problem.grid.nx) * problem.grid.dx_mm
    for target in problem.targets:
        fitted = profiles[target.lap][0]
        profile_figure(tmp / f"profile_lap{target.lap:02d}.png", x_mm, target.profile, fitted, target.lap)
        band = _band_for_plot(args.objective, target.profile, problem.grid.dx_mm, parse_band(args.band))
        spectrum_figure(tmp / f"spectrum_lap{target.lap:02d}.png", target.profile, fitted, problem.grid.dx_mm, target.lap, band)
    cost_figure(tmp / "cost_history.png", result.cost_history)


def _record_best_run(recorder, problem: Problem, result: FitResult, evaluator: Evaluator) -> None:
    """The best parameters' evolution on timeline ``lap``, measured targets beside it."""
    sim = Simulation(problem.initial, ModelParams.broadcast(1, **result.best), problem.options,
                     device=evaluator.device_used)
    targets = {t.lap - problem.start_lap: t.profile for t in problem.targets}
    steps = evaluator.steps
    every = max(1, steps // 20)
    marks = set(range(0, steps + 1, every)) | set(targets)

    def frame(step: int, s: Simulation) -> None:
        if step in marks:
            recorder.log_surface_frame(step, s.heights(), evaluator.cut_row, measured=targets.get(step))

    run_with_snapshots(sim, steps, 1, frame)


def _run_pso(evaluator: Evaluator, space: ParameterSpace, pso_options: dict[str, float], recorder,
             args: argparse.Namespace) -> FitResult:
    progress = bar(args.iters, "fit", "iter", quiet=args.quiet)

    def on_iteration(rec: IterationRecord) -> None:
        progress.set_postfix(best=f"{rec.best_cost:.4g}", refresh=False)
        progress.update(1)
        if recorder is not None:
            recorder.log_fit_iteration(rec.iteration, rec.positions, rec.costs, list(space.names),
                                       rec.best_cost, space.full(rec.best_position))

    result = run_pso(SwarmObjective(evaluator, space), space, args.particles, args.iters, pso_options, args.seed,
                     on_iteration)
    progress.close()
    return result


def _run_global(evaluator: Evaluator, space: ParameterSpace, settings: GlobalSettings,
                args: argparse.Namespace) -> GlobalFit:
    budget = settings.evaluations(space)
    progress = bar(budget["landscape"] + budget["refine"], "fit (global)", "eval", quiet=args.quiet)
    seen = {"landscape": 0, "refine": 0}

    def on_progress(stage: str, done: int, total: int) -> None:
        now = round(budget[stage] * done / total)
        progress.update(now - seen[stage])
        seen[stage] = now
        progress.set_postfix(stage=stage, refresh=False)

    found = global_fit(evaluator, space, settings, args.seed, on_progress)[0]
    progress.close()
    return found


def _stages(method: str, found: GlobalFit | None, result: FitResult, wall: float) -> list[dict]:
    """What ran, stage by stage: evaluations and wall seconds (the record's ``stages``)."""
    if found is None:
        return [{"stage": "pso", "evaluations": result.n_evaluations, "wall_s": wall}]
    conf = found.landscape.confidence_region()
    return [
        {"stage": "landscape", "evaluations": found.stage_evaluations["landscape"],
         "wall_s": found.stage_wall_s["landscape"], "best_cost": float(np.nanmin(found.landscape.costs)),
         "confidence_region_5pct": conf,
         "basins": [{"rank": b.rank, **b.position, "cost": b.cost} for b in found.basins]},
        {"stage": "refine", "evaluations": found.stage_evaluations["refine"], "wall_s": found.stage_wall_s["refine"],
         "swarms": [{"basin": b.rank, "best_cost": f.best_cost, "best": f.best, "bounds": {
             n: [float(lo), float(hi)] for n, lo, hi in zip(f.space.names, f.space.lower, f.space.upper)}}
             for b, f in zip(found.basins, found.refinements)],
         "best_basin": found.best_basin},
    ]


def run(args: argparse.Namespace) -> int:
    synthetic = args.initial is None and not args.target
    known: dict[str, float] | None = None
    if synthetic:
        if args.start_lap < 0:
            raise InputError(f"--start-lap {args.start_lap}: must be >= 0")
        problem, known = _synthetic_problem(args)
    else:
        problem = build_problem(args)
        if args.steps is not None and args.steps != problem.steps:
            raise InputError(f"--steps {args.steps}: the targets need {problem.steps} laps from --start-lap (drop --steps)")
    names = parse_names(args.fit)
    fixed_all = known if known is not None else {
        "L0": common.lab_or_demo(args, "L0"), "b": common.lab_or_demo(args, "b"), "D": args.D, "Q": args.Q, "c": args.c}
    bounds = parse_bounds(args.bounds)
    if synthetic and not args.bounds:
        bounds = {k: v for k, v in SYNTHETIC["bounds"].items() if k in names}
    space = ParameterSpace.build(names, bounds, {k: v for k, v in fixed_all.items() if k not in names}, problem.grid.nx)
    method = args.method or ("pso" if synthetic else "global")
    pso_options = parse_pso_options(args.pso)
    if args.particles < 1:
        raise InputError(f"--particles {args.particles}: must be >= 1")
    settings = strategy_settings(args, space.dims) if method == "global" else None
    evaluator = Evaluator(problem, device=args.device)
    out = args.out or common.default_out("fit")

    recorder = common.open_recorder(args, problem.grid.dx_mm, problem.start_lap)
    with atomic_output_dir(out, overwrite=args.overwrite) as tmp, recorder or contextlib.nullcontext():
        t0 = time.perf_counter()
        found: GlobalFit | None = None
        if settings is not None:
            found = _run_global(evaluator, space, settings, args)
            result = found.result
        else:
            result = _run_pso(evaluator, space, pso_options, recorder, args)
        wall = time.perf_counter() - t0
        fitted = np.isfinite(result.best_cost)
        if fitted:
            _write_plots(tmp, problem, evaluator, result, args)
            if recorder is not None:
                _record_best_run(recorder, problem, result, evaluator)
        clamp = clamp_report(problem, result.best) if fitted else None
        record = {
            "command": "fit",
            "interrupted": result.interrupted,
            "synthetic": synthetic,
            "known": known,
            "best": result.best if np.isfinite(result.best_cost) else None,
            "best_cost": result.best_cost if np.isfinite(result.best_cost) else None,
            "L0_mod_nx": float(np.mod(result.best["L0"], problem.grid.nx)) if np.isfinite(result.best_cost) else None,
            "clamp": clamp,
            "method": method,
            "stages": _stages(method, found, result, wall),
            "cost_history": result.cost_history,
            "iterations_done": len(result.cost_history),
            "n_evaluations": result.n_evaluations,
            "wall_s": wall,
            "evaluations_per_s": result.n_evaluations / wall if wall > 0 else None,
            "timings_s": {"simulate": evaluator.timings.simulate_s, "transfer": evaluator.timings.transfer_s,
                          "objective": evaluator.timings.objective_s},
            "fitted": list(space.names),
            "bounds": {n: [float(lo), float(hi)] for n, lo, hi in zip(space.names, space.lower, space.upper)},
            "fixed": space.fixed,
            "pso": pso_options,
            "particles": args.particles if method == "pso" else None,
            "iters": args.iters if method == "pso" else None,
            "global": None if settings is None else {**vars(settings), "coarse": list(settings.counts(space))},
            "objective": args.objective,
            "band": args.band,
            "steps": evaluator.steps,
            "start_lap": problem.start_lap,
            "targets": [{"file": f, "lap": t.lap} for f, t in zip(problem.target_sources, problem.targets)],
            "initial": problem.initial_source,
            "grid": vars(problem.grid),
            "options": problem.options.as_dict(),
            "seed": args.seed,
            "cut_row": evaluator.cut_row,
            "rrd": str(args.rrd) if args.rrd else None,
            "device": device_description(evaluator.device_used),
            "versions": common.versions(),
            "final_positions": result.last_positions,
            "final_costs": result.last_costs,
        }
        write_json(tmp / "fit.json", record)
    if known is not None and np.isfinite(result.best_cost):
        print("synthetic self-check: " + ", ".join(
            f"{n} known {known[n]:g} recovered {result.best[n]:.4g}" for n in space.names))
    state = "interrupted" if result.interrupted else "done"
    best = ", ".join(f"{n}={result.best[n]:.6g}" for n in space.names) if np.isfinite(result.best_cost) else "none"
    print(f"wbwarp fit {state} ({method}): {result.n_evaluations} evaluations in {wall:.1f} s, best cost "
          f"{result.best_cost:.6g} at {best}; results in {out}/", file=sys.stderr if result.interrupted else sys.stdout)
    if clamp is not None and "L0" in space.names:
        print(f"L0 {result.best['L0']:.6g}: {clamp['L0_mod_nx_note']}")
    return 130 if result.interrupted else 0
