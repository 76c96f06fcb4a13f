"""The work of one chunk of a study, as plain picklable functions for a Dask worker.

Each function here is what one Dask task runs (:mod:`wbwarp.studies.cluster` submits them);
none of them imports Dask. A worker process keeps, per thread, the last study's
evaluator (its :class:`~wbwarp.simulation.Simulation` buffers, and through Warp's
module cache the compiled kernels and the Warp context) between tasks, keyed by a
token the client gives each study; so only a worker's first chunk of a study pays for
building them.

The rows a chunk returns are the ones the serial command writes for the same members:
the kernel treats members independently and the metrics and costs do not depend on
which other rows share a batch (see :mod:`wbwarp.studies.sweep`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Hashable
from dataclasses import replace
from typing import TypeVar

import numpy as np

from ..fit.evaluator import Evaluator
from ..fit.landscape import LandscapeAxes, chunk_costs
from ..fit.problem import Problem
from ..fit.pso import SwarmObjective
from ..fit.space import ParameterSpace
from .sweep import ChunkRunner, SweepSetup, chunk_params, format_rows
from .sweep_plan import Member

T = TypeVar("T")

_local = threading.local()

WORKER_GPU: int | None = None
"""CUDA device index this worker process runs on (set by the local cluster's worker
plugin, one GPU per worker); ``None``: ``cuda`` means the first visible GPU."""


def worker_device(device: str) -> str:
    """The Warp device this worker uses for a study asked to run on ``device``.

    A GPU study (``auto``, ``cuda``, ``cuda:N``) runs on the worker's own GPU when the
    local cluster assigned one (``cuda:WORKER_GPU``), else on the first GPU it sees
    (give each worker one GPU with ``CUDA_VISIBLE_DEVICES``); ``cpu`` stays ``cpu``.
    """
    if device == "cpu":
        return device
    if WORKER_GPU is not None:
        return f"cuda:{WORKER_GPU}"
    return "cuda:0" if device.startswith("cuda") else device


BUILT: dict[str, int] = {}
"""Evaluators this process has built, by study token (each worker thread builds one per study part)."""


def cached(study: str, part: Hashable, build: Callable[[], T]) -> T:
    """This thread's object for ``part`` of study ``study``, built once; an older study's are dropped."""
    held = getattr(_local, "held", None)
    if held is None or held[0] != study:
        held = _local.held = (study, {})
    if part not in held[1]:
        held[1][part] = build()
        BUILT[study] = BUILT.get(study, 0) + 1
    return held[1][part]


def sweep_chunk(setup: SweepSetup, study: str, members: list[Member]) -> tuple[list[str], float]:
    """The ``sweep.csv`` lines of ``members`` (one initial surface), and the seconds they took here."""
    t0 = time.perf_counter()
    runner = cached(study, None, lambda: ChunkRunner(replace(setup, device=worker_device(setup.device))))
    final, costs = runner(members[0].initial, chunk_params(members))
    return format_rows(members, final, costs, setup.dx_mm), time.perf_counter() - t0


def swarm_costs(group: tuple[list[Problem], ParameterSpace, str], study: str,
                part: tuple[int, np.ndarray]) -> np.ndarray:
    """Costs (G, P) of lockstep swarms' positions (G, P, dims), swarm g against problem g of ``group``
    (problems, parameter space, device); ``part`` is (group index, positions)."""
    problems, space, device = group
    index, positions = part
    objective = cached(study, index, lambda: SwarmObjective(Evaluator(problems, device=worker_device(device)), space))
    return objective(positions)


def landscape_chunk(study_setup: tuple[Problem, LandscapeAxes, int, str], study: str, chunk: int) -> np.ndarray:
    """Costs of chunk ``chunk`` of a landscape; ``study_setup`` is (problem, grid, chunk size, device)."""
    problem, grid, chunk_size, device = study_setup
    evaluator = cached(study, None, lambda: Evaluator(problem, device=worker_device(device)))
    return chunk_costs(evaluator, grid, chunk, chunk_size)
