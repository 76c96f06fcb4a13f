"""What a particle-swarm fit gives: a record of every iteration and the result at the end.

Made by the PSO driver (:func:`wbwarp.fit.lockstep.run_lockstep_pso`, and
:func:`wbwarp.fit.pso.run_pso`, its one-swarm case); positions are in the fitted
parameters' units (:class:`~wbwarp.fit.space.ParameterSpace`), costs those of the objective.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .space import ParameterSpace


@dataclass
class IterationRecord:
    """What one iteration evaluated."""

    iteration: int
    positions: np.ndarray
    costs: np.ndarray
    best_cost: float
    best_position: np.ndarray


@dataclass
class FitResult:
    """Outcome of a fit; ``interrupted`` when stopped early (best so far kept)."""

    space: ParameterSpace
    best_position: np.ndarray
    best_cost: float
    cost_history: list[float]
    n_evaluations: int
    wall_s: float
    interrupted: bool
    last_positions: np.ndarray
    last_costs: np.ndarray
    iterations: list[IterationRecord] = field(default_factory=list)

    @property
    def best(self) -> dict[str, float]:
        return self.space.full(self.best_position)
