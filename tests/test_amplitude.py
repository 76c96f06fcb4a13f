"""Crest-to-trough amplitude: synthetic profiles and the measured growth table."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import butter, filtfilt, find_peaks

from wbwarp.errors import InputError
from wbwarp.metrics.amplitude import CUTOFF_MM, MIN_SPACING_MM, crest_to_trough
from wbwarp.profiles import load_profile

NX = 4450
SUBCRITICAL = ["0.78ms", "1.03ms"]
WASHBOARD = ["1.29ms", "1.55ms", "2.08ms", "2.61ms", "3.15ms"]


def _sine(amp_mm: float, wavelength_mm: float, nx: int = NX, dx_mm: float = 1.0,
          phase: float = 0.7) -> np.ndarray:
    x = np.arange(nx) * dx_mm
    return amp_mm * np.sin(2 * np.pi * x / wavelength_mm + phase)


def _thesis_amplitude(z: np.ndarray) -> float:
    """The thesis code's steps on the 1 mm grid (low_pass=0.2, min_distance=200)."""
    b, a = butter(5, 0.2 / (0.5 * 1.0), btype="low", analog=False)
    smooth = filtfilt(b, a, z)
    crests = smooth[find_peaks(smooth, distance=200)[0]]
    troughs = smooth[find_peaks(-smooth, distance=200)[0]]
    return float(np.mean(crests) - np.mean(troughs))


def test_defaults_are_the_thesis_settings() -> None:
    assert CUTOFF_MM == 5.0 and MIN_SPACING_MM == 200.0


@pytest.mark.parametrize("amp_mm", [0.5, 3.0, 12.0])
@pytest.mark.parametrize("wavelength_mm", [250.0, 445.0, 890.0, 1000.0])
def test_sine_gives_twice_its_amplitude(amp_mm: float, wavelength_mm: float) -> None:
    value = crest_to_trough(_sine(amp_mm, wavelength_mm))
    assert isinstance(value, float)
    assert value == pytest.approx(2 * amp_mm, rel=1e-3)


def test_roughness_below_the_cutoff_is_filtered_out() -> None:
    # 4451 points: the 2.5 mm roughness is zero at both ends (see the seam note below)
    rough = _sine(4.0, 445.0, nx=4451) + _sine(1.5, 2.5, nx=4451, phase=0.0)
    assert np.ptp(rough) > 10.5
    assert crest_to_trough(rough) == pytest.approx(8.0, rel=1e-3)


def test_roughness_at_the_seam_can_add_a_spurious_extremum() -> None:
    """The thesis filters the circular track as an open signal: on 4450 points the
    removed roughness ends at -0.9 mm, and the odd extension at that end leaves a
    spurious crest in the last ripple."""
    rough = _sine(4.0, 445.0) + _sine(1.5, 2.5, phase=0.0)
    assert crest_to_trough(rough) == pytest.approx(7.875, abs=0.01)


def test_spacing_keeps_one_crest_per_ripple_shorter_than_twice_the_spacing() -> None:
    bumpy = _sine(4.0, 300.0) + _sine(0.5, 300.0 / 7, phase=0.0)
    thesis = crest_to_trough(bumpy)
    assert 8.0 <= thesis <= 9.0
    assert crest_to_trough(bumpy, min_spacing_mm=10.0) < thesis - 2.0


def test_bumps_in_the_troughs_of_longer_ripples_count_as_crests() -> None:
    """Ripples of 445 mm leave 45 mm around each trough farther than 200 mm from both
    neighbouring crests, so a bump there is taken as a crest."""
    bumpy = _sine(4.0, 445.0) + _sine(0.5, 445.0 / 7, phase=0.0)
    assert crest_to_trough(bumpy) < 7.6
    assert crest_to_trough(bumpy, min_spacing_mm=300.0) == pytest.approx(8.78, abs=0.02)


def test_grid_spacing_is_in_mm() -> None:
    coarse = crest_to_trough(_sine(3.0, 400.0))
    fine = crest_to_trough(_sine(3.0, 400.0, nx=2 * NX, dx_mm=0.5), dx_mm=0.5)
    assert fine == pytest.approx(coarse, rel=1e-3)


def test_matches_the_thesis_steps_on_random_profiles() -> None:
    rng = np.random.default_rng(3)
    z = np.cumsum(rng.normal(size=(4, NX)), axis=1) + 3 * _sine(1.0, 300.0)
    expected = [_thesis_amplitude(row) for row in z]
    np.testing.assert_allclose(crest_to_trough(z), expected, rtol=1e-12)


def test_batch_equals_rows() -> None:
    z = np.stack([_sine(a, w) for a, w in ((1.0, 300.0), (5.0, 445.0), (2.0, 700.0))])
    batch = crest_to_trough(z)
    assert batch.shape == (3,)
    np.testing.assert_allclose(batch, [crest_to_trough(row) for row in z], rtol=0)
    np.testing.assert_allclose(batch, [2.0, 10.0, 4.0], rtol=1e-3)


