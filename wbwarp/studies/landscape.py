"""The landscape driver: the fitting cost over a grid of two parameters, its basins and region (no argparse).

:func:`run_landscape` evaluates a :class:`LandscapeSetup` chunk by chunk
(:func:`wbwarp.fit.landscape.compute_landscape`), here or as Dask tasks on a given
``client`` (the same chunks, so the same costs, bit for bit), writes ``landscape.npy``,
``landscape.nc`` and ``basins.csv``, scores the thesis's published sets of the speed and,
with replicas, re-scores the basins on fresh replicas (their statistical region).
Ctrl-C keeps the finished chunks (:mod:`wbwarp.interrupts`); the stages after the costs are
skipped once an interrupt came.

``landscape.npy`` holds the costs, shape (count of the first parameter, count of the second),
NaN where not evaluated; ``landscape.nc`` the same costs as a netCDF dataset with the parameters
as coordinates, with units (``xarray.open_dataset`` reads it); ``basins.csv`` the distinct local
minima, best first. :meth:`LandscapeOutcome.record` is ``landscape.json``: the axes, basins, the
ranges within ``margin`` of the best (one plain run per point) or the fresh region (replicas:
the re-scored basins within two combined standard errors of the best), the thesis points' costs,
device and timings.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import __version__, interrupts
from ..defaults import LANDSCAPE_BYTES, LANDSCAPE_MEMBERS, batch_members, default_bounds
from ..errors import FieldError, InputError, ref
from ..fit.replicas import FRESH_REPLICAS, ExpectedCost
from ..params import ModelParams

if TYPE_CHECKING:
    from ..fit.evaluator import Evaluator
    from ..fit.landscape import Landscape, LandscapeAxes
    from ..fit.problem import Problem
    from .inputs import RunInputs
    from .sweep_plan import Axis

LANDSCAPE_FILES = ("landscape.npy", "landscape.nc", "basins.csv")
"""What :func:`run_landscape` writes into its folder."""

MAX_AXIS = 10_000_000
"""Most values on one axis of a landscape (the whole grid is checked against memory and time as well)."""

DEFAULT_B_COUNT = 101
"""Default count of b values with one plain run on CUDA: 0 to 100 cells/mm in steps of 1."""


def fine_device(device: str) -> bool:
    """Whether ``device`` resolves to CUDA (the fine default grid and the large chunks)."""
    from ..device import resolve_device

    return resolve_device(device).startswith("cuda")


def default_axes(nx: int, replicas: int = 1, device: str = "auto") -> tuple[tuple[str, np.ndarray], ...]:
    """L0 (cells) and b (cells/mm) over the default bounds of a track of ``nx`` cells: with ``replicas`` > 1
    the expected cost's steps (:data:`~wbwarp.fit.strategy.REPLICA_STEP`), with one replica one cell of L0
    and b in steps of 1 on CUDA, :data:`~wbwarp.fit.strategy.COARSE_STEP` on the CPU."""
    from ..fit.strategy import COARSE_STEP, REPLICA_STEP, GlobalSettings

    if replicas > 1:
        step = REPLICA_STEP[GlobalSettings.for_device(device, replicas).resolution]
    else:
        step = None if fine_device(device) else COARSE_STEP
    lo, hi = default_bounds(nx)["L0"]
    if step is None:
        return ("L0", np.arange(np.ceil(lo), np.floor(hi) + 1.0)), ("b", np.linspace(0.0, 100.0, DEFAULT_B_COUNT))
    b_lo, b_hi = default_bounds(nx)["b"]
    return (("L0", np.linspace(lo, hi, int(np.ceil((hi - lo) / step["L0"])) + 1)),
            ("b", np.linspace(b_lo, b_hi, int(np.ceil((b_hi - b_lo) / step["b"])) + 1)))


def landscape_axis(axis: Axis) -> tuple[str, np.ndarray]:
    """A landscape's axis as (name, values): at least 2 values, at most :data:`MAX_AXIS`, from ``lo`` < ``hi``
    with a finite width; the error names the axis's field (``x`` or ``y``)."""
    if axis.count < 2 or not axis.lo < axis.hi or not np.isfinite(axis.hi - axis.lo):
        raise FieldError(axis.field, axis.shown, "need lo < hi (hi - lo finite too) and count >= 2")
    if axis.count > MAX_AXIS:
        raise FieldError(axis.field, axis.shown, f"count {axis.count} is more than {MAX_AXIS} values on one axis")
    return axis.name, axis.values


