"""The slope term of the saltation law, L = L0 + b h + c s: kernel against reference,
c = 0 unchanged, conservation, periodicity (seeded random inputs)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from wbwarp import reference
from wbwarp.params import BACKWARDS, LANDINGS, SCHEMES, ModelOptions, ModelParams
from wbwarp.simulation import Simulation

from support import assert_steps_match_reference, random_case

COMBOS = list(itertools.product(SCHEMES, LANDINGS, BACKWARDS))


def slope_case(seed: int, members: int = 4, ny: int = 5, nx: int = 40):
    """Random surfaces and parameters with slope coefficients of both signs."""
    return random_case(np.random.default_rng(seed), members, ny, nx, slope=True)


def test_reference_slope_is_the_centred_periodic_difference() -> None:
    nx = 64
    x = np.arange(nx)
    h = np.sin(2 * np.pi * x / nx)[None, None, :]
    s = reference.slope(h)[0, 0]
    # centred difference of a sine: cos times sin(k) / 1, with k = 2 pi / nx
    np.testing.assert_allclose(s, np.cos(2 * np.pi * x / nx) * np.sin(2 * np.pi / nx), atol=1e-15)
    ramp = np.arange(5.0)[None, None, :]
    np.testing.assert_array_equal(reference.slope(ramp)[0, 0], [-1.5, 1.0, 1.0, 1.0, -1.5])


@pytest.mark.parametrize("scheme,landing,backward", COMBOS)
def test_slope_kernel_matches_reference(scheme: str, landing: str, backward: str, device: str) -> None:
    h, params = slope_case(11)
    options = ModelOptions(scheme, landing, backward, "float64")
    assert_steps_match_reference(Simulation(h, params, options, device=device), h, params, options, 6)


@pytest.mark.parametrize("scheme,landing", list(itertools.product(SCHEMES, LANDINGS)))
def test_slope_changes_the_run_and_c_zero_is_the_plain_law(scheme: str, landing: str, device: str) -> None:
    """A member with c = 0 in a batch compiled with the slope term (another member has
    c != 0) has the same bits as the plain kernel's run; the c != 0 member differs."""
    h, params = slope_case(12, members=2)
    options = ModelOptions(scheme, landing, "clamp", "float64")
    mixed = ModelParams.broadcast(2, L0=params.L0, b=params.b, D=params.D, Q=params.Q, c=[0.0, 25.0])
    batch = Simulation(h, mixed, options, device=device)
    batch.run(12)
    plain = ModelParams.broadcast(2, L0=params.L0, b=params.b, D=params.D, Q=params.Q)
    alone = Simulation(h, plain, options, device=device)
    alone.run(12)
    assert not plain.has_slope and mixed.has_slope
    np.testing.assert_array_equal(batch.heights()[0], alone.heights()[0])
    assert np.abs(batch.heights()[1] - alone.heights()[1]).max() > 1e-3
    np.testing.assert_array_equal(reference.run(h, mixed, options, 12)[0], reference.run(h, plain, options, 12)[0])


@pytest.mark.parametrize("scheme,landing,backward", COMBOS)
def test_slope_conserves_mass(scheme: str, landing: str, backward: str, device: str) -> None:
    h, params = slope_case(13, members=3, ny=4, nx=36)
    sim = Simulation(h, params, ModelOptions(scheme, landing, backward, "float64"), device=device)
    sim.run(25)
    np.testing.assert_allclose(sim.total_height(), h.sum(axis=(1, 2)), rtol=0, atol=1e-9)


@pytest.mark.parametrize("scheme,landing", list(itertools.product(SCHEMES, LANDINGS)))
def test_slope_is_periodic(scheme: str, landing: str, device: str) -> None:
    """Shifting the initial surface by k cells along x (and y) shifts the result alike."""
    h, params = slope_case(14, members=2, ny=4, nx=30)
    options = ModelOptions(scheme, landing, "allow", "float64")
    runs = []
    for shift in ((0, 0), (7, 3)):
        sim = Simulation(np.roll(h, shift, axis=(2, 1)), params, options, device=device)
        sim.run(15)
        runs.append(sim.heights())
    np.testing.assert_array_equal(np.roll(runs[0], (7, 3), axis=(2, 1)), runs[1])


def test_reset_switches_between_plain_and_slope_kernels(device: str) -> None:
    h, params = slope_case(15, members=2, ny=3, nx=32)
    options = ModelOptions("cellbedform", "nearest", "clamp", "float64")
    plain = ModelParams.broadcast(2, L0=params.L0, b=params.b, D=params.D, Q=params.Q)
    sim = Simulation(h, plain, options, device=device)
    sim.run(5)
    sim.reset(params=params)
    sim.run(5)
    fresh = Simulation(h, params, options, device=device)
    fresh.run(5)
    np.testing.assert_array_equal(sim.heights(), fresh.heights())
    sim.reset(params=plain)
    sim.run(5)
    np.testing.assert_allclose(sim.heights(), reference.run(h, plain, options, 5), rtol=0, atol=1e-12)


def test_simulate_c_reaches_the_kernel(tmp_path) -> None:
    import json

    from wbwarp import surfaces
    from wbwarp.cli.main import main

    out = tmp_path / "s"
    assert main(["simulate", "--nx", "48", "--ny", "3", "--steps", "6", "--c", "12.5", "--device", "cpu",
                 "--out", str(out), "--quiet"]) == 0
    assert json.loads((out / "run.json").read_text())["params"]["c"] == 12.5
    h0 = surfaces.builtin_surface("random", 48, 3, dx_mm=1.0, seed=0, amplitude_mm=1.0)
    params = ModelParams.broadcast(1, L0=40.0, b=5.0, c=12.5)
    expected = reference.run(h0, params, ModelOptions(), 6)
    np.testing.assert_allclose(np.load(out / "final.npy"), expected, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_score_fit_sweep_speeds_take_c(lab_dir, tmp_path, capsys) -> None:
    """--c in score (changes the cost), --fit L0,b,c, --vary c=..., and speeds --fit ...,c."""
    import csv
    import json

    from wbwarp.cli.main import main

    d = lab_dir / "2.08ms"
    lab = ["--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80", "--device", "cpu",
           "--L0", "4808.84625969", "--b", "50.93852038"]
    costs = []
    for c in ("0", "300"):
        assert main(["score", *lab, "--c", c]) == 0
        costs.append(json.loads(capsys.readouterr().out)["cost"])
    assert costs[0] == pytest.approx(139.536, rel=1e-3) and costs[1] != costs[0]
    out = tmp_path / "f"
    assert main(["fit", "--replicas", "1", *lab, "--fit", "L0,b,c", "--method", "pso", "--particles", "3", "--iters", "1", "--out", str(out), "--quiet"]) == 0
    best = json.loads((out / "fit.json").read_text())["best"]
    assert -4450 <= best["c"] <= 4450 and best["c"] != 0
    out = tmp_path / "w"
    assert main(["sweep", *lab, "--vary", "c=-100:100:3", "--out", str(out), "--quiet"]) == 0
    with (out / "sweep.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["c"]) for r in rows] == [-100.0, 0.0, 100.0]
    assert float(rows[1]["cost"]) == pytest.approx(costs[0], rel=1e-12)
    out = tmp_path / "sp"
    assert main(["speeds", "--replicas", "1", str(lab_dir), "--speeds", "2.08", "--fit", "L0,c", "--method", "pso", "--particles", "2",
                 "--iters", "1",
                 "--device", "cpu", "--quiet", "--out", str(out)]) == 0
    with (out / "speeds.csv").open(newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert float(row["c"]) != 0 and float(row["b"]) == 50.94
