"""Built-in initial surfaces."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from wbwarp.errors import InputError
from wbwarp.surfaces import builtin_surface, extrude, flat, random, sine


def _assert_grid(z: np.ndarray, ny: int, nx: int) -> None:
    assert z.shape == (ny, nx)
    assert z.dtype == np.float64
    assert z.flags.c_contiguous


# --- flat ------------------------------------------------------------------------


def test_flat_is_zero() -> None:
    z = flat(7, 3)
    _assert_grid(z, 3, 7)
    assert not z.any()


def test_flat_noise_is_bounded_zero_mean_and_seeded() -> None:
    z = flat(200, 10, noise_mm=0.3, seed=4)
    _assert_grid(z, 10, 200)
    assert z.std() > 0.1
    assert abs(z.mean()) < 1e-12
    assert np.abs(z).max() <= 0.3 + 0.01  # within the band, up to the small mean shift
    assert np.array_equal(z, flat(200, 10, noise_mm=0.3, seed=4))
    assert not np.array_equal(z, flat(200, 10, noise_mm=0.3, seed=5))


# --- random ----------------------------------------------------------------------


def test_random_same_seed_same_bits() -> None:
    a = random(64, 8, amplitude_mm=2.0, seed=11)
    b = random(64, 8, amplitude_mm=2.0, seed=11)
    _assert_grid(a, 8, 64)
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, random(64, 8, amplitude_mm=2.0, seed=12))


def test_random_range_and_mean() -> None:
    amp = 2.0
    z = random(500, 20, amplitude_mm=amp, seed=1)
    raw = np.random.default_rng(1).random((20, 500)) * amp
    np.testing.assert_array_equal(z, raw - raw.mean())
    assert abs(z.mean()) < 1e-12
    assert z.max() - z.min() == pytest.approx(amp, rel=1e-3)


# --- sine ------------------------------------------------------------------------


def test_sine_amplitude_and_wavelength() -> None:
    z = sine(200, 4, wavelength_mm=40.0, amplitude_mm=0.7)
    _assert_grid(z, 4, 200)
    assert z.max() == pytest.approx(0.7)  # x = 10 mm is a crest
    assert z.min() == pytest.approx(-0.7)
    assert z[0, 10] == pytest.approx(0.7)
    np.testing.assert_allclose(z[:, 40:], z[:, :-40], atol=1e-12)  # period 40 cells
    spectrum = np.abs(np.fft.rfft(z[0]))
    assert np.argmax(spectrum) == 200 // 40  # 5 wavelengths in the domain
    assert np.all(z == z[0])  # uniform in y


def test_sine_uses_cell_size() -> None:
    z = sine(100, 1, wavelength_mm=40.0, amplitude_mm=1.0, dx_mm=2.0)
    x_mm = np.arange(100) * 2.0
    np.testing.assert_allclose(z[0], np.sin(2 * np.pi * x_mm / 40.0), atol=1e-12)


def test_sine_noise_is_seeded() -> None:
    clean = sine(100, 5, wavelength_mm=25.0, amplitude_mm=1.0)
    a = sine(100, 5, wavelength_mm=25.0, amplitude_mm=1.0, noise_mm=0.1, seed=3)
    b = sine(100, 5, wavelength_mm=25.0, amplitude_mm=1.0, noise_mm=0.1, seed=3)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, clean)
    assert np.abs(a - clean).max() <= 0.1 + 0.01
    assert not np.array_equal(a[0], a[1])  # noise differs between rows


# --- extrude ---------------------------------------------------------------------


def test_extrude_rows_equal() -> None:
    profile = np.array([0.5, -1.0, 2.0, 0.25])
    z = extrude(profile, 6)
    _assert_grid(z, 6, 4)
    for row in z:
        np.testing.assert_array_equal(row, profile)
    z[0, 0] = 99.0  # a copy, not a view of the profile
    assert profile[0] == 0.5 and z[1, 0] == 0.5


@pytest.mark.parametrize("bad", [np.zeros((2, 3)), np.zeros(0)])
def test_extrude_rejects_non_profiles(bad: np.ndarray) -> None:
    with pytest.raises(InputError, match="1-D"):
        extrude(bad, 3)


def test_extrude_rejects_bad_ny() -> None:
    with pytest.raises(InputError, match=r"^ny "):
        extrude(np.zeros(5), 0)


# --- builtin_surface -------------------------------------------------------------


def test_builtin_dispatch() -> None:
    assert np.array_equal(builtin_surface("flat", 10, 3), flat(10, 3))
    assert np.array_equal(
        builtin_surface("random", 10, 3, seed=7, amplitude_mm=0.5),
        random(10, 3, amplitude_mm=0.5, seed=7),
    )
    assert np.array_equal(
        builtin_surface("sine", 50, 2, dx_mm=0.5, wavelength_mm=10.0),
        sine(50, 2, wavelength_mm=10.0, dx_mm=0.5),
    )


def test_builtin_unknown_name() -> None:
    with pytest.raises(InputError, match=r"^surface: unknown surface 'bumpy'; choose one of flat, random, sine$"):
        builtin_surface("bumpy", 10, 3)


def test_builtin_unknown_option() -> None:
    with pytest.raises(InputError, match=r"^surface flat: unknown option\(s\) wavelength_mm"):
        builtin_surface("flat", 10, 3, wavelength_mm=5.0)


# --- validation ------------------------------------------------------------------


@pytest.mark.parametrize("name", ["flat", "random", "sine"])
def test_bad_grid_size(name: str) -> None:
    with pytest.raises(InputError, match=r"^nx "):
        builtin_surface(name, 0, 3)
    with pytest.raises(InputError, match=r"^ny "):
        builtin_surface(name, 3, 0)


@pytest.mark.parametrize("wavelength", [0.0, -5.0, float("nan")])
def test_bad_wavelength(wavelength: float) -> None:
    with pytest.raises(InputError, match="wavelength_mm"):
        sine(10, 2, wavelength_mm=wavelength)


def test_bad_dx() -> None:
    with pytest.raises(InputError, match=r"^dx_mm "):
        sine(10, 2, dx_mm=0.0)


@pytest.mark.parametrize(
    "make,kwargs",
    [
        (flat, {"noise_mm": -0.1}),
        (random, {"amplitude_mm": -1.0}),
        (sine, {"amplitude_mm": -0.5}),
        (sine, {"noise_mm": -0.1}),
        (random, {"amplitude_mm": float("inf")}),
    ],
)
def test_negative_amplitudes_and_noise(make: Callable[..., np.ndarray], kwargs: dict[str, float]) -> None:
    name = next(iter(kwargs))
    with pytest.raises(InputError, match=name):
        make(10, 2, **kwargs)
