"""The values that describe a model run against measured targets, and what they build.

:class:`RunInputs` holds, as plain values, what every command that runs the model is given:
the initial surface and its grid, the model's parameters and options, the measured targets
and how they are scored. Its methods turn them into the library's objects (the grid, the
initial surface, a :class:`~wbwarp.fit.problem.Problem`, a parameter space), each value
checked where it is used and a bad one named by its field (:class:`~wbwarp.errors.FieldError`).
A command line fills it from its options; Python fills it directly::

    >>> from wbwarp.studies.inputs import RunInputs
    >>> inputs = RunInputs(surface="sine", nx=256, ny=1, L0=20.0, b=2.0)
    >>> grid = inputs.grid()
    >>> (grid.nx, grid.ny, inputs.model_values()["L0"])
    (256, 1, 20.0)
    >>> inputs.initial_surface(grid)[0].shape
    (1, 256)
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import surfaces
from ..defaults import DEMO, SURFACES, SYNTHETIC, THESIS, check_steps, resolve_cut_row
from ..errors import FieldError, ref
from ..fit.replicas import REPLICA_NOISE_MM, SEARCH_REPLICAS
from ..grid import Grid
from ..params import PARAM_NAMES, ModelOptions, ModelParams, check_representable
from ..profiles import lap_from_name

if TYPE_CHECKING:
    from ..fit.problem import Problem, Target
    from ..fit.replicas import Replicas
    from ..fit.space import ParameterSpace


@dataclass(frozen=True)
class RunInputs:
    """What a model run from an initial surface against measured targets is given.

    ``None`` means "the default for this run": L0, b, nx, ny and the laps default to the
    lab's (:data:`~wbwarp.defaults.THESIS`) with an ``initial`` file and to the demo's
    (:data:`~wbwarp.defaults.DEMO`) without.
    """

    initial: str | Path | None = None
    """Measured profile file of the initial surface (x in m, height in mm), extruded across y."""
    surface: str | None = None
    """Built-in initial surface without ``initial``: flat, random or sine."""
    amplitude_mm: float | None = None
    """Amplitude of the random/sine surface, mm."""
    wavelength_mm: float = SURFACES.sine_wavelength_mm
    """Wavelength of the sine surface, mm."""
    noise_mm: float = SURFACES.noise_mm
    """Uniform noise added to flat/sine surfaces, mm."""
    nx: int | None = None
    """Cells along the travel direction."""
    ny: int | None = None
    """Cells across the track."""
    dx_mm: float = THESIS.dx_mm
    """Cell width, mm."""
    seed: int = 0
    """Seed of every random choice."""
    L0: float | None = None
    """Base saltation length, cells."""
    b: float | None = None
    """Saltation length per mm of height, cells/mm."""
    D: float = THESIS.D
    """Creep rate, in [0, D_MAX)."""
    Q: float = THESIS.Q
    """Height ejected per cell and lap, mm."""
    c: float = 0.0
    """Saltation length per unit slope along travel, cells."""
    scheme: str = "cellbedform"
    landing: str = "nearest"
    backward: str = "clamp"
    dtype: str = "float64"
    device: str = "auto"
    targets: tuple[tuple[str | Path, int], ...] = ()
    """Measured profiles as (file, lap after which it was measured)."""
    start_lap: int | None = None
    """Lap of the initial surface (default: the lap in the ``initial`` file's name)."""
    objective: str = "direct"
    band: tuple[float, float] | None = None
    """Wavelength band of the band/logpsd objectives, mm (default from the measured peak)."""
    cut_row: int | None = None
    """Row (y index) of the simulated profile (default ny // 2)."""
    steps: int | None = None
    """Laps to run where no target sets them."""
    replicas: int | None = None
    """Replicas K per candidate whose mean cost is scored (1: one plain run; None: the study's default,
    :data:`~wbwarp.fit.replicas.SEARCH_REPLICAS` for a fit or landscape, one plain run for a score)."""
    replica_noise_mm: float = REPLICA_NOISE_MM
    """Sd of the replicas' initial noise, mm."""

    @classmethod
    def of(cls, values: object, **given: object) -> RunInputs:
        """The inputs among the attributes of ``values`` (e.g. parsed options), ``given`` replacing them."""
        found = {f.name: getattr(values, f.name) for f in fields(cls) if hasattr(values, f.name)}
        return cls(**{**found, **given})

    @property
    def synthetic(self) -> bool:
        """Whether these are the synthetic self-check's inputs (no ``initial``, no ``targets``)."""
        return self.initial is None and not self.targets

    def lab_or_demo(self, key: str) -> float | int:
        """``key`` (nx, ny, L0, b, steps) as given, else the lab's with ``initial`` and the demo's without."""
        value = getattr(self, key, None)
        if value is not None:
            return value
        return getattr(THESIS if self.initial else DEMO, key)

    def model_values(self) -> dict[str, float]:
        """The five model parameters, L0 and b defaulting as :meth:`lab_or_demo` says."""
        return {"L0": self.lab_or_demo("L0"), "b": self.lab_or_demo("b"), "D": self.D, "Q": self.Q, "c": self.c}

    def lab_values(self) -> dict[str, float]:
        """The five model parameters of a run that always starts from lab files (L0, b default to the lab's)."""
        return {n: getattr(THESIS, n) if getattr(self, n) is None else getattr(self, n) for n in PARAM_NAMES}

    def options(self) -> ModelOptions:
        """The model's options (scheme, landing, backward jumps, dtype)."""
        return ModelOptions(scheme=self.scheme, landing=self.landing, backward=self.backward, dtype=self.dtype)

    def checked_seed(self, pso: bool = False) -> int:
        """``seed``, as numpy takes it: ``default_rng`` any integer >= 0; pyswarms draws from numpy's
        legacy global generator (``pso``), which takes 0 .. 2**32 - 1."""
        if self.seed < 0:
            raise FieldError("seed", self.seed, "must be >= 0")
        if pso and self.seed > 2**32 - 1:
            raise FieldError("seed", self.seed, f"must be at most 2**32 - 1 = {2**32 - 1} (the PSO's random generator)")
        return int(self.seed)

    def check_run_size(self, grid: Grid, members: int) -> None:
        """Refuse, before anything is allocated, ``members`` surfaces of ``grid`` that cannot fit on the device."""
        from ..device import resolve_device  # these import Warp: only when a run is checked
        from ..run_size import check_run_size

        check_run_size(grid, members, self.options(), resolve_device(self.device))

    def check_laps_time(self, grid: Grid, members: int, laps: int, setting: str) -> None:
        """Refuse ``laps`` laps of ``members`` surfaces of ``grid`` that cannot end in a sane time
        on the device; ``setting`` (a :func:`~wbwarp.errors.ref`) set the laps."""
        from ..device import resolve_device
        from ..run_size import check_laps_time

        check_laps_time(grid, members, laps, resolve_device(self.device), setting)

    def grid(self, members: int = 1) -> Grid:
        """The grid (:func:`wbwarp.run_size.checked_grid`), refused before allocation when
        ``members`` surfaces of it cannot fit (:meth:`check_run_size`)."""
        from ..run_size import checked_grid

        grid = checked_grid(int(self.lab_or_demo("nx")), int(self.lab_or_demo("ny")), self.dx_mm)
        self.checked_seed()
        self.check_run_size(grid, members)
        return grid

    def start(self, default: int) -> tuple[int, str]:
        """The lap of the initial surface and where that number came from: ``start_lap`` when given;
        else the lap in the name of ``initial`` (``lap20.txt``, ``Vuelta05.txt``); else the thesis's
        (5) with ``initial`` and ``default`` without."""
        if self.start_lap is not None:
            if self.start_lap < 0:
                raise FieldError("start_lap", self.start_lap, "must be >= 0")
            return int(self.start_lap), "start_lap"
        if self.initial is not None:
            lap = lap_from_name(self.initial)
            if lap is not None:
                return lap, f"file name {Path(self.initial).name}"
            return THESIS.start_lap, f"default with an initial file (the thesis's lap {THESIS.start_lap})"
        return default, "default"

    def initial_surface(self, grid: Grid) -> tuple[np.ndarray, str]:
        """The initial surface (ny, nx) in mm and where it came from (:func:`wbwarp.surfaces.initial_surface`)."""
        return surfaces.initial_surface(grid, self.initial, self.surface, self.amplitude_mm, self.wavelength_mm,
                                        self.noise_mm, self.seed)

    def check_params(self, params: ModelParams, initial: np.ndarray, steps: int,
                     sources: dict[str, str] | None = None) -> None:
        """Refuse parameters that overflow or break landing in ``dtype`` over ``steps`` laps from
        ``initial`` (:func:`wbwarp.params.check_representable`; ``sources``: the field that set a
        parameter, ``{"L0": "vary"}``); the surface is named by its ``initial`` file when it has one."""
        surface = str(self.initial) if self.initial is not None else "initial surface"
        check_representable(params, self.dtype, initial, steps, sources, surface)

    def synthetic_case(self, members: int) -> SyntheticInputs:
        """The synthetic self-check's set-up (``fit``, ``posterior``): nx, ny, L0, b and the laps default
        to the self-check's (:data:`~wbwarp.defaults.SYNTHETIC`), checked for ``members`` members."""
        start, start_source = self.start(default=THESIS.start_lap)
        case = replace(self, nx=SYNTHETIC.nx if self.nx is None else self.nx,
                       ny=SYNTHETIC.ny if self.ny is None else self.ny)
        grid = case.grid(members)
        initial, source = case.initial_surface(grid)
        steps = check_steps(self.steps if self.steps is not None else SYNTHETIC.steps)
        if steps < 1:
            raise FieldError("steps", None, "the synthetic case needs at least 1 lap")
        known = {"L0": SYNTHETIC.L0 if self.L0 is None else self.L0, "b": SYNTHETIC.b if self.b is None else self.b,
                 "D": self.D, "Q": self.Q, "c": self.c}
        case.check_params(ModelParams.broadcast(1, **known), initial, steps)
        return SyntheticInputs(start, start_source, grid, initial, source, steps, known)

    def lab(self) -> RunInputs:
        """These inputs on the lab's grid where ``nx`` and ``ny`` are not given (:data:`~wbwarp.defaults.THESIS`):
        a study of lab folders, whose files name no ``initial``."""
        return replace(self, nx=THESIS.nx if self.nx is None else self.nx, ny=THESIS.ny if self.ny is None else self.ny)

    def searched(self) -> RunInputs:
        """These inputs with the replicas of a search: ``replicas`` None becomes
        :data:`~wbwarp.fit.replicas.SEARCH_REPLICAS` (the expected cost of a chaotic model)."""
        return self if self.replicas is not None else replace(self, replicas=SEARCH_REPLICAS)

    def replica_ensemble(self, seed: int | None = None) -> Replicas:
        """The ensemble whose mean cost is scored (``replicas`` None: one plain run), its noise seeded by
        ``seed`` (default ``seed``)."""
        from ..fit.replicas import Replicas

        return Replicas(1 if self.replicas is None else self.replicas, self.replica_noise_mm,
                        self.seed if seed is None else seed)

    def load_targets(self, grid: Grid, start_lap: int) -> list[Target]:
        """The measured targets resampled onto ``grid``, each lap after ``start_lap``."""
        from ..fit.problem import load_target

        return [load_target(path, lap, grid, start_lap, shown=f"{path}@{lap}") for path, lap in self.targets]

    def problem(self, members: int = 1) -> Problem:
        """The measured problem (the lab's grid by default); the grid is refused when ``members``
        surfaces of it cannot fit, and ``steps``, if given, must be the targets' laps."""
        from ..fit.problem import Problem

        if not self.targets:
            raise FieldError("targets", None, f"FILE@LAP is required with {ref('initial')}" if self.initial is not None
                             else f"FILE@LAP is required (and {ref('initial')} FILE)")
        if self.initial is None:
            raise FieldError("initial", None, f"FILE is required with {ref('targets')}")
        start, start_source = self.start(default=THESIS.start_lap)
        grid = self.grid(members)
        initial, source = self.initial_surface(grid)
        self.check_laps_time(grid, members, max(lap for _, lap in self.targets) - start, ref("targets"))
        targets = self.load_targets(grid, start)
        problem = Problem.from_lab(initial, [(t.profile, t.lap) for t in targets], grid, start_lap=start,
                                   objective=self.objective, band=self.band, options=self.options(),
                                   cut_row=resolve_cut_row(self.cut_row, grid.ny))
        self.check_target_laps(problem.steps)
        return replace(problem, initial_source=source, start_lap_source=start_source,
                       target_sources=tuple(str(Path(p).resolve()) for p, _ in self.targets)).with_replicas(
            self.replica_ensemble())

    def check_target_laps(self, laps: int) -> None:
        """Refuse ``steps``, where given, other than the ``laps`` from the start lap to the last target."""
        if self.steps is not None and self.steps != laps:
            raise FieldError("steps", self.steps, f"the targets need {laps} laps from {ref('start_lap')} "
                                                  f"(drop {ref('steps')})")

    def bounded_space(self, names: tuple[str, ...], bounds: dict[str, tuple[float, float]],
                      fixed: dict[str, float], nx: int, initial: np.ndarray, steps: int) -> ParameterSpace:
        """The space of ``names`` within ``bounds``, the others at ``fixed``, its corners refused where
        they overflow over ``steps`` laps from ``initial`` (each bound named by its field, ``bounds``)."""
        from ..fit.space import ParameterSpace

        space = ParameterSpace.build(names, bounds, {k: v for k, v in fixed.items() if k not in names}, nx)
        self.check_params(space.to_params(np.stack([space.lower, space.upper])), initial, steps,
                          {n: "bounds" for n in space.names})
        return space

    def problem_space(self, names: tuple[str, ...], bounds: dict[str, tuple[float, float]], problem: Problem,
                      known: dict[str, float] | None) -> ParameterSpace:
        """The space of ``names`` over ``problem``: the self-check's (``known``) bounds and values unless
        ``bounds`` are given, else ``bounds`` and the model's values (:meth:`bounded_space`)."""
        if known is not None and not bounds:
            bounds = {k: v for k, v in SYNTHETIC.bounds.items() if k in names}
        fixed = known if known is not None else self.model_values()
        return self.bounded_space(names, bounds, fixed, problem.grid.nx, problem.initial, problem.steps)


@dataclass(frozen=True)
class SyntheticInputs:
    """The synthetic self-check's set-up (:meth:`RunInputs.synthetic_case`)."""

    start_lap: int
    start_lap_source: str
    grid: Grid
    initial: np.ndarray
    """Initial surface (ny, nx), mm."""
    initial_source: str
    steps: int
    known: dict[str, float]
    """The known parameters that made the 'measurement'."""
