"""Re-simulating one recorded run for its report: the amplitude of every lap and chosen cut profiles."""

from __future__ import annotations

import numpy as np

from ..metrics.amplitude import crest_to_trough
from ..params import PARAM_NAMES, ModelOptions, ModelParams
from ..simulation import Simulation
from ..studies.amplitude_growth import amplitude_development

RERUN_MAX_UPDATES = 2e9
"""Largest re-simulation (cells x laps) the report runs for the amplitude of every lap."""


def rerun(h0: np.ndarray, params: dict[str, float], options: dict[str, str], device: str, steps: int, row: int,
          dx_mm: float, keep: set[int]) -> tuple[np.ndarray, np.ndarray, dict[int, np.ndarray]]:
    """Run one member from ``h0`` (ny, nx): steps 0..steps, amplitude (mm) at each, cut profiles at ``keep`` steps."""
    sim = Simulation(h0, ModelParams.broadcast(1, **{k: params[k] for k in PARAM_NAMES if k in params}),
                     ModelOptions(**options), device=device)
    amplitude = [float(crest_to_trough(h0[row], dx_mm))]
    kept: dict[int, np.ndarray] = {}
    for mark in sorted({s for s in keep if 0 < s <= steps} | {steps}):
        amplitude.extend(amplitude_development(sim, mark - sim.step, row, dx_mm).amplitude_mm[:, 0])
        kept[mark] = sim.profiles(row)[0].astype(np.float64)
    return np.arange(steps + 1), np.array(amplitude), kept
