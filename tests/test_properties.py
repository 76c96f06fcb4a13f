"""Physical and structural properties of the model, checked on the Warp kernels."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from wbwarp.params import BACKWARDS, LANDINGS, SCHEMES, ModelOptions, ModelParams
from wbwarp.simulation import Simulation

COMBOS = list(itertools.product(SCHEMES, LANDINGS, BACKWARDS))


def params_for(rng: np.random.Generator, members: int, nx: int) -> ModelParams:
    return ModelParams.broadcast(
        members,
        L0=rng.uniform(0.0, 3.0 * nx, members),
        b=rng.uniform(-6.0, 6.0, members),
        D=rng.uniform(0.0, 1.45, members),
        Q=rng.uniform(0.05, 0.5, members),
    )


@pytest.mark.parametrize("scheme,landing,backward", COMBOS)
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_total_height_conserved(scheme: str, landing: str, backward: str, dtype: str, device: str) -> None:
    rng = np.random.default_rng(108)
    h = rng.normal(0.3, 0.5, size=(3, 7, 40))
    sim = Simulation(h, params_for(rng, 3, 40), ModelOptions(scheme, landing, backward, dtype), device=device)
    before = h.astype(dtype).astype(np.float64).sum(axis=(1, 2))
    sim.run(25)
    tol = 1e-9 if dtype == "float64" else 2e-3
    np.testing.assert_allclose(sim.total_height(), before, rtol=0, atol=tol)


@pytest.mark.parametrize("scheme,landing,backward", COMBOS)
def test_y_uniform_stays_uniform_and_ny1_equals_extruded(scheme: str, landing: str, backward: str, device: str) -> None:
    rng = np.random.default_rng(109)
    nx = 64
    line = rng.normal(0.0, 0.5, size=(2, 1, nx))
    params = params_for(rng, 2, nx)
    options = ModelOptions(scheme, landing, backward, "float64")
    thin = Simulation(line, params, options, device=device)
    wide = Simulation(np.repeat(line, 40, axis=1), params, options, device=device)
    thin.run(20)
    wide.run(20)
    wide_h = wide.heights()
    np.testing.assert_array_equal(wide_h, np.repeat(wide_h[:, :1, :], 40, axis=1))
    np.testing.assert_array_equal(wide_h[:, :1, :], thin.heights())


@pytest.mark.parametrize("scheme,landing,backward", COMBOS)
@pytest.mark.parametrize("level", [0.0, 1.75])
def test_flat_surface_never_changes(scheme: str, landing: str, backward: str, level: float, device: str) -> None:
    rng = np.random.default_rng(110)
    h = np.full((3, 4, 30), level)
    sim = Simulation(h, params_for(rng, 3, 30), ModelOptions(scheme, landing, backward, "float64"), device=device)
    sim.run(12)
    np.testing.assert_allclose(sim.heights(), h, rtol=0, atol=1e-13)


@pytest.mark.parametrize("scheme,landing,backward", COMBOS)
def test_zero_q_and_zero_d_leave_surface_unchanged(scheme: str, landing: str, backward: str, device: str) -> None:
    rng = np.random.default_rng(111)
    h = rng.normal(size=(2, 5, 33))
    params = ModelParams.broadcast(2, L0=[7.3, 50.0], b=[2.0, -3.0], D=0.0, Q=0.0)
    sim = Simulation(h, params, ModelOptions(scheme, landing, backward, "float64"), device=device)
    sim.run(10)
    np.testing.assert_array_equal(sim.heights(), h)


@pytest.mark.parametrize("scheme,landing", list(itertools.product(SCHEMES, LANDINGS)))
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_members_are_independent(scheme: str, landing: str, dtype: str, device: str) -> None:
    """Member k of a batch has the same bits as the same run alone."""
    rng = np.random.default_rng(112)
    members, ny, nx = 5, 3, 50
    h = rng.normal(0.0, 0.5, size=(members, ny, nx))
    params = params_for(rng, members, nx)
    options = ModelOptions(scheme, landing, "allow", dtype)
    batch = Simulation(h, params, options, device=device)
    batch.run(15)
    together = batch.heights()
    for k in (0, 3):
        alone = Simulation(h[k : k + 1], params.member(k), options, device=device)
        alone.run(15)
        np.testing.assert_array_equal(together[k : k + 1], alone.heights())


@pytest.mark.parametrize("landing", LANDINGS)
def test_same_inputs_same_bits(landing: str, device: str) -> None:
    rng = np.random.default_rng(113)
    h = rng.normal(size=(3, 8, 40))
    params = params_for(rng, 3, 40)
    options = ModelOptions("cellbedform", landing, "clamp", "float32")
    runs = []
    for _ in range(2):
        sim = Simulation(h, params, options, device=device)
        sim.run(30)
        runs.append(sim.heights())
    np.testing.assert_array_equal(runs[0], runs[1])


def test_ripples_grow_from_noise(device: str) -> None:
    """The model's raison d'etre: a random surface grows ripples of a dominant wavelength."""
    rng = np.random.default_rng(3)
    h = rng.uniform(0.0, 1.0, size=(1, 1, 512))
    h -= h.mean()
    params = ModelParams.broadcast(1, L0=20.0, b=3.0, D=1.2, Q=0.2)
    sim = Simulation(h, params, ModelOptions("cellbedform", "nearest", "clamp", "float64"), device=device)
    sim.run(300)
    z = sim.profiles(0)[0]
    assert z.std() > 5 * h.std()
    k = int(np.argmax(np.abs(np.fft.rfft(z))[1:])) + 1
    assert 15.0 < 512 / k < 80.0


def test_oversized_batch_is_refused_before_allocating() -> None:
    from wbwarp.errors import InputError
    from wbwarp.simulation import check_fits

    from wbwarp.device import available_host_memory
    from wbwarp.simulation import MAX_CELLS, state_bytes

    side = int((MAX_CELLS // 2) ** 0.5)
    shape = (2, side, side)
    need = state_bytes(shape, "float64", "linear")
    if need <= (available_host_memory() or 0):
        pytest.skip(f"this machine has more than {need / 2**30:.0f} GiB free")
    with pytest.raises(InputError, match="GiB on cpu"):
        check_fits(shape, ModelOptions(landing="linear"), "cpu")
    with pytest.raises(InputError, match="split the members"):
        check_fits((4, 32768, 32768), ModelOptions(dtype="float32"), "cpu")
