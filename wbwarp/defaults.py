"""The one home of wbwarp's default values and of the checks on run settings.

Presets (every command's argparse defaults and help text are made from these):

- :data:`THESIS`: the thesis's lab case (2.08 m/s, lap 5 -> lap 80 on the 4450 mm track,
  fitted L0 and b, fixed D and Q), used whenever a run starts from a measured profile;
- :data:`DEMO`: the built-in demo, a random 512 x 64 surface that forms ripples in a
  few hundred laps (bare ``wbwarp``);
- :data:`SYNTHETIC`: the synthetic self-check of ``wbwarp fit`` (known parameters, a
  random track, seeded noise, and the tolerance its verdict uses);
- :data:`SURFACES`: the built-in initial surfaces (random, sine) and their amplitudes;
- :data:`PSO`: the thesis's swarm (10 particles, 100 iterations, c1, c2, w).

The checks raise :class:`~wbwarp.errors.FieldError` naming the setting (``steps``,
``cut_row``, ...); the CLI turns the field into its option (``--steps``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field

from .errors import FieldError, ref


@dataclass(frozen=True)
class Preset:
    """A grid (cells, mm), model parameters (cells, cells/mm, -, mm) and a lap count."""

    nx: int
    ny: int
    L0: float
    b: float
    D: float
    Q: float
    steps: int
    start_lap: int
    dx_mm: float = 1.0

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


THESIS = Preset(nx=4450, ny=1, L0=4808.85, b=50.94, D=1.2, Q=0.2, steps=75, start_lap=5)
"""The thesis's lab case: L0 and b as fitted for 2.08 m/s, D and Q as fixed there."""

THESIS_TARGET_LAP = 80
"""Lap of the thesis's target profile (lap 5 + 75 laps)."""

TRAIN_LAPS = (10, 20, 40)
"""Laps fitted together by ``wbwarp validate``."""

HELDOUT_LAP = THESIS_TARGET_LAP
"""The lap ``wbwarp validate`` predicts and never fits."""

@dataclass(frozen=True)
class BuiltinSurfaces:
    """Defaults of the built-in initial surfaces (mm): ``random`` and ``sine`` amplitudes, sine wavelength."""

    surface: str = "random"
    random_amplitude_mm: float = 1.0
    sine_amplitude_mm: float = 0.5
    sine_wavelength_mm: float = 50.0
    noise_mm: float = 0.0

    def amplitude_mm(self, name: str, given: float | None) -> float:
        """``given``, or the default amplitude of the surface ``name``."""
        if given is not None:
            return given
        return self.sine_amplitude_mm if name == "sine" else self.random_amplitude_mm


SURFACES = BuiltinSurfaces()


DEMO = Preset(nx=512, ny=64, L0=40.0, b=5.0, D=THESIS.D, Q=THESIS.Q, steps=300, start_lap=0)
"""The built-in demo of bare ``wbwarp``: ripples within a few hundred laps."""


@dataclass(frozen=True)
class SyntheticCase:
    """``wbwarp fit``'s self-check: fit back a 'measurement' simulated from known values."""

    L0: float = 40.0
    b: float = 5.0
    bounds: dict[str, tuple[float, float]] = field(default_factory=lambda: {"L0": (10.0, 100.0), "b": (1.0, 10.0)})
    """Fit bounds of the self-check (narrower than :func:`default_bounds`: 10 particles do not
    find L0 = 40 over the whole 512-cell track)."""
    nx: int = 512
    ny: int = 1
    steps: int = 100
    noise_mm: float = 0.02
    tolerance: dict[str, float] = field(default_factory=lambda: {"L0": 0.05, "b": 0.15, "D": 0.05, "Q": 0.05})
    """Largest relative error of each recovered parameter for the verdict ``PASS``. b is
    weakly determined (with nearest landing, nearby b give the same landings for most
    cells). With the thesis's 10 particles seed 0 passes (L0 3 %, b 13 % off); other seeds
    may not (seeds 1-3: up to 21 % and 26 %); more particles (40: 1 % and 5 %) do better."""

    def tolerance_text(self, names: tuple[str, ...]) -> str:
        return ", ".join(f"{n} {100 * self.tolerance[n]:g} %" for n in names)

    def bounds_text(self) -> str:
        return ",".join(f"{k}={lo:g}:{hi:g}" for k, (lo, hi) in self.bounds.items())

    def verdict(self, known: dict[str, float], recovered: dict[str, float], names: tuple[str, ...]) -> dict[str, object]:
        """Relative error of each fitted parameter and whether all lie within :attr:`tolerance`."""
        errors = {n: abs(recovered[n] - known[n]) / abs(known[n]) if known[n] else abs(recovered[n]) for n in names}
        return {"tolerance": {n: self.tolerance[n] for n in names}, "relative_errors": errors,
                "passed": bool(all(errors[n] <= self.tolerance[n] for n in names))}