def landscape_grid(nx: int, fixed: dict[str, float], replicas: int = 1, device: str = "auto",
                   x: tuple[str, np.ndarray] | None = None, y: tuple[str, np.ndarray] | None = None) -> LandscapeAxes:
    """The grid of the two parameters ``x`` and ``y`` (name, values; by default :func:`default_axes`),
    the others at ``fixed``; refused when both name one parameter, when its costs cannot fit in the
    host's memory, or when its values are not the model's."""
    from ..fit.landscape import LandscapeAxes
    from ..memory import check_host_memory

    default_x, default_y = default_axes(nx, replicas, device)
    x, y = x or default_x, y or default_y
    if x[0] == y[0]:
        raise InputError(f"{ref('x')}/{ref('y')}: both name {x[0]}; choose two different parameters")
    check_host_memory(x[1].size * y[1].size * LANDSCAPE_BYTES, f"{ref('x')}/{ref('y')} ({x[1].size} x {y[1].size} points)")
    rest = {k: v for k, v in fixed.items() if k not in (x[0], y[0])}
    ModelParams.broadcast(1, **rest, **{x[0]: x[1][0], y[0]: y[1][0]})
    return LandscapeAxes((x[0], y[0]), (x[1], y[1]), rest)


@dataclass(frozen=True)
class LandscapeSetup:
    """A landscape, as values.

    ``problem``: what is scored (its ensemble: K replicas per point); ``grid``: the two
    parameters' values and the fixed ones; ``chunk``: grid points per batched simulation
    (None: 5e7 cells a batch, at most 8192 members on CUDA, 256 on the CPU, a point being K
    members); ``basins``: distinct local minima listed, ``separation`` grid steps apart;
    ``margin``: relative cost margin of the single-run confidence region; ``fresh_replicas``:
    N of the basins' re-scoring (K > 1); ``seed``: of the fresh replicas; ``speed``: the
    lab speed (e.g. ``2.08``) whose published thesis sets are scored too (None: none).
    """

    problem: Problem
    grid: LandscapeAxes
    chunk: int | None = None
    basins: int = 10
    separation: int = 2
    margin: float = 0.05
    fresh_replicas: int = FRESH_REPLICAS
    seed: int = 0
    device: str = "auto"
    speed: str | None = None

    def __post_init__(self) -> None:
        if self.chunk is not None and self.chunk < 1:
            raise FieldError("chunk", self.chunk, "must be >= 1")
        if self.basins < 1:
            raise FieldError("basins", self.basins, "must be >= 1")
        if self.separation < 0:
            raise FieldError("separation", self.separation, "must be >= 0")
        if not 0 < self.margin < 1:
            raise FieldError("margin", self.margin, "must lie in (0, 1)")
        if self.fresh_replicas < 1:
            raise FieldError("fresh_replicas", self.fresh_replicas, "must be >= 1")

    @property
    def chunk_size(self) -> int:
        """Grid points per batched simulation."""
        if self.chunk is not None:
            return self.chunk
        from ..fit.strategy import CHUNK

        cells = self.problem.grid.nx * self.problem.grid.ny
        members = LANDSCAPE_MEMBERS if fine_device(self.device) else CHUNK
        return max(1, batch_members(cells, members) // self.problem.replicas)



def landscape_setup(inputs: RunInputs, x: Axis | None = None, y: Axis | None = None,
                    chunk: int | None = None, basins: int = 10, separation: int = 2, margin: float = 0.05,
                    fresh_replicas: int = FRESH_REPLICAS) -> LandscapeSetup:
    """The landscape over the measured problem of ``inputs``: :func:`landscape_grid` of the axes ``x`` and
    ``y`` (:class:`~wbwarp.studies.sweep_plan.Axis`, each checked by :func:`landscape_axis`, its errors naming
    ``x`` or ``y``; None: the default axis) with K = ``inputs.replicas`` replicas (None:
    :data:`~wbwarp.fit.replicas.SEARCH_REPLICAS`), its size checked before the work."""
    from .amplitude_growth import speed_of

    axes = [None if a is None else landscape_axis(replace(a, field=name)) for a, name in ((x, "x"), (y, "y"))]
    inputs = inputs.searched()
    problem = inputs.problem()
    fixed = {k: v for k, v in inputs.model_values().items() if k != "c"}
    grid = landscape_grid(problem.grid.nx, fixed, inputs.replicas, inputs.device, *axes)
    setup = LandscapeSetup(problem, grid, chunk, basins, separation, margin, fresh_replicas, inputs.seed,
                           inputs.device, speed_of(inputs.initial))
    k = problem.replicas  # surfaces per grid point
    inputs.check_run_size(problem.grid, min(setup.chunk_size, grid.members) * k)
    inputs.check_laps_time(problem.grid, grid.members * k, problem.steps, f"{ref('x')}/{ref('y')}")
    return setup


@dataclass
class LandscapeOutcome:
    """What a landscape found: the costs, the basins (rows: rank, the two values, cost, index),
    the thesis sets scored, the fresh region (replicas only) and what a cluster did."""

    setup: LandscapeSetup
    landscape: Landscape
    evaluator: Evaluator
    basins: list[dict[str, Any]] = field(default_factory=list)
    thesis: list[dict[str, Any]] = field(default_factory=list)
    region: dict[str, Any] | None = None
    cluster: dict[str, Any] | None = None
    stopped: bool = False
    """A Ctrl-C after the costs: the thesis points or the fresh region were not (all) scored, or the
    figures not drawn."""

    @property
    def interrupted(self) -> bool:
        """Whether a Ctrl-C cut the chunks, or a later stage."""
        return self.landscape.interrupted or self.stopped

    def summary_lines(self, folder: object) -> list[str]:
        """What the end of the landscape says: its state, the runs done, the best basin, where the results
        (``folder``) are."""
        names, basins = self.setup.grid.names, self.basins
        state = "interrupted" if self.interrupted else "done"
        if self.region is not None:  # the answer: the fresh expected cost, not the lowest of the noisy search costs
            point = self.region["best"]
            best = (f"best {point['source']} at " + ", ".join(f"{n}={point[n]:.6g}" for n in names)
                    + f", fresh {ExpectedCost(**self.region['expected_cost']).describe()}")
        elif basins:
            what = "one run" if self.evaluator.replicas.plain else f"search ensemble of {self.evaluator.replicas.count}"
            best = f"lowest cost {basins[0]['cost']:.6g} ({what}) at " + ", ".join(
                f"{n}={basins[0][n]:.6g}" for n in names)
        else:
            best = "no cost"
        return [f"wbwarp landscape {state}: {self.landscape.evaluations} of {self.setup.grid.members} runs, {best}; "
                f"results in {folder}/"]

    def record(self, *, invocation: dict[str, Any] | None = None, rrd: str | None = None,
               scheduler: str | None = None) -> dict[str, Any]:
        """``landscape.json``; the arguments are what only the caller knows."""
        from ..device import device_description
        from ..records import SCHEMA_VERSION, versions

        s, land, ev = self.setup, self.landscape, self.evaluator
        problem, grid = s.problem, s.grid
        return {
            "command": "landscape", "interrupted": self.interrupted,
            "axes": {n: {"lo": float(a[0]), "hi": float(a[-1]), "count": int(a.size)}
                     for n, a in zip(grid.names, grid.axes)},
            "fixed": grid.fixed, "evaluations": land.evaluations, "members": grid.members,
            "chunk": s.chunk_size, "chunks": grid.chunk_count(s.chunk_size), "basins": self.basins,
            "confidence_region": land.confidence_region(s.margin)
            if np.isfinite(land.costs).any() and ev.replicas.plain else None,
            "replicas": ev.replicas.as_dict(), "region": self.region,
            "thesis_points": self.thesis, "objective": problem.objective.objective, "steps": problem.steps,
            "initial": problem.initial_source, "targets": list(problem.target_sources),
            "grid": vars(problem.grid), "options": problem.options.as_dict(),
            "device": device_description(ev.device_used), "timings_s": vars(ev.timings),
            "versions": versions(cluster=self.cluster is not None),
            "rrd": rrd, "scheduler": scheduler, "cluster": self.cluster,
            "schema_version": SCHEMA_VERSION, "invocation": invocation,
        }


def thesis_points(evaluator: Evaluator, grid: LandscapeAxes, speed: str | None) -> list[dict[str, Any]]:
    """The published thesis sets of ``speed``, scored (none unless the grid is L0 x b)."""
    from ..fit.thesis import published_sets

    sets = published_sets(speed) if speed else {}
    if not sets or set(grid.names) != {"L0", "b"}:
        return []
    labels = list(sets)
    params = ModelParams.broadcast(len(labels), **grid.fixed, L0=[sets[k]["L0"] for k in labels],
                                   b=[sets[k]["b"] for k in labels])
    costs = evaluator.costs(params)
    return [{"label": k, "speed": speed, **sets[k], "cost": float(c)} for k, c in zip(labels, costs)]


def write_basins(path: Path, landscape: Landscape, count: int, separation: int) -> list[dict[str, Any]]:
    """``basins.csv`` (rank, the two values, cost; best first) and its rows."""
    rows = [{"rank": b.rank, **b.position, "cost": b.cost, "index": list(b.index)}
            for b in landscape.basins(count, separation)]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["rank", *landscape.grid.names, "cost"])
        for r in rows:
            w.writerow([r["rank"], *(repr(r[n]) for n in landscape.grid.names), repr(r["cost"])])
    return rows


