"""Amplitude spectra with reused pyFFTW plans, checked against numpy.fft."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from wbwarp.errors import InputError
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

SHAPES = [(4450,), (3, 4450), (1, 64), (5, 65), (2, 7), (4, 2)]


def _numpy_spectrum(z: np.ndarray, dx_mm: float) -> np.ndarray:
    return np.abs(np.fft.fft(np.asarray(z, dtype=np.float64), axis=-1)) * dx_mm / 1000


def _sine(nx: int, wavelength_mm: float, amp_mm: float, dx_mm: float = 1.0,
          phase: float = 0.3) -> np.ndarray:
    x = np.arange(nx) * dx_mm
    return amp_mm * np.sin(2 * np.pi * x / wavelength_mm + phase)


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("dx_mm", [1.0, 0.4])
def test_float64_matches_numpy_fft(shape: tuple[int, ...], dx_mm: float) -> None:
    z = np.random.default_rng(1).normal(size=shape) * 5 + 2
    s = amplitude_spectrum(z, dx_mm, SpectrumPlanner())
    ref = _numpy_spectrum(z, dx_mm)
    assert s.shape == z.shape and s.dtype == np.float64
    np.testing.assert_allclose(s, ref, rtol=1e-12, atol=1e-12 * ref.max())


@pytest.mark.parametrize("shape", SHAPES)
def test_float32_matches_numpy_fft(shape: tuple[int, ...]) -> None:
    z = np.random.default_rng(2).normal(size=shape).astype(np.float32)
    s = amplitude_spectrum(z, 1.0, SpectrumPlanner())
    ref = _numpy_spectrum(z, 1.0)
    assert s.dtype == np.float32
    np.testing.assert_allclose(s, ref, rtol=1e-5, atol=1e-5 * ref.max())


def test_integer_input_is_transformed_in_float64() -> None:
    z = np.arange(10) % 3
    s = amplitude_spectrum(z)
    assert s.dtype == np.float64
    np.testing.assert_allclose(s, _numpy_spectrum(z, 1.0), atol=1e-15)


def test_spectrum_is_two_sided_symmetric() -> None:
    s = amplitude_spectrum(np.random.default_rng(3).normal(size=(2, 101)))
    np.testing.assert_array_equal(s[:, 1:], s[:, 1:][:, ::-1])


def test_plan_is_made_once_per_shape_and_reused() -> None:
    planner = SpectrumPlanner()
    z = np.random.default_rng(4).normal(size=(6, 128))
    first = amplitude_spectrum(z, planner=planner)
    plan = planner.plan(6, 128, np.float64)
    second = amplitude_spectrum(z * 2, planner=planner)
    assert planner.n_plans == 1
    assert planner.plan(6, 128, np.float64) is plan
    np.testing.assert_allclose(second, 2 * first, rtol=1e-13)
    amplitude_spectrum(z[:3], planner=planner)
    amplitude_spectrum(z.astype(np.float32), planner=planner)
    assert planner.n_plans == 3
    assert planner.plan(6, 128, np.float64) is plan


def test_one_profile_uses_a_one_row_plan() -> None:
    planner = SpectrumPlanner()
    amplitude_spectrum(np.ones(50), planner=planner)
    amplitude_spectrum(np.ones((1, 50)), planner=planner)
    assert planner.n_plans == 1


def test_default_threads_are_the_allowed_cpus() -> None:
    from wbwarp.device import usable_cpu_count

    assert SpectrumPlanner().threads == usable_cpu_count()
    assert PLANNER.threads == usable_cpu_count()


def test_concurrent_calls_share_one_planner() -> None:
    planner = SpectrumPlanner()
    rng = np.random.default_rng(5)
    batches = [rng.normal(size=(4, 300)) for _ in range(16)]
    with ThreadPoolExecutor(max_workers=8) as pool:
        results = list(pool.map(lambda z: amplitude_spectrum(z, planner=planner), batches))
    for z, s in zip(batches, results):
        np.testing.assert_allclose(s, _numpy_spectrum(z, 1.0), rtol=1e-12, atol=1e-14)
    assert planner.n_plans == 1


def test_wisdom_round_trip() -> None:
    SpectrumPlanner().plan(2, 96, np.float64)
    wisdom = SpectrumPlanner.export_wisdom()
    assert len(wisdom) == 3 and len(wisdom[0]) > 0
    assert SpectrumPlanner.import_wisdom(wisdom)[0]


def test_one_sided_bins_and_wavelengths() -> None:
    z = np.random.default_rng(6).normal(size=(3, 100))
    lam, amp = one_sided(z, 2.0)
    np.testing.assert_allclose(lam, 200.0 / np.arange(1, 51))
    np.testing.assert_allclose(amp, _numpy_spectrum(z, 2.0)[:, 1:51], rtol=1e-12)
    np.testing.assert_allclose(wavelengths_mm(101, 1.0), 101 / np.arange(1, 51))


def test_dominant_wavelength_of_a_pure_sine() -> None:
    nx, amp_mm = 4450, 3.0
    z = _sine(nx, 445.0, amp_mm)
    lam, peak = dominant_wavelength(z, 1.0)
    assert isinstance(lam, float) and isinstance(peak, float)
    assert lam == pytest.approx(445.0)
    assert peak == pytest.approx(amp_mm * nx / 2 * 1e-3, rel=1e-9)


def test_dominant_wavelength_per_row() -> None:
    z = np.stack([_sine(4450, w, 1.0) for w in (890.0, 445.0, 50.0)])
    z[1] += 0.2 * _sine(4450, 89.0, 1.0)
    lam, peak = dominant_wavelength(z, 1.0)
    assert lam.shape == (3,) and peak.shape == (3,)
    np.testing.assert_allclose(lam, [890.0, 445.0, 50.0])


def test_dominant_wavelength_scales_with_dx() -> None:
    lam, _ = dominant_wavelength(_sine(1000, 250.0, 1.0, dx_mm=0.5), 0.5)
    assert lam == pytest.approx(250.0)


def test_rms_and_peak_to_peak() -> None:
    z = _sine(4450, 445.0, 2.0) + 7.0
    assert rms(z) == pytest.approx(2.0 / np.sqrt(2), rel=1e-12)
    assert peak_to_peak(z) == pytest.approx(4.0, rel=1e-3)
    batch = np.stack([z, 3 * z])
    np.testing.assert_allclose(rms(batch), [np.sqrt(2), 3 * np.sqrt(2)], rtol=1e-12)
    np.testing.assert_allclose(peak_to_peak(batch), np.ptp(batch, axis=1))


@pytest.mark.parametrize("bad", [np.zeros((2, 2, 8)), np.zeros(1), np.zeros(8, complex)])
def test_bad_profiles_are_input_errors(bad: np.ndarray) -> None:
    with pytest.raises(InputError, match="^z: "):
        amplitude_spectrum(bad)


@pytest.mark.parametrize("dx_mm", [0.0, -1.0, float("nan")])
def test_bad_spacing_is_an_input_error(dx_mm: float) -> None:
    with pytest.raises(InputError, match="^dx_mm: "):
        amplitude_spectrum(np.zeros(8), dx_mm)