SYNTHETIC = SyntheticCase()


@dataclass(frozen=True)
class SwarmPreset:
    """The thesis's particle swarm."""

    particles: int = 10
    iters: int = 100
    coefficients: dict[str, float] = field(default_factory=lambda: {"c1": 0.5, "c2": 0.3, "w": 0.9})

    def coefficients_text(self) -> str:
        return ",".join(f"{k}={v:g}" for k, v in self.coefficients.items())


PSO = SwarmPreset()

@dataclass(frozen=True)
class ObjectiveInfo:
    """What an objective is, without its FFT code: name, whether it compares a wavelength band,
    whether it doubles the thesis's window around the measured peak, and a one-line description."""

    name: str
    uses_band: bool
    weighted: bool
    description: str


OBJECTIVE_INFO: tuple[ObjectiveInfo, ...] = (
    ObjectiveInfo("direct", False, False, "sum over all two-sided bins of (S_meas - S_sim)^2 (the thesis's)"),
    ObjectiveInfo("weighted", False, True, "direct, with the differences within +-10 % of nx bins of the measured "
                                           "peak doubled (the thesis's)"),
    ObjectiveInfo("band", True, False, "mean of (S_meas - S_sim)^2 over the bins of a wavelength band"),
    ObjectiveInfo("logpsd", True, False, "mean of (log10 P_meas - log10 P_sim)^2 over the bins of a wavelength band"),
)
"""The fitting objectives (their costs: :data:`wbwarp.metrics.objectives.REGISTRY`), here so that
parsers and help texts need not import the FFT stack."""

OBJECTIVES: tuple[str, ...] = tuple(o.name for o in OBJECTIVE_INFO)
"""The objectives' names (``--objective``), in the order tables list them."""

BATCH_CELLS = 50_000_000
"""Cells (members x ny x nx) of the largest default batch: about 1.4 GB of float64 state."""

LANDSCAPE_MEMBERS = 8192
"""Most members of a default landscape batch (8192 members of the 4450-cell lab track: 36 M cells)."""

LANDSCAPE_BYTES = 64
"""Host bytes per landscape point: its cost, and the basin search's temporaries over the grid."""


