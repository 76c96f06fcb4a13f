"""A fitting problem built from values: initial surface, measured targets, objective, model.

A :class:`Problem` is everything needed to score parameters against measurements, with
no reference to the command line: the initial surface (ny, nx) in mm at lap
``start_lap``, the measured profiles (nx,) in mm at later laps, the objective that
compares them, the model options and the cut row the profiles are read from. Build it
from lab files or arrays with :meth:`Problem.from_lab`, or from known parameters with
:meth:`Problem.synthetic`; evaluate it with :class:`wbwarp.fit.evaluator.Evaluator`.

Example (a 64-cell track whose target is simulated from known parameters)::

    >>> import numpy as np
    >>> from wbwarp.fit.problem import Problem
    >>> from wbwarp.fit.replicas import Replicas
    >>> h0 = np.random.default_rng(0).normal(0.0, 1.0, (1, 64))
    >>> problem = Problem.synthetic(h0, {"L0": 10.0, "b": 2.0}, [20], device="cpu")
    >>> problem.grid.nx, problem.laps, problem.steps
    (64, (20,), 20)
    >>> noisy = problem.with_replicas(Replicas(8, noise_mm=1e-3, seed=1))
    >>> noisy.ensemble.count, noisy.ensemble.surfaces(noisy.initial).shape
    (8, (8, 1, 64))
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import surfaces
from ..defaults import THESIS, check_lap_after, resolve_cut_row
from ..errors import FieldError, InputError
from ..grid import Grid
from ..metrics.objectives import MultiTargetObjective, Target
from ..metrics.spectra import SpectrumPlanner
from ..params import ModelOptions, ModelParams
from ..profiles import load_profile
from .replicas import REPLICA_NOISE_MM, Replicas

TargetSpec = tuple["str | Path | np.ndarray", int]
"""A measured profile (a lab file, or heights (nx,) in mm on the grid) and its lap."""


def load_target(path: str | Path, lap: int, grid: Grid, start_lap: int, shown: str | None = None) -> Target:
    """The measured profile of lab file ``path`` at ``lap``, resampled onto ``grid``, as a Target
    (``shown``: the target as the error of a bad lap shows it)."""
    return Target(load_profile(path, grid.nx, grid.dx_mm), check_lap_after("targets", lap, start_lap, shown))


def _surface(initial: str | Path | np.ndarray, grid: Grid) -> tuple[np.ndarray, str]:
    """A lab file or an array (nx,) / (ny, nx) -> the surface (ny, nx) in mm and its source."""
    if isinstance(initial, (str, Path)):
        return surfaces.extrude(load_profile(initial, grid.nx, grid.dx_mm), grid.ny), f"file {Path(initial).resolve()}"
    h = np.asarray(initial, dtype=np.float64)
    if h.ndim == 1:
        h = surfaces.extrude(h, grid.ny)
    if h.shape != (grid.ny, grid.nx):
        raise InputError(f"initial: surface of shape {h.shape} does not match the grid (ny={grid.ny}, nx={grid.nx})")
    return h, "array"


def _profile(profile: str | Path | np.ndarray, grid: Grid) -> tuple[np.ndarray, str]:
    if isinstance(profile, (str, Path)):
        return load_profile(profile, grid.nx, grid.dx_mm), str(Path(profile).resolve())
    return np.asarray(profile, dtype=np.float64), "array"


@dataclass(frozen=True)
class Problem:
    """One fitting problem: surface, targets (inside ``objective``), model and cut row.

    ``initial``: (ny, nx) mm at lap ``start_lap``; ``objective``: the targets and how
    they are compared; ``cut_row``: the simulated row compared with the targets
    (``None``: ny // 2); ``initial_source`` / ``target_sources``: where the surface and
    each target came from (for records); ``name``: a label (e.g. the speed folder);
    ``start_lap_source``: where the start lap came from (for records); ``replicas``,
    ``replica_noise_mm`` (mm), ``replica_seed``: the replica ensemble whose mean cost is the
    problem's cost (:mod:`wbwarp.fit.replicas`; 1 replica: the plain, unperturbed run).
    """

    initial: np.ndarray
    objective: MultiTargetObjective
    start_lap: int = THESIS.start_lap
    options: ModelOptions = ModelOptions()
    dx_mm: float = 1.0
    cut_row: int | None = None
    initial_source: str = "array"
    target_sources: tuple[str, ...] = ()
    name: str = ""
    start_lap_source: str = "given"
    replicas: int = 1
    replica_noise_mm: float = REPLICA_NOISE_MM
    replica_seed: int = 0

    def __post_init__(self) -> None:
        Replicas(self.replicas, self.replica_noise_mm, self.replica_seed)  # raises FieldError on a bad value
        h = np.asarray(self.initial, dtype=np.float64)
        if h.ndim != 2:
            raise InputError(f"initial: expected a surface (ny, nx), got shape {h.shape}")
        object.__setattr__(self, "initial", h)
        ny, nx = h.shape
        for t in self.objective.targets:
            if t.profile.shape != (nx,):
                raise FieldError("targets", f"lap {t.lap}", f"profile has {t.profile.shape[0]} cells, the grid has nx={nx}")
            check_lap_after("targets", t.lap, self.start_lap)
        object.__setattr__(self, "cut_row", resolve_cut_row(self.cut_row, ny))
        sources = tuple(self.target_sources) or ("array",) * len(self.objective.targets)
        if len(sources) != len(self.objective.targets):
            raise InputError(f"target_sources: {len(sources)} names for {len(self.objective.targets)} targets")
        object.__setattr__(self, "target_sources", sources)

    @classmethod
    def from_lab(
        cls,
        initial: str | Path | np.ndarray,
        targets: Sequence[TargetSpec],
        grid: Grid = Grid(THESIS.nx, THESIS.ny, THESIS.dx_mm),
        *,
        start_lap: int = THESIS.start_lap,
        objective: str = "direct",
        band: tuple[float, float] | None = None,
        options: ModelOptions | None = None,
        cut_row: int | None = None,
        planner: SpectrumPlanner | None = None,
        name: str = "",
        replicas: Replicas = Replicas(),
    ) -> Problem:
        """A problem from measured profiles: lab files (resampled onto ``grid``) or arrays.

        ``initial``: the lap-``start_lap`` surface, a file (extruded across ny) or heights
        (nx,) / (ny, nx) mm; ``targets``: (file or heights (nx,) mm, lap) pairs;
        ``objective`` / ``band`` (mm): see :mod:`wbwarp.metrics.objectives`; ``replicas``:
        the ensemble whose mean cost is scored (default one plain run).
        """
        if not targets:
            raise FieldError("targets", None, "need at least one measured profile")
        h0, source = _surface(initial, grid)
        profiles = [(*_profile(p, grid), int(lap)) for p, lap in targets]
        objective_ = MultiTargetObjective([Target(z, lap) for z, _, lap in profiles], objective, grid.dx_mm, band, planner)
        return cls(h0, objective_, start_lap, options or ModelOptions(), grid.dx_mm, cut_row, source,
                   tuple(s for _, s, _ in profiles), name, replicas=replicas.count,
                   replica_noise_mm=replicas.noise_mm, replica_seed=replicas.seed)

    @classmethod
    def synthetic(
        cls,
        initial: np.ndarray,
        known: Mapping[str, float],
        laps: Sequence[int],
        *,
        start_lap: int = 0,
        noise_mm: float = 0.0,
        seed: int = 0,
        dx_mm: float = 1.0,
        objective: str = "direct",
        band: tuple[float, float] | None = None,
        options: ModelOptions | None = None,
        cut_row: int | None = None,
        device: str = "auto",
    ) -> Problem:
        """A 'measurement' simulated from ``known`` parameters (L0, b, D, Q) at each lap of
        ``laps``, plus seeded normal noise of ``noise_mm`` mm, then mean-removed.

        ``initial``: (ny, nx) mm at lap ``start_lap``.
        """
        from ..simulation import Simulation

        h0 = np.asarray(initial, dtype=np.float64)
        options = options or ModelOptions()
        laps = sorted(int(lap) for lap in laps)
        if not laps or laps[0] <= start_lap:
            raise FieldError("laps", laps, f"need at least one lap after the start lap {start_lap}")
        sim = Simulation(h0, ModelParams.broadcast(1, **known), options, device=device)
        row = resolve_cut_row(cut_row, h0.shape[0])
        rng = np.random.default_rng(seed)
        targets = []
        for lap in laps:
            sim.run(lap - start_lap - sim.step)
            z = sim.profiles(row)[0].astype(np.float64)
            z += rng.normal(0.0, noise_mm, z.size)
            targets.append(Target(z - z.mean(), lap))
        return cls(h0, MultiTargetObjective(targets, objective, dx_mm, band), start_lap, options, dx_mm, cut_row,
                   "array", ("synthetic",) * len(targets))

    @property
    def ensemble(self) -> Replicas:
        """The replica ensemble of this problem's cost."""
        return Replicas(self.replicas, self.replica_noise_mm, self.replica_seed)

    def with_replicas(self, replicas: Replicas) -> Problem:
        """This problem with another replica ensemble."""
        return replace(self, replicas=replicas.count, replica_noise_mm=replicas.noise_mm, replica_seed=replicas.seed)

    @property
    def grid(self) -> Grid:
        ny, nx = self.initial.shape
        return Grid(nx, ny, self.dx_mm)

    @property
    def targets(self) -> tuple[Target, ...]:
        return self.objective.targets

    @property
    def laps(self) -> tuple[int, ...]:
        """The target laps, in target order."""
        return self.objective.laps

    @property
    def steps(self) -> int:
        """Laps a simulation runs: from the start lap to the last target lap."""
        return max(self.laps) - self.start_lap
