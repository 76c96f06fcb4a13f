"""The neighbourhood of a fitted point: smooth optima are recognised, the lab model's rough one too."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbwarp.fit import Evaluator, ParameterSpace
from wbwarp.fit.roughness import SHIFT, describe, neighbourhood
from wbwarp.params import ModelOptions, ModelParams
from wbwarp.studies.speeds import StudySetup, build_problems, discover


class Bowl:
    """A smooth cost with its minimum 1 at (L0, b) = (100, 10)."""

    def costs(self, params: ModelParams) -> np.ndarray:
        return 1.0 + ((params.L0 - 100.0) / 50.0) ** 2 + ((params.b - 10.0) / 5.0) ** 2


def test_smooth_optimum_has_neighbours_at_its_cost_and_is_deterministic() -> None:
    best = {"L0": 100.0, "b": 10.0, "D": 1.2, "Q": 0.2, "c": 0.0}
    a = neighbourhood(Bowl(), best, ("L0", "b"), points=16, seed=3)
    assert a == neighbourhood(Bowl(), best, ("L0", "b"), points=16, seed=3)
    assert a["points"] == 16 and a["shift"] == {"L0": SHIFT["L0"], "b": SHIFT["b"]}
    assert a["cost_at_best"] == 1.0 and 0.0 <= a["median_excess"] < 1e-9 and a["below_best"] == 0.0
    assert a["q10"] <= a["median"] <= a["q90"]
    assert neighbourhood(Bowl(), best, ("L0", "b"), points=16, seed=4)["median"] != a["median"]
    assert "16 neighbours" in describe(a) and "L0 +-0.001" in describe(a)


def test_only_fitted_parameters_move() -> None:
    seen: list[ModelParams] = []

    class Spy(Bowl):
        def costs(self, params: ModelParams) -> np.ndarray:
            seen.append(params)
            return super().costs(params)

    neighbourhood(Spy(), {"L0": 100.0, "b": 10.0, "D": 1.2, "Q": 0.2, "c": 0.0}, ("L0",), points=8)
    p = seen[0]
    assert p.members == 9 and p.L0[0] == 100.0
    assert np.all(np.abs(p.L0 - 100.0) <= SHIFT["L0"]) and np.ptp(p.L0) > 0
    assert np.all(p.b == 10.0) and np.all(p.D == 1.2)


@pytest.mark.slow
def test_the_lab_cost_is_rough_below_one_cell(lab_dir: Path) -> None:
    """At the thesis's 2.08 m/s parameters (lap 5 to lap 80), parameter sets within 1e-3 cell
    of L0 score differently (measured: a median shift of about 15 %); a smooth optimum would not."""
    space = ParameterSpace.build(("L0", "b"), {}, {"D": 1.2, "Q": 0.2}, 4450)
    setup = StudySetup(discover(lab_dir, 5, 80, ["2.08ms"]), 4450, 1, 1.0, 5, 80, space, ModelOptions(), "direct",
                       None, "cpu", None)
    ev = Evaluator(build_problems(setup)[0], device="cpu")
    around = neighbourhood(ev, {"L0": 4808.84626, "b": 50.94, "D": 1.2, "Q": 0.2, "c": 0.0}, ("L0", "b"))
    assert np.isfinite(around["cost_at_best"]) and around["cost_at_best"] > 0
    assert around["q90"] > 1.05 * around["q10"]
    assert abs(around["median_excess"]) > 0.02
