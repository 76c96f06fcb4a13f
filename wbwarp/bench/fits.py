"""Fits end to end: the thesis's 10 x 100 and a 1024-particle swarm, with time shares."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .. import surfaces
from ..defaults import THESIS, THESIS_TARGET_LAP
from ..fit.evaluator import Evaluator
from ..fit.problem import Problem
from ..fit.pso import SwarmObjective, run_pso
from ..fit.space import ParameterSpace
from .thesis_loop import thesis_style_run


def thesis_problem(data_dir: Path | None) -> tuple[Problem, str]:
    """The 2.08 m/s lap 5 -> lap 80 fit (nx 4450, ny 1, 75 laps, direct); a seeded
    random track of the same size stands in when the lab data is absent."""
    nx, start, end = THESIS.nx, THESIS.start_lap, THESIS_TARGET_LAP
    run = data_dir / "ibagon2023" / "density1740_mass1200" / "2.08ms" if data_dir else None
    if run is not None and (run / f"lap{start:02d}.txt").exists():
        return (Problem.from_lab(run / f"lap{start:02d}.txt", [(run / f"lap{end:02d}.txt", end)], start_lap=start),
                "2.08 m/s lab data")
    initial = surfaces.random(nx, 1, 1.0, seed=0)
    target = surfaces.random(nx, 1, 3.0, seed=1)[0]
    return Problem.from_lab(initial, [(target, end)], start_lap=start), "synthetic stand-in (lab data absent)"


def thesis_objective(data_dir: Path | None, device: str, spectra: str = "auto"
                     ) -> tuple[SwarmObjective, ParameterSpace, str]:
    """The thesis problem's swarm objective over the benchmarks' bounds (L0 0..4450, b 0..100)."""
    problem, source = thesis_problem(data_dir)
    space = ParameterSpace.build(("L0", "b"), {"L0": (0.0, float(THESIS.nx)), "b": (0.0, 100.0)},
                                 {"D": THESIS.D, "Q": THESIS.Q}, THESIS.nx)
    return SwarmObjective(Evaluator(problem, device=device, spectra=spectra), space), space, source


def time_fit(particles: int, iters: int, data_dir: Path | None, device: str, spectra: str = "auto") -> dict:
    """Wall time of a whole PSO fit and its split into simulate / transfer / FFT+objective / PSO.

    ``spectra``: where the costs are computed (see :class:`~wbwarp.fit.evaluator.Evaluator`).
    """
    objective, space, source = thesis_objective(data_dir, device, spectra)
    evaluator = objective.evaluator
    objective(np.tile((space.lower + space.upper) / 2, (particles, 1)))  # warm-up: compile, plan FFTs
    evaluator.timings.__init__()
    t0 = time.perf_counter()
    result = run_pso(objective, space, particles, iters, seed=0, keep_history=False)
    wall = time.perf_counter() - t0
    if result.interrupted:  # the PSO driver keeps a cut-short fit; as a timing it is no measurement
        raise KeyboardInterrupt
    t = evaluator.timings
    other = wall - t.simulate_s - t.transfer_s - t.objective_s
    return {
        "particles": particles, "iters": iters, "data": source, "wall_s": wall, "best_cost": result.best_cost,
        "spectra": "device" if evaluator.spectra_on_device() else "host",
        "best": result.best, "evaluations_per_s": result.n_evaluations / wall,
        "share": {"kernels": t.simulate_s / wall, "transfers": t.transfer_s / wall,
                  "fft_objective": t.objective_s / wall, "pso_and_python": other / wall},
    }


def time_thesis_loop(data_dir: Path | None, evaluations: int = 2) -> dict:
    """The thesis-style evaluation (numpy, 4450 x 40, one simulation per particle), timed on a
    few evaluations and scaled to the thesis's 1000."""
    problem, source = thesis_problem(data_dir)
    h0 = np.tile(problem.initial[0][:, None], (1, 40))
    t0 = time.perf_counter()
    for _ in range(evaluations):
        thesis_style_run(h0, THESIS.L0, THESIS.b, THESIS.D, THESIS.Q, THESIS.steps)
    per = (time.perf_counter() - t0) / evaluations
    return {"data": source, "seconds_per_evaluation": per, "scaled_to_1000_s": per * 1000}
