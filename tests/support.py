"""Helpers shared by several test modules (imported as ``support``; pytest puts tests/ on the path)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wbwarp import reference
from wbwarp.params import ModelOptions, ModelParams
from wbwarp.simulation import Simulation


def profile_file(path: Path, phase: float) -> Path:
    """A profile file of 64 points 1 mm apart (x in m, height in mm): a sine of about 15.7 mm
    wavelength, shifted by ``phase`` (rad)."""
    x = np.arange(1, 65) * 1e-3
    path.write_text("x\tz\n" + "".join(f"{a:.4f}\t{np.sin(a * 400 + phase):.6f}\n" for a in x))
    return path


def random_case(rng: np.random.Generator, members: int = 4, ny: int = 6, nx: int = 48,
                slope: bool = False) -> tuple[np.ndarray, ModelParams]:
    """Random surfaces (mm) and per-member parameters, with some backward jumps; with
    ``slope``, slope coefficients c of both signs are drawn last."""
    h = rng.normal(0.0, 0.6, size=(members, ny, nx))
    values = {
        "L0": rng.uniform(-3.0, 2.5 * nx, members),
        "b": rng.uniform(-8.0, 8.0, members),
        "D": rng.uniform(0.0, 1.45, members),
        "Q": rng.uniform(0.0, 0.6, members),
    }
    if slope:
        values["c"] = rng.uniform(-30.0, 30.0, members)
    return h, ModelParams.broadcast(members, **values)


def assert_steps_match_reference(sim: Simulation, h: np.ndarray, params: ModelParams, options: ModelOptions,
                                 laps: int) -> None:
    """Step ``sim`` lap by lap against the float64 numpy reference from ``h``, checking every lap.

    Linear landing keeps fractions in fixed point (6e-14 of a grain); the continuous map can
    amplify that by up to 1 + (|b| + |c|) Q per lap, so its tolerance grows by that factor."""
    expected = h.copy()
    growth = float(np.max(1 + (np.abs(params.b) + np.abs(params.c)) * params.Q))
    for lap in range(1, laps + 1):
        sim.run_one_step()
        expected = reference.step(expected, params, options)
        tol = 1e-12 if options.landing != "linear" else 1e-13 * growth ** lap
        np.testing.assert_allclose(sim.heights(), expected, rtol=0, atol=tol, err_msg=f"lap {lap}")


def heights_of_variants(h: np.ndarray, params: ModelParams, options: ModelOptions, device: str, laps: int,
                        variants: list[dict[str, object]]) -> list[np.ndarray]:
    """Heights after ``laps`` laps of one Simulation per keyword set of ``variants`` (kernel variants)."""
    out = []
    for kwargs in variants:
        sim = Simulation(h, params, options, device=device, **kwargs)
        sim.run(laps)
        out.append(sim.heights())
    return out


class InterruptAfterFirstChunk:
    """A progress bar that raises Ctrl-C when told of the first finished chunk."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        pass

    def update(self, n: int) -> None:
        if n:
            raise KeyboardInterrupt

    def close(self) -> None:
        pass