def test_flat_profile_has_no_amplitude() -> None:
    assert np.isnan(crest_to_trough(np.zeros(NX)))


@pytest.mark.parametrize("kwargs, name", [
    ({"cutoff_mm": 2.0}, "cutoff_mm"),
    ({"cutoff_mm": float("nan")}, "cutoff_mm"),
    ({"min_spacing_mm": 0.0}, "min_spacing_mm"),
    ({"dx_mm": -1.0}, "dx_mm"),
])
def test_bad_settings_name_the_parameter(kwargs: dict[str, float], name: str) -> None:
    with pytest.raises(InputError, match=f"^{name}: "):
        crest_to_trough(np.zeros(NX), **kwargs)


@pytest.mark.parametrize("bad", [np.zeros(10), np.zeros((2, 2, 100))])
def test_bad_profiles_are_input_errors(bad: np.ndarray) -> None:
    with pytest.raises(InputError, match="^z: "):
        crest_to_trough(bad)


# --- the measured growth table -----------------------------------------------------------


def _table(lab_dir: Path) -> dict[int, dict[str, float]]:
    with open(lab_dir / "amplitude_growth.csv", newline="") as f:
        return {int(row.pop("lap")): {k: float(v) for k, v in row.items()}
                for row in csv.DictReader(f)}


def _measured(path: Path) -> np.ndarray:
    return load_profile(path, NX, 1.0)


def test_lap80_profiles_agree_with_the_growth_table(lab_dir: Path) -> None:
    """The metric on the measured lap-80 profiles against the table's lap-80 row.

    Found (mm, metric / table): 0.78 m/s 2.00 / 1.08, 1.03 m/s 2.80 / 1.12,
    1.29 m/s 13.8 / 11.0, 1.55 m/s 15.2 / 17.8, 2.08 m/s 12.8 / 17.6,
    2.61 m/s 8.8 / 14.1, 3.15 m/s 6.0 / 7.1.

    What holds, and is asserted:
    - the critical-speed onset: every sub-critical speed stays below 3 mm and every
      washboard speed exceeds 5 mm, as in the table (below 1.2 mm, above 7 mm);
    - at washboard speeds the metric is within 40 % of the table (ratios 0.62-1.25).

    What does not hold, and why no tighter tolerance is honest: the ordering among
    washboard speeds differs (table 1.55 > 2.08 > 2.61 > 1.29 > 3.15, metric
    1.55 > 1.29 > 2.08 > 2.61 > 3.15). No amplitude measure of these single profiles
    can follow the table there: the 2.61 m/s profile has a larger rms (8.1 mm) and
    peak-to-peak (42 mm) than the 2.08 m/s one (5.8, 33 mm), yet the table puts it
    lower, so the table was not computed from these files by this rule. The 200 mm
    spacing also counts shoulders of the long 2.08-2.61 m/s ripples as crests (lower
    values there), and below the critical speed the metric reads roughness bumps
    (about 2 mm) where the table reads about 1 mm.
    """
    row = _table(lab_dir)[80]
    found = {s: crest_to_trough(_measured(lab_dir / s / "lap80.txt")) for s in row}
    assert max(found[s] for s in SUBCRITICAL) < 3.0
    assert min(found[s] for s in WASHBOARD) > 5.0
    assert max(row[s] for s in SUBCRITICAL) < 1.2 and min(row[s] for s in WASHBOARD) > 7.0
    for speed in WASHBOARD:
        assert found[speed] == pytest.approx(row[speed], rel=0.4), speed


@pytest.mark.parametrize("speed", ["1.29ms", "2.08ms"])
def test_growth_over_laps_follows_the_table(lab_dir: Path, speed: str) -> None:
    """Above the critical speed the amplitude grows with every recorded lap, as in the
    table, and by more than 4x from lap 5 to lap 80 (metric 7.9x and 5.3x, table 3.9x
    and 4.4x)."""
    table = _table(lab_dir)
    laps = [5, 10, 20, 40, 80]
    found = [crest_to_trough(_measured(lab_dir / speed / "laps" / f"lap{n:02d}.txt"))
             for n in laps]
    assert np.all(np.diff(found) > 0) and np.all(np.diff([table[n][speed] for n in laps]) > 0)
    assert found[-1] / found[0] > 4.0 and table[80][speed] / table[5][speed] > 3.5


def test_no_growth_below_the_critical_speed(lab_dir: Path) -> None:
    """At 0.78 m/s the table stays near 1.1 mm; the metric stays at roughness level
    (1.6-2.1 mm) at every recorded lap."""
    found = [crest_to_trough(_measured(lab_dir / "0.78ms" / "laps" / f"lap{n:02d}.txt"))
             for n in (5, 10, 20, 40, 80)]
    assert max(found) < 2.5