def write_netcdf(path: Path, landscape: Landscape, objective: str) -> None:
    """The costs as a netCDF (3) dataset: ``cost (NAME1, NAME2)`` on coordinates named by the
    parameters, with units; ``xarray.open_dataset(path)`` reads it (no xarray needed to write)."""
    from scipy.io import netcdf_file

    from ..params import PARAM_UNITS

    with netcdf_file(path, "w", version=2) as nc:
        nc.Conventions = "CF-1.10"
        nc.title = "wbwarp landscape: fitting cost over two parameters"
        nc.source = f"wbwarp {__version__}"
        for name, values in zip(landscape.grid.names, landscape.grid.axes):
            nc.createDimension(name, values.size)
            axis = nc.createVariable(name, "d", (name,))
            axis[:] = values
            axis.units = PARAM_UNITS[name]
            axis.long_name = f"model parameter {name}"
        for name, value in landscape.grid.fixed.items():
            setattr(nc, f"fixed_{name}", float(value))
        cost = nc.createVariable("cost", "d", tuple(landscape.grid.names))
        cost[:] = landscape.costs
        cost.units = "1"
        cost.long_name = f"fitting cost ({objective}); NaN where not evaluated"
        cost.missing_value = np.nan


def recording(landscape: Landscape) -> bytes:
    """The log10 cost as a Rerun tensor, axes named by the parameters: the recording's bytes."""
    import rerun as rr

    from ..viz.recorder import application_id

    rec = rr.RecordingStream(application_id("landscape"))
    binary = rec.binary_stream()
    with np.errstate(divide="ignore", invalid="ignore"):
        log_cost = np.log10(np.where(landscape.costs > 0, landscape.costs, np.nan))
    rec.log("landscape/log10_cost", rr.Tensor(log_cost, dim_names=list(landscape.grid.names)))
    rec.log("landscape/axes", rr.TextDocument("\n".join(
        f"{n}: {a[0]:g} .. {a[-1]:g}, {a.size} values" for n, a in zip(landscape.grid.names, landscape.grid.axes))))
    rec.disconnect()
    return binary.read(flush=False) or b""


