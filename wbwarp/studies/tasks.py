"""The work of one chunk of a study, as plain picklable functions for a Dask worker.

Each function here is what one Dask task runs (:mod:`wbwarp.distributed` submits them);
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
from collections.abc import Callable
from dataclasses import replace
from typing import TypeVar

import numpy as np

from .grid import Member
from .speeds import MultiSpeedObjective
from .sweep import ChunkRunner, SweepSetup, chunk_params, format_rows

T = TypeVar("T")

_local = threading.local()

WORKER_GPU: int | None = None
"""CUDA device index this worker process runs on (set by the local cluster's worker
plugin, one GPU per worker); ``None``: ``cuda`` means the first visible GPU."""


def worker_device(device: str) -> str:
    """The Warp device this worker uses for a study resolved to ``device`` on the client.

    A CUDA study runs on the worker's own GPU (``cuda:WORKER_GPU``); elsewhere on the
    first GPU the worker sees (give each worker one GPU with ``CUDA_VISIBLE_DEVICES``).
    """
    if not device.startswith("cuda"):
        return device
    return "cuda:0" if WORKER_GPU is None else f"cuda:{WORKER_GPU}"


def cached(token: str, build: Callable[[], T]) -> T:
    """This thread's object for study ``token``, built once; an older study's is dropped."""
    held = getattr(_local, "held", None)
    if held is None or held[0] != token:
        held = _local.held = (token, build())
    return held[1]


def sweep_chunk(setup: SweepSetup, token: str, members: list[Member]) -> tuple[list[str], float]:
    """The ``sweep.csv`` lines of ``members`` (one initial surface), and the seconds they took here."""
    t0 = time.perf_counter()
    runner = cached(token, lambda: ChunkRunner(replace(setup, device=worker_device(setup.device))))
    final, costs = runner(members[0].initial, chunk_params(members))
    return format_rows(members, final, costs, setup.dx_mm), time.perf_counter() - t0


def speed_costs(objective: MultiSpeedObjective, token: str, positions: np.ndarray) -> np.ndarray:
    """Costs (S, P) of the particle positions (S, P, dims) of the speeds ``objective`` holds."""
    local = cached(token, lambda: replace(objective, device=worker_device(objective.device)))
    return local(positions)

