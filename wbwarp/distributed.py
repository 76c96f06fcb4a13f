"""Chunks of a study as tasks on a Dask cluster: what ``--scheduler ADDRESS`` does.

Only the commands given ``--scheduler`` import this module (and with it Dask).

- ``--scheduler local`` starts a :class:`distributed.LocalCluster` on this machine: one
  single-threaded worker process per GPU when there are GPUs (each pinned to its own
  GPU by :class:`GpuPerWorker`), else one per CPU core this process may use (Warp's CPU
  kernels run on one thread, so a core is a worker's share).
- ``--scheduler tcp://host:8786`` connects to a cluster the user started with
  ``dask scheduler`` and ``dask worker`` (give each worker one GPU, e.g. with
  ``CUDA_VISIBLE_DEVICES`` or dask-cuda, and ``--nthreads 1``).

The study's fixed part (surfaces, targets, model) is scattered once to every worker;
each chunk is one task running a plain function of :mod:`wbwarp.studies.tasks`, which
keeps its evaluator between tasks. Results come back in completion order and are
handed to the caller in chunk order, so the caller writes exactly what a serial run
writes. A task whose worker dies is run again on another worker (Dask reschedules
the work of a lost worker, and :data:`RETRIES` more attempts follow an error).
"""

from __future__ import annotations

import contextlib
import logging
import os
import uuid
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
from distributed import Client, LocalCluster, WorkerPlugin, as_completed

from .device import cuda_count
from .errors import InputError
from .studies import tasks

CONNECT_TIMEOUT_S = 30
"""Seconds to reach the scheduler, and to wait for its first worker."""

RETRIES = 3
"""Extra attempts of a chunk whose task raised (a lost worker's chunks are rescheduled anyway)."""


class GpuPerWorker(WorkerPlugin):
    """Pins worker ``k`` of a local cluster (workers are named 0, 1, ...) to GPU ``k mod gpus``."""

    def __init__(self, gpus: int) -> None:
        self.gpus = gpus

    def setup(self, worker: Any) -> None:
        tasks.WORKER_GPU = int(worker.name) % self.gpus


def local_layout() -> tuple[int, int]:
    """(workers, GPUs) of ``--scheduler local`` on this machine."""
    gpus = cuda_count()
    if gpus:
        return gpus, gpus
    return max(1, len(os.sched_getaffinity(0))), 0


@contextlib.contextmanager
def connect(address: str) -> Iterator[Client]:
    """A client of the cluster at ``address`` (``local``: a new LocalCluster, closed afterwards).

    Dask's own log lines below errors are silenced in this process (the scheduler of a
    local cluster runs here), its notices about closing connections entirely, and a local
    cluster's workers log nothing (a chunk's error reaches this process as its exception).
    """
    logging.getLogger("distributed").setLevel(logging.ERROR)
    logging.getLogger("distributed.batched").setLevel(logging.CRITICAL)
    if address == "local":
        workers, gpus = local_layout()
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL) as local, \
                Client(local, set_as_default=False) as client:  # the user's own dask setup stays as it was
            if gpus:
                client.register_plugin(GpuPerWorker(gpus))
            yield client
        return
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise InputError(f"--scheduler {address}: cannot reach a Dask scheduler there ({exc})") from None
    with client:
        try:
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
        except TimeoutError:
            raise InputError(f"--scheduler {address}: the scheduler has no workers "
                             f"(none joined within {CONNECT_TIMEOUT_S} s; start some with `dask worker {address}`)")
        yield client


def worker_count(client: Client) -> int:
    """Workers connected to the scheduler now."""
    return len(client.scheduler_info(n_workers=-1)["workers"])


def study_token() -> str:
    """A new key under which workers keep this study's evaluators."""
    return uuid.uuid4().hex


def map_unordered(client: Client, fn: Callable[..., Any], shared: Any, items: Sequence[Any],
                  on_result: Callable[[int, Any], None]) -> None:
    """Run ``fn(shared, study, item)`` for every item as one task each, and call
    ``on_result(k, result)`` as each item k finishes (in any order).

    ``shared`` goes to every worker once; ``study`` is a new token under which the
    workers keep their evaluators. On any exception (Ctrl-C included) the tasks not
    yet finished are cancelled.
    """
    study = study_token()
    [shared_future] = client.scatter([shared], broadcast=True, hash=False)
    futures = [client.submit(fn, shared_future, study, item, retries=RETRIES, pure=False) for item in items]
    position = {f.key: k for k, f in enumerate(futures)}
    try:
        with client.as_current():  # as_completed finds the client here, not in dask's global default
            for future in as_completed(futures):
                result = future.result()
                future.release()
                on_result(position[future.key], result)
    finally:
        client.cancel([f for f in futures if not f.done()])
        client.cancel([shared_future])


def map_in_order(client: Client, fn: Callable[..., Any], shared: Any, items: Sequence[Any],
                 on_result: Callable[[int, Any], None], on_done: Callable[[int], None] | None = None) -> None:
    """As :func:`map_unordered`, but ``on_result(k, result)`` is called in item order
    (k = 0, 1, ...) as soon as items 0..k are all done; ``on_done(k)`` is told when item k
    finishes (in any order, for progress)."""
    finished: dict[int, Any] = {}
    following = 0

    def arrived(k: int, result: Any) -> None:
        nonlocal following
        finished[k] = result
        if on_done is not None:
            on_done(k)
        while following in finished:
            on_result(following, finished.pop(following))
            following += 1

    map_unordered(client, fn, shared, items, arrived)


class ClusterSwarmObjective:
    """Lockstep swarms on a cluster: positions (S, P, dims) -> costs (S, P), swarm s against problem s.

    The S problems are cut into ``groups`` contiguous groups (at most one per worker),
    each scattered once; every call is one task per group, each evaluated on its
    worker as :class:`~wbwarp.fit.pso.SwarmObjective` does for the whole batch. Member
    costs do not depend on the batch they ran in, so the costs are those of the serial
    objective, bit for bit.
    """

    def __init__(self, client: Client, problems: Sequence[Any], space: Any, device: str, groups: int) -> None:
        self.client = client
        self.study = study_token()
        edges = [round(k * len(problems) / groups) for k in range(groups + 1)]
        self.bounds = [(a, b) for a, b in zip(edges, edges[1:]) if b > a]
        self.shared = [client.scatter((list(problems[a:b]), space, device), broadcast=True, hash=False)
                       for a, b in self.bounds]

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        futures = [self.client.submit(tasks.swarm_costs, shared, self.study, (g, positions[a:b]), retries=RETRIES,
                                      pure=False) for g, (shared, (a, b)) in enumerate(zip(self.shared, self.bounds))]
        try:
            return np.concatenate(self.client.gather(futures))
        finally:
            self.client.cancel([f for f in futures if not f.done()])
