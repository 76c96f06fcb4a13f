"""Fitting the model to measured profiles: problems, the batched evaluator, PSO.

- :class:`Problem` (:mod:`wbwarp.fit.problem`): initial surface, targets, objective, model;
- :class:`Evaluator` (:mod:`wbwarp.fit.evaluator`): a batch of parameters -> profiles, costs;
- :class:`ParameterSpace` (:mod:`wbwarp.fit.space`): fitted names, bounds, fixed values;
- :func:`run_pso` and :class:`SwarmObjective` (:mod:`wbwarp.fit.pso`): pyswarms over an evaluator;
- :class:`FitResult` (:mod:`wbwarp.fit.pso_results`): what a PSO fit gives;
- :class:`Replicas` and :class:`ExpectedCost` (:mod:`wbwarp.fit.replicas`): the expected cost of a chaotic model.

The fit driver (the protocol of ``wbwarp fit``) is :func:`wbwarp.studies.fitting.run_fit`.

Names are imported on first use, so ``import wbwarp.fit`` loads neither warp nor pyswarms.
"""

from __future__ import annotations

import importlib
from typing import Any

_HOMES = {
    "Problem": "problem", "load_target": "problem",
    "Evaluator": "evaluator", "Evaluation": "evaluator", "Timings": "evaluator",
    "ParameterSpace": "space",
    "FitResult": "pso_results", "SwarmObjective": "pso", "run_pso": "pso",
    "Replicas": "replicas", "ExpectedCost": "replicas",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module 'wbwarp.fit' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
