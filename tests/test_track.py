"""The shared-memory track kernel (ny = 1, all laps of a member in one block).

Against the float64 numpy reference lap by lap, bit for bit against the global-memory
kernel, and its physics (mass, periodicity) and driver (multi-lap write-back, buffer
rotation, read-back, kernel choice). ``WBWARP_TEST_DEVICE=cuda`` runs it on a GPU; on
the CPU Warp runs a block as one thread unless ``wp.config.enable_cpu_blocks`` is set,
which :func:`test_cooperative_blocks_have_the_bits_of_the_global_kernel` does so that
the many-lane path (rounds of ``block_dim`` cells, masked lanes, barriers) runs here too.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import warp as wp
from support import assert_steps_match_reference, random_case

from wbwarp import reference
from wbwarp.errors import InputError
from wbwarp.kernels.track import shared_bytes, shared_limit
from wbwarp.params import BACKWARDS, LANDINGS, SCHEMES, ModelOptions, ModelParams
from wbwarp.simulation import Simulation, choose_kernel

NX = 48


def run_both(h: np.ndarray, params: ModelParams, options: ModelOptions, device: str, chunks: list[int],
             block_dim: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Heights after ``sum(chunks)`` laps, global kernel (one run) and track kernel (one run per chunk)."""
    plain = Simulation(h, params, options, device=device, kernel="global")
    plain.run(sum(chunks))
    track = Simulation(h, params, options, device=device, kernel="track",
                       **({} if block_dim is None else {"track_block_dim": block_dim}))
    for n in chunks:
        track.run(n)
    assert track.step == plain.step == sum(chunks)
    return plain.heights(), track.heights()


@pytest.mark.parametrize("scheme,landing,backward", list(itertools.product(SCHEMES, LANDINGS, BACKWARDS)))
def test_track_matches_reference_lap_by_lap(scheme: str, landing: str, backward: str, device: str) -> None:
    rng = np.random.default_rng(2101)
    h, params = random_case(rng, members=4, ny=1, nx=NX)
    options = ModelOptions(scheme, landing, backward, "float64")
    sim = Simulation(h, params, options, device=device, kernel="track")
    assert sim.kernel_name == "track"
    assert_steps_match_reference(sim, h, params, options, 8)


@pytest.mark.parametrize("landing", LANDINGS)
def test_track_with_slope_matches_reference(landing: str, device: str) -> None:
    rng = np.random.default_rng(2102)
    h, params = random_case(rng, members=4, ny=1, nx=NX, slope=True)
    for scheme in SCHEMES:
        options = ModelOptions(scheme, landing, "clamp", "float64")
        assert_steps_match_reference(Simulation(h, params, options, device=device, kernel="track"), h, params,
                                     options, 6)


@pytest.mark.parametrize("landing,slope", list(itertools.product(LANDINGS, [False, True])))
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_track_has_the_bits_of_the_global_kernel(landing: str, slope: bool, dtype: str, device: str) -> None:
    """Integer landing counts sum the same in any atomic order, and the per-cell arithmetic
    is the global kernel's: every landing gives the same bits, 40 laps in uneven chunks."""
    rng = np.random.default_rng(2103)
    h, params = random_case(rng, members=5, ny=1, nx=NX, slope=slope)
    for scheme, backward in zip(SCHEMES, BACKWARDS):
        plain, track = run_both(h, params, ModelOptions(scheme, landing, backward, dtype), device, [1, 2, 13, 24])
        np.testing.assert_array_equal(track, plain)


