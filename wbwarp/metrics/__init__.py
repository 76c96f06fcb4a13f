"""Profile metrics: spectra (pyFFTW), fitting objectives and ripple amplitude."""

from wbwarp.metrics.amplitude import crest_to_trough
from wbwarp.metrics.objectives import (
    OBJECTIVES,
    MultiTargetObjective,
    Target,
    default_band,
)
from wbwarp.metrics.spectra import (
    PLANNER,
    SpectrumPlanner,
    amplitude_spectrum,
    dominant_wavelength,
    one_sided,
    peak_to_peak,
    rms,
    wavelengths_mm,
)

__all__ = [
    "OBJECTIVES",
    "PLANNER",
    "MultiTargetObjective",
    "SpectrumPlanner",
    "Target",
    "amplitude_spectrum",
    "crest_to_trough",
    "default_band",
    "dominant_wavelength",
    "one_sided",
    "peak_to_peak",
    "rms",
    "wavelengths_mm",
]
