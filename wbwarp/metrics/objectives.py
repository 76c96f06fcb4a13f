"""Fitting objectives: how far simulated profiles are from a measured one.

:class:`MultiTargetObjective` computes one of the objectives below for a batch: each
target's ``measured`` is one prepared profile (nx,) in mm, the simulated profiles a
batch (M, nx) in mm per target lap, the costs have shape (M,) and lower is better. Each simulated row has its mean removed
inside the objective (the thesis removes the mean of the simulated centre cut); the
measured profile is used as given (the thesis mean-removes it *before* interpolating
onto the grid, so its DC bin is small but not zero, and it counts in ``direct`` and
``weighted``). Spectra are ``S = |FFT(z)| * dx_m`` (mm * m) from
:func:`wbwarp.metrics.spectra.amplitude_spectrum`, one FFT call for the batch.

- ``direct``: sum over all nx two-sided bins of ``(S_meas - S_sim)**2`` (mm^2 m^2).
- ``weighted``: as ``direct``, but the differences in bins ``[start, end)`` are doubled
  before squaring, with ``peak = argmax(S_meas)`` (first occurrence, all bins),
  ``margin = int(0.1 * nx)``, ``start = max(0, peak - margin)``,
  ``end = min(nx, peak + margin)`` (the thesis's rule). ``S_meas`` is exactly
  symmetric here, so the first maximum is the positive-frequency bin; numpy's FFT can
  round its mirror ``nx - peak`` one ulp higher (the 2.08 m/s lap-80 profile: bin 4441
  instead of 9), which moves a clipped window by one bin and the cost by about 1e-6.
- ``band``: mean over the one-sided bins whose wavelength lies in ``band = (lo, hi)``
  mm of ``(S_meas - S_sim)**2``.
- ``logpsd``: mean over the same bins of ``(log10(P_meas) - log10(P_sim))**2`` with
  ``P = S**2 + floor``, ``floor = 1e-12 * max(S_meas**2 in the band)``.

The default band is :func:`default_band`: ``[0.5, 2] x`` the measured profile's
dominant wavelength, i.e. an octave either side of the ripple the fit is about.

Why ``band`` and ``logpsd`` suit ripples that drift: a ripple pattern that has moved
as a whole along the periodic track (a phase drift) changes only the phases of its
Fourier coefficients,
so any amplitude spectrum, including all four costs here, ignores it; ``band``
additionally ignores the long-wavelength trend and short-wavelength roughness outside
the band. ``logpsd`` compares power ratios rather than differences: a bin that is off
by a factor c contributes ``(2 log10 c)**2`` to the mean whatever its power, so the dominant peak does not
swamp the rest of the band, and an overall scale error of the simulated amplitude costs
the square of its log, ``(2 log10 c)**2`` (0.36 for a factor 2 at any amplitude),
instead of growing with the square of the peak's height as in ``direct``. It is
therefore less sensitive to scale, not blind to it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from wbwarp.defaults import OBJECTIVE_INFO, ObjectiveInfo
from wbwarp.defaults import OBJECTIVES as OBJECTIVES
from wbwarp.errors import FieldError, InputError, ref
from wbwarp.metrics.spectra import (
    SpectrumPlanner,
    amplitude_spectrum,
    half_spectrum,
    wavelengths_mm,
)

Band = tuple[float, float]
"""A wavelength band (lo, hi), mm."""

BAND_FACTORS = (0.5, 2.0)
"""Default band around the measured dominant wavelength, as factors of it."""

_LOG_FLOOR = 1e-12


def _checked(simulated: np.ndarray, nx: int) -> np.ndarray:
    sim = np.asarray(simulated)
    if sim.ndim == 1:
        sim = sim[np.newaxis, :]
    if sim.ndim != 2 or sim.shape[1] != nx:
        raise InputError(f"simulated: expected shape (M, {nx}) to match the measured "
                         f"profile, got {np.shape(simulated)}")
    return sim


def _peak_and_margin(s_meas: np.ndarray) -> tuple[int, int]:
    """The measured peak bin (numpy argmax, first occurrence, all bins) and the thesis's margin, int(0.1 nx)."""
    return int(np.argmax(s_meas)), int(0.1 * s_meas.shape[-1])


def weighted_window(s_meas: np.ndarray) -> tuple[int, int]:
    """The thesis's doubled bins ``[start, end)``: +-10 % of nx around the measured peak."""
    peak, margin = _peak_and_margin(s_meas)
    return max(0, peak - margin), min(s_meas.shape[-1], peak + margin)


