"""Particle swarm optimisation (pyswarms GlobalBestPSO) over a batched objective.

Each PSO iteration is one call of the objective with the whole swarm, i.e. one batched
simulation. :class:`SwarmObjective` is the thin adapter from pyswarms's positions to an
:class:`~wbwarp.fit.evaluator.Evaluator`. :func:`run_pso` is the lockstep driver
(:mod:`wbwarp.fit.lockstep`) with one swarm; the driver tracks the best position itself,
so an interrupted fit (Ctrl-C) still returns the best found so far.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .evaluator import Evaluator
from .pso_results import FitResult, IterationRecord
from .space import ParameterSpace

@dataclass(frozen=True)
class SwarmObjective:
    """pyswarms's objective contract over an :class:`Evaluator`.

    Positions (particles, dims) -> costs (particles,) against problem 0; positions
    (swarms, particles, dims) -> costs (swarms, particles), swarm s against problem
    ``swarm_problems[s]`` (default s: the speed study's lockstep swarms), all in one batch.
    """

    evaluator: Evaluator
    space: ParameterSpace
    swarm_problems: tuple[int, ...] | None = None

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        pos = np.asarray(positions, dtype=np.float64)
        if pos.ndim == 2:
            return self.evaluator.costs(self.space.to_params(pos))
        swarms, particles, dims = pos.shape
        owners = np.arange(swarms) if self.swarm_problems is None else np.asarray(self.swarm_problems)
        assign = np.repeat(owners, particles)
        return self.evaluator.costs(self.space.to_params(pos.reshape(swarms * particles, dims)), assign).reshape(
            swarms, particles)


def run_pso(
    objective: Callable[[np.ndarray], np.ndarray],
    space: ParameterSpace,
    particles: int = 10,
    iters: int = 100,
    options: dict[str, float] | None = None,
    seed: int = 0,
    on_iteration: Callable[[IterationRecord], None] | None = None,
    keep_history: bool = True,
) -> FitResult:
    """Minimise ``objective`` over ``space`` with one GlobalBestPSO swarm.

    ``objective`` takes (particles, dims) positions and returns (particles,) costs. This is
    :func:`~wbwarp.fit.lockstep.run_lockstep_pso` with one swarm (the one PSO driver):
    pyswarms's generator is seeded with ``seed``, so the same seed gives the same fit on the
    same device, and Ctrl-C keeps the best found so far (``interrupted``).
    ``on_iteration`` is told each iteration's record; ``keep_history`` keeps them in
    :attr:`FitResult.iterations`.
    """
    from .lockstep import run_lockstep_pso  # loads pyswarms: only when a fit runs

    records: list[IterationRecord] = []

    def each(swarm_records: list[IterationRecord]) -> None:
        if keep_history:
            records.append(swarm_records[0])
        if on_iteration is not None:
            on_iteration(swarm_records[0])

    [result] = run_lockstep_pso(lambda positions: np.asarray(objective(positions[0]), dtype=np.float64)[None], 1,
                                space, particles, iters, options, seed, on_records=each)
    result.iterations = records
    return result
