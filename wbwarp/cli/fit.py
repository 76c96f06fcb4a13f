"""``wbwarp fit``: parse the options -> :class:`~wbwarp.studies.fitting.FitSetup` -> the fit driver -> write.

The protocol itself (first pass, regime probe, expected-cost search, fresh re-scoring,
region) lives in :mod:`wbwarp.studies.fitting`; this module only turns options into a
setup and an outcome into ``fit.json``, figures, a recording and the terminal's lines."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import interrupts
from ..defaults import BOUNDS_HELP, PSO, SYNTHETIC, resolve_cut_row
from ..errors import InputError
from ..memory import check_host_memory
from ..progress import bar
from ..records import FitRecord, invocation, versions
from . import common
from .score import (
    add_replica_options,
    add_target_options,
    build_problem,
    parse_band,
    replicas_from_args,
)

if TYPE_CHECKING:
    from ..fit.problem import Problem
    from ..fit.strategy import GlobalSettings
    from ..studies.fitting import FitOutcome, FitSetup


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
    add_expected_cost_options(p)
    common.add_output_options(p, "fit")
    common.add_recording_options(p)
    p.set_defaults(func=run)


def add_expected_cost_options(p: argparse.ArgumentParser) -> None:
    """``--replicas``, ``--replica-noise-mm``, ``--fresh-replicas``, ``--regime``."""
    from ..fit.replicas import FRESH_REPLICAS, PROBE_REPLICAS, REGIMES, SEARCH_REPLICAS

    g = add_replica_options(p, SEARCH_REPLICAS)
    g.add_argument("--fresh-replicas", type=int, default=FRESH_REPLICAS,
                   help=f"N fresh replicas (another seed) on which the best point of every basin is re-scored; the "
                        f"answer is the lowest fresh expected cost (default {FRESH_REPLICAS})")
    g.add_argument("--regime", choices=REGIMES, default="auto",
                   help=f"auto: {PROBE_REPLICAS} replicas at the first pass's best decide whether the problem is "
                        "chaotic (expected cost over --replicas) or regular (one plain run is exact); or force one")


def add_strategy_options(g: argparse._ArgumentGroup) -> None:
    """``--method`` and the budgets of the global strategy and of plain PSO."""
    from ..fit.strategy import REPLICA_REFINE, GlobalSettings

    d = GlobalSettings()
    rp, ri = REPLICA_REFINE["replica-coarse"]
    fp, fi = REPLICA_REFINE["replica-fine"]
    g.add_argument("--method", choices=("global", "pso"), default=None,
                   help="global: a coarse landscape over the bounds, then PSO swarms in its best basins (default with "
                        "measured targets and at most two fitted parameters); pso: one GlobalBestPSO over the bounds, "
                        "the thesis's method (default of the synthetic self-check and of three or more fitted parameters)")
    g.add_argument("--coarse", default=None, metavar="NxM",
                   help="global: landscape points per fitted parameter, e.g. 166x21 (default on the CPU one per 50 cells "
                        "of L0, 5 cells/mm of b, 0.15 of D, 0.1 mm of Q: 166x21 for L0,b on the lab track; on CUDA one "
                        "per cell of L0 and 1 cell/mm of b, 8234x101, at most 1e6 points)")
    g.add_argument("--basins", type=int, default=None, help=f"global: basins refined (default {d.basins})")
    g.add_argument("--box", type=float, default=None,
                   help=f"global: half-width of a basin's swarm bounds, in landscape steps (default {d.box:g})")
    g.add_argument("--refine-particles", type=int, default=None,
                   help=f"global: particles per basin swarm (default {d.particles}; on the expected cost {rp} on the "
                        f"CPU, {fp} on CUDA)")
    g.add_argument("--refine-iters", type=int, default=None,
                   help=f"global: PSO iterations per basin (default {d.iters}; on the expected cost {ri} on the CPU, "
                        f"{fi} on CUDA)")
    g.add_argument("--particles", type=int, default=PSO.particles,
                   help=f"pso: swarm size (default {PSO.particles}, the thesis's)")
    g.add_argument("--iters", type=int, default=PSO.iters, help=f"pso: iterations (default {PSO.iters}, the thesis's)")
    g.add_argument("--pso", default=None,
                   help=f"c1=..,c2=..,w=.. of every swarm (default {PSO.coefficients_text()}, the thesis's)")


def budget_given(args: argparse.Namespace) -> bool:
    """Whether any option of the global strategy's budget was given (else the driver picks it per regime)."""
    return any(getattr(args, n) is not None for n in ("coarse", "basins", "box", "refine_particles", "refine_iters",
                                                       "pso"))


