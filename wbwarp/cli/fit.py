"""``wbwarp fit``: batched PSO of the model's parameters to measured (or synthetic) profiles."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..defaults import BOUNDS_HELP, PSO, SYNTHETIC, THESIS, check_steps, resolve_cut_row
from ..errors import InputError
from ..output import write_record
from ..params import ModelParams
from ..progress import bar
from ..records import FitRecord, invocation
from . import common
from .score import add_target_options, build_problem, parse_band

if TYPE_CHECKING:
    from ..fit.evaluator import Evaluator
    from ..fit.problem import Problem
    from ..fit.pso import FitResult
    from ..fit.space import ParameterSpace
    from ..fit.strategy import GlobalFit, GlobalSettings



def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit", help="fit L0, b (and optionally D, Q, c) to measured profiles, each swarm one batched simulation",
                       description="Fit the model to measured profiles with PSO, the whole swarm as one batched "
                       "simulation. Without --initial/--target: a synthetic self-check with known parameters.")
    common.add_surface_options(p, "measured initial profile (the lap --start-lap surface)")
    common.add_model_options(p)
    add_target_options(p)
    g = p.add_argument_group("fit")
    g.add_argument("--steps", type=int, default=None, help="laps of the synthetic case (with --target the laps come from the targets)")
    g.add_argument("--fit", default="L0,b", help="parameters to fit, any of L0,b,D,Q,c (default L0,b; the others stay at --L0 ... --c)")
    g.add_argument("--bounds", default=None, help=f"NAME=lo:hi,... (default {BOUNDS_HELP}; in the synthetic "
                   f"self-check {SYNTHETIC.bounds_text()})")
    add_strategy_options(g)
    common.add_output_options(p, "fit")
    common.add_recording_options(p)
    p.set_defaults(func=run)


def add_strategy_options(g: argparse._ArgumentGroup) -> None:
    """``--method`` and the budgets of the global strategy and of plain PSO."""
    from ..fit.strategy import GlobalSettings

    d = GlobalSettings()
    g.add_argument("--method", choices=("global", "pso"), default=None,
                   help="global: a coarse landscape over the bounds, then PSO swarms in its best basins (default with "
                        "measured targets and at most two fitted parameters); pso: one GlobalBestPSO over the bounds, "
                        "the thesis's method (default of the synthetic self-check and of three or more fitted parameters)")
    g.add_argument("--coarse", default=None, metavar="NxM",
                   help="global: landscape points per fitted parameter, e.g. 166x21 (default on the CPU one per 50 cells "
                        "of L0, 5 cells/mm of b, 0.15 of D, 0.1 mm of Q: 166x21 for L0,b on the lab track; on CUDA one "
                        "per cell of L0 and 1 cell/mm of b, 8234x101, at most 1e6 points)")
    g.add_argument("--basins", type=int, default=d.basins, help=f"global: basins refined (default {d.basins})")
    g.add_argument("--box", type=float, default=d.box,
                   help=f"global: half-width of a basin's swarm bounds, in landscape steps (default {d.box:g})")
    g.add_argument("--refine-particles", type=int, default=d.particles,
                   help=f"global: particles per basin swarm (default {d.particles})")
    g.add_argument("--refine-iters", type=int, default=d.iters, help=f"global: PSO iterations per basin (default {d.iters})")
    g.add_argument("--particles", type=int, default=PSO.particles,
                   help=f"pso: swarm size (default {PSO.particles}, the thesis's)")
    g.add_argument("--iters", type=int, default=PSO.iters, help=f"pso: iterations (default {PSO.iters}, the thesis's)")
    g.add_argument("--pso", default=None,
                   help=f"c1=..,c2=..,w=.. of every swarm (default {PSO.coefficients_text()}, the thesis's)")


def strategy_settings(args: argparse.Namespace, dims: int) -> GlobalSettings:
    """The global strategy's settings from the options."""
    from ..fit.pso import parse_pso_options
    from ..fit.strategy import GlobalSettings

    coarse = None
    if args.coarse is not None:
        try:
            coarse = tuple(int(v) for v in args.coarse.lower().split("x"))
        except ValueError:
            raise InputError(f"--coarse {args.coarse}: expected counts like 166x21") from None
        if len(coarse) != dims:
            raise InputError(f"--coarse {args.coarse}: give one count per fitted parameter ({dims})")
    settings = GlobalSettings.for_device(args.device, coarse=coarse, basins=args.basins, box=args.box,
                                         particles=args.refine_particles, iters=args.refine_iters,
                                         pso=parse_pso_options(args.pso))
    settings.check()
    return settings


