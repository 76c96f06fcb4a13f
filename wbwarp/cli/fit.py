"""``wbwarp fit``: parse the options -> :class:`~wbwarp.studies.fitting.FitSetup` -> the fit driver -> write.

The protocol itself (first pass, regime probe, expected-cost search, fresh re-scoring,
region) lives in :mod:`wbwarp.studies.fitting`; this module only turns options into a
setup and an outcome into ``fit.json``, figures, a recording and the terminal's lines."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from .. import interrupts
from ..progress import bar
from ..records import FitRecord, invocation, versions
from . import common, options
from .syntax import parse_band

if TYPE_CHECKING:
    from ..studies.fitting import FitOutcome, FitSetup


HELP = "fit L0, b (and optionally D, Q, c) to measured profiles, each swarm one batched simulation"

DESCRIPTION = """Fit the model to measured profiles with PSO, the whole swarm as one batched simulation. Without
--initial/--target: a synthetic self-check with known parameters."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = options.command(sub, "fit", run, help=HELP, description=DESCRIPTION)
    options.add_scored_run_options(p)
    g = p.add_argument_group("fit")
    options.add_synthetic_steps(g)
    options.add_parameters(g)
    options.add_bounds(g, synthetic=True)
    options.add_strategy_options(g)
    options.add_expected_cost_options(p)
    options.add_output_options(p, "fit")
    options.add_recording_options(p)


def strategy_budget(args: argparse.Namespace) -> dict[str, object] | None:
    """The options of the global strategy's budget that were given (None: none; the driver picks it per regime)."""
    from .syntax import parse_coarse, parse_pso_options

    given = {"coarse": parse_coarse(args.coarse), "basins": args.basins, "box": args.box,
             "particles": args.refine_particles, "iters": args.refine_iters,
             "pso": None if args.pso is None else parse_pso_options(args.pso)}
    return {k: v for k, v in given.items() if v is not None} or None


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


def _setup(args: argparse.Namespace) -> FitSetup:
    """The options as a :class:`~wbwarp.studies.fitting.FitSetup`."""
    from ..studies.fitting import fit_setup
    from .syntax import parse_bounds, parse_names, parse_pso_options

    return fit_setup(common.inputs(args), parse_names(args.fit), parse_bounds(args.bounds), args.method,
                     strategy_budget(args), args.particles, args.iters, parse_pso_options(args.pso), args.regime,
                     args.fresh_replicas)


def _record(outcome: FitOutcome, args: argparse.Namespace, synthetic: bool, rrd: str | None = None) -> FitRecord:
    """``fit.json`` of an outcome, with what only the command line knows (``rrd``: the recording, once written)."""
    return outcome.record(band=args.band, invocation=invocation(args, "fit"), rrd=rrd,
                          initial_file=str(Path(args.initial).resolve()) if args.initial is not None else None,
                          synthetic=synthetic, versions=versions())


def run(args: argparse.Namespace) -> int:
    from ..extras import require

    require("viz", "wbwarp fit (its figures)", ("matplotlib",))
    from ..report.fit_outputs import record_best_run, record_global, write_figures
    from ..studies.fitting import run_fit

    setup = _setup(args)
    synthetic = setup.known is not None
    dest = common.output_dir(args, "fit")
    rrd_claim = common.recording_claim(args, dest)
    latest: list[FitOutcome] = []

    def keep(outcome: FitOutcome, rrd: str | None = None) -> None:  # the search's result first: a Ctrl-C from here keeps it
        latest[:] = [outcome]
        dest.record(FitRecord.FILE, _record(outcome, args, synthetic, rrd).to_dict())

    with dest as tmp, common.recording(args, setup.problem.grid.dx_mm, setup.problem.start_lap, dest, rrd_claim,
                                       lambda rrd: keep(latest[0], rrd)) as recorder:
        outcome = run_fit(setup, *_progress(setup, recorder, args), on_search=keep)
        try:  # the search is recorded: a Ctrl-C from here stops the extras, and the record says so
            if recorder is not None and outcome.found is not None and not interrupts.requested():
                record_global(recorder, outcome.found)
            keep(outcome)
            if outcome.fitted and not interrupts.requested():
                write_figures(tmp, outcome, parse_band(args.band))
                if recorder is not None:
                    record_best_run(recorder, outcome)
        except KeyboardInterrupt:
            outcome.interrupted = True
        outcome.interrupted = outcome.interrupted or interrupts.requested()
        keep(outcome)
    done, *notes = outcome.summary_lines(dest.shown, args.rrd)
    return common.finish(done, outcome.interrupted, after=tuple(notes))
