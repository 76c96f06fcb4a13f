"""Crest-to-trough ripple amplitude, as the thesis code computes it, with its presets.

Definition (``CellBedform.obtain_average_amplitude`` in
``washboad_fft_comparison/fft_comparison_cellbedform.py`` of the thesis repository
pabseb22/washBoardAnalsys, run with ``low_pass=0.2`` and ``min_distance=200`` for every
speed in ``main_fft_comparison.py``), on a profile sampled every ``dx_mm``:

1. Low-pass: Butterworth of order 5 with cutoff frequency 0.2 cycles per mm (a
   wavelength of 5 mm on the thesis's 1 mm grid), applied forward and backward
   (``scipy.signal.filtfilt``, zero phase, its default odd extension at the two ends;
   the track is periodic but the thesis filters it as an open signal, and so do we).
2. Crests: ``scipy.signal.find_peaks`` of the filtered profile with
   ``distance = 200`` samples (200 mm); troughs: the same on its negative.
3. Amplitude = mean crest height - mean trough height (mm), i.e. mean crest height
   plus mean trough depth about the profile's mean. A profile without a crest or
   without a trough has no amplitude (NaN here; the thesis skips it).

The thesis's field scripts (``ProcessDataPabloMedicionesWashboardCampo/*/
AverageAmplitudD1D2.py``) use the same crest/trough averaging without the filter.

Consequences worth knowing:

- A sine ``A sin(2 pi x / lambda)`` with lambda well above the cutoff gives 2 A.
- A crest is any local maximum of the filtered profile with no higher one within the
  spacing. For ripples longer than twice the spacing (400 mm by default), the trough
  region between two crests lies farther than the spacing from both, so a bump there
  counts as a crest (and a bump on a crest as a trough), which lowers the amplitude.
  On the measured 2.08 and 2.61 m/s lap-80 profiles (dominant wavelengths 494 and
  742 mm) this makes the amplitude 35 % and 42 % smaller than a 300 mm spacing does.
- The ends of the profile (the seam of the circular track) are filtered as open
  ends: where roughness that the filter removes leaves the end sample off the local
  mean, the odd extension makes a spurious crest or trough near the seam.
- On a profile without ripples the amplitude measures roughness bumps at least
  200 mm apart (about 2 mm on the measured sub-critical lap-80 profiles).

The thesis used several settings: :data:`PRESETS` names them, and
:func:`growth_table_metric` gives the one its published growth table
(``amplitude_growth.csv``) used for each speed (a 0.02 cycles/mm cutoff at 0.78 m/s,
0.2 elsewhere). The same metric applies to measured and simulated profiles alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, filtfilt, find_peaks

from wbwarp.errors import InputError

CUTOFF_MM = 5.0
"""Low-pass cutoff wavelength (mm): the thesis's 0.2 cycles per mm."""

MIN_SPACING_MM = 200.0
"""Minimum distance between two crests (or two troughs), mm: the thesis's 200 cells."""

FILTER_ORDER = 5
"""Order of the Butterworth low-pass (applied twice by filtfilt)."""


@dataclass(frozen=True)
class AmplitudeMetric:
    """The crest-to-trough settings: low-pass cutoff (cycles/mm) and crest spacing (mm)."""

    cutoff_cycles_per_mm: float = 1.0 / CUTOFF_MM
    min_spacing_mm: float = MIN_SPACING_MM

    def __call__(self, z: np.ndarray, dx_mm: float = 1.0) -> np.ndarray | float:
        """:func:`crest_to_trough` of ``z`` (mm) with these settings."""
        if not (np.isfinite(self.cutoff_cycles_per_mm) and self.cutoff_cycles_per_mm > 0):
            raise InputError(f"cutoff: must be a positive frequency in cycles/mm, got {self.cutoff_cycles_per_mm}")
        return crest_to_trough(z, dx_mm, 1.0 / self.cutoff_cycles_per_mm, self.min_spacing_mm)


PRESETS: dict[str, AmplitudeMetric] = {
    "thesis": AmplitudeMetric(0.2, 200.0),
    "thesis-0.78ms": AmplitudeMetric(0.02, 200.0),
}
"""Named settings: ``thesis`` (0.2 cycles/mm, 200 mm; every speed of the thesis's
comparison scripts and of its growth table except 0.78 m/s), ``thesis-0.78ms`` (0.02
cycles/mm, the growth table's 0.78 m/s column)."""


def growth_table_metric(speed: str) -> AmplitudeMetric:
    """The settings the thesis's growth table used for ``speed`` (``"0.78ms"``, ``"2.08ms"``)."""
    return PRESETS["thesis-0.78ms" if speed == "0.78ms" else "thesis"]


def _row_amplitude(smooth: np.ndarray, distance: int) -> float:
    crests, _ = find_peaks(smooth, distance=distance)
    troughs, _ = find_peaks(-smooth, distance=distance)
    if crests.size == 0 or troughs.size == 0:
        return float("nan")
    return float(smooth[crests].mean() - smooth[troughs].mean())


def crest_to_trough(z: np.ndarray, dx_mm: float = 1.0, cutoff_mm: float = CUTOFF_MM,
                    min_spacing_mm: float = MIN_SPACING_MM) -> np.ndarray | float:
    """Mean crest height minus mean trough height (mm) of each profile (row).

    ``z``: heights (mm), shape (nx,) or (M, nx), sampled every ``dx_mm`` mm.
    ``cutoff_mm``: wavelength (mm) of the low-pass cutoff, above ``2 * dx_mm``.
    ``min_spacing_mm``: least distance (mm) between crests and between troughs.
    Returns a float for one profile, shape (M,) for a batch; NaN where a filtered
    profile has no interior crest or no trough.
    """
    arr = np.asarray(z, dtype=np.float64)
    if arr.ndim not in (1, 2):
        raise InputError(f"z: expected shape (nx,) or (M, nx), got {arr.shape}")
    if not (np.isfinite(dx_mm) and dx_mm > 0):
        raise InputError(f"dx_mm: grid spacing must be a positive number of mm, got {dx_mm}")
    if not (np.isfinite(cutoff_mm) and cutoff_mm > 2 * dx_mm):
        raise InputError(f"cutoff_mm: must exceed the Nyquist wavelength 2*dx_mm = "
                         f"{2 * dx_mm:g} mm, got {cutoff_mm}")
    if not (np.isfinite(min_spacing_mm) and min_spacing_mm > 0):
        raise InputError(f"min_spacing_mm: must be a positive number of mm, got {min_spacing_mm}")
    b, a = butter(FILTER_ORDER, 2.0 * dx_mm / cutoff_mm, btype="low")
    padlen = 3 * max(len(a), len(b))
    if arr.shape[-1] <= padlen:
        raise InputError(f"z: need more than {padlen} points per profile, got {arr.shape[-1]}")
    smooth = filtfilt(b, a, arr, axis=-1)
    distance = max(1, int(round(min_spacing_mm / dx_mm)))
    if arr.ndim == 1:
        return _row_amplitude(smooth, distance)
    return np.array([_row_amplitude(row, distance) for row in smooth])