def _synthetic_problem(args: argparse.Namespace) -> tuple[Problem, dict[str, float]]:
    """A 'measurement' simulated from known parameters plus seeded noise."""
    from ..fit.problem import Problem

    start, start_source = common.start_lap(args, default=THESIS.start_lap)
    if args.nx is None:
        args.nx = SYNTHETIC.nx
    if args.ny is None:
        args.ny = SYNTHETIC.ny
    grid = common.grid_from_args(args, max(args.particles, 1))
    initial, source = common.initial_surface(args, grid)
    steps = check_steps(args.steps if args.steps is not None else SYNTHETIC.steps)
    if steps < 1:
        raise InputError("--steps: the synthetic case needs at least 1 lap")
    known = {"L0": SYNTHETIC.L0 if args.L0 is None else args.L0, "b": SYNTHETIC.b if args.b is None else args.b,
             "D": args.D, "Q": args.Q, "c": args.c}
    common.check_params(ModelParams.broadcast(1, **known), args, initial, steps)
    problem = Problem.synthetic(initial, known, [start + steps], start_lap=start,
                                noise_mm=SYNTHETIC.noise_mm, seed=args.seed, dx_mm=grid.dx_mm, objective=args.objective,
                                band=parse_band(args.band), options=common.options_from_args(args),
                                cut_row=resolve_cut_row(args.cut_row, grid.ny), device=args.device)
    return replace(problem, initial_source=source, start_lap_source=start_source), known


def _band_for_plot(objective: str, measured: np.ndarray, dx_mm: float, band: tuple[float, float] | None) -> tuple[float, float] | None:
    from ..metrics.objectives import default_band

    if objective in ("band", "logpsd"):
        return band or default_band(measured, dx_mm)
    if objective == "weighted":
        nx = measured.size
        k = int(np.argmax(np.abs(np.fft.fft(measured))))
        k = min(k, nx - k) or 1
        margin = int(0.1 * nx)
        return nx * dx_mm / (k + margin), nx * dx_mm / max(k - margin, 1)
    return None


def _write_plots(tmp: Path, problem: Problem, evaluator: Evaluator, result: FitResult,
                 args: argparse.Namespace) -> None:
    """The figures, each drawn under a hidden name and renamed, so none is left half written."""
    from ..fit.plots import cost_figure, profile_figure, spectrum_figure

    def save(name: str, draw: Callable[..., None], *values: object) -> None:
        part = tmp / f".{name}"
        try:
            draw(part, *values)
        except BaseException:
            part.unlink(missing_ok=True)
            raise
        os.replace(part, tmp / name)

    best = ModelParams.broadcast(1, **result.best)
    profiles = evaluator.profiles(best)
    x_mm = np.arange(problem.grid.nx) * problem.grid.dx_mm
    for target in problem.targets:
        fitted = profiles[target.lap][0]
        save(f"profile_lap{target.lap:02d}.png", profile_figure, x_mm, target.profile, fitted, target.lap)
        band = _band_for_plot(args.objective, target.profile, problem.grid.dx_mm, parse_band(args.band))
        save(f"spectrum_lap{target.lap:02d}.png", spectrum_figure, target.profile, fitted, problem.grid.dx_mm,
             target.lap, band)
    save("cost_history.png", cost_figure, result.cost_history)


def _record_best_run(recorder, problem: Problem, result: FitResult, evaluator: Evaluator) -> None:
    """The best parameters' evolution on timeline ``lap``, measured targets beside it."""
    from ..simulation import Simulation, run_with_snapshots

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