def batch_members(cells: int, most: int | None = None) -> int:
    """Members per default batch of members of ``cells`` cells each: at most :data:`BATCH_CELLS`
    cells (and at most ``most`` members), at least one member."""
    members = max(1, BATCH_CELLS // cells)
    return members if most is None else min(most, members)
D_MAX = 1.5
"""Creep is stable for 0 <= D < D_MAX."""


L0_BOUNDS_TRACKS = (-0.25, 1.6)
"""Default L0 bounds in track lengths: from -nx/4 (no saltation: L = L0 + b h < 0 is
clamped to 0 wherever h < -L0/b) to 1.6 nx (beyond the track, where L0 and L0 - nx differ
once the clamp acts); -1112.5 to 7120 cells on the 4450-cell lab track."""

B_BOUNDS = (0.0, 100.0)
"""Default b bounds (cells/mm): from 0 (pure creep) up."""


def default_bounds(nx: int) -> dict[str, tuple[float, float]]:
    """Fit bounds when none are given: L0 from -nx/4 to 1.6 nx, b 0 to 100 cells/mm, D 0 to
    1.49, Q 0 to 1 mm, the slope coefficient c within one track length per unit slope either
    way. They contain every published thesis parameter set on the lab track (L0 -70.89 ...
    6794.85, b 10 ... 68.99)."""
    lo, hi = L0_BOUNDS_TRACKS
    return {"L0": (lo * nx, hi * nx), "b": B_BOUNDS, "D": (0.0, 1.49), "Q": (0.0, 1.0), "c": (-float(nx), float(nx))}


BOUNDS_HELP = ("L0=-nx/4:1.6nx, i.e. -1112.5:7120 on the 4450-cell track, b=0:100, D=0:1.49, Q=0:1, c=-nx:nx; they "
               "contain every published thesis set, L0 -70.89..6794.85, b 10..68.99")
""":func:`default_bounds` as the help text writes it."""


def check_steps(steps: int) -> int:
    """Laps to run: an integer >= 0."""
    if steps < 0:
        raise FieldError("steps", steps, "must be >= 0")
    return int(steps)


def check_cells(nx: int, ny: int = 1) -> tuple[int, int]:
    """Cells along (nx >= 1) and across (ny >= 1) the track."""
    if nx < 1:
        raise FieldError("nx", nx, "must be >= 1")
    if ny < 1:
        raise FieldError("ny", ny, "must be >= 1")
    return int(nx), int(ny)


def check_dx(dx_mm: float) -> float:
    """The cell width, a finite number of mm > 0."""
    if not math.isfinite(dx_mm) or dx_mm <= 0:
        raise FieldError("dx_mm", dx_mm, "must be > 0")
    return float(dx_mm)


def check_grid(nx: int, ny: int, dx_mm: float) -> tuple[int, int, float]:
    """Cells along (nx >= 1) and across (ny >= 1) the track, cell width dx_mm > 0 (mm)."""
    return (*check_cells(nx, ny), check_dx(dx_mm))


def resolve_cut_row(row: int | None, ny: int) -> int:
    """The row (y index) of the cut profile: ``ny // 2`` by default, else checked to lie in [0, ny)."""
    if row is None:
        return ny // 2
    if not 0 <= row < ny:
        raise FieldError("cut_row", row, f"must lie in [0, {ny - 1}] for {ref('ny')} {ny}")
    return int(row)


def check_lap_after(field: str, lap: int, start_lap: int, shown: object = None) -> int:
    """A lap of ``field`` (a target's, a study's ``target_lap``) after the start lap, itself >= 0; the
    error shows the value as ``shown`` (``None``: the field alone)."""
    if start_lap < 0:
        raise FieldError("start_lap", start_lap, "must be >= 0")
    if lap <= start_lap:
        raise FieldError(field, shown, f"lap {lap} must come after the start lap {start_lap} ({ref('start_lap')})")
    return int(lap)


def check_count(field: str, value: int, least: int = 1) -> int:
    """A count (particles, iterations, replicas, ...): an integer >= ``least``; the error names ``field``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
        raise FieldError(field, value, f"must be an integer >= {least}")
    return int(value)


def check_swarm(particles: int, iters: int) -> None:
    """A particle swarm of ``particles`` >= 1 particles run for ``iters`` >= 1 iterations."""
    check_count("particles", particles)
    check_count("iters", iters)


def check_coefficients(coefficients: Mapping[str, float], field: str = "pso") -> dict[str, float]:
    """The swarm's coefficients: exactly those of :data:`PSO` (c1, c2, w), each a finite number >= 0."""
    if set(coefficients) != set(PSO.coefficients):
        raise FieldError(field, ",".join(map(str, coefficients)), f"must give exactly {', '.join(PSO.coefficients)}")
    for key, value in coefficients.items():
        if not (isinstance(value, numbers.Real) and math.isfinite(value) and value >= 0):
            raise FieldError(field, f"{key}={value}", f"{key} must be a finite number >= 0")
    return {k: float(v) for k, v in coefficients.items()}


def check_D(lo: float, hi: float, field: str = "D", value: object = None) -> None:
    """Creep rates from ``lo`` to ``hi`` must lie in [0, D_MAX); the error names ``field`` and ``value``."""
    if lo < 0 or hi >= D_MAX:
        raise FieldError(field, lo if value is None else value, f"D must stay in [0, {D_MAX}) (creep is unstable beyond)")


STATISTICS = ("band_power", "dominant_wavelength", "rms", "amplitude")
"""The summary statistics of :mod:`wbwarp.metrics.statistics` (for parsers that must not import
the FFT stack), in the order their values are laid out."""

SHORTEST_BAND_MM = 32.0
"""Default short edge (mm) of the shortest octave band of the ``band_power`` statistic: 32 grid
cells of 1 mm, well above the grid scale and the thesis's 5 mm low-pass, below the shortest
measured ripples (~300 mm)."""
