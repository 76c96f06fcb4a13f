"""Warp kernels against the numpy float64 reference, on fresh random inputs."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from wbwarp import reference
from wbwarp.params import BACKWARDS, LANDINGS, SCHEMES, ModelOptions, ModelParams
from wbwarp.simulation import Simulation

from support import assert_steps_match_reference, heights_of_variants, random_case

COMBOS = list(itertools.product(SCHEMES, LANDINGS, BACKWARDS))


@pytest.mark.parametrize("scheme,landing,backward", COMBOS)
def test_float64_matches_reference(scheme: str, landing: str, backward: str, device: str) -> None:
    rng = np.random.default_rng(102)
    h, params = random_case(rng)
    options = ModelOptions(scheme, landing, backward, "float64")
    sim = Simulation(h, params, options, device=device)
    assert_steps_match_reference(sim, h, params, options, 8)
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


@pytest.mark.parametrize("scheme,landing", list(itertools.product(SCHEMES, LANDINGS)))
def test_thin_stencil_has_the_bits_of_the_9_point_stencil(scheme: str, landing: str, device: str) -> None:
    """ny = 1 runs the 3-point creep specialisation; it equals the general kernel bit for bit."""
    rng = np.random.default_rng(31)
    h, params = random_case(rng, members=3, ny=1, nx=64)
    options = ModelOptions(scheme, landing, "clamp", "float64")
    auto, nine = heights_of_variants(h, params, options, device, 20, [{"stencil": "auto"}, {"stencil": "9-point"}])
    np.testing.assert_array_equal(auto, nine)


def test_launch_inputs_follow_the_buffer_rotation(device: str) -> None:
    rng = np.random.default_rng(32)
    h, params = random_case(rng, members=2, ny=3, nx=16)
    sim = Simulation(h, params, ModelOptions("paper"), device=device)
    assert sim.launch_flags(0) == (0, 0, 1) and sim.launch_flags(1) == (1, 1, 1)
    heights = [g.ptr for g in sim._g]
    counts = [n.ptr for n in sim._n]
    assert len(set(heights)) == 2 and len(set(counts)) == 3
    for k in range(7):
        src, dst, clear = sim.launch_inputs(k)[:3]
        assert (src.g.ptr, dst.g.ptr) == (heights[k % 2], heights[(k + 1) % 2])
        assert (src.n.ptr, dst.n.ptr, clear.ptr) == (counts[k % 3], counts[(k + 1) % 3], counts[(k + 2) % 3])
        assert src.g.ptr == sim.launch_inputs(k + 2)[0].g.ptr and dst.n.ptr == sim.launch_inputs(k + 1)[0].n.ptr
    cb = Simulation(h, params, ModelOptions("creep-first"), device=device)
    assert cb.options.scheme == "cellbedform" and cb.launch_flags(0) == (0, 1, 1) and cb.launch_flags(5) == (1, 1, 1)
    assert ModelOptions("saltation-first").scheme == "paper"


@pytest.mark.parametrize("scheme,landing", list(itertools.product(SCHEMES, LANDINGS)))
def test_landing_pass_has_the_bits_of_the_fused_landing(scheme: str, landing: str, device: str) -> None:
    """Applying the pending landing in its own pass gives the same bits (and graphs on CUDA)."""
    rng = np.random.default_rng(33)
    h, params = random_case(rng, members=3, ny=4, nx=40)
    options = ModelOptions(scheme, landing, "clamp", "float64")
    fused, separate = heights_of_variants(h, params, options, device, 30,
                                          [{"landing_pass": False}, {"landing_pass": True}])
    np.testing.assert_array_equal(fused, separate)
