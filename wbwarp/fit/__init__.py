"""Fitting the model to measured profiles: batched objectives and PSO."""

from .problem import BatchedObjective, parse_target
from .pso import FitResult, run_pso
from .space import ParameterSpace

__all__ = ["BatchedObjective", "FitResult", "ParameterSpace", "parse_target", "run_pso"]
