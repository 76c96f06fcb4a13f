"""Amplitude development per lap (from cut rows only) and the measured growth table.

The metric itself (sines, the thesis's steps, the measured lap-80 profiles against the
table) is tested in test_amplitude.py; here: the development function, the table loader
and the lab-file finders.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from wbwarp import ModelParams, Simulation, surfaces
from wbwarp.errors import InputError
from wbwarp.metrics.amplitude import crest_to_trough
from wbwarp.metrics.spectra import rms
from wbwarp.profiles import lap_files_beside, load_profile
from wbwarp.studies.amplitude_growth import (
    amplitude_development,
    find_growth_table,
    load_growth_table,
    measured_development,
    speed_of,
)

SPEEDS = ("0.78ms", "1.03ms", "1.29ms", "1.55ms", "2.08ms", "2.61ms", "3.15ms")


def _sim(members: int = 3) -> Simulation:
    h0 = surfaces.random(nx=600, ny=3, amplitude_mm=1.0, seed=2)
    params = ModelParams.broadcast(members, L0=np.linspace(20, 60, members), b=np.linspace(3, 8, members))
    return Simulation(h0, params, device="cpu")


def test_development_equals_the_metric_of_each_lap() -> None:
    dev = amplitude_development(_sim(), 12, row=1)
    ref = _sim()
    assert dev.amplitude_mm.shape == dev.rms_mm.shape == (12, 3)
    np.testing.assert_array_equal(dev.steps, np.arange(1, 13))
    for i in range(12):
        ref.run(1)
        cut = ref.heights()[:, 1, :].astype(np.float64)
        np.testing.assert_array_equal(dev.amplitude_mm[i], crest_to_trough(cut))
        np.testing.assert_array_equal(dev.rms_mm[i], rms(cut))
    assert np.all(dev.amplitude_mm[-1] > dev.amplitude_mm[0])


def test_development_copies_only_the_cut_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    sim = _sim()
    read = sim._read_rows
    copied: list[int] = []

    def spy(row0: int, rows: int) -> np.ndarray:
        copied.append(rows)
        return read(row0, rows)

    monkeypatch.setattr(sim, "_read_rows", spy)
    monkeypatch.setattr(sim, "heights", lambda: pytest.fail("the whole field was copied"))
    amplitude_development(sim, 5)
    assert copied == [1] * 5


def test_development_continues_from_the_current_step() -> None:
    sim = _sim(1)
    sim.run(4)
    dev = amplitude_development(sim, 3)
    np.testing.assert_array_equal(dev.steps, [5, 6, 7])
    assert amplitude_development(sim, 0).amplitude_mm.shape == (0, 1)
    with pytest.raises(InputError, match="laps -1"):
        amplitude_development(sim, -1)


def test_growth_table_loader(lab_dir: Path) -> None:
    table = load_growth_table(lab_dir / "amplitude_growth.csv")
    assert table.speeds == SPEEDS
    np.testing.assert_array_equal(table.laps, np.arange(1, 151))
    assert table.amplitude_mm.shape == (150, 7)
    with open(lab_dir / "amplitude_growth.csv", newline="") as f:
        row80 = next(r for r in csv.DictReader(f) if r["lap"] == "80")
    for speed in SPEEDS:
        assert table.column(speed)[79] == float(row80[speed])
    with pytest.raises(InputError, match="no column '9.99ms'"):
        table.column("9.99ms")


@pytest.mark.parametrize("text, message", [
    ("speed,1ms\n1,2\n", ":1: expected a header"),
    ("lap,1ms,2ms\n1,2\n", ":2: expected 3 fields"),
    ("lap,1ms\n1,2\nx,3\n", ":3: expected a lap number"),
    ("lap,1ms\n", "no data rows"),
])
def test_growth_table_errors_name_the_line(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "amplitude_growth.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        load_growth_table(path)


def test_lab_files_are_found(lab_dir: Path) -> None:
    initial = lab_dir / "2.08ms" / "lap05.txt"
    assert speed_of(initial) == "2.08ms" and speed_of("/tmp/x/lap05.txt") is None
    assert find_growth_table(initial) == lab_dir / "amplitude_growth.csv"
    beside = lap_files_beside(initial)
    assert beside[80] == lab_dir / "2.08ms" / "lap80.txt"
    assert beside[20] == lab_dir / "2.08ms" / "laps" / "lap20.txt"
    assert beside.get(21) is None
    laps, amp = measured_development(initial, list(range(5, 81)), 4450)
    np.testing.assert_array_equal(laps, [5, 10, 20, 40, 80])
    assert amp[-1] == crest_to_trough(load_profile(lab_dir / "2.08ms" / "lap80.txt", 4450))


def test_thesis_parameters_grow_like_the_table(lab_dir: Path) -> None:
    """The thesis's 2.08 m/s fit, run from the measured lap-5 profile: the amplitude grows
    with the laps as the table's does (found: 2.5 mm at lap 6 to 10.6 mm at lap 80; table
    2.7 to 17.6 mm), and ends within a factor two of the table."""
    h0 = surfaces.extrude(load_profile(lab_dir / "2.08ms" / "lap05.txt", 4450), 1)
    sim = Simulation(h0, ModelParams.broadcast(1), device="cpu")
    dev = amplitude_development(sim, 75)
    model = dev.amplitude_mm[:, 0]
    table = load_growth_table(lab_dir / "amplitude_growth.csv").column("2.08ms")
    assert model[-1] > 3 * model[0]
    assert np.mean(model[-10:]) > np.mean(model[:10]) * 2.5
    assert 0.5 < model[-1] / table[79] < 2.0
