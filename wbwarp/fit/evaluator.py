"""The one evaluator: a batch of ModelParams -> cut profiles at the target laps, and costs.

An :class:`Evaluator` holds one or several :class:`~wbwarp.fit.problem.Problem` s that
share a grid, model options, start lap and cut row. Each call runs the whole batch as
one :class:`~wbwarp.simulation.Simulation` (its buffers are kept and reused while the
member count stays the same), copies only the cut rows at each target lap, and scores
each member against the targets of its own problem. Member ``k`` starts from the
initial surface of problem ``assign[k]``, or from ``initial[k]`` when per-member
surfaces are given.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..params import ModelParams
from .problem import Problem


@dataclass
class Timings:
    """Wall seconds spent in each part of the evaluations, and the members evaluated."""

    simulate_s: float = 0.0
    transfer_s: float = 0.0
    objective_s: float = 0.0
    evaluations: int = 0


@dataclass(frozen=True)
class Evaluation:
    """Cut profiles {lap: (M, nx) float64 mm} at every target lap, and costs (M,)."""

    profiles: dict[int, np.ndarray]
    costs: np.ndarray


class Evaluator:
    """Profiles and costs of batches of parameters for one or several problems.

    ``device``: ``auto``, ``cpu``, ``cuda`` or ``cuda:N``.
    """

    def __init__(self, problems: Problem | Sequence[Problem], device: str = "auto") -> None:
        self.problems: tuple[Problem, ...] = (problems,) if isinstance(problems, Problem) else tuple(problems)
        if not self.problems:
            raise InputError("problems: need at least one")
        first = self.problems[0]
        for p in self.problems[1:]:
            for what, a, b in (("grid", p.initial.shape, first.initial.shape), ("model options", p.options, first.options),
                               ("start lap", p.start_lap, first.start_lap), ("cut row", p.cut_row, first.cut_row),
                               ("dx_mm", p.dx_mm, first.dx_mm)):
                if a != b:
                    raise InputError(f"problem {p.name or '?'}: its {what} {a} differs from {first.name or 'the first'}'s "
                                     f"{b}; one batch needs one")
        self.device = device
        self.timings = Timings()
        self._sim = None
        self._uploaded: np.ndarray | None = None

    @property
    def device_used(self) -> str:
        """The Warp device of the last evaluation (``device`` before the first)."""
        return self._sim.device if self._sim is not None else self.device

    @property
    def laps(self) -> tuple[int, ...]:
        """Every lap some problem has a target at, ascending."""
        return tuple(sorted({lap for p in self.problems for lap in p.laps}))

    @property
    def steps(self) -> int:
        """Laps each evaluation runs: from the start lap to the last target lap."""
        return self.laps[-1] - self.problems[0].start_lap

    @property
    def cut_row(self) -> int:
        return int(self.problems[0].cut_row)  # type: ignore[arg-type]

    def _assign(self, assign: int | Sequence[int] | np.ndarray | None, members: int) -> np.ndarray:
        if assign is None:
            assign = 0
        a = np.broadcast_to(np.asarray(assign, dtype=np.int64), (members,))
        if a.size and (a.min() < 0 or a.max() >= len(self.problems)):
            raise InputError(f"assign: problem indices must lie in [0, {len(self.problems) - 1}]")
        return a

    def _surfaces(self, assign: np.ndarray, initial: np.ndarray | None) -> np.ndarray:
        ny, nx = self.problems[0].initial.shape
        if initial is not None:
            h = np.asarray(initial, dtype=np.float64)
            if h.shape != (assign.size, ny, nx):
                raise InputError(f"initial: expected per-member surfaces ({assign.size}, {ny}, {nx}), got {h.shape}")
            return h
        if np.all(assign == assign[0]):
            return self.problems[int(assign[0])].initial
        return np.stack([self.problems[int(k)].initial for k in assign])

    def profiles(self, params: ModelParams, assign: int | Sequence[int] | np.ndarray | None = None,
                 initial: np.ndarray | None = None) -> dict[int, np.ndarray]:
        """Run every member; {lap: cut profiles (M, nx) float64 mm} at each target lap.

        ``assign``: the problem of each member (an index, or one per member; default 0);
        ``initial``: per-member initial surfaces (M, ny, nx) mm instead of the problems'.
        """
        from ..simulation import Simulation

        a = self._assign(assign, params.members)
        h0 = self._surfaces(a, initial)
        first = self.problems[0]
        if self._sim is None or self._sim.members != params.members:
            self._sim = Simulation(h0, params, first.options, device=self.device)
        elif self._uploaded is not None and self._uploaded.shape == h0.shape and np.array_equal(self._uploaded, h0):
            self._sim.reset(params=params)
        else:
            self._sim.reset(heights=h0, params=params)
        self._uploaded = h0
        out: dict[int, np.ndarray] = {}
        for lap in self.laps:
            t0 = time.perf_counter()
            self._sim.run(lap - first.start_lap - self._sim.step)
            self._sim.synchronize()
            t1 = time.perf_counter()
            out[lap] = self._sim.profiles(self.cut_row).astype(np.float64, copy=False)
            self.timings.simulate_s += t1 - t0
            self.timings.transfer_s += time.perf_counter() - t1
        return out

    def score(self, profiles: dict[int, np.ndarray], assign: int | Sequence[int] | np.ndarray | None = None) -> np.ndarray:
        """Costs (M,) of profiles {lap: (M, nx)}, each member against its problem's targets."""
        members = next(iter(profiles.values())).shape[0]
        a = self._assign(assign, members)
        t0 = time.perf_counter()
        costs = np.empty(members)
        for k, problem in enumerate(self.problems):
            rows = np.flatnonzero(a == k)
            if rows.size == members:
                costs[:] = problem.objective.cost({lap: profiles[lap] for lap in problem.laps})
            elif rows.size:
                costs[rows] = problem.objective.cost({lap: profiles[lap][rows] for lap in problem.laps})
        self.timings.objective_s += time.perf_counter() - t0
        self.timings.evaluations += members
        return costs

    def evaluate(self, params: ModelParams, assign: int | Sequence[int] | np.ndarray | None = None,
                 initial: np.ndarray | None = None) -> Evaluation:
        """Profiles at the target laps and costs of a batch (see :meth:`profiles`)."""
        profiles = self.profiles(params, assign, initial)
        return Evaluation(profiles, self.score(profiles, assign))

    def costs(self, params: ModelParams, assign: int | Sequence[int] | np.ndarray | None = None,
              initial: np.ndarray | None = None) -> np.ndarray:
        """Costs (M,) of a batch (see :meth:`profiles`)."""
        return self.evaluate(params, assign, initial).costs