@pytest.mark.parametrize("block_dim", [20, 32, 64])
def test_cooperative_blocks_have_the_bits_of_the_global_kernel(block_dim: int, device: str,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """Several lanes per block: 48 cells in rounds of 20 (less than a warp), of 32 (a
    ragged last round), and in one round with idle lanes (64)."""
    if device == "cpu":
        monkeypatch.setattr(wp.config, "enable_cpu_blocks", True)
    rng = np.random.default_rng(2104)
    h, params = random_case(rng, members=3, ny=1, nx=NX, slope=True)
    for scheme, landing in (("paper", "linear"), ("cellbedform", "nearest")):
        plain, track = run_both(h, params, ModelOptions(scheme, landing, "allow", "float64"), device, [3, 20],
                                block_dim)
        np.testing.assert_array_equal(track, plain)


def test_track_at_the_fit_size_has_the_bits_of_the_global_kernel(device: str) -> None:
    """nx = 4450, float64 with linear landing's int64 counts: the largest tiles of the fit (142 KB)."""
    rng = np.random.default_rng(2105)
    h = rng.normal(0.0, 0.5, size=(3, 1, 4450))
    params = ModelParams.broadcast(3, L0=[300.0, 4000.0, 8000.0], b=[50.0, -20.0, 5.0], D=1.2, Q=0.2)
    plain, track = run_both(h, params, ModelOptions("cellbedform", "linear", "clamp", "float64"), device, [25, 50])
    np.testing.assert_array_equal(track, plain)


@pytest.mark.parametrize("landing", LANDINGS)
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_track_conserves_mass(landing: str, dtype: str, device: str) -> None:
    rng = np.random.default_rng(2106)
    h, params = random_case(rng, members=4, ny=1, nx=NX)
    for scheme in SCHEMES:
        sim = Simulation(h, params, ModelOptions(scheme, landing, "allow", dtype), device=device, kernel="track")
        sim.run(60)
        before = h.astype(dtype).astype(np.float64).sum(axis=(1, 2))
        np.testing.assert_allclose(sim.total_height(), before, rtol=0, atol=1e-9 if dtype == "float64" else 2e-3)


def test_track_is_periodic(device: str) -> None:
    """Rolling the initial track by s cells rolls the result by s (jumps wrap around the row)."""
    rng = np.random.default_rng(2107)
    h, params = random_case(rng, members=4, ny=1, nx=NX)
    options = ModelOptions("cellbedform", "nearest", "allow", "float64")
    sim = Simulation(h, params, options, device=device, kernel="track")
    sim.run(15)
    for shift in (1, 17, NX - 1):
        moved = Simulation(np.roll(h, shift, axis=2), params, options, device=device, kernel="track")
        moved.run(15)
        np.testing.assert_allclose(moved.heights(), np.roll(sim.heights(), shift, axis=2), rtol=0, atol=1e-12)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_multi_lap_write_back_reads_back_at_every_chunk(scheme: str, device: str) -> None:
    """Runs split into chunks of every length mod 6 (the buffers' period) leave the state the
    reference and the read-back paths (heights, profiles, device cut profiles) agree on."""
    rng = np.random.default_rng(2108)
    h, params = random_case(rng, members=3, ny=1, nx=NX)
    options = ModelOptions(scheme, "floor", "clamp", "float64")
    sim = Simulation(h, params, options, device=device, kernel="track")
    expected = h.copy()
    cut = wp.zeros((4, NX + 3), dtype=wp.float64, device=sim.device)
    for n in (1, 6, 2, 7, 3, 5, 4):
        sim.run(n)
        expected = reference.run(expected, params, options, n)
        np.testing.assert_allclose(sim.heights(), expected, rtol=0, atol=1e-11, err_msg=f"after {sim.step} laps")
        np.testing.assert_array_equal(sim.profiles(), sim.heights()[:, 0, :])
        sim.cut_profiles_into(cut)
        np.testing.assert_array_equal(cut.numpy()[:3, :NX], sim.heights()[:, 0, :])
    sim.reset()
    sim.run(28)
    np.testing.assert_allclose(sim.heights(), expected, rtol=0, atol=1e-11)
    sim.run(0)
    assert sim.step == 28


def test_kernel_choice(device: str) -> None:
    opts = ModelOptions(dtype="float64", landing="linear")
    assert choose_kernel((1000, 1, 4450), opts, device) == "track"
    assert choose_kernel((1000, 1, 4450), opts, device, "global") == "global"
    assert choose_kernel((4, 40, 4450), opts, device) == "global"
    assert choose_kernel((4, 1, 4450), opts, device, variant=True) == "global"
    too_long = next(nx for nx in (2**k for k in range(10, 24)) if shared_bytes(nx, "float64", "linear") > shared_limit(device))
    assert choose_kernel((4, 1, too_long), opts, device) == "global"
    with pytest.raises(InputError, match="kernel 'track': needs ny = 1"):
        choose_kernel((4, 2, 64), opts, device, "track")
    with pytest.raises(InputError, match="kernel 'fast'"):
        choose_kernel((4, 1, 64), opts, device, "fast")
    rng = np.random.default_rng(2109)
    h, params = random_case(rng, members=2, ny=1, nx=NX)
    assert Simulation(h, params, opts, device=device).kernel_name == "track"
    assert Simulation(h, params, opts, device=device, stencil="9-point").kernel_name == "global"
    assert Simulation(h, params, opts, device=device, landing_pass=True).kernel_name == "global"
    with pytest.raises(InputError, match="track_block_dim 0"):
        Simulation(h, params, opts, device=device, track_block_dim=0)
    wide, params = random_case(rng, members=2, ny=3, nx=NX)
    assert Simulation(wide, params, opts, device=device).kernel_name == "global"


@pytest.mark.parametrize("landing,slope", [("nearest", False), ("floor", False), ("linear", False), ("nearest", True)])
def test_track_lands_every_grain_in_its_row_for_any_float(landing: str, slope: bool, device: str) -> None:
    """Non-finite and huge jumps (the parameter checks bypassed): every grain is counted in
    its own member's row, none lands outside the tile."""
    from wbwarp.kernels.cells import FIXED_POINT_BITS, count_dtype
    from wbwarp.kernels.structs import batch_model, surface_state
    from wbwarp.kernels.track import BLOCK_DIM, get_track_kernel

    for dtype in ("float32", "float64"):
        top = float(np.finfo(dtype).max)
        L0 = np.array([np.nan, np.inf, -np.inf, top, -top, 1e20, -1e20, 5.0, 2.0**60], dtype)
        b = np.array([0, 0, 0, top, 0, 0, 0, np.inf, -top], dtype)
        m = len(L0)
        real = wp.float32 if dtype == "float32" else wp.float64
        kernel = get_track_kernel(dtype, landing, slope, NX)
        g = wp.array(np.random.default_rng(1).normal(size=m * NX).astype(dtype), dtype=real, device=device)
        c = L0[::-1].copy() if slope else np.zeros(m, dtype)
        par = [wp.array(a, dtype=real, device=device) for a in (L0, b, np.full(m, 1.2, dtype), np.full(m, 0.2, dtype), c)]
        for clamp in (0, 1):
            counts = [wp.zeros(m * NX, dtype=count_dtype(landing), device=device) for _ in range(2)]
            src = surface_state(dtype, landing, g, counts[0])
            dst = surface_state(dtype, landing, wp.zeros_like(g), counts[1])
            model = batch_model(dtype, *par, lift=False, clamp=bool(clamp))
            wp.launch_tiled(kernel, dim=[m], inputs=[src, dst, model, 1, 0, 1], block_dim=BLOCK_DIM, device=device)
            n = counts[1].numpy().reshape(m, NX).astype(np.int64)
            unit = 2**FIXED_POINT_BITS if landing == "linear" else 1
            assert (n.sum(axis=1) == NX * unit).all(), (dtype, landing, clamp, n.sum(axis=1))
