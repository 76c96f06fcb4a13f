"""Fits that can be trusted more than one PSO run: several seeds, and the pure-creep check.

A PSO run with a small budget depends on its seed (the trustworthy-fits issue measured a
factor of two between seeds). :func:`fit_swarms` runs S lockstep swarms (one batch of
S x P members per iteration, :mod:`wbwarp.fit.lockstep`) once per seed, keeps each
swarm's best over the seeds, and then scores the pure-creep point (b = 0, exactly no
ripple growth for any L0; MODEL.md) when it lies inside the bounds: where a swarm's best
is worse than pure creep, the optimiser missed the trivial solution and the pure-creep
point is the answer. Every seed's best cost is kept, so the spread between seeds is
reported next to the result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..fit.space import ParameterSpace
from ..fit.lockstep import run_lockstep_pso


@dataclass(frozen=True)
class RobustFit:
    """One swarm's answer: best position and cost, every seed's best cost, and where it came from.

    ``source`` is ``"seed <k>"`` (the seed whose PSO found the best) or ``"pure creep"``.
    """

    position: np.ndarray
    cost: float
    seed_costs: list[float]
    pure_creep_cost: float | None
    source: str
    evaluations: int
    interrupted: bool

    @property
    def seed_spread(self) -> float:
        """(worst - best) / best of the seeds' best costs (0 for one seed)."""
        finite = [c for c in self.seed_costs if np.isfinite(c)]
        if len(finite) < 2 or min(finite) <= 0:
            return 0.0
        return (max(finite) - min(finite)) / min(finite)


def pure_creep_position(space: ParameterSpace) -> np.ndarray | None:
    """The position with b = 0 (other parameters at the centre of their bounds), or None
    when b is not fitted or 0 lies outside its bounds."""
    if "b" not in space.names:
        return None
    j = space.names.index("b")
    if not space.lower[j] <= 0.0 <= space.upper[j]:
        return None
    position = 0.5 * (space.lower + space.upper)
    position[j] = 0.0
    return position


def fit_swarms(
    evaluate: Callable[[np.ndarray], np.ndarray],
    swarms: int,
    space: ParameterSpace,
    particles: int,
    iters: int,
    pso: dict[str, float],
    seeds: list[int],
    on_iteration: Callable[[int, list[float]], None] | None = None,
) -> list[RobustFit]:
    """Minimise ``swarms`` objectives over ``space``: one lockstep PSO per seed, then the pure-creep check.

    ``evaluate``: positions (swarms, particles, dims) -> costs (swarms, particles).
    ``on_iteration(i, best)`` counts iterations over all seeds (1 .. len(seeds) * iters).
    Ctrl-C stops after the last finished iteration; the results say ``interrupted``.
    """
    best_pos = np.full((swarms, space.dims), np.nan)
    best_cost = np.full(swarms, np.inf)
    seed_costs: list[list[float]] = [[] for _ in range(swarms)]
    source = ["none"] * swarms
    evaluations = 0
    interrupted = False
    for k, seed in enumerate(seeds):
        def counted(i: int, best: list[float], offset: int = k * iters) -> None:
            if on_iteration is not None:
                on_iteration(offset + i, best)

        fits = run_lockstep_pso(evaluate, swarms, space, particles, iters, pso, seed, counted)
        for s, f in enumerate(fits):
            seed_costs[s].append(f.best_cost)
            evaluations += f.n_evaluations
            if f.best_cost < best_cost[s]:
                best_cost[s], best_pos[s], source[s] = f.best_cost, f.best_position, f"seed {seed}"
        if fits[0].interrupted:
            interrupted = True
            break
    creep = pure_creep_position(space)
    creep_costs: list[float | None] = [None] * swarms
    if creep is not None and not interrupted:
        costs = np.asarray(evaluate(np.broadcast_to(creep, (swarms, 1, space.dims)).copy()), dtype=np.float64)[:, 0]
        evaluations += swarms
        for s in range(swarms):
            creep_costs[s] = float(costs[s])
            if costs[s] < best_cost[s]:
                best_cost[s], best_pos[s], source[s] = float(costs[s]), creep.copy(), "pure creep"
    return [RobustFit(best_pos[s], float(best_cost[s]), seed_costs[s], creep_costs[s], source[s], evaluations // swarms,
                      interrupted) for s in range(swarms)]
