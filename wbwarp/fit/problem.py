"""A batched fitting objective: a whole swarm (or sweep) is one batched simulation.

:class:`BatchedObjective` follows pyswarms's objective contract: it takes an
(n_particles, dims) array of positions and returns n_particles costs. Each call runs
one Simulation of n_particles members from the same initial surface, records the cut
profiles at every target lap, and scores them with a
:class:`~wbwarp.metrics.objectives.MultiTargetObjective`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import warp as wp

from ..device import resolve_device
from ..errors import InputError
from ..metrics.device_spectra import DeviceCosts
from ..metrics.objectives import MultiTargetObjective, Target
from ..params import ModelOptions, ModelParams
from ..profiles import load_profile
from ..simulation import Simulation
from .space import ParameterSpace


def parse_target(text: str, nx: int, dx_mm: float, start_lap: int) -> tuple[Path, Target]:
    """``FILE@LAP`` -> the measured profile resampled onto the grid, as a Target."""
    path_s, sep, lap_s = text.rpartition("@")
    if not sep or not path_s:
        raise InputError(f"--target {text}: expected FILE@LAP (e.g. lap80.txt@80)")
    try:
        lap = int(lap_s)
    except ValueError:
        raise InputError(f"--target {text}: lap {lap_s!r} is not an integer") from None
    if lap <= start_lap:
        raise InputError(f"--target {text}: lap {lap} must come after the start lap {start_lap} (--start-lap)")
    return Path(path_s), Target(load_profile(path_s, nx, dx_mm), lap)


@dataclass
class Timings:
    """Wall seconds spent in each part of the evaluations (for benchmarks)."""

    simulate_s: float = 0.0
    transfer_s: float = 0.0
    objective_s: float = 0.0
    evaluations: int = 0


def reuse_simulation(sim: Simulation | None, initial: Callable[[], np.ndarray], params: ModelParams,
                     options: ModelOptions, device: str) -> Simulation:
    """``sim`` restarted with ``params`` (buffers reused), or a new Simulation when the
    member count changes; ``initial()`` builds its surfaces only then."""
    if sim is None or sim.members != params.members:
        return Simulation(initial(), params, options, device=device)
    sim.reset(params=params)
    return sim


def cut_profiles_at_laps(sim: Simulation, laps: set[int], start_lap: int, cut_row: int | None,
                         timings: Timings) -> dict[int, np.ndarray]:
    """Run ``sim`` from ``start_lap`` through every lap of ``laps``; {lap: (M, nx) float64}."""
    out: dict[int, np.ndarray] = {}
    for lap in sorted(laps):
        t0 = time.perf_counter()
        sim.run(lap - start_lap - sim.step)
        sim.synchronize()
        t1 = time.perf_counter()
        out[lap] = sim.profiles(cut_row).astype(np.float64, copy=False)
        timings.simulate_s += t1 - t0
        timings.transfer_s += time.perf_counter() - t1
    return out


@dataclass
class BatchedObjective:
    """Cost of parameter positions against measured targets, one batch per call."""

    initial: np.ndarray  # (ny, nx) mm, shared by every member
    space: ParameterSpace
    objective: MultiTargetObjective
    start_lap: int
    options: ModelOptions
    device: str = "auto"
    cut_row: int | None = None
    spectra: str = "auto"  # auto: on the device when the simulation runs on CUDA; host; device
    timings: Timings = field(default_factory=Timings)
    _sim: Simulation | None = field(default=None, repr=False)
    _device_costs: DeviceCosts | None = field(default=None, repr=False)
    _profile_buffers: dict[int, wp.array] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        ny, nx = self.initial.shape
        for t in self.objective.targets:
            if t.profile.shape != (nx,):
                raise InputError(f"target lap {t.lap}: profile has {t.profile.shape[0]} cells, the grid has nx={nx}")
        self.cut_row = ny // 2 if self.cut_row is None else self.cut_row
        if self.spectra not in ("auto", "host", "device"):
            raise InputError(f"spectra {self.spectra!r}: must be auto, host or device")

    @property
    def device_used(self) -> str:
        """The Warp device of the last evaluation (``device`` resolved)."""
        return self._sim.device if self._sim is not None else self.device

    @property
    def steps(self) -> int:
        """Laps each evaluation runs: from the start lap to the last target lap."""
        return max(self.objective.laps) - self.start_lap

    def profiles_at_laps(self, params: ModelParams) -> dict[int, np.ndarray]:
        """Run every member and return {lap: cut profiles (M, nx) float64} at each target lap."""
        self._sim = reuse_simulation(self._sim, lambda: self.initial, params, self.options, self.device)
        return cut_profiles_at_laps(self._sim, set(self.objective.laps), self.start_lap, self.cut_row, self.timings)

    def spectra_on_device(self) -> bool:
        """Whether costs are computed on the simulation's device (profiles stay there)."""
        if self.spectra == "auto":
            return wp.get_device(self._sim.device if self._sim is not None else resolve_device(self.device)).is_cuda
        return self.spectra == "device"

    def _costs_on_device(self, params: ModelParams) -> np.ndarray:
        """Costs with the cut profiles kept on the device: only the M costs come back."""
        self._sim = sim = reuse_simulation(self._sim, lambda: self.initial, params, self.options, self.device)
        if self._device_costs is None or self._device_costs.device != sim.device:
            self._device_costs = DeviceCosts(self.objective, self.initial.shape[1], sim.device)
            self._profile_buffers = {}
        dc = self._device_costs
        buffers = self._profile_buffers
        if any(b.shape[0] < sim.members for b in buffers.values()) or len(buffers) != len(set(dc.laps)):
            buffers = self._profile_buffers = {lap: dc.profile_buffer(sim.members) for lap in set(dc.laps)}
        t0 = time.perf_counter()
        for lap in sorted(buffers):
            sim.run(lap - self.start_lap - sim.step)
            sim.cut_profiles_into(buffers[lap], self.cut_row)
        sim.synchronize()
        t1 = time.perf_counter()
        c = dc.costs(buffers, sim.members)
        self.timings.simulate_s += t1 - t0
        self.timings.objective_s += time.perf_counter() - t1
        return c

    def costs(self, params: ModelParams) -> np.ndarray:
        if self.spectra_on_device():
            c = self._costs_on_device(params)
            self.timings.evaluations += params.members
            return c
        profiles = self.profiles_at_laps(params)
        t0 = time.perf_counter()
        c = self.objective.cost(profiles)
        self.timings.objective_s += time.perf_counter() - t0
        self.timings.evaluations += params.members
        return c

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        """pyswarms contract: (n_particles, dims) positions -> (n_particles,) costs."""
        return self.costs(self.space.to_params(positions))