def strategy_settings(args: argparse.Namespace, dims: int, replicas: int = 1) -> GlobalSettings:
    """The global strategy's settings from the options (the device's default for ``replicas`` where not given)."""
    from .syntax import parse_pso_options
    from ..fit.strategy import GlobalSettings

    coarse = None
    if args.coarse is not None:
        try:
            coarse = tuple(int(v) for v in args.coarse.lower().split("x"))
        except ValueError:
            raise InputError(f"--coarse {args.coarse}: expected counts like 166x21") from None
        if len(coarse) != dims:
            raise InputError(f"--coarse {args.coarse}: give one count per fitted parameter ({dims})")
        check_host_memory(math.prod(coarse) * 64, f"--coarse {args.coarse}")
    settings = GlobalSettings.for_device(args.device, replicas, coarse=coarse, basins=args.basins, box=args.box,
                                         particles=args.refine_particles, iters=args.refine_iters,
                                         pso=parse_pso_options(args.pso))
    settings.check()
    return settings


def _synthetic_problem(args: argparse.Namespace) -> tuple[Problem, dict[str, float]]:
    """A 'measurement' simulated from known parameters plus seeded noise."""
    from ..fit.problem import Problem

    start, start_source, grid, initial, source, steps, known = common.synthetic_case(args, max(args.particles, 1))
    problem = Problem.synthetic(initial, known, [start + steps], start_lap=start,
                                noise_mm=SYNTHETIC.noise_mm, seed=args.seed, dx_mm=grid.dx_mm, objective=args.objective,
                                band=parse_band(args.band), options=common.options_from_args(args),
                                cut_row=resolve_cut_row(args.cut_row, grid.ny), device=args.device)
    return replace(problem, initial_source=source, start_lap_source=start_source).with_replicas(
        replicas_from_args(args)), known


def _progress(setup: FitSetup, recorder, args: argparse.Namespace):
    """``(on_progress, on_iteration)`` for the driver: one bar over every stage's runs, and the recording's swarm."""
    budget = setup.budget()
    progress = bar(sum(budget.values()), f"fit ({setup.method})", "run", quiet=args.quiet)
    seen: dict[str, int] = {}

    def on_progress(stage: str, done: int, total: int) -> None:
        now = round(budget.get(stage, total) * done / max(total, 1))
        progress.update(max(0, now - seen.get(stage, 0)))
        seen[stage] = max(now, seen.get(stage, 0))
        progress.set_postfix(stage=stage, refresh=False)

    def on_iteration(rec) -> None:
        if recorder is not None:
            recorder.log_fit_iteration(rec.iteration, rec.positions, rec.costs, list(setup.space.names),
                                       rec.best_cost, setup.space.full(rec.best_position))

    return on_progress, on_iteration


def _setup(args: argparse.Namespace) -> tuple[FitSetup, bool]:
    """The options as a :class:`~wbwarp.studies.fitting.FitSetup` (and whether it is the synthetic self-check)."""
    from ..fit.space import ParameterSpace
    from .syntax import parse_bounds, parse_names, parse_pso_options
    from ..studies.fitting import FitSetup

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
    settings = strategy_settings(args, space.dims, problem.replicas) if method == "global" and budget_given(args) \
        else None
    return FitSetup(problem, space, method, settings, args.particles, args.iters, pso_options, args.seed,
                    args.device, args.regime, args.fresh_replicas, known=known), synthetic