def fresh_region(setup: LandscapeSetup, evaluator: Evaluator, grid: LandscapeAxes,
                 basins: list[dict[str, Any]]) -> dict[str, Any]:
    """The listed basins' points on fresh replicas, and those within two combined SE of the best."""
    from ..fit.expected import best_candidate, region, rescore
    from ..fit.replicas import fresh_seed
    from ..fit.space import ParameterSpace

    names = grid.names
    space = ParameterSpace(names, np.array([a[0] for a in grid.axes]), np.array([a[-1] for a in grid.axes]),
                           dict(grid.fixed))
    fresh = evaluator.replicas.fresh(setup.fresh_replicas, fresh_seed(setup.seed))
    points = [(f"basin {b['rank']}", np.array([b[n] for n in names]), b["cost"]) for b in basins]
    candidates = rescore(evaluator, points, space, fresh)
    best = best_candidate(candidates)
    return {**region(candidates, names), "best": {"source": best.source, **best.position},
            "expected_cost": best.expected.as_dict(), "candidates_scored": [c.as_dict() for c in candidates]}


def _on_cluster(client: Any, setup: LandscapeSetup, progress: Any) -> tuple[Landscape, dict[str, Any]]:
    """The chunks as Dask tasks (the same chunks as here, so the same costs) and the workers seen
    and lost; Ctrl-C keeps every chunk finished, as :func:`compute_landscape` does."""
    from ..fit.landscape import Landscape
    from . import cluster, tasks

    grid, chunk = setup.grid, setup.chunk_size
    flat = np.full(grid.members, np.nan)

    def arrived(k: int, costs: np.ndarray) -> None:
        members = grid.chunk_members(k, chunk)
        flat[members] = costs
        progress.update(members.size)

    interrupted = False
    watch = cluster.WorkerWatch(client)
    progress.set_description(f"landscape on {watch.started} Dask worker{'s' if watch.started != 1 else ''}")
    try:
        cluster.map_unordered(client, tasks.landscape_chunk, (setup.problem, grid, chunk, setup.device),
                              range(grid.chunk_count(chunk)), arrived, watch)
    except KeyboardInterrupt:
        interrupted = True
    return Landscape(grid, flat.reshape(grid.shape), interrupted), watch.as_dict()


