"""``wbwarp fit``: batched PSO of the model's parameters to measured (or synthetic) profiles."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from collections.abc import Callable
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
from .score import Problem, add_target_options, batched_objective, build_problem, parse_band

if TYPE_CHECKING:
    from ..fit import BatchedObjective
    from ..fit.pso import FitResult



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
    g.add_argument("--bounds", default=None, help=f"NAME=lo:hi,... (default {BOUNDS_HELP}; in the synthetic "
                   f"self-check {SYNTHETIC.bounds_text()})")
    g.add_argument("--particles", type=int, default=PSO.particles, help=f"swarm size (default {PSO.particles}, the thesis's)")
    g.add_argument("--iters", type=int, default=PSO.iters, help=f"PSO iterations (default {PSO.iters}, the thesis's)")
    g.add_argument("--pso", default=None, help=f"c1=..,c2=..,w=.. (default {PSO.coefficients_text()}, the thesis's)")
    common.add_output_options(p, "fit")
    common.add_recording_options(p)
    p.set_defaults(func=run)


def _synthetic_problem(args: argparse.Namespace) -> tuple[Problem, dict[str, float]]:
    """A 'measurement' simulated from known parameters plus seeded noise."""
    from ..metrics.objectives import MultiTargetObjective, Target
    from ..simulation import Simulation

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
    sim = Simulation(initial, ModelParams.broadcast(1, **known), common.options_from_args(args), device=args.device)
    sim.run(steps)
    row = resolve_cut_row(args.cut_row, grid.ny)
    measured = sim.profiles(row)[0].astype(np.float64)
    measured += np.random.default_rng(args.seed).normal(0.0, SYNTHETIC.noise_mm, grid.nx)
    measured -= measured.mean()
    objective = MultiTargetObjective([Target(measured, start + steps)], args.objective, grid.dx_mm, parse_band(args.band))
    return Problem(grid, initial, source, [(None, objective.targets[0])], objective, start, start_source), known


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


def _write_plots(tmp: Path, problem: Problem, evaluator: BatchedObjective, result: FitResult,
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
    profiles = evaluator.profiles_at_laps(best)
    x_mm = np.arange(problem.grid.nx) * problem.grid.dx_mm
    for _, target in problem.targets:
        fitted = profiles[target.lap][0]
        save(f"profile_lap{target.lap:02d}.png", profile_figure, x_mm, target.profile, fitted, target.lap)
        band = _band_for_plot(args.objective, target.profile, problem.grid.dx_mm, parse_band(args.band))
        save(f"spectrum_lap{target.lap:02d}.png", spectrum_figure, target.profile, fitted, problem.grid.dx_mm,
             target.lap, band)
    save("cost_history.png", cost_figure, result.cost_history)


def _record_best_run(recorder, problem: Problem, result: FitResult, evaluator: BatchedObjective,
                     args: argparse.Namespace) -> None:
    """The best parameters' evolution on timeline ``lap``, measured targets beside it."""
    from ..simulation import Simulation, run_with_snapshots

    sim = Simulation(problem.initial, ModelParams.broadcast(1, **result.best), common.options_from_args(args),
                     device=evaluator.device_used)
    targets = {t.lap - problem.start_lap: t.profile for _, t in problem.targets}
    steps = evaluator.steps
    every = max(1, steps // 20)
    marks = set(range(0, steps + 1, every)) | set(targets)

    def frame(step: int, s: Simulation) -> None:
        if step in marks:
            recorder.log_surface_frame(step, s.heights(), evaluator.cut_row, measured=targets.get(step))

    run_with_snapshots(sim, steps, 1, frame)


def run(args: argparse.Namespace) -> int:
    from ..device import device_description
    from ..fit import ParameterSpace, run_pso
    from ..fit.pso import IterationRecord, parse_pso_options
    from ..fit.space import parse_bounds, parse_names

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
        if args.steps is not None and args.steps != max(problem.objective.laps) - problem.start_lap:
            raise InputError(f"--steps {args.steps}: the targets need {max(problem.objective.laps) - problem.start_lap} laps "
                             "from --start-lap (drop --steps)")
    fixed_all = known if known is not None else {
        "L0": common.lab_or_demo(args, "L0"), "b": common.lab_or_demo(args, "b"), "D": args.D, "Q": args.Q, "c": args.c}
    if synthetic and not args.bounds:
        bounds = {k: v for k, v in SYNTHETIC.bounds.items() if k in names}
    space = ParameterSpace.build(names, bounds, {k: v for k, v in fixed_all.items() if k not in names}, problem.grid.nx)
    common.check_params(space.to_params(np.stack([space.lower, space.upper])), args, problem.initial,
                        max(problem.objective.laps) - problem.start_lap, {n: f"--bounds {n}" for n in space.names})
    evaluator = batched_objective(problem, space, args)
    dest = common.output_dir(args, "fit")
    rrd_claim = common.recording_claim(args, dest)
    with dest as tmp:
        recorder = common.open_recorder(args, problem.grid.dx_mm, problem.start_lap, dest, rrd_claim)
        with recorder or contextlib.nullcontext():
            progress = bar(args.iters, "fit", "iter", quiet=args.quiet)

            def on_iteration(rec: IterationRecord) -> None:
                progress.set_postfix(best=f"{rec.best_cost:.4g}", refresh=False)
                progress.update(1)
                if recorder is not None:
                    recorder.log_fit_iteration(rec.iteration, rec.positions, rec.costs, list(space.names),
                                               rec.best_cost, space.full(rec.best_position))

            t0 = time.perf_counter()
            result = run_pso(evaluator, space, args.particles, args.iters, pso_options, args.seed, on_iteration)
            wall = time.perf_counter() - t0
            progress.close()
            found = bool(np.isfinite(result.best_cost))
            check = SYNTHETIC.verdict(known, result.best, space.names) if known is not None and found else None
            record = FitRecord(
                interrupted=result.interrupted,
                synthetic=synthetic,
                known=known,
                self_check=check,
                best=result.best if found else None,
                best_cost=result.best_cost if found else None,
                L0_mod_nx=float(np.mod(result.best["L0"], problem.grid.nx)) if found else None,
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
                targets=[{"file": str(p.resolve()) if p else "synthetic", "lap": t.lap} for p, t in problem.targets],
                initial=problem.initial_source,
                initial_file=str(Path(args.initial).resolve()) if args.initial is not None else None,
                grid=vars(problem.grid),
                options=common.options_from_args(args).as_dict(),
                seed=args.seed,
                cut_row=evaluator.cut_row,
                rrd=common.recording_path(args),
                device=device_description(evaluator.device_used),
                versions=common.versions(),
                final_positions=result.last_positions,
                final_costs=result.last_costs,
                invocation=invocation(args, "fit"),
            )
            write_record(tmp / FitRecord.FILE, record.to_dict())
            dest.keep()  # from here an interruption still publishes fit.json
            if found:
                try:
                    _write_plots(tmp, problem, evaluator, result, args)
                    if recorder is not None:
                        _record_best_run(recorder, problem, result, evaluator, args)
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
    best = ", ".join(f"{n}={result.best[n]:.6g}" for n in space.names) if found else "none"
    print(f"wbwarp fit {state}: {result.n_evaluations} evaluations in {wall:.1f} s, best cost {result.best_cost:.6g} at {best}; "
          f"results in {dest.shown}/" + (f", recording in {args.rrd}" if args.rrd else ""),
          file=sys.stderr if result.interrupted else sys.stdout)
    return 130 if result.interrupted else 0