def _record(outcome: FitOutcome, args: argparse.Namespace, synthetic: bool) -> FitRecord:
    """``fit.json`` of an outcome, with what only the command line knows."""
    return outcome.record(band=args.band, invocation=invocation(args, "fit"), rrd=common.recording_path(args),
                          initial_file=str(Path(args.initial).resolve()) if args.initial is not None else None,
                          synthetic=synthetic, versions=versions())


def _done_lines(setup: FitSetup, outcome: FitOutcome, shown: str, rrd: str | None) -> list[str]:
    """What the terminal is told at the end."""
    from ..fit.expected import describe_region
    from ..fit.roughness import describe

    names = setup.space.names
    state = "interrupted" if outcome.interrupted else "done"
    best = ", ".join(f"{n}={outcome.best[n]:.6g}" for n in names) if outcome.fitted else "none"
    lines = [f"wbwarp fit {state} ({setup.method}, regime {outcome.regime.name}): {outcome.evaluations} runs in "
             f"{outcome.wall_s:.1f} s; best {best}; results in {shown}/" + (f", recording in {rrd}" if rrd else "")]
    if outcome.expected is not None:
        lines.append(f"{outcome.expected.describe()}; one unperturbed run there scores {outcome.single_run_cost:.6g} "
                     f"(one draw); search cost {outcome.chosen.search_cost:.6g}")
        lines.append(f"region: {describe_region(outcome.region)}")
    lines.append(f"regime: {outcome.regime.reason}")
    if outcome.self_check is not None:
        check = outcome.self_check
        lines.append("synthetic self-check: " + ", ".join(
            f"{n} known {setup.known[n]:g} recovered {outcome.best[n]:.4g} ({100 * check['relative_errors'][n]:.1f} % off)"
            for n in names) + f": {'PASS' if check['passed'] else 'FAIL'} (tolerance {SYNTHETIC.tolerance_text(names)})")
    if outcome.clamp is not None and "L0" in names:
        lines.append(f"L0 {outcome.best['L0']:.6g}: {outcome.clamp['L0_mod_nx_note']}")
    if outcome.neighbourhood is not None:
        lines.append(f"around the best point: {describe(outcome.neighbourhood)}")
    return lines


def run(args: argparse.Namespace) -> int:
    from ..extras import require

    require("viz", "wbwarp fit (its figures)", ("matplotlib",))
    from ..report.fit_outputs import record_best_run, record_global, write_figures
    from ..studies.fitting import run_fit

    setup, synthetic = _setup(args)
    dest = common.output_dir(args, "fit")
    rrd_claim = common.recording_claim(args, dest)
    with dest as tmp:
        recorder = common.open_recorder(args, setup.problem.grid.dx_mm, setup.problem.start_lap, dest, rrd_claim)
        with recorder or contextlib.nullcontext():
            def keep(outcome: FitOutcome) -> None:  # the search's result first: a Ctrl-C from here keeps it
                dest.record(FitRecord.FILE, _record(outcome, args, synthetic).to_dict())

            outcome = run_fit(setup, *_progress(setup, recorder, args), on_search=keep)
            if recorder is not None and outcome.found is not None and not interrupts.requested():
                record_global(recorder, outcome.found)
            dest.record(FitRecord.FILE, _record(outcome, args, synthetic).to_dict())
            try:
                if outcome.fitted and not interrupts.requested():
                    write_figures(tmp, outcome, parse_band(args.band))
                    if recorder is not None:
                        record_best_run(recorder, outcome)
            except KeyboardInterrupt:
                outcome.interrupted = True
            outcome.interrupted = outcome.interrupted or interrupts.requested()
    lines = _done_lines(setup, outcome, dest.shown, args.rrd)
    print(lines[0], file=sys.stderr if outcome.interrupted else sys.stdout)
    for line in lines[1:]:
        print(line)
    return 130 if outcome.interrupted else 0