def run_landscape(setup: LandscapeSetup, folder: Path, *, client: Any = None, progress: Any = None,
                  on_record: Callable[[LandscapeOutcome], None] | None = None) -> LandscapeOutcome:
    """Evaluate ``setup`` and write ``landscape.npy``, ``landscape.nc`` and ``basins.csv`` into ``folder``.

    ``client``: a ``distributed.Client`` whose workers evaluate the chunks (None: here);
    ``progress``: a tqdm-like bar told of every grid point done; ``on_record(outcome)``: called
    after the costs, the thesis points and the region, each time with what is known (e.g. to
    write the record, the costs first). A :class:`~wbwarp.errors.ClusterError` is raised
    when the cluster cannot finish the chunks. ``folder`` must exist and hold none of the three files.
    """
    from ..fit.evaluator import Evaluator
    from ..fit.landscape import compute_landscape
    from ..output import check_unwritten
    from ..progress import bar

    folder = check_unwritten(folder, LANDSCAPE_FILES)

    progress = progress if progress is not None else bar(setup.grid.members, "landscape", "point", quiet=True)
    tell = on_record or (lambda _outcome: None)
    evaluator = Evaluator(setup.problem, device=setup.device)
    workers = None
    if client is None:
        land = compute_landscape(evaluator, setup.grid, setup.chunk_size, 0, lambda _k, m: progress.update(m.size))
    else:
        land, workers = _on_cluster(client, setup, progress)
    outcome = None
    try:
        with interrupts.held():  # the costs are finished: a Ctrl-C from here takes effect once they are kept
            progress.close()
            np.save(folder / "landscape.npy", land.costs)
            write_netcdf(folder / "landscape.nc", land, setup.problem.objective.objective)
            basins = write_basins(folder / "basins.csv", land, setup.basins, setup.separation)
            outcome = LandscapeOutcome(setup, land, evaluator, basins, cluster=workers)
            tell(outcome)
        if not land.interrupted and not interrupts.requested():
            outcome.thesis = thesis_points(evaluator, setup.grid, setup.speed)
            tell(outcome)
        if not evaluator.replicas.plain and basins and not land.interrupted and not interrupts.requested():
            outcome.region = fresh_region(setup, evaluator, setup.grid, basins)
            tell(outcome)
    except KeyboardInterrupt:  # held back to the end of the block above, or in a later stage: the costs stay
        if outcome is None:  # (no interrupts.install: nothing was held, the costs were not kept)
            raise
        outcome.stopped = True
        with interrupts.held():
            tell(outcome)
    return outcome
