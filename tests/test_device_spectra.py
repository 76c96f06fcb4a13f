"""Costs on the Warp device (batched DFT tile matmul) against the pyFFTW host path.

Runs on the CPU device by default (the same kernels CUDA runs) and on a GPU with
``WBWARP_TEST_DEVICE=cuda``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbwarp import surfaces
from wbwarp.bench.fits import thesis_objective
from wbwarp.metrics.device_spectra import DeviceCosts, padded_shape, twiddles
from wbwarp.metrics.objectives import MultiTargetObjective, Target
from wbwarp.params import ModelOptions, ModelParams
from wbwarp.simulation import Simulation

OBJECTIVES = ("direct", "weighted", "band", "logpsd")


def test_twiddles_are_the_dft_of_the_mean_removed_profile() -> None:
    rng = np.random.default_rng(41)
    nx = 90
    z = rng.normal(size=nx) + 3.0
    bins = np.array([0, 1, 7, 45])
    w = twiddles(bins, nx)
    k_pad = w.shape[0] // 2
    re, im = w[: len(bins), :nx] @ z, w[k_pad : k_pad + len(bins), :nx] @ z
    expected = np.abs(np.fft.fft(z - z.mean()))[bins]
    np.testing.assert_allclose(np.hypot(re, im), expected, rtol=0, atol=1e-12)
    assert not w[len(bins) : k_pad].any() and not w[:, nx:].any()


@pytest.mark.parametrize("objective", OBJECTIVES)
@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_device_costs_equal_host_costs(objective: str, dtype: str, device: str) -> None:
    """Two target laps with weights, members of a real batch, every objective."""
    rng = np.random.default_rng(42)
    nx, members = 250, 7
    h0 = surfaces.random(nx, 2, 1.0, seed=3)
    params = ModelParams.broadcast(members, L0=rng.uniform(10, 80, members), b=rng.uniform(1, 8, members))
    targets = [Target(surfaces.random(nx, 1, 2.0, seed=4)[0], 12), Target(surfaces.random(nx, 1, 2.0, seed=5)[0], 30, 0.5)]
    mto = MultiTargetObjective(targets, objective, dx_mm=1.5)
    sim = Simulation(h0, params, ModelOptions(dtype=dtype), device=device)
    costs = DeviceCosts(mto, nx, sim.device)
    buffers, host = {}, {}
    for lap in mto.laps:
        sim.run(lap - sim.step)
        buffers[lap] = costs.profile_buffer(members)
        assert buffers[lap].shape == padded_shape(members, nx)
        sim.cut_profiles_into(buffers[lap], row=1)
        host[lap] = sim.profiles(1).astype(np.float64)
    np.testing.assert_allclose(costs.costs(buffers, members), mto.cost(host), rtol=1e-9, atol=0)


@pytest.mark.slow
def test_thesis_fit_costs_on_the_device_equal_pyfftw(lab_dir: Path, device: str) -> None:
    """The 2.08 m/s lap 5 -> 80 problem: device and host costs agree to 1e-9, and the
    thesis's parameters still give 139.536 on the device path."""
    swarm, _, source = thesis_objective(lab_dir.parents[1], device)
    objective = swarm.evaluator
    assert source == "2.08 m/s lab data"
    params = ModelParams.broadcast(3, L0=[4808.84625969, 4000.0, 2500.0], b=[50.93852038, 40.0, 65.0])
    objective.spectra = "host"
    host = objective.costs(params)
    objective.spectra = "device"
    device = objective.costs(params)
    assert objective.spectra_on_device()
    np.testing.assert_allclose(device, host, rtol=1e-9, atol=0)
    assert device[0] == pytest.approx(139.536, rel=1e-5)
    again = objective.costs(params)
    np.testing.assert_array_equal(again, device)


def test_auto_spectra_follow_the_device(device: str) -> None:
    objective = thesis_objective(None, device)[0].evaluator
    assert objective.spectra == "auto"
    assert objective.spectra_on_device() == device.startswith("cuda")
