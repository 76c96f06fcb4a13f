"""Reproduction of the thesis code's published output (seed_reference) and lap-80 runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbwarp import surfaces
from wbwarp.params import ModelOptions, ModelParams
from wbwarp.profiles import load_profile
from wbwarp.simulation import Simulation

LAPS = (10, 20, 40, 80)


@pytest.mark.parametrize("ny", [40, 1])
def test_reproduces_thesis_code_output(lab_dir: Path, seed_ref_dir: Path, ny: int, device: str) -> None:
    """2.08 m/s lap 5 -> laps 10, 20, 40, 80 (cellbedform, float64) within 1e-4 mm."""
    lap05 = load_profile(lab_dir / "2.08ms" / "lap05.txt", nx=4450)
    params = ModelParams.broadcast(1, L0=4808.85, b=50.94, D=1.2, Q=0.2)
    sim = Simulation(surfaces.extrude(lap05, ny), params, ModelOptions("cellbedform", dtype="float64"), device=device)
    for lap in LAPS:
        sim.run(lap - 5 - sim.step)
        z = sim.profiles(ny // 2)[0]
        expected = np.loadtxt(seed_ref_dir / f"lap{lap:02d}.txt")
        assert np.max(np.abs((z - z.mean()) - expected)) < 1e-4, f"lap {lap}"


def test_float32_drifts_from_thesis_output(lab_dir: Path, seed_ref_dir: Path, device: str) -> None:
    """MODEL.md: float32 cannot reproduce the thesis code (landings near rounding flip)."""
    lap05 = load_profile(lab_dir / "2.08ms" / "lap05.txt", nx=4450)
    params = ModelParams.broadcast(1, L0=4808.85, b=50.94, D=1.2, Q=0.2)
    sim = Simulation(lap05[None], params, ModelOptions("cellbedform", dtype="float32"), device=device)
    sim.run(75)
    z = sim.profiles(0)[0].astype(np.float64)
    assert np.max(np.abs((z - z.mean()) - np.loadtxt(seed_ref_dir / "lap80.txt"))) > 1e-3


SPEEDS = ["0.52", "0.78", "1.03", "1.29", "1.55", "2.08", "2.61", "3.15"]


@pytest.mark.parametrize("speed", SPEEDS)
def test_every_speed_matches_thesis_scheme(lab_dir: Path, speed: str, device: str) -> None:
    """For each speed's lap-5 surface, the Warp run (4450 x 40) equals the numpy
    transcription of the thesis code (wbwarp.reference) at lap 80 within 1e-4 mm."""
    from wbwarp import reference

    lap05 = load_profile(lab_dir / f"{speed}ms" / "lap05.txt", nx=4450)
    params = ModelParams.broadcast(1, L0=4808.85, b=50.94, D=1.2, Q=0.2)
    options = ModelOptions("cellbedform", dtype="float64")
    sim = Simulation(surfaces.extrude(lap05, 40), params, options, device=device)
    sim.run(75)
    expected = reference.run(lap05[None, None, :], params, options, 75)[0, 0]
    assert np.max(np.abs(sim.profiles(20)[0] - expected)) < 1e-4
