"""Helpers shared by several test modules (imported as ``support``; pytest puts tests/ on the path)."""

from __future__ import annotations

import numpy as np

from wbwarp.params import ModelParams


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


class InterruptAfterFirstChunk:
    """A progress bar that raises Ctrl-C when told of the first finished chunk."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        pass

    def update(self, n: int) -> None:
        if n:
            raise KeyboardInterrupt

    def close(self) -> None:
        pass