def _record_global(recorder, found: GlobalFit) -> None:
    """The global fit in the recording: its landscape (2-D fits) as an image, each refinement
    swarm's best cost per iteration and its last particles on the landscape, and the best
    cost of all (iteration 0: the landscape's best grid point)."""
    land = found.landscape
    if len(land.grid.names) == 2:
        recorder.log_landscape(land.costs, land.grid.axes, land.grid.names)
    histories = [fit.cost_history for fit in found.refinements]
    finite = land.costs[np.isfinite(land.costs)]
    best = float(finite.min()) if finite.size else float("inf")
    if np.isfinite(best):
        recorder.log_best_cost(0, best)
    for i in range(max((len(h) for h in histories), default=0)):
        for k, history in enumerate(histories):
            if i < len(history) and np.isfinite(history[i]):
                recorder.log_swarm_cost(k, i + 1, history[i])
                best = min(best, history[i])
        if np.isfinite(best):
            recorder.log_best_cost(i + 1, best)
    for k, fit in enumerate(found.refinements):
        if fit.cost_history and fit.last_positions is not None:
            recorder.log_swarm(k, len(fit.cost_history), fit.last_positions, fit.last_costs, list(fit.space.names))


def _run_pso(evaluator: Evaluator, space: ParameterSpace, pso_options: dict[str, float], recorder,
             args: argparse.Namespace) -> FitResult:
    from ..fit.pso import IterationRecord, SwarmObjective, run_pso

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
    from ..fit.strategy import global_fit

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
    from ..extras import require

    require("viz", "wbwarp fit (its figures)", ("matplotlib",))
    from ..device import device_description
    from ..fit.clamp import clamp_report
    from ..fit.evaluator import Evaluator
    from ..fit.roughness import describe, neighbourhood
    from ..fit.pso import parse_pso_options
    from ..fit.space import ParameterSpace, parse_bounds, parse_names

    synthetic = args.initial is None and not args.target
    known: dict[str, float] | None = None
    common.check_seed(args.seed, pso=True)
    pso_options = parse_pso_options(args.pso)
    names = parse_names(args.fit)
    bounds = parse_bounds(args.bounds)
    if synthetic:
        problem, known = _synthetic_problem(args)
    else:
        problem = build_problem(args, max(args.particles, 1))
        if args.steps is not None and args.steps != problem.steps:
            raise InputError(f"--steps {args.steps}: the targets need {problem.steps} laps from --start-lap (drop --steps)")
    fixed_all = known if known is not None else {
        "L0": common.lab_or_demo(args, "L0"), "b": common.lab_or_demo(args, "b"), "D": args.D, "Q": args.Q, "c": args.c}
    if synthetic and not args.bounds:
        bounds = {k: v for k, v in SYNTHETIC.bounds.items() if k in names}
    space = ParameterSpace.build(names, bounds, {k: v for k, v in fixed_all.items() if k not in names}, problem.grid.nx)
    common.check_params(space.to_params(np.stack([space.lower, space.upper])), args, problem.initial,
                        problem.steps, {n: f"--bounds {n}" for n in space.names})
    method = args.method or ("pso" if synthetic or space.dims > 2 else "global")
    if args.particles < 1:
        raise InputError(f"--particles {args.particles}: must be >= 1")
    settings = strategy_settings(args, space.dims) if method == "global" else None
    evaluator = Evaluator(problem, device=args.device)
    dest = common.output_dir(args, "fit")
    rrd_claim = common.recording_claim(args, dest)
    with dest as tmp:
        recorder = common.open_recorder(args, problem.grid.dx_mm, problem.start_lap, dest, rrd_claim)
        with recorder or contextlib.nullcontext():
            t0 = time.perf_counter()
            found: GlobalFit | None = None
            if settings is not None:
                found = _run_global(evaluator, space, settings, args)
                result = found.result
                if recorder is not None:
                    _record_global(recorder, found)
            else:
                result = _run_pso(evaluator, space, pso_options, recorder, args)
            wall = time.perf_counter() - t0
            fitted = bool(np.isfinite(result.best_cost))
            clamp = clamp_report(problem, result.best) if fitted else None
            around = neighbourhood(evaluator, result.best, space.names, seed=args.seed) \
                if fitted and not result.interrupted else None
            check = SYNTHETIC.verdict(known, result.best, space.names) if known is not None and fitted else None
            record = FitRecord(
                interrupted=result.interrupted,
                synthetic=synthetic,
                known=known,
                self_check=check,
                best=result.best if fitted else None,
                best_cost=result.best_cost if fitted else None,
                L0_mod_nx=float(np.mod(result.best["L0"], problem.grid.nx)) if fitted else None,
                cost_history=result.cost_history,
                iterations_done=len(result.cost_history),
                n_evaluations=result.n_evaluations,
                wall_s=wall,
                evaluations_per_s=result.n_evaluations / wall if wall > 0 else None,
                timings_s={"simulate": evaluator.timings.simulate_s, "transfer": evaluator.timings.transfer_s,
                           "objective": evaluator.timings.objective_s},
                fitted=list(space.names),
                bounds={n: [float(lo), float(hi)] for n, lo, hi in zip(space.names, space.lower, space.upper)},
                fixed=space.fixed,
                pso=pso_options,
                particles=args.particles,
                iters=args.iters,
                objective=args.objective,
                band=args.band,
                steps=evaluator.steps,
                start_lap=problem.start_lap,
                start_lap_source=problem.start_lap_source,
                targets=[{"file": f, "lap": t.lap} for f, t in zip(problem.target_sources, problem.targets)],
                initial=problem.initial_source,
                initial_file=str(Path(args.initial).resolve()) if args.initial is not None else None,
                grid=vars(problem.grid),
                options=problem.options.as_dict(),
                seed=args.seed,
                cut_row=evaluator.cut_row,
                rrd=common.recording_path(args),
                device=device_description(evaluator.device_used),
                versions=common.versions(),
                final_positions=result.last_positions,
                final_costs=result.last_costs,
                invocation=invocation(args, "fit"),
                method=method,
                stages=_stages(method, found, result, wall),
                strategy=None if settings is None else {**vars(settings), "coarse": list(settings.counts(space))},
                clamp=clamp,
                neighbourhood=around,
            )
            write_record(tmp / FitRecord.FILE, record.to_dict())
            dest.keep()  # from here an interruption still publishes fit.json
            if fitted:
                try:
                    _write_plots(tmp, problem, evaluator, result, args)
                    if recorder is not None:
                        _record_best_run(recorder, problem, result, evaluator)
                except KeyboardInterrupt:
                    result.interrupted = True
                    print(f"wbwarp fit: interrupted while drawing the figures; fit.json is kept in {dest.shown}/",
                          file=sys.stderr)
    if check is not None:
        print("synthetic self-check: " + ", ".join(
            f"{n} known {known[n]:g} recovered {result.best[n]:.4g} ({100 * check['relative_errors'][n]:.1f} % off)"
            for n in space.names)
            + f": {'PASS' if check['passed'] else 'FAIL'} (tolerance {SYNTHETIC.tolerance_text(space.names)})")
    state = "interrupted" if result.interrupted else "done"
    best = ", ".join(f"{n}={result.best[n]:.6g}" for n in space.names) if fitted else "none"
    print(f"wbwarp fit {state} ({method}): {result.n_evaluations} evaluations in {wall:.1f} s, best cost "
          f"{result.best_cost:.6g} at {best}; results in {dest.shown}/" + (f", recording in {args.rrd}" if args.rrd else ""),
          file=sys.stderr if result.interrupted else sys.stdout)
    if clamp is not None and "L0" in space.names:
        print(f"L0 {result.best['L0']:.6g}: {clamp['L0_mod_nx_note']}")
    if around is not None:
        print(f"around the best point: {describe(around)}")
    return 130 if result.interrupted else 0
