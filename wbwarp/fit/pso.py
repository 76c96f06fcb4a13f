"""Particle swarm optimisation (pyswarms GlobalBestPSO) over a batched objective.

Each PSO iteration is one call of the objective with the whole swarm, i.e. one batched
simulation. :class:`SwarmObjective` is the thin adapter from pyswarms's positions to an
:class:`~wbwarp.fit.evaluator.Evaluator`. The wrapper in :func:`run_pso` tracks the best
position itself, so an interrupted fit (Ctrl-C) still returns the best found so far.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
from .swarm_logging import GlobalBestPSO

from ..defaults import PSO
from ..errors import InputError, excerpt
from .evaluator import Evaluator
from .space import ParameterSpace

#: The thesis's PSO options.
THESIS_PSO = PSO.coefficients


def parse_pso_options(text: str | None) -> dict[str, float]:
    """``"c1=0.5,c2=0.3,w=0.9"`` -> dict (``--pso``); missing keys take the thesis's values."""
    opts = dict(THESIS_PSO)
    if not text:
        return opts
    given: set[str] = set()
    for item in text.split(","):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in THESIS_PSO:
            raise InputError(f"--pso {excerpt(item)}: expected c1=, c2= or w= followed by a number")
        if key in given:
            raise InputError(f"--pso {excerpt(text)}: {key} is given twice")
        given.add(key)
        try:
            opts[key] = float(value)
        except ValueError:
            raise InputError(f"--pso {excerpt(item)}: {excerpt(value)} is not a number") from None
        if not (np.isfinite(opts[key]) and opts[key] >= 0):
            raise InputError(f"--pso {excerpt(item)}: {key} must be a finite number >= 0")
    return opts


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


@contextlib.contextmanager
def _quiet_pyswarms() -> Iterator[None]:
    log = logging.getLogger("pyswarms")
    level = log.level
    log.setLevel(logging.WARNING)
    try:
        yield
    finally:
        log.setLevel(level)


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
    """Minimise ``objective`` over ``space`` with GlobalBestPSO.

    ``objective`` takes (particles, dims) positions and returns (particles,) costs.
    pyswarms draws from numpy's global generator; it is seeded with ``seed`` here, so
    the same seed gives the same fit on the same device.
    """
    if particles < 1:
        raise InputError(f"--particles {particles}: must be >= 1")
    if iters < 1:
        raise InputError(f"--iters {iters}: must be >= 1")
    opts = options or dict(THESIS_PSO)
    best_cost = np.inf
    best_pos = np.full(space.dims, np.nan)
    history: list[float] = []
    records: list[IterationRecord] = []
    last_pos = np.empty((0, space.dims))
    last_cost = np.empty(0)
    n_eval = 0

    def wrapped(positions: np.ndarray) -> np.ndarray:
        nonlocal best_cost, best_pos, last_pos, last_cost, n_eval
        costs = np.asarray(objective(positions), dtype=np.float64)
        costs = np.where(np.isfinite(costs), costs, np.inf)
        n_eval += len(costs)
        k = int(np.argmin(costs))
        if costs[k] < best_cost:
            best_cost, best_pos = float(costs[k]), positions[k].copy()
        history.append(best_cost)
        last_pos, last_cost = positions.copy(), costs.copy()
        record = IterationRecord(len(history), last_pos, last_cost, best_cost, best_pos.copy())
        if keep_history:
            records.append(record)
        if on_iteration is not None:
            on_iteration(record)
        return costs

    np.random.seed(seed)
    optimizer = GlobalBestPSO(n_particles=particles, dimensions=space.dims, options=opts, bounds=(space.lower, space.upper))
    t0 = time.perf_counter()
    interrupted = False
    try:
        with _quiet_pyswarms():
            optimizer.optimize(wrapped, iters, verbose=False)
    except KeyboardInterrupt:
        interrupted = True
    return FitResult(space, best_pos, best_cost, history, n_eval, time.perf_counter() - t0, interrupted,
                     last_pos, last_cost, records)
