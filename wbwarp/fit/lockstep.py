"""Several particle swarms advanced in lockstep, each iteration evaluated as one batch: the one PSO driver.

Every swarm is a pyswarms 1.3 ``GlobalBestPSO``, stepped through its backend one
iteration at a time in the order ``GlobalBestPSO.optimize`` uses: cost of the current
positions, ``compute_pbest``, ``Star.compute_gbest``, the options handler,
``compute_velocity`` and ``compute_position``. All swarms' positions (S, P, dims) go to
one ``evaluate`` call per iteration, so S fits cost one batched simulation per
iteration instead of S.

pyswarms draws its random numbers from numpy's global generator. Each swarm is seeded
with ``np.random.seed(seed)`` before it is made, as ``GlobalBestPSO.optimize`` after a
seed would be, and keeps its own generator state, which is swapped into the global
generator around its draws. Swarm s therefore follows the same trajectory, bit for bit, as
one swarm (:func:`wbwarp.fit.pso.run_pso`) with the same seed on its own objective.

This copies the loop of pyswarms's ``GlobalBestPSO.optimize`` and relies on its draws
from the global generator, so it is tied to the pyswarms versions it was tested with
(:data:`TESTED_PYSWARMS`, also pinned in ``pyproject.toml``); another version is refused
rather than silently giving fits that differ from ``wbwarp fit``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from ..defaults import PSO, check_coefficients, check_swarm
from ..errors import InputError
from .pso_results import FitResult, IterationRecord
from .space import ParameterSpace
from .swarm_logging import GlobalBestPSO, compute_pbest

TESTED_PYSWARMS = ((1, 3),)
"""(major, minor) versions of pyswarms whose ``GlobalBestPSO.optimize`` the lockstep loop follows."""


def check_pyswarms_version() -> None:
    """Refuse a pyswarms whose optimisation loop this module was not tested against."""
    import importlib.metadata

    version = importlib.metadata.version("pyswarms")
    if tuple(int(v) for v in version.split(".")[:2]) not in TESTED_PYSWARMS:
        tested = ", ".join(f"{a}.{b}" for a, b in TESTED_PYSWARMS)
        raise RuntimeError(f"pyswarms {version}: the lockstep speed study follows GlobalBestPSO.optimize of pyswarms "
                           f"{tested} (tested equal to single fits); install pyswarms>=1.3,<1.4")


class _Track:
    """What the driver records for one swarm: best so far, history, last batch."""

    def __init__(self, dims: int) -> None:
        self.best_cost = np.inf
        self.best_pos = np.full(dims, np.nan)
        self.history: list[float] = []
        self.last_pos = np.empty((0, dims))
        self.last_cost = np.empty(0)
        self.evaluations = 0

    def record(self, positions: np.ndarray, costs: np.ndarray) -> None:
        self.evaluations += len(costs)
        k = int(np.argmin(costs))
        if costs[k] < self.best_cost:
            self.best_cost, self.best_pos = float(costs[k]), positions[k].copy()
        self.history.append(self.best_cost)
        self.last_pos, self.last_cost = positions.copy(), costs.copy()


def _step(opt: GlobalBestPSO, costs: np.ndarray, i: int, iters: int) -> None:
    """One iteration of ``GlobalBestPSO.optimize`` after the costs are known."""
    sw = opt.swarm
    sw.current_cost = costs
    sw.pbest_pos, sw.pbest_cost = compute_pbest(sw)
    sw.best_pos, sw.best_cost = opt.top.compute_gbest(sw)
    sw.options = opt.oh(opt.options, iternow=i, itermax=iters)
    sw.velocity = opt.top.compute_velocity(sw, opt.velocity_clamp, opt.vh, opt.bounds)
    sw.position = opt.top.compute_position(sw, opt.bounds, opt.bh)


def first_particle_at(space: ParameterSpace, start: np.ndarray, particles: int, rng: np.random.Generator
                      ) -> np.ndarray:
    """Initial positions (particles, dims) for :func:`run_lockstep_pso`'s ``init_pos``: ``start``
    (clipped to the bounds) for the first particle, the others uniform over ``space`` from ``rng``."""
    pos = rng.uniform(space.lower, space.upper, size=(particles, space.dims))
    pos[0] = np.clip(start, space.lower, space.upper)
    return pos


def run_lockstep_pso(
    evaluate: Callable[[np.ndarray], np.ndarray],
    swarms: int,
    space: ParameterSpace | Sequence[ParameterSpace],
    particles: int = 10,
    iters: int = 100,
    options: dict[str, float] | None = None,
    seed: int | Sequence[int] = 0,
    on_iteration: Callable[[int, list[float]], None] | None = None,
    init_pos: Sequence[np.ndarray | None] | None = None,
    on_records: Callable[[list[IterationRecord]], None] | None = None,
) -> list[FitResult]:
    """Minimise ``swarms`` objectives over ``space`` at once; one :class:`FitResult` per swarm.

    ``evaluate`` takes positions (swarms, particles, dims) and returns costs
    (swarms, particles); non-finite costs count as +inf. ``space`` and ``seed`` may
    be one per swarm (each swarm then searches its own bounds), ``init_pos`` gives
    swarms their initial positions (particles, dims) (``None``: pyswarms's uniform
    draw). ``on_iteration(i, best)`` is told each finished iteration and every swarm's
    best cost; ``on_records`` each iteration's :class:`~wbwarp.fit.pso_results.IterationRecord` of every
    swarm (positions, costs, best so far). Ctrl-C stops after the last finished iteration and
    marks the results ``interrupted``. With one swarm this is :func:`wbwarp.fit.pso.run_pso`.
    """
    check_pyswarms_version()
    spaces = [space] * swarms if isinstance(space, ParameterSpace) else list(space)
    seeds = [seed] * swarms if isinstance(seed, (int, np.integer)) else list(seed)
    starts = [None] * swarms if init_pos is None else list(init_pos)
    if not len(spaces) == len(seeds) == len(starts) == swarms:
        raise InputError(f"swarms {swarms}: need one space, seed and start per swarm")
    if swarms < 1:
        raise InputError(f"swarms {swarms}: need at least one")
    check_swarm(particles, iters)
    opts = check_coefficients(options or dict(PSO.coefficients))
    optimizers, states = [], []
    for sp, sd, start in zip(spaces, seeds, starts):
        np.random.seed(sd)
        opt = GlobalBestPSO(n_particles=particles, dimensions=sp.dims, options=dict(opts),
                            bounds=(sp.lower, sp.upper), init_pos=start)
        opt.bh.memory = opt.swarm.position
        opt.vh.memory = opt.swarm.position
        opt.swarm.pbest_cost = np.full(particles, np.inf)
        optimizers.append(opt)
        states.append(np.random.get_state())
    tracks = [_Track(sp.dims) for sp in spaces]
    interrupted = False
    t0 = time.perf_counter()
    try:
        for i in range(iters):
            positions = np.stack([opt.swarm.position for opt in optimizers])
            costs = np.asarray(evaluate(positions), dtype=np.float64)
            costs = np.where(np.isfinite(costs), costs, np.inf)
            for s, opt in enumerate(optimizers):
                tracks[s].record(positions[s], costs[s])
                np.random.set_state(states[s])
                _step(opt, costs[s].copy(), i, iters)
                states[s] = np.random.get_state()
            if on_iteration is not None:
                on_iteration(i + 1, [t.best_cost for t in tracks])
            if on_records is not None:
                on_records([IterationRecord(i + 1, t.last_pos, t.last_cost, t.best_cost, t.best_pos.copy())
                            for t in tracks])
    except KeyboardInterrupt:
        interrupted = True
    wall = time.perf_counter() - t0
    return [FitResult(sp, t.best_pos, t.best_cost, t.history, t.evaluations, wall, interrupted, t.last_pos, t.last_cost)
            for sp, t in zip(spaces, tracks)]
