"""Chunks of a study as tasks on a Dask cluster: what ``--scheduler`` and ``--scheduler-file`` do.

Only the commands given one of them import this module (and with it Dask); the address is
checked (:func:`check_address`, :func:`address_from_file`, :func:`address_from_config`) and
the cluster reached (:func:`connect`) before any output folder is made, so a failed connect
leaves nothing.

- ``--scheduler local`` starts a cluster on this machine: with GPUs and dask-cuda
  installed a ``dask_cuda.LocalCUDACluster`` (one worker per GPU, each seeing only its
  own), with GPUs but no dask-cuda a :class:`distributed.LocalCluster` of one worker per
  GPU pinned by :class:`GpuPerWorker` (the fallback), without GPUs one single-threaded
  worker process per CPU core this process may use (Warp's CPU kernels run on one thread).
  Its scratch space (``dask-scratch-space``, the scheduler's and the workers') lies in a
  temporary folder of its own (Dask's ``temporary-directory`` and ``local_directory``),
  removed with the cluster, so nothing is left in ``$TMPDIR``.
- An address (``tcp://host:8786``), ``--scheduler-file FILE`` or ``--scheduler config``
  (Dask's ``scheduler-address``, e.g. ``$DASK_SCHEDULER_ADDRESS``) connects to a cluster
  the user started (``dask scheduler`` and ``dask worker --nthreads 1``, or ``dask cuda
  worker`` on GPU machines). The client's and the workers' package versions are compared
  first (``Client.get_versions(check=True)``, wbwarp, Warp and numpy included).

The study's fixed part (surfaces, targets, model) is one task of its own whose input the
scheduler keeps, so when the workers holding it die it is computed again on the next
worker instead of being lost (data scattered to workers has no such copy). Each chunk is
one task running a plain function of :mod:`wbwarp.studies.tasks`, which keeps its
evaluator between tasks. Results come back in completion order and are handed to the
caller in chunk order, so the caller writes exactly what a serial run writes. A task
whose worker dies is run again on another worker (Dask reschedules the work of a lost
worker, and :data:`RETRIES` more attempts follow an error). When the cluster cannot go
on (no worker left for :data:`NO_WORKERS_GRACE_S`, the scheduler gone, a task lost too
often) a :class:`ClusterError` says so in one line; the commands add what was kept and
how to go on (a sweep's ``--resume``).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import tempfile
import time
import uuid
import warnings
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import CancelledError
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import dask.config
import numpy as np
from distributed import Client, LocalCluster, WorkerPlugin, wait

from ..device import cuda_count, usable_cpu_count
from ..errors import ClusterError, FieldError, InputError, excerpt, ref
from . import tasks

SCHEMES = ("tcp", "tls", "ucx")
"""Address schemes of a Dask scheduler that wbwarp accepts (``host:port`` means ``tcp://``)."""

CONNECT_TIMEOUT_S = 5
"""Seconds to reach the scheduler (a refused or unroutable address fails after this)."""

WORKERS_TIMEOUT_S = 30
"""Seconds to wait for a reached scheduler's first worker."""

NO_WORKERS_GRACE_S = 15
"""Seconds a running study waits for a worker to (re)join when the cluster has none."""

POLL_S = 0.5
"""Seconds between two looks at the cluster while tasks run."""

RETRIES = 3
"""Extra attempts of a chunk whose task raised (a lost worker's chunks are rescheduled anyway)."""

CHECKED_PACKAGES = ("wbwarp", "warp", "numpy", "pyswarms", "pyFFTW")
"""Packages whose versions must be the same on the client and every worker (besides Dask's own)."""


def check_address(address: str, where: str = ref("scheduler")) -> str:
    """``address`` as Dask takes it (``host:port`` -> ``tcp://host:port``), or one line saying
    what is wrong with it (starting with ``where``, the setting that gave it)."""
    text = address.strip()
    parts = urlsplit(text if "://" in text else f"tcp://{text}")
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme not in SCHEMES or not parts.hostname or port is None or parts.path not in ("", "/") \
            or parts.query or parts.fragment:
        raise InputError(f"{where} {excerpt(address, 80)}: not a Dask scheduler address (expected 'local', "
                         f"'config' or {'|'.join(SCHEMES)}://HOST:PORT, e.g. tcp://127.0.0.1:8786)")
    return f"{parts.scheme}://{parts.netloc}"


def address_from_file(path: Path) -> str:
    """The checked address in the JSON file ``dask scheduler --scheduler-file FILE`` wrote."""
    try:
        data: Any = json.loads(path.read_text())
    except FileNotFoundError:
        raise FieldError("scheduler_file", path, "no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FieldError("scheduler_file", path, f"not a scheduler file ({excerpt(exc, 80)})") from None
    address = data.get("address") if isinstance(data, dict) else None
    if not isinstance(address, str):
        raise FieldError("scheduler_file", path, "names no scheduler address (no \"address\" text in it)")
    return check_address(address, f"{ref('scheduler_file')} {path}: address")


def address_from_config() -> str:
    """The checked scheduler of Dask's configuration (``scheduler-address``, else ``scheduler-file``)."""
    address = dask.config.get("scheduler-address", None)
    if address:
        return check_address(str(address), f"{ref('scheduler')} config: scheduler-address")
    file = dask.config.get("scheduler-file", None)
    if file:
        return address_from_file(Path(os.path.expanduser(str(file))))
    raise FieldError("scheduler", "config", "Dask's configuration names no scheduler (set $DASK_SCHEDULER_ADDRESS, "
                     "or scheduler-address in ~/.config/dask/*.yaml)")


class GpuPerWorker(WorkerPlugin):
    """Pins worker ``k`` of a local cluster (workers are named 0, 1, ...) to GPU ``k mod gpus``.

    The fallback for machines without dask-cuda, whose ``LocalCUDACluster`` gives each
    worker its own ``CUDA_VISIBLE_DEVICES`` instead."""

    def __init__(self, gpus: int) -> None:
        self.gpus = gpus

    def setup(self, worker: Any) -> None:
        tasks.WORKER_GPU = int(worker.name) % self.gpus


def local_layout() -> tuple[int, int]:
    """(workers, GPUs) of ``--scheduler local`` on this machine."""
    gpus = cuda_count()
    if gpus:
        return gpus, gpus
    return usable_cpu_count(), 0


@contextlib.contextmanager
def _quiet_dask_logs() -> Iterator[None]:
    """Dask's log lines below errors silenced, its notices about closing connections entirely,
    while the cluster is used (the scheduler of a local cluster runs in this process); the
    levels are restored afterwards."""
    loggers = {name: logging.getLogger(name) for name in ("distributed", "distributed.batched")}
    levels = {name: log.level for name, log in loggers.items()}
    loggers["distributed"].setLevel(logging.ERROR)
    loggers["distributed.batched"].setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for name, log in loggers.items():
            log.setLevel(levels[name])


@contextlib.contextmanager
def _local_cluster(scratch: str) -> Iterator[Any]:
    workers, gpus = local_layout()
    common = dict(threads_per_worker=1, host="127.0.0.1", dashboard_address="127.0.0.1:0",
                  silence_logs=logging.CRITICAL, local_directory=scratch)
    if gpus:
        try:
            from dask_cuda import LocalCUDACluster
        except ImportError:
            LocalCUDACluster = None  # noqa: N806 - the plugin below pins the GPUs instead
        if LocalCUDACluster is not None:
            with LocalCUDACluster(n_workers=workers, **common) as cluster:
                yield cluster, 0
            return
    with LocalCluster(n_workers=workers, processes=True, **common) as cluster:
        yield cluster, gpus


def _close(client: Client) -> None:
    """Close ``client`` without waiting long on a cluster that is gone."""
    with contextlib.suppress(Exception):
        client.close(timeout=CONNECT_TIMEOUT_S)


def check_versions(client: Client, address: str) -> None:
    """Refuse a cluster whose workers run other versions of Dask's packages or of
    :data:`CHECKED_PACKAGES` than this client (one line naming the packages)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # optional packages that differ are only a warning to Dask
        try:
            client.get_versions(check=True, packages=list(CHECKED_PACKAGES))
        except ValueError:
            found = client.get_versions(packages=list(CHECKED_PACKAGES))
        else:
            return
    mine = found["client"]["packages"]
    differ = sorted({p for w in found["workers"].values() if isinstance(w, dict)
                     for p, v in w.get("packages", {}).items() if mine.get(p) != v})
    said = ", ".join(f"{p} {mine.get(p)} here" for p in differ) or "Dask's packages"
    raise ClusterError(f"{ref('scheduler')} {address}: the workers run other package versions than this client "
                       f"({said}); install the same versions on both")


@contextlib.contextmanager
def connect(address: str) -> Iterator[Client]:
    """A client of the cluster at ``address`` (``local``: a new local cluster, closed afterwards).

    Any failure to reach a scheduler, a scheduler without workers or mismatched versions
    is a :class:`ClusterError` (one line); a local cluster's workers log nothing (a
    chunk's error reaches this process as its exception).
    """
    with _quiet_dask_logs():
        if address == "local":
            with tempfile.TemporaryDirectory(prefix="wbwarp-dask-") as scratch, \
                    dask.config.set({"temporary-directory": scratch}), _local_cluster(scratch) as (local, gpus), \
                    Client(local, set_as_default=False) as client:  # the user's own dask setup stays as it was
                if gpus:
                    client.register_plugin(GpuPerWorker(gpus))
                yield client
            return
        try:
            client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except Exception as exc:  # noqa: BLE001 - whatever Dask raises, the scheduler was not reached
            raise ClusterError(f"{ref('scheduler')} {address}: cannot reach a Dask scheduler there "
                               f"({excerpt(exc, 120)})") from None
        try:
            try:
                client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
            except TimeoutError:
                raise ClusterError(f"{ref('scheduler')} {address}: the scheduler has no workers (none joined within "
                                   f"{WORKERS_TIMEOUT_S} s; start some with `dask worker {address}`)") from None
            check_versions(client, address)
            yield client
        finally:
            _close(client)


def worker_names(client: Client) -> set[str]:
    """Addresses of the workers connected to the scheduler now."""
    return set(client.scheduler_info(n_workers=-1)["workers"])


@dataclass
class WorkerWatch:
    """Which workers a study saw: its record's ``workers`` (at the start), ``workers_seen``
    and ``workers_lost`` (seen, but gone at the last look)."""

    client: Client
    seen: set[str] = field(default_factory=set)
    now: set[str] = field(default_factory=set)
    started: int = 0
    _without_since: float | None = None

    def __post_init__(self) -> None:
        self.look()
        self.started = len(self.now)

    def look(self) -> None:
        """Take the scheduler's list of workers; a :class:`ClusterError` when the scheduler is
        gone or no worker has been there for :data:`NO_WORKERS_GRACE_S`."""
        try:
            self.now = worker_names(self.client)
        except Exception as exc:  # noqa: BLE001 - the scheduler cannot be asked: it is gone
            raise ClusterError(f"lost the Dask scheduler ({excerpt(exc, 80)})") from None
        self.seen |= self.now
        if self.now:
            self._without_since = None
            return
        self._without_since = self._without_since or time.monotonic()
        if time.monotonic() - self._without_since > NO_WORKERS_GRACE_S:
            raise ClusterError(f"every Dask worker was lost ({len(self.seen)} seen) and none joined within "
                               f"{NO_WORKERS_GRACE_S} s")

    def as_dict(self) -> dict[str, int]:
        return {"workers": self.started, "workers_seen": len(self.seen), "workers_lost": len(self.seen - self.now)}


def study_token() -> str:
    """A new key under which workers keep this study's evaluators."""
    return uuid.uuid4().hex


def _keep(value: Any) -> Any:
    return value


def share(client: Client, value: Any) -> Any:
    """``value`` as a future that survives the loss of every worker holding it: a task
    returning it, whose input the scheduler keeps, so Dask computes it again when needed."""
    return client.submit(_keep, value, pure=False)


def _each_result(client: Client, futures: list, watch: WorkerWatch, on_result: Callable[[int, Any], None]) -> None:
    """``on_result(k, result)`` for futures[k] as each finishes, the cluster watched meanwhile;
    a task that failed for the cluster's sake (lost, cancelled) is a :class:`ClusterError`,
    a task's own exception is raised as it is."""
    from distributed.scheduler import KilledWorker

    position = {f.key: k for k, f in enumerate(futures)}
    pending = set(futures)
    while pending:
        try:
            with client.as_current():  # wait finds the client here, not in dask's global default
                done, pending = wait(pending, timeout=POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        for future in sorted(done, key=lambda f: position[f.key]):
            try:
                result = future.result()
            except (CancelledError, KilledWorker) as exc:  # CancelledError: FutureCancelledError too
                raise ClusterError(f"a task was lost with its workers ({excerpt(exc, 80)})") from None
            future.release()
            on_result(position[future.key], result)
        watch.look()


def map_unordered(client: Client, fn: Callable[..., Any], shared: Any, items: Sequence[Any],
                  on_result: Callable[[int, Any], None], watch: WorkerWatch | None = None) -> None:
    """Run ``fn(shared, study, item)`` for every item as one task each, and call
    ``on_result(k, result)`` as each item k finishes (in any order).

    ``shared`` is one recomputable task (:func:`share`); ``study`` is a new token under
    which the workers keep their evaluators. ``watch`` counts the workers seen and lost.
    On any exception (Ctrl-C included) the tasks not yet finished are cancelled.
    """
    watch = watch or WorkerWatch(client)
    study = study_token()
    shared_future = share(client, shared)
    futures = [client.submit(fn, shared_future, study, item, retries=RETRIES, pure=False) for item in items]
    try:
        _each_result(client, futures, watch, on_result)
    finally:
        with contextlib.suppress(Exception):  # a cluster that is gone has nothing left to cancel
            client.cancel([f for f in futures if not f.done()])
            client.cancel([shared_future])


def map_in_order(client: Client, fn: Callable[..., Any], shared: Any, items: Sequence[Any],
                 on_result: Callable[[int, Any], None], on_done: Callable[[int], None] | None = None,
                 watch: WorkerWatch | None = None) -> None:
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

    map_unordered(client, fn, shared, items, arrived, watch)


class ClusterSwarmObjective:
    """Lockstep swarms on a cluster: positions (S, P, dims) -> costs (S, P), swarm s against problem s.

    The S problems are cut into ``groups`` contiguous groups (at most one per worker),
    each shared once (:func:`share`); every call is one task per group, each evaluated on
    its worker as :class:`~wbwarp.fit.pso.SwarmObjective` does for the whole batch. Member
    costs do not depend on the batch they ran in, so the costs are those of the serial
    objective, bit for bit.
    """

    def __init__(self, client: Client, problems: Sequence[Any], space: Any, device: str, groups: int,
                 watch: WorkerWatch | None = None) -> None:
        self.client = client
        self.watch = watch or WorkerWatch(client)
        self.study = study_token()
        edges = [round(k * len(problems) / groups) for k in range(groups + 1)]
        self.bounds = [(a, b) for a, b in zip(edges, edges[1:]) if b > a]
        self.shared = [share(client, (list(problems[a:b]), space, device)) for a, b in self.bounds]

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        futures = [self.client.submit(tasks.swarm_costs, shared, self.study, (g, positions[a:b]), retries=RETRIES,
                                      pure=False) for g, (shared, (a, b)) in enumerate(zip(self.shared, self.bounds))]
        costs: list[Any] = [None] * len(futures)
        try:
            _each_result(self.client, futures, self.watch, costs.__setitem__)
        finally:
            with contextlib.suppress(Exception):
                self.client.cancel([f for f in futures if not f.done()])
        return np.concatenate(costs)

