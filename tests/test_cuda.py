"""CUDA against the CPU on the same inputs (skipped where Warp finds no CUDA device).

Run the whole kernel suite on a GPU with ``WBWARP_TEST_DEVICE=cuda python -m pytest``;
this file adds what needs both devices and the CUDA-only graph path.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from wbwarp.device import cuda_count
from wbwarp.kernels.track import BLOCK_DIM
from wbwarp.params import BACKWARDS, LANDINGS, SCHEMES, ModelOptions, ModelParams
from wbwarp.simulation import Simulation

pytestmark = pytest.mark.skipif(cuda_count() == 0, reason="no CUDA device (Warp found none)")


def case(rng: np.random.Generator, members: int = 6, ny: int = 9, nx: int = 300):
    h = rng.normal(0.0, 0.5, size=(members, ny, nx))
    params = ModelParams.broadcast(members, L0=rng.uniform(0, 2 * nx, members), b=rng.uniform(-5, 5, members),
                                   D=rng.uniform(0, 1.4, members), Q=rng.uniform(0.05, 0.4, members))
    return h, params


@pytest.mark.parametrize("scheme,landing,backward", list(itertools.product(SCHEMES, LANDINGS, BACKWARDS)))
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_cuda_agrees_with_cpu(scheme: str, landing: str, backward: str, dtype: str) -> None:
    """float64: equal to 1e-9 mm after 20 laps (CUDA contracts a*b+c into FMAs, the CPU
    build may not, so bits can differ); ``linear`` landing is a continuous map that
    amplifies such ulp differences by up to (1 + b Q) per lap, so it is compared after 5
    laps. float32: equal where landings are not near a rounding boundary, so compared
    after 2 laps within 1e-4 mm."""
    rng = np.random.default_rng(105)
    h, params = case(rng)
    options = ModelOptions(scheme, landing, backward, dtype)
    laps = 2 if dtype == "float32" else (5 if landing == "linear" else 20)
    runs = []
    for device in ("cpu", "cuda:0"):
        sim = Simulation(h, params, options, device=device)
        sim.run(laps)
        runs.append(sim.heights().astype(np.float64))
    diff = np.abs(runs[0] - runs[1])
    if dtype == "float64":
        assert diff.max() < 1e-9
    else:
        assert np.mean(diff < 1e-4) > 0.999


@pytest.mark.parametrize("landing", LANDINGS)
def test_cuda_same_bits_twice_and_graphs_equal_plain_launches(landing: str) -> None:
    rng = np.random.default_rng(106)
    h, params = case(rng, members=4, ny=33, nx=512)
    options = ModelOptions("cellbedform", landing, "allow", "float32")
    results = []
    for graphs in (True, True, False):
        sim = Simulation(h, params, options, device="cuda:0")
        sim.use_graphs = graphs
        sim.run(101)
        results.append(sim.heights())
    np.testing.assert_array_equal(results[0], results[1])
    np.testing.assert_array_equal(results[0], results[2])


def test_cuda_conserves_mass_on_a_large_batch() -> None:
    rng = np.random.default_rng(107)
    h, params = case(rng, members=64, ny=16, nx=1024)
    sim = Simulation(h, params, ModelOptions("paper", "linear", "clamp", "float64"), device="cuda:0")
    sim.run(200)
    np.testing.assert_allclose(sim.total_height(), h.sum(axis=(1, 2)), atol=1e-8)


def test_oversized_batch_is_refused_before_allocating() -> None:
    from wbwarp.errors import InputError
    from wbwarp.simulation import check_fits

    with pytest.raises(InputError, match="split the members"):
        check_fits((4, 32768, 32768), ModelOptions(dtype="float32"), "cuda:0")
    check_fits((1, 32768, 32768), ModelOptions(dtype="float32"), "cuda:0")  # 21.5 GiB: fits an 80 GB card


@pytest.mark.parametrize("scheme,landing", list(itertools.product(SCHEMES, LANDINGS)))
def test_cuda_agrees_with_cpu_with_slope(scheme: str, landing: str) -> None:
    """The slope term (c != 0) on CUDA against the CPU, float64, tolerances as above."""
    rng = np.random.default_rng(21)
    h, params = case(rng)
    params = ModelParams.broadcast(params.members, L0=params.L0, b=params.b, D=params.D, Q=params.Q,
                                   c=rng.uniform(-40, 40, params.members))
    options = ModelOptions(scheme, landing, "clamp", "float64")
    laps = 5 if landing == "linear" else 20
    runs = []
    for device in ("cpu", "cuda:0"):
        sim = Simulation(h, params, options, device=device)
        sim.run(laps)
        runs.append(sim.heights())
    assert np.abs(runs[0] - runs[1]).max() < 1e-9


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_cuda_track_kernel_at_the_fit_size_has_the_bits_of_the_global_kernel(dtype: str) -> None:
    """The bench's configurations on the card: (64, 1, 4450), nearest landing at every block
    size it times, linear at the default one; track kernel against global kernel, both on CUDA."""
    rng = np.random.default_rng(2110)
    h, params = case(rng, members=64, ny=1, nx=4450)
    for landing, blocks in (("nearest", (128, 256, 512, 1024)), ("linear", (BLOCK_DIM,))):
        options = ModelOptions("cellbedform", landing, "clamp", dtype)
        plain = Simulation(h, params, options, device="cuda:0", kernel="global")
        plain.run(75)
        for block in blocks:
            track = Simulation(h, params, options, device="cuda:0", kernel="track", track_block_dim=block)
            track.run(75)
            np.testing.assert_array_equal(track.heights(), plain.heights(), err_msg=f"{landing}, block {block}")


def test_cuda_track_kernel_agrees_with_cpu() -> None:
    """The same track kernel on both devices, float64, within the FMA tolerance of the global kernel's test."""
    rng = np.random.default_rng(2111)
    h, params = case(rng, members=8, ny=1, nx=4450)
    runs = []
    for device in ("cpu", "cuda:0"):
        sim = Simulation(h, params, ModelOptions("paper", "nearest", "allow", "float64"), device=device)
        assert sim.kernel_name == "track"
        sim.run(20)
        runs.append(sim.heights())
    assert np.abs(runs[0] - runs[1]).max() < 1e-9
