"""Warp kernels against the numpy float64 reference, on fresh random inputs."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from wbwarp import reference
from wbwarp.params import BACKWARDS, LANDINGS, SCHEMES, ModelOptions, ModelParams
from wbwarp.simulation import Simulation

COMBOS = list(itertools.product(SCHEMES, LANDINGS, BACKWARDS))


def random_case(rng: np.random.Generator, members: int = 4, ny: int = 6, nx: int = 48):
    """Random surfaces and per-member parameters, with some backward jumps."""
    h = rng.normal(0.0, 0.6, size=(members, ny, nx))
    params = ModelParams.broadcast(
        members,
        L0=rng.uniform(-3.0, 2.5 * nx, members),
        b=rng.uniform(-8.0, 8.0, members),
        D=rng.uniform(0.0, 1.45, members),
        Q=rng.uniform(0.0, 0.6, members),
    )
    return h, params


@pytest.mark.parametrize("scheme,landing,backward", COMBOS)
def test_float64_matches_reference(scheme: str, landing: str, backward: str, device: str) -> None:
    rng = np.random.default_rng(102)
    h, params = random_case(rng)
    options = ModelOptions(scheme, landing, backward, "float64")
    sim = Simulation(h, params, options, device=device)
    expected = h.copy()
    for lap in range(1, 9):
        sim.run_one_step()
        expected = reference.step(expected, params, options)
        # linear landing keeps fractions in fixed point (6e-14 of a grain); the
        # continuous map can amplify that by about (1 + b Q) per lap.
        tol = 1e-12 if landing != "linear" else 1e-13 * float(np.max(1 + np.abs(params.b) * params.Q)) ** lap
        np.testing.assert_allclose(sim.heights(), expected, rtol=0, atol=tol, err_msg=f"lap {lap}")
    assert sim.step == 8


@pytest.mark.parametrize("scheme,landing,backward", COMBOS)
def test_float32_matches_reference(scheme: str, landing: str, backward: str, device: str) -> None:
    """float32 against float64: inputs are redrawn until no landing lies within 1e-3
    cells of a rounding boundary, where float32 error could send grains elsewhere."""
    rng = np.random.default_rng(103)
    options = ModelOptions(scheme, landing, backward, "float32")
    steps = 3
    for _ in range(200):
        h, params = random_case(rng, members=3, ny=3, nx=24)
        params = ModelParams.broadcast(3, L0=params.L0 / 4, b=params.b / 2, D=params.D, Q=params.Q)
        if reference.landing_margin(h, params, options, steps) > 1e-3:
            break
    else:
        pytest.fail("no well-conditioned random input found")
    h32 = h.astype(np.float32).astype(np.float64)
    sim = Simulation(h32, params, options, device=device)
    sim.run(steps)
    expected = reference.run(h32, params, options, steps)
    assert sim.heights().dtype == np.float32
    np.testing.assert_allclose(sim.heights(), expected, rtol=0, atol=2e-5)


def test_profiles_and_rows_read_back(device: str) -> None:
    rng = np.random.default_rng(104)
    h, params = random_case(rng, members=2, ny=5, nx=32)
    options = ModelOptions("paper", "nearest", "clamp", "float64")
    sim = Simulation(h, params, options, device=device)
    sim.run(4)
    full = sim.heights()
    for row in range(5):
        np.testing.assert_array_equal(sim.profiles(row), full[:, row, :])
    np.testing.assert_array_equal(sim.profiles(), full[:, 2, :])
