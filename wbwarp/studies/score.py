"""The score driver: the objective of a problem at one parameter set, as a JSON-able summary (no argparse)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..fit.problem import Problem
    from ..params import ModelParams


def score(problem: Problem, params: ModelParams, device: str = "auto") -> dict[str, Any]:
    """Run ``problem`` at ``params`` (one member) and say its cost, L0 mod nx (cells), the laps and, per
    target, the measured and modelled dominant wavelengths (mm)."""
    from ..fit.evaluator import Evaluator
    from ..metrics.spectra import dominant_wavelength

    evaluator = Evaluator(problem, device=device)
    result = evaluator.evaluate(params)
    per_lap = []
    for source, target in zip(problem.target_sources, problem.targets):
        model = result.profiles[target.lap][0]
        per_lap.append({
            "file": source, "lap": target.lap,
            "target_wavelength_mm": dominant_wavelength(target.profile, problem.grid.dx_mm)[0],
            "model_wavelength_mm": dominant_wavelength(model - model.mean(), problem.grid.dx_mm)[0],
        })
    return {
        "cost": float(result.costs[0]), "objective": problem.objective.objective, "params": params.as_dict(0),
        "L0_mod_nx": float(np.mod(params.L0[0], problem.grid.nx)),
        "steps": evaluator.steps, "start_lap": problem.start_lap,
        "start_lap_source": problem.start_lap_source, "grid": vars(problem.grid),
        "options": problem.options.as_dict(), "device": evaluator.device_used,
        "targets": per_lap,
    }
