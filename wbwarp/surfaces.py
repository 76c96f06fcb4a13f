"""Built-in initial surfaces.

Every surface is a C-contiguous float64 array of shape (ny, nx) holding heights in
millimetres; x (the travel direction, index ``k``, position ``k*dx_mm``) runs along
the last axis. Random surfaces are drawn from ``np.random.default_rng(seed)``, so the
same arguments give the same bits.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .defaults import SURFACES, check_cells, check_dx
from .errors import FieldError, InputError
from .grid import Grid


def _check_nonnegative(name: str, value: float) -> None:
    """Refuse a negative or non-finite length (mm) for the parameter ``name``."""
    if not (value >= 0 and math.isfinite(value)):
        raise FieldError(name, value, "must be a finite number of mm >= 0")


def _noise(nx: int, ny: int, noise_mm: float, seed: int) -> np.ndarray:
    """Uniform noise in [-noise_mm, noise_mm] (mm), mean removed, shape (ny, nx)."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(-noise_mm, noise_mm, size=(ny, nx))
    return z - z.mean()


def flat(nx: int, ny: int, noise_mm: float = 0.0, seed: int = 0) -> np.ndarray:
    """A flat surface (mm), optionally with uniform noise of half-width ``noise_mm`` mm.

    With noise, the heights are uniform in [-noise_mm, noise_mm] with the mean removed.
    """
    check_cells(nx, ny)
    _check_nonnegative("noise_mm", noise_mm)
    if noise_mm == 0:
        return np.zeros((ny, nx), dtype=np.float64)
    return _noise(nx, ny, noise_mm, seed)


def random(nx: int, ny: int, amplitude_mm: float = 1.0, seed: int = 0) -> np.ndarray:
    """Heights uniform in [0, amplitude_mm) mm minus their mean, shape (ny, nx)."""
    check_cells(nx, ny)
    _check_nonnegative("amplitude_mm", amplitude_mm)
    z = np.random.default_rng(seed).random((ny, nx)) * amplitude_mm
    return z - z.mean()


def sine(
    nx: int,
    ny: int,
    wavelength_mm: float = 50.0,
    amplitude_mm: float = 0.5,
    dx_mm: float = 1.0,
    noise_mm: float = 0.0,
    seed: int = 0,
) -> np.ndarray:
    """``amplitude_mm * sin(2*pi*x/wavelength_mm)`` (mm) along x, uniform in y.

    ``x = k*dx_mm`` for k = 0..nx-1; optional seeded noise as in :func:`flat` is added.
    """
    check_cells(nx, ny)
    if not (wavelength_mm > 0 and math.isfinite(wavelength_mm)):
        raise FieldError("wavelength_mm", wavelength_mm, "must be a positive number of mm")
    check_dx(dx_mm)
    _check_nonnegative("amplitude_mm", amplitude_mm)
    _check_nonnegative("noise_mm", noise_mm)
    x_mm = np.arange(nx, dtype=np.float64) * dx_mm
    z = extrude(amplitude_mm * np.sin(2 * np.pi * x_mm / wavelength_mm), ny)
    if noise_mm > 0:
        z += _noise(nx, ny, noise_mm, seed)
    return z


def extrude(profile: np.ndarray, ny: int) -> np.ndarray:
    """Copy a (nx,) height profile (mm) onto every one of ``ny`` rows: shape (ny, nx)."""
    profile = np.asarray(profile, dtype=np.float64)
    if profile.ndim != 1 or profile.size < 1:
        raise InputError(f"profile must be a non-empty 1-D array, got shape {profile.shape}")
    check_cells(profile.size, ny)
    return np.ascontiguousarray(np.tile(profile, (ny, 1)))


_BUILTINS: dict[str, Callable[..., np.ndarray]] = {"flat": flat, "random": random, "sine": sine}


def builtin_surface(
    name: str, nx: int, ny: int, dx_mm: float = 1.0, seed: int = 0, **opts: Any
) -> np.ndarray:
    """Build the built-in surface ``name`` ("flat", "random" or "sine"), heights in mm.

    ``opts`` are passed to the surface function (e.g. ``amplitude_mm``); ``dx_mm`` is
    used by "sine" only, the others do not depend on the cell size.
    """
    make = _BUILTINS.get(name)
    if make is None:
        raise FieldError("surface", None, f"unknown surface {name!r}; choose one of {', '.join(_BUILTINS)}")
    if make is sine:
        opts["dx_mm"] = dx_mm
    allowed = set(inspect.signature(make).parameters) - {"nx", "ny", "seed"}
    unknown = sorted(set(opts) - allowed)
    if unknown:
        raise FieldError("surface", name, f"unknown option(s) {', '.join(unknown)}; it takes {', '.join(sorted(allowed))}")
    return make(nx, ny, seed=seed, **opts)


def initial_surface(grid: Grid, initial: str | Path | None = None, surface: str | None = None,
                    amplitude_mm: float | None = None, wavelength_mm: float = SURFACES.sine_wavelength_mm,
                    noise_mm: float = SURFACES.noise_mm, seed: int = 0) -> tuple[np.ndarray, str]:
    """A run's initial surface (ny, nx) in mm on ``grid`` and a one-line description of where it came from.

    The measured profile ``initial`` (resampled onto the grid and extruded across y), else the
    built-in ``surface`` (default :data:`wbwarp.defaults.SURFACES`'s): random of ``amplitude_mm``,
    sine of ``amplitude_mm`` and ``wavelength_mm`` with ``noise_mm`` noise, or flat with ``noise_mm``.
    """
    if initial is not None:
        from .profiles import load_profile

        return extrude(load_profile(initial, grid.nx, grid.dx_mm), grid.ny), f"file {Path(initial).resolve()}"
    name = surface or SURFACES.surface
    opts: dict[str, float] = {}
    if name == "random":
        opts["amplitude_mm"] = SURFACES.amplitude_mm(name, amplitude_mm)
    elif name == "sine":
        opts["amplitude_mm"] = SURFACES.amplitude_mm(name, amplitude_mm)
        opts["wavelength_mm"] = wavelength_mm
        opts["noise_mm"] = noise_mm
    else:
        opts["noise_mm"] = noise_mm
    h = builtin_surface(name, grid.nx, grid.ny, dx_mm=grid.dx_mm, seed=seed, **opts)
    return h, f"built-in {name} " + ", ".join(f"{k}={v:g}" for k, v in opts.items())
