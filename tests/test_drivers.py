"""The library drivers of the commands, driven from Python with values (no argparse)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbwarp import surfaces
from wbwarp.errors import FieldError
from wbwarp.params import ModelOptions, ModelParams
from wbwarp.studies.simulate import SimulateSetup, run_simulation

PARAMS = ModelParams.broadcast(1, L0=20.0, b=4.0, D=1.2, Q=0.2)


@pytest.mark.parametrize("field, value", [("steps", -1), ("save_every", 0), ("fields_every", 0), ("cut_row", 2)])
def test_simulate_setup_names_the_field_it_refuses(field: str, value: int, tmp_path: Path) -> None:
    h0 = surfaces.flat(64, 2, noise_mm=0.1, seed=0)
    extra = {"fields": tmp_path / "f.zarr"} if field.startswith("fields") else {}
    with pytest.raises(FieldError) as caught:
        SimulateSetup(h0, PARAMS, **extra, **{field: value})
    assert caught.value.field == field and caught.value.value == value


def test_a_simulation_from_python_writes_its_outputs_and_equals_two_halves(tmp_path: Path) -> None:
    h0 = surfaces.random(96, 2, amplitude_mm=1.0, seed=3)
    for name in ("whole", "a", "b"):
        (tmp_path / name).mkdir()
    whole = run_simulation(SimulateSetup(h0, PARAMS, ModelOptions(), steps=24, save_every=8, device="cpu"),
                           tmp_path / "whole")
    assert sorted(p.name for p in (tmp_path / "whole").iterdir()) == ["final.npy", "initial.npy", "profiles.csv"]
    assert sorted(whole.profiles) == [0, 8, 16, 24] and not whole.interrupted
    np.testing.assert_array_equal(np.load(tmp_path / "whole" / "final.npy"), whole.final)
    half = run_simulation(SimulateSetup(h0, PARAMS, steps=12, device="cpu"), tmp_path / "a")
    rest = run_simulation(SimulateSetup(half.final, PARAMS, steps=12, start_lap=12, device="cpu"), tmp_path / "b")
    np.testing.assert_array_equal(rest.final, whole.final)
    record = rest.record()
    assert record.steps_done == 12 and record.start_lap == 12 and record.saved_steps == sorted(rest.profiles)