def _fold_weights(s_meas: np.ndarray, weighted: bool) -> np.ndarray:
    """Weights c_j on bins j = 0 .. nx // 2 such that the two-sided sum of squared
    (doubled) differences equals ``sum_j c_j d_j**2``: bin k of the two-sided spectrum
    equals bin min(k, nx - k) of the half spectrum for a real profile."""
    nx = s_meas.shape[-1]
    w2 = np.ones(nx)
    if weighted:
        start, end = weighted_window(s_meas)
        w2[start:end] = 4.0
    k = np.arange(nx)
    return np.bincount(np.minimum(k, nx - k), weights=w2, minlength=nx // 2 + 1)


def _measured(measured: np.ndarray) -> np.ndarray:
    meas = np.asarray(measured)
    if meas.ndim != 1:
        raise InputError(f"measured: expected one profile of shape (nx,), got {meas.shape}")
    return meas


def _band_around_peak(s_meas: np.ndarray, dx_mm: float) -> Band:
    """``BAND_FACTORS x`` the wavelength (mm) of the strongest bin k >= 1 of ``s_meas``."""
    nx = s_meas.shape[-1]
    peak = nx * dx_mm / (1 + int(np.argmax(s_meas[1:nx // 2 + 1])))
    return BAND_FACTORS[0] * peak, BAND_FACTORS[1] * peak


def _band_bins(band: Band, nx: int, dx_mm: float) -> np.ndarray:
    """Indices k in 1 .. nx // 2 whose wavelength ``nx*dx/k`` lies in ``[lo, hi]``."""
    try:
        lo, hi = (float(v) for v in band)
    except (TypeError, ValueError):
        raise FieldError("band", None, f"expected two wavelengths LO HI in mm, got {band!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
        raise FieldError("band", None, f"need 0 < LO < HI (mm), got LO={lo:g} HI={hi:g}")
    lam = wavelengths_mm(nx, dx_mm)
    bins = np.flatnonzero((lam >= lo) & (lam <= hi)) + 1
    if bins.size == 0:
        raise FieldError("band", None, f"[{lo:g}, {hi:g}] mm holds no spectral bin; resolvable "
                         f"wavelengths are {lam[-1]:g} to {lam[0]:g} mm")
    return bins


def default_band(measured: np.ndarray, dx_mm: float = 1.0,
                 planner: SpectrumPlanner | None = None) -> Band:
    """``(0.5, 2) x`` the dominant wavelength (mm) of the measured profile."""
    return _band_around_peak(amplitude_spectrum(_measured(measured), dx_mm, planner), dx_mm)


# Costs of the band objectives from precomputed half spectra: s_meas (nx // 2 + 1,), s_sim (M, ...), bins.
# ``direct`` and ``weighted`` have no such function: they fold onto the half spectrum with
# :func:`_fold_weights` (the weighted window :func:`weighted_window` doubled).

def _band_cost(s_meas: np.ndarray, s_sim: np.ndarray, bins: np.ndarray) -> np.ndarray:
    return np.mean((s_meas[bins] - s_sim[:, bins]) ** 2, axis=-1)


def _logpsd_cost(s_meas: np.ndarray, s_sim: np.ndarray, bins: np.ndarray) -> np.ndarray:
    p_meas = s_meas[bins].astype(np.float64) ** 2
    floor = _LOG_FLOOR * p_meas.max()
    p_sim = s_sim[:, bins].astype(np.float64) ** 2
    return np.mean((np.log10(p_meas + floor) - np.log10(p_sim + floor)) ** 2, axis=-1)


@dataclass(frozen=True)
class Objective:
    """One registered objective: what it is (:class:`~wbwarp.defaults.ObjectiveInfo`) and its band
    cost (``None`` for ``direct``/``weighted``: the folded two-sided sum)."""

    info: ObjectiveInfo
    band_cost: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None

    @property
    def name(self) -> str:
        return self.info.name

    @property
    def uses_band(self) -> bool:
        return self.info.uses_band

    @property
    def weighted(self) -> bool:
        return self.info.weighted


_BAND_COSTS = {"band": _band_cost, "logpsd": _logpsd_cost}

REGISTRY: dict[str, Objective] = {info.name: Objective(info, _BAND_COSTS.get(info.name)) for info in OBJECTIVE_INFO}
"""Every objective, by name: the one registry (names, band use and descriptions from
:data:`wbwarp.defaults.OBJECTIVE_INFO`)."""


def registered(name: str) -> Objective:
    """The registered objective ``name``."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise FieldError("objective", None, f"unknown objective {name!r}; choose one of "
                         f"{', '.join(REGISTRY)}") from None


def uses_band(name: str) -> bool:
    """Whether the objective ``name`` compares a wavelength band (``band``, ``logpsd``)."""
    return registered(name).uses_band


def _bins_for(kind: Objective, s_meas: np.ndarray, dx_mm: float, band: Band | None
              ) -> np.ndarray | None:
    if not kind.uses_band:
        return None
    if band is None:
        band = _band_around_peak(s_meas, dx_mm)
    return _band_bins(band, s_meas.shape[-1], dx_mm)


def compared_band(name: str, measured: np.ndarray, dx_mm: float = 1.0, band: Band | None = None) -> Band | None:
    """The wavelength band (mm) the objective ``name`` looks at for ``measured``: the given or
    default band of ``band``/``logpsd``, the doubled window of ``weighted`` as wavelengths,
    ``None`` for ``direct``."""
    kind = registered(name)
    if kind.uses_band:
        return band or default_band(measured, dx_mm)
    if not kind.weighted:
        return None
    s = amplitude_spectrum(_measured(measured), dx_mm)
    nx = s.shape[-1]
    peak, margin = _peak_and_margin(s)
    k = min(peak, nx - peak) or 1  # the window's centre as a positive frequency
    return nx * dx_mm / (k + margin), nx * dx_mm / max(k - margin, 1)




@dataclass(frozen=True)
class SpectralTerm:
    """One target lap's cost as a weighted sum over half-spectrum bins k (for device paths).

    cost = weight * sum_j bin_weights[j] * (reference[j] - s[bins[j]])**2 with ``s`` the
    simulated half spectrum (mm * m); with ``log_floor`` set, both sides are
    ``log10(s**2 + log_floor)`` instead (``reference`` still holds the measured spectrum).
    """

    lap: int
    weight: float
    bins: np.ndarray
    reference: np.ndarray
    bin_weights: np.ndarray
    log_floor: float | None


@dataclass(frozen=True)
class Target:
    """One measured profile (nx,) in mm, the lap it was measured after, and a weight."""

    profile: np.ndarray
    lap: int
    weight: float = 1.0


class MultiTargetObjective:
    """Weighted sum of one objective over several measured laps.

    The measured spectra (and band bins) are computed once at construction;
    :meth:`cost` then transforms each lap's batch of simulated profiles in one FFT.
    ``band=None`` gives each target its own :func:`default_band`.
    """

    def __init__(self, targets: Sequence[Target], objective: str = "direct",
                 dx_mm: float = 1.0, band: Band | None = None,
                 planner: SpectrumPlanner | None = None) -> None:
        if not targets:
            raise InputError("targets: need at least one measured profile")
        for t in targets:
            if not (np.isfinite(t.weight) and t.weight > 0):
                raise InputError(f"targets: weight of lap {t.lap} must be positive, "
                                 f"got {t.weight}")
        self._kind = registered(objective)
        if band is not None and not self._kind.uses_band:
            raise FieldError("band", None, f"only applies to {ref('objective')} band or logpsd, "
                             f"not {objective!r}")
        self.objective = objective
        self.dx_mm = dx_mm
        self.planner = planner
        self.targets = tuple(targets)
        spectra = [amplitude_spectrum(_measured(t.profile), dx_mm, planner) for t in self.targets]
        self._bins = [_bins_for(self._kind, s, dx_mm, band) for s in spectra]
        self._halves = [s[: s.shape[0] // 2 + 1] for s in spectra]
        self._folds = [None if self._kind.uses_band else _fold_weights(s, self._kind.weighted) for s in spectra]

    @property
    def laps(self) -> tuple[int, ...]:
        """The laps the simulation must record, in target order."""
        return tuple(t.lap for t in self.targets)

    def spectral_terms(self) -> list[SpectralTerm]:
        """The cost of each target as bins, measured values and weights, in target order."""
        terms = []
        for target, h_meas, bins, fold in zip(self.targets, self._halves, self._bins, self._folds):
            if fold is not None:
                terms.append(SpectralTerm(target.lap, target.weight, np.arange(h_meas.shape[0]), h_meas, fold, None))
                continue
            reference = h_meas[bins]
            floor = _LOG_FLOOR * float(np.max(reference.astype(np.float64) ** 2)) if self.objective == "logpsd" else None
            terms.append(SpectralTerm(target.lap, target.weight, bins, reference, np.full(bins.size, 1.0 / bins.size),
                                      floor))
        return terms

    def cost(self, simulated_by_lap: Mapping[int, np.ndarray]) -> np.ndarray:
        """``sum_i weight_i * objective(target_i, simulated_by_lap[lap_i])``, shape (M,)."""
        total: np.ndarray | None = None
        for target, h_meas, bins, fold in zip(self.targets, self._halves, self._bins, self._folds):
            if target.lap not in simulated_by_lap:
                raise ValueError(f"simulated_by_lap: no profiles for target lap {target.lap}")
            sim = _checked(simulated_by_lap[target.lap], target.profile.shape[0])
            h_sim = half_spectrum(sim, self.dx_mm, self.planner, centre=True)
            if fold is None:
                part = self._kind.band_cost(h_meas, h_sim, bins)
            else:
                diff = h_sim - h_meas
                diff *= diff
                diff *= fold
                part = diff.sum(axis=-1)  # per-row pairwise sum: no dependence on M (a BLAS gemv has)
            part = target.weight * part
            total = part if total is None else total + part
        return total
