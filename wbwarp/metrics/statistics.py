"""Phase-insensitive summary statistics of height profiles, for the synthetic likelihood.

Above the ripple onset one run's profile is a random draw (:mod:`wbwarp.fit.replicas`):
where the crests sit after 75 laps is chaos, but how much power the ripples carry at each
wavelength, how long they are and how high, is not. The synthetic likelihood
(:mod:`wbwarp.fit.synthetic_likelihood`) compares those. Each statistic is a function of
the circular profile alone: a circular shift of the profile (moving the track's seam)
leaves it unchanged, to rounding. Every statistic is a logarithm, which brings replicas'
values closer to normal (the likelihood assumes they are) and makes ratios differences.

The statistics (names of :data:`STATISTICS`), of a profile z (nx,) in mm on a grid of
``dx_mm`` mm, with X = rfft(z - mean z):

- ``band_power``: log of the power (mm^2) in each octave band of wavelength: band j holds
  the bins k = 2^j .. 2^(j+1) - 1 (wavelengths nx dx / k), power 2 sum |X_k|^2 / nx^2 (its
  share of the profile's variance); bands from the track length down to the band whose
  short edge nx dx / 2^(j+1) is still >= ``shortest_band_mm`` (default
  :data:`SHORTEST_BAND_MM`): 4 bands on the 512-cell synthetic track, 7 on the 4450-cell
  lab track. One value per band.
- ``dominant_wavelength``: log of nx dx / k_c (mm), k_c the power-weighted mean bin of the
  strongest bin k* >= 1 and its two neighbours (a continuous refinement of the peak bin).
- ``rms``: log of the root-mean-square height (mm).
- ``amplitude``: log of the thesis's crest-to-trough amplitude (mm;
  :mod:`wbwarp.metrics.amplitude`: Butterworth low-pass of order 5 at 0.2 cycles/mm applied
  forward and backward, crests and troughs at least 200 mm apart), computed on the
  circular track so that it does not depend on where the seam is: the zero-phase filter is
  applied in the Fourier domain (gain |H|^2, filtfilt's away from the ends), and crests are
  found on the filtered profile rotated to start at its lowest point (troughs: at its
  highest), so that no crest is lost at an end. On a profile without a seam effect it is the
  thesis's value.

:data:`DEFAULT_STATISTICS` is all four (10 values per lap on the lab track, 7 on the
synthetic one).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, find_peaks, freqz

from ..defaults import SHORTEST_BAND_MM, STATISTICS
from ..errors import FieldError, InputError
from .amplitude import CUTOFF_MM, FILTER_ORDER, MIN_SPACING_MM

DEFAULT_STATISTICS = STATISTICS
"""The default set: every implemented statistic (:data:`wbwarp.defaults.STATISTICS`, in the
order their values are laid out)."""


def check_statistics(names: Sequence[str]) -> tuple[str, ...]:
    """``("rms", "band_power")`` -> ("band_power", "rms"): one or more of :data:`STATISTICS`, none twice,
    in :data:`STATISTICS` order."""
    shown = ",".join(names)
    unknown = [n for n in names if n not in STATISTICS]
    if unknown or not names:
        raise FieldError("statistics", shown, f"choose one or more of {', '.join(STATISTICS)}"
                         + (f" (unknown: {', '.join(unknown)})" if unknown else ""))
    if len(set(names)) != len(names):
        raise FieldError("statistics", shown, "a statistic is named twice")
    return tuple(n for n in STATISTICS if n in names)


def octave_bands(nx: int, dx_mm: float = 1.0, shortest_mm: float = SHORTEST_BAND_MM) -> list[tuple[int, int]]:
    """Bins [k_lo, k_hi) of each octave band j (k = 2^j .. 2^(j+1) - 1, at most nx // 2) whose
    short edge nx dx / 2^(j+1) is >= ``shortest_mm``."""
    bands = []
    j = 0
    while 2 ** j <= nx // 2 and nx * dx_mm / 2 ** (j + 1) >= shortest_mm:
        bands.append((2 ** j, min(2 ** (j + 1), nx // 2 + 1)))
        j += 1
    return bands


def periodic_lowpass(z: np.ndarray, dx_mm: float = 1.0, cutoff_mm: float = CUTOFF_MM) -> np.ndarray:
    """Zero-phase order-5 Butterworth low-pass (cutoff wavelength ``cutoff_mm``) of circular
    profiles (..., nx): each bin times |H|^2, the gain of filtfilt."""
    nx = z.shape[-1]
    return np.fft.irfft(np.fft.rfft(z, axis=-1) * _lowpass_gain(nx, dx_mm, cutoff_mm), n=nx, axis=-1)


@functools.lru_cache(maxsize=16)
def _lowpass_gain(nx: int, dx_mm: float, cutoff_mm: float) -> np.ndarray:
    """|H|^2 of the order-5 Butterworth low-pass at the nx // 2 + 1 bins of an nx-point profile."""
    b, a = butter(FILTER_ORDER, 2.0 * dx_mm / cutoff_mm, btype="low")
    _, h = freqz(b, a, worN=2 * np.pi * np.arange(nx // 2 + 1) / nx)
    gain = np.abs(h) ** 2
    gain.flags.writeable = False
    return gain


def _mean_peaks(row: np.ndarray, distance: int) -> float:
    """Mean height of the crests of circular ``row``, found with it rotated to start at its lowest point."""
    rotated = np.roll(row, -np.argmin(row))
    crests, _ = find_peaks(rotated, distance=distance)
    return float(rotated[crests].mean()) if crests.size else float("nan")


def periodic_crest_to_trough(z: np.ndarray, dx_mm: float = 1.0, cutoff_mm: float = CUTOFF_MM,
                             min_spacing_mm: float = MIN_SPACING_MM) -> np.ndarray:
    """Crest-to-trough amplitude (mm) of circular profiles (..., nx): shape (...); NaN without a crest."""
    smooth = periodic_lowpass(np.asarray(z, dtype=np.float64), dx_mm, cutoff_mm)
    distance = max(1, round(min_spacing_mm / dx_mm))
    rows = smooth.reshape(-1, smooth.shape[-1])
    out = np.array([_mean_peaks(r, distance) + _mean_peaks(-r, distance) for r in rows])
    return out.reshape(smooth.shape[:-1])


@dataclass(frozen=True)
class SummaryStatistics:
    """The statistics ``names`` (of :data:`STATISTICS`) of profiles on a grid of ``dx_mm`` mm.

    ``shortest_band_mm``: short edge (mm) of the shortest octave band of ``band_power``.
    """

    names: tuple[str, ...] = DEFAULT_STATISTICS
    dx_mm: float = 1.0
    shortest_band_mm: float = SHORTEST_BAND_MM

    def __post_init__(self) -> None:
        check_statistics(self.names)
        if not (np.isfinite(self.dx_mm) and self.dx_mm > 0):
            raise FieldError("dx_mm", self.dx_mm, "must be a positive number of mm")
        if not (np.isfinite(self.shortest_band_mm) and self.shortest_band_mm > 0):
            raise FieldError("shortest_band_mm", self.shortest_band_mm, "must be a positive number of mm")

    def labels(self, nx: int) -> list[str]:
        """One name per value, in the layout of :meth:`__call__` (e.g. ``log_power_256-128mm``)."""
        out = []
        for name in self.names:
            if name == "band_power":
                out += [f"log_power_{nx * self.dx_mm / lo:.4g}-{nx * self.dx_mm / hi:.4g}mm"
                        for lo, hi in self._bands(nx)]
            else:
                out.append(f"log_{name}")
        return out

    def _bands(self, nx: int) -> list[tuple[int, int]]:
        bands = octave_bands(nx, self.dx_mm, self.shortest_band_mm)
        if not bands:
            raise FieldError("shortest_band_mm", f"{self.shortest_band_mm:g}", f"no octave band of a track of "
                             f"{nx * self.dx_mm:g} mm reaches it (at most half the track length)")
        return bands

    def size(self, nx: int) -> int:
        """Values per profile."""
        return len(self.labels(nx))

    def __call__(self, z: np.ndarray) -> np.ndarray:
        """Statistics (..., d) of profiles (..., nx) in mm; -inf where a power is 0, NaN where no crest."""
        z = np.asarray(z, dtype=np.float64)
        if z.ndim < 1 or z.shape[-1] < 4:
            raise InputError(f"z: expected profiles (..., nx) with nx >= 4, got shape {z.shape}")
        nx = z.shape[-1]
        centred = z - z.mean(axis=-1, keepdims=True)
        power = np.abs(np.fft.rfft(centred, axis=-1)) ** 2 * (2.0 / nx ** 2)
        parts = []
        with np.errstate(divide="ignore", invalid="ignore"):
            for name in self.names:
                if name == "band_power":
                    parts += [np.log(power[..., lo:hi].sum(axis=-1)) for lo, hi in self._bands(nx)]
                elif name == "dominant_wavelength":
                    parts.append(np.log(nx * self.dx_mm / _peak_bin(power[..., 1:nx // 2 + 1])))
                elif name == "rms":
                    parts.append(0.5 * np.log(np.mean(centred ** 2, axis=-1)))
                else:
                    parts.append(np.log(periodic_crest_to_trough(centred, self.dx_mm)))
        return np.stack(parts, axis=-1)


def _peak_bin(power: np.ndarray) -> np.ndarray:
    """Power-weighted mean bin (1-based) of the strongest bin and its neighbours, of power (..., n) over bins 1..n."""
    n = power.shape[-1]
    k = np.argmax(power, axis=-1)[..., None]
    window = np.clip(k + np.arange(-1, 2), 0, n - 1)
    w = np.take_along_axis(power, window, axis=-1)
    w = np.where(np.diff(np.concatenate([window[..., :1] - 1, window], axis=-1), axis=-1) > 0, w, 0.0)
    return (w * (window + 1)).sum(axis=-1) / w.sum(axis=-1)


def statistics_of(profiles: dict[int, np.ndarray], laps: Sequence[int], statistics: SummaryStatistics) -> np.ndarray:
    """The statistics of every target lap, concatenated: profiles {lap: (..., nx)} -> (..., d * laps)."""
    return np.concatenate([statistics(profiles[lap]) for lap in laps], axis=-1)
