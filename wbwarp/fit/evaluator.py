"""The one evaluator: a batch of ModelParams -> cut profiles at the target laps, and costs.

An :class:`Evaluator` holds one or several :class:`~wbwarp.fit.problem.Problem` s that
share a grid, model options, start lap and cut row. Each call runs the whole batch as
one :class:`~wbwarp.simulation.Simulation` (its buffers are kept and reused while the
member count stays the same), copies only the cut rows at each target lap, and scores
each member against the targets of its own problem. Member ``k`` starts from the
initial surface of problem ``assign[k]``, or from ``initial[k]`` when per-member
surfaces are given.

When the problems' replica ensemble (:mod:`wbwarp.fit.replicas`) has K > 1 noisy
replicas, :meth:`Evaluator.costs` is the expected cost: every candidate runs as K members
(candidate-major, one batch), each from its problem's surface plus that replica's noise,
and its cost is the mean of the K costs. :meth:`Evaluator.replica_costs` gives the K costs
themselves, for any ensemble (e.g. fresh replicas from another seed).

Example (three candidates in one batch; with replicas each is K members)::

    >>> import numpy as np
    >>> from wbwarp.fit.evaluator import Evaluator
    >>> from wbwarp.fit.problem import Problem
    >>> from wbwarp.fit.replicas import Replicas
    >>> from wbwarp.params import ModelParams
    >>> h0 = np.random.default_rng(0).normal(0.0, 1.0, (1, 64))
    >>> problem = Problem.synthetic(h0, {"L0": 10.0, "b": 2.0}, [20], device="cpu")
    >>> params = ModelParams.broadcast(3, L0=np.array([8.0, 10.0, 12.0]), b=2.0)
    >>> ev = Evaluator(problem, device="cpu")
    >>> ev.costs(params).shape, round(float(ev.costs(params)[1]), 12)  # the known pair reproduces its target
    ((3,), 0.0)
    >>> ev.replica_costs(params, replicas=Replicas(4, 1e-3, 0)).shape
    (3, 4)
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..params import ModelParams
from .problem import Problem
from .replicas import Replicas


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

    ``device``: ``auto``, ``cpu``, ``cuda`` or ``cuda:N``. ``spectra``: where the costs
    of :meth:`costs` are computed: ``device`` (the cut profiles stay on the device and
    only the M costs come back, :class:`~wbwarp.metrics.device_spectra.DeviceCosts`;
    for batches whose members share one problem), ``host`` (pyFFTW), or ``auto``
    (the device when the simulation runs on CUDA).
    """

    def __init__(self, problems: Problem | Sequence[Problem], device: str = "auto", spectra: str = "auto") -> None:
        if spectra not in ("auto", "host", "device"):
            raise InputError(f"spectra {spectra!r}: must be auto, host or device")
        self.spectra = spectra
        self._device_costs: dict[int, object] = {}
        self._profile_buffers: dict[int, dict[int, object]] = {}
        self.problems: tuple[Problem, ...] = (problems,) if isinstance(problems, Problem) else tuple(problems)
        if not self.problems:
            raise InputError("problems: need at least one")
        first = self.problems[0]
        for p in self.problems[1:]:
            for what, a, b in (("grid", p.initial.shape, first.initial.shape), ("model options", p.options, first.options),
                               ("start lap", p.start_lap, first.start_lap), ("cut row", p.cut_row, first.cut_row),
                               ("dx_mm", p.dx_mm, first.dx_mm), ("replica ensemble", p.ensemble, first.ensemble)):
                if a != b:
                    raise InputError(f"problem {p.name or '?'}: its {what} {a} differs from {first.name or 'the first'}'s "
                                     f"{b}; one batch needs one")
        self.device = device
        self.timings = Timings()
        self._sim = None
        self._uploaded: np.ndarray | None = None
        self._uploaded_key: tuple | None = None
        self._noise: dict[tuple[Replicas, tuple[int, int]], np.ndarray] = {}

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
    def replicas(self) -> Replicas:
        """The problems' replica ensemble (the one :meth:`costs` averages over)."""
        return self.problems[0].ensemble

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

    def spectra_on_device(self) -> bool:
        """Whether :meth:`costs` computes the costs on the simulation's device."""
        if self.spectra == "auto":
            import warp as wp

            from ..device import resolve_device

            return wp.get_device(self._sim.device if self._sim is not None else resolve_device(self.device)).is_cuda
        return self.spectra == "device"

    def _start(self, params: ModelParams, a: np.ndarray, initial: np.ndarray | None,
               replicas: Replicas | None = None):
        """The simulation of this batch at the start lap (buffers reused while M stays).

        With ``replicas``, ``params`` and ``a`` are already repeated per replica and the
        surfaces are the replicas' (built only when the batch's layout changed).
        """
        from ..simulation import Simulation

        key = None if replicas is None else (replicas, a.tobytes())
        if key is not None and key == self._uploaded_key and self._sim is not None \
                and self._sim.members == params.members:
            self._sim.reset(params=params)
            return self._sim
        h0 = self._surfaces(a, initial) if replicas is None else self._replica_surfaces(a, replicas)
        if self._sim is None or self._sim.members != params.members:
            self._sim = Simulation(h0, params, self.problems[0].options, device=self.device)
        elif (key is None and self._uploaded_key is None and self._uploaded is not None
              and self._uploaded.shape == h0.shape and np.array_equal(self._uploaded, h0)):
            self._sim.reset(params=params)
        else:
            self._sim.reset(heights=h0, params=params)
        self._uploaded, self._uploaded_key = (None, key) if key is not None else (h0, None)
        return self._sim

    def _replica_noise(self, replicas: Replicas) -> np.ndarray:
        shape = self.problems[0].initial.shape
        noise = self._noise.get((replicas, shape))
        if noise is None:
            self._noise.clear()
            noise = self._noise[(replicas, shape)] = replicas.noise(shape)
        return noise

    def _replica_surfaces(self, a: np.ndarray, replicas: Replicas) -> np.ndarray:
        """Surfaces (M K, ny, nx) of members ``a`` (already repeated K times, candidate-major)."""
        noise = self._replica_noise(replicas)
        k = replicas.count
        owners = a[::k]
        if np.all(owners == owners[0]):
            one = self.problems[int(owners[0])].initial[None] + noise
            return np.tile(one, (owners.size, 1, 1))
        return np.concatenate([self.problems[int(p)].initial[None] + noise for p in owners])

    def _expand(self, params: ModelParams, assign: int | Sequence[int] | np.ndarray | None,
                replicas: Replicas) -> tuple[ModelParams, np.ndarray]:
        a = self._assign(assign, params.members)
        return params.repeat(replicas.count), np.repeat(a, replicas.count)

    def replica_costs(self, params: ModelParams, assign: int | Sequence[int] | np.ndarray | None = None,
                      replicas: Replicas | None = None) -> np.ndarray:
        """Costs (M, K) of every candidate on each of the K replicas of ``replicas``
        (default: the problems' ensemble), all M K members in one batch."""
        replicas = replicas or self.replicas
        rep, a = self._expand(params, assign, replicas)
        if a.size and np.all(a == a[0]) and self.spectra_on_device():
            costs = self._costs_on_device(rep, int(a[0]), a, None, replicas)
        else:
            costs = self.score(self._run(rep, a, None, replicas), a)
        return costs.reshape(params.members, replicas.count)

    def replica_profiles(self, params: ModelParams, assign: int | Sequence[int] | np.ndarray | None = None,
                         replicas: Replicas | None = None) -> dict[int, np.ndarray]:
        """Cut profiles {lap: (M, K, nx) float64 mm} of every candidate's K replicas."""
        replicas = replicas or self.replicas
        rep, a = self._expand(params, assign, replicas)
        out = self._run(rep, a, None, replicas)
        return {lap: z.reshape(params.members, replicas.count, -1) for lap, z in out.items()}

    def profiles(self, params: ModelParams, assign: int | Sequence[int] | np.ndarray | None = None,
                 initial: np.ndarray | None = None) -> dict[int, np.ndarray]:
        """Run every member once, unperturbed; {lap: cut profiles (M, nx) float64 mm} at each target lap.

        ``assign``: the problem of each member (an index, or one per member; default 0);
        ``initial``: per-member initial surfaces (M, ny, nx) mm instead of the problems'.
        """
        return self._run(params, self._assign(assign, params.members), initial, None)

    def _run(self, params: ModelParams, a: np.ndarray, initial: np.ndarray | None,
             replicas: Replicas | None) -> dict[int, np.ndarray]:
        self._start(params, a, initial, replicas)
        first = self.problems[0]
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
        """Costs (M,) of a batch (see :meth:`profiles`); on the device when
        :meth:`spectra_on_device` and every member has the same problem. With a noisy
        replica ensemble (and no per-member ``initial``) the expected cost: the mean of
        :meth:`replica_costs`."""
        if initial is None and not self.replicas.plain:
            return self.replica_costs(params, assign).mean(axis=1)
        a = self._assign(assign, params.members)
        if a.size and np.all(a == a[0]) and self.spectra_on_device():
            return self._costs_on_device(params, int(a[0]), a, initial)
        return self.evaluate(params, a, initial).costs

    def _costs_on_device(self, params: ModelParams, k: int, a: np.ndarray, initial: np.ndarray | None,
                         replicas: Replicas | None = None) -> np.ndarray:
        """Costs against problem ``k`` with the cut profiles kept on the device."""
        from ..metrics.device_spectra import DeviceCosts

        sim = self._start(params, a, initial, replicas)
        problem = self.problems[k]
        dc = self._device_costs.get(k)
        if dc is None or dc.device != sim.device:
            dc = self._device_costs[k] = DeviceCosts(problem.objective, problem.initial.shape[1], sim.device)
            self._profile_buffers[k] = {}
        buffers = self._profile_buffers[k]
        if any(b.shape[0] < sim.members for b in buffers.values()) or len(buffers) != len(set(dc.laps)):
            buffers = self._profile_buffers[k] = {lap: dc.profile_buffer(sim.members) for lap in set(dc.laps)}
        t0 = time.perf_counter()
        for lap in sorted(buffers):
            sim.run(lap - problem.start_lap - sim.step)
            sim.cut_profiles_into(buffers[lap], self.cut_row)
        sim.synchronize()
        t1 = time.perf_counter()
        c = dc.costs(buffers, sim.members)
        self.timings.simulate_s += t1 - t0
        self.timings.objective_s += time.perf_counter() - t1
        self.timings.evaluations += params.members
        return c
