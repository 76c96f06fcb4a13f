"""The thesis's simulated growth table, reproduced from its per-speed parameters."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbwarp.fit.thesis import GROWTH_TABLE_PARAMS
from wbwarp.metrics.amplitude import PRESETS, growth_table_metric
from wbwarp.params import ModelOptions, ModelParams
from wbwarp.profiles import load_profile
from wbwarp.simulation import Simulation
from wbwarp.studies.amplitude_growth import load_growth_table


@pytest.mark.slow
def test_all_1050_values_of_the_growth_table(lab_dir: Path) -> None:
    """Row n is the amplitude after model step n (lap 5 + n) of the cellbedform scheme in
    float64 from each speed's lap-5 surface, with the README's parameters and cutoffs."""
    table = load_growth_table(lab_dir / "amplitude_growth.csv")
    speeds = list(GROWTH_TABLE_PARAMS)
    assert list(table.speeds) == speeds and table.laps.tolist() == list(range(1, 151))
    h0 = np.stack([load_profile(lab_dir / s / "lap05.txt", 4450)[None] for s in speeds])
    params = ModelParams.broadcast(len(speeds), L0=[GROWTH_TABLE_PARAMS[s]["L0"] for s in speeds],
                                   b=[GROWTH_TABLE_PARAMS[s]["b"] for s in speeds])
    sim = Simulation(h0, params, ModelOptions(scheme="cellbedform", dtype="float64"), device="cpu")
    got = np.empty((150, len(speeds)))
    for n in range(150):
        sim.run(1)
        cut = sim.profiles(0)
        got[n] = [growth_table_metric(s)(cut[k]) for k, s in enumerate(speeds)]
    np.testing.assert_allclose(got, table.amplitude_mm, rtol=0, atol=1e-6)
    assert np.all(table.model_laps == 5 + table.laps)


def test_presets_are_the_thesis_settings() -> None:
    assert PRESETS["thesis"].cutoff_cycles_per_mm == 0.2 and PRESETS["thesis"].min_spacing_mm == 200
    assert growth_table_metric("0.78ms").cutoff_cycles_per_mm == 0.02
    assert growth_table_metric("2.08ms") == PRESETS["thesis"]
    x = np.arange(4450.0)
    assert PRESETS["thesis"](1.5 * np.sin(2 * np.pi * x / 445.0)) == pytest.approx(3.0, rel=1e-3)
