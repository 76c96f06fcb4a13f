"""The sweep driver: the members of a :class:`~wbwarp.studies.sweep.SweepSetup` into a resumable work
folder, here or as Dask tasks on a given ``client`` (no argparse).

:func:`run_sweep` adds each chunk's rows to a :class:`~wbwarp.studies.workfolder.WorkFolder` in
member order, its state saved whole (a Ctrl-C keeps every finished chunk, and the same
command with ``--resume`` continues after them); :func:`sweep_definition` is the identity a
resumed sweep must match; :func:`finish_sweep` writes the plots and ``sweep.json`` of a finished
sweep and publishes its folder (:func:`sweep_record` is ``sweep.json``).
:func:`initial_surfaces` builds the named initial surfaces of ``--vary-initial``.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import interrupts, surfaces
from ..defaults import SURFACES, THESIS, check_steps, resolve_cut_row
from ..errors import FieldError, ref
from ..params import ModelParams
from ..profiles import load_profile

if TYPE_CHECKING:
    from ..grid import Grid
    from ..records import SweepRecord
    from .inputs import RunInputs
    from .sweep import SweepSetup
    from .sweep_plan import Axis, Member, SweepPlan
    from .sweep_table import SweepTable
    from .workfolder import WorkFolder


def digest(a: np.ndarray) -> str:
    """A short fingerprint of a surface or target, so a resumed sweep notices a changed input."""
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()[:16]


def extremes(grid: SweepPlan) -> ModelParams:
    """Two members holding every parameter's smallest and largest value in the sweep."""
    values = {n: [v] for n, v in grid.base.items()}
    for axis in grid.axes:
        values[axis.name] += [axis.lo, axis.hi]
    return ModelParams.broadcast(2, **{n: np.array([min(v), max(v)]) for n, v in values.items()})


def initial_surfaces(names: tuple[str, ...], nx: int, ny: int, dx_mm: float, *, initial: Path | None,
                     noise_mm: float, amplitude_mm: float | None, seed: int
                     ) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The initial surfaces (ny, nx) in mm named ``measured`` (the profile file ``initial``, extruded),
    ``flat`` (``noise_mm`` of noise) or ``random`` (``amplitude_mm``; with ``initial``, scaled to its
    RMS), and where each came from."""
    from ..metrics.spectra import rms

    measured = None if initial is None else surfaces.extrude(load_profile(initial, nx, dx_mm), ny)
    out: dict[str, np.ndarray] = {}
    sources: dict[str, str] = {}
    for name in names:
        if name == "measured":
            out[name], sources[name] = measured, f"file {Path(initial).resolve()}"
        elif name == "flat":
            out[name] = surfaces.flat(nx, ny, noise_mm=noise_mm, seed=seed)
            sources[name] = f"built-in flat noise_mm={noise_mm:g}"
        elif measured is None:
            amplitude = SURFACES.amplitude_mm("random", amplitude_mm)
            out[name] = surfaces.random(nx, ny, amplitude_mm=amplitude, seed=seed)
            sources[name] = f"built-in random amplitude_mm={amplitude:g}"
        else:
            z = surfaces.random(nx, ny, amplitude_mm=SURFACES.random_amplitude_mm, seed=seed)
            out[name] = z * (rms(measured.ravel()) / rms(z.ravel()))
            sources[name] = f"built-in random scaled to the RMS of {initial} ({rms(measured.ravel()):.4g} mm)"
    return out, sources



def sweep_surfaces(inputs: RunInputs, grid: Grid, names: tuple[str, ...] | None) -> tuple[dict, dict[str, str]]:
    """Initial surfaces (ny, nx) in mm by name (``names``: those of ``vary_initial``; None: the inputs'
    one), and where each came from."""
    if names is None:
        h, source = inputs.initial_surface(grid)
        name = "measured" if inputs.initial else (inputs.surface or SURFACES.surface)
        return {name: h}, {name: source}
    if inputs.surface is not None:
        raise FieldError("surface", None, f"not with {ref('vary_initial')} (which names the initial surfaces)")
    if "measured" in names and inputs.initial is None:
        raise FieldError("vary_initial", "measured", f"needs {ref('initial')} FILE")
    return initial_surfaces(names, grid.nx, grid.ny, grid.dx_mm, initial=inputs.initial, noise_mm=inputs.noise_mm,
                            amplitude_mm=inputs.amplitude_mm, seed=inputs.seed)


def sweep_setup(inputs: RunInputs, vary: tuple[Axis, ...], one_at_a_time: bool = False,
                vary_initial: tuple[str, ...] | None = None,
                chunk: int | None = None) -> tuple[SweepSetup, Grid, dict[str, str], int]:
    """The sweep of ``vary`` (a full grid, or ``one_at_a_time`` around the inputs' values) from each
    surface of ``vary_initial`` (default the inputs' one), its surface grid, where each initial surface
    came from and the members per batch (``chunk``; default :func:`~.sweep.default_chunk`), every size
    and parameter checked before anything large is allocated."""
    from ..device import resolve_device
    from ..metrics.amplitude import crest_to_trough
    from ..metrics.objectives import MultiTargetObjective
    from ..metrics.spectra import DETERMINISTIC
    from .sweep import SweepSetup, default_chunk
    from .sweep_plan import SweepPlan

    start, start_source = inputs.start(default=THESIS.start_lap)
    grid = inputs.grid()
    objective = None
    if inputs.targets:
        if inputs.initial is None:
            raise FieldError("initial", None, f"FILE is required with {ref('targets')}")
        objective = MultiTargetObjective(inputs.load_targets(grid, start), inputs.objective, grid.dx_mm, inputs.band,
                                         planner=DETERMINISTIC)
        steps = max(objective.laps) - start
        inputs.check_target_laps(steps)
    else:
        steps = check_steps(int(inputs.lab_or_demo("steps")))
    base = {k: float(v) for k, v in inputs.model_values().items()}
    names = vary_initial or ("measured" if inputs.initial else (inputs.surface or SURFACES.surface),)
    plan = SweepPlan(tuple(vary), one_at_a_time, base, names)
    chunk = default_chunk(grid.ny, grid.nx) if chunk is None else chunk
    if chunk < 1:
        raise FieldError("chunk", chunk, "must be >= 1")
    inputs.check_run_size(grid, min(chunk, plan.points_per_initial))
    found, sources = sweep_surfaces(inputs, grid, vary_initial)
    labels = {a.name: "vary" for a in plan.axes}
    cut_row = resolve_cut_row(inputs.cut_row, grid.ny)
    for h in found.values():
        inputs.check_params(extremes(plan), h, steps, labels)
        crest_to_trough(h[cut_row], grid.dx_mm)  # refuses a grid too short for the amplitude filter
    setup = SweepSetup(plan, found, inputs.options(), resolve_device(inputs.device), cut_row, grid.dx_mm, steps,
                       start, objective, start_source)
    return setup, grid, sources, chunk


def sweep_definition(setup: SweepSetup, inputs: RunInputs, grid: Grid, *, targets: list[str] | None = None,
                     band: str | None = None) -> dict[str, Any]:
    """Every value that shapes the rows of the sweep ``setup`` of ``inputs`` on the surface ``grid``: a resumed
    sweep must match it (:meth:`~wbwarp.studies.workfolder.WorkFolder.open`).

    ``targets`` and ``band`` are kept as written (the command line's ``FILE@LAP`` and ``LO:HI`` texts,
    so a sweep resumes only with the same text); by default they are written from ``inputs``.
    """
    if targets is None:
        targets = [f"{file}@{lap}" for file, lap in inputs.targets]
    if band is None and inputs.band is not None:
        band = f"{float(inputs.band[0])!r}:{float(inputs.band[1])!r}"
    scored = bool(inputs.targets)
    return {
        "grid": setup.grid.as_dict(), "surface_grid": vars(grid), "steps": setup.steps, "start_lap": setup.start_lap,
        "cut_row": setup.cut_row, "options": setup.options.as_dict(), "device": setup.device, "seed": inputs.seed,
        "initial": None if inputs.initial is None else str(inputs.initial), "surface": inputs.surface,
        "amplitude_mm": inputs.amplitude_mm, "wavelength_mm": inputs.wavelength_mm, "noise_mm": inputs.noise_mm,
        "surfaces_sha256": {k: digest(v) for k, v in setup.surfaces.items()},
        "targets": list(targets), "objective": inputs.objective if scored else None, "band": band if scored else None,
        "targets_sha256": [digest(t.profile) for t in setup.objective.targets] if setup.objective else [],
    }


def _on_cluster(client: Any, setup: SweepSetup, todo: list[Member], asked: int | None, largest: int,
                folder: WorkFolder, progress: Any) -> tuple[int, dict[str, Any]]:
    """The members ``todo`` as Dask tasks of one chunk each, their rows added to ``folder`` in member
    order as they arrive; the chunk size used and what the cluster did. Without ``asked`` the members
    are cut into at least 4 chunks per worker (at most ``largest`` members each)."""
    from . import cluster, tasks
    from .sweep import chunks

    watch = cluster.WorkerWatch(client)
    workers = max(1, watch.started)
    chunk = asked if asked is not None else max(1, min(largest, -(-len(todo) // (4 * workers))))
    parts = list(chunks(todo, 0, chunk))
    progress.set_description(f"sweep on {workers} Dask worker{'s' if workers > 1 else ''}")
    clock = [time.perf_counter()]
    compute = [0.0]

    def add(k: int, result: tuple[list[str], float]) -> None:
        now = time.perf_counter()
        folder.add(result[0], now - clock[0])
        compute[0] += result[1]
        clock[0] = now

    cluster.map_in_order(client, tasks.sweep_chunk, setup, parts, add,
                         on_done=lambda k: progress.update(len(parts[k])), watch=watch)
    return chunk, {**watch.as_dict(), "tasks": len(parts), "worker_compute_s": compute[0]}


def run_sweep(setup: SweepSetup, folder: WorkFolder, chunk: int, *, client: Any = None, asked: int | None = None,
              progress: Any = None) -> tuple[int, dict[str, Any] | None]:
    """The members of ``setup`` not yet in ``folder``, ``chunk`` members a batch; the chunk size used and
    what a cluster did (None without ``client``).

    ``client``: a ``distributed.Client`` whose workers run the chunks (``asked``: the chunk size
    given, else ``chunk`` is the largest); ``progress``: a tqdm-like bar told of every member done.
    A Ctrl-C (``KeyboardInterrupt``) or a :class:`~wbwarp.errors.ClusterError` propagates, every
    finished chunk kept in ``folder``.
    """
    from ..progress import bar
    from .sweep import ChunkRunner, chunk_params, chunks, format_rows

    members = setup.grid.members()
    progress = progress if progress is not None else bar(len(members), "sweep", "member", quiet=True)
    if client is not None:
        return _on_cluster(client, setup, members[len(folder.rows):], asked, chunk, folder, progress)
    runner = ChunkRunner(setup)
    for part in chunks(members, len(folder.rows), chunk):
        t0 = time.perf_counter()
        final, costs = runner(part[0].initial, chunk_params(part))
        with interrupts.held():  # the chunk's rows and state are saved whole
            folder.add(format_rows(part, final, costs, setup.dx_mm), time.perf_counter() - t0)
        progress.update(len(part))
    return chunk, None


def best_row(table: Any) -> dict[str, Any] | None:
    """The row of the lowest cost of a :class:`~wbwarp.studies.sweep_table.SweepTable` (None without targets)."""
    if not table.has_cost:
        return None
    k = int(np.nanargmin(table.columns["cost"]))
    return {"member": k, "initial": table.initial[k], **{n: float(c[k]) for n, c in table.columns.items()}}


def sweep_record(setup: SweepSetup, folder: WorkFolder, chunk: int, *, cluster: dict[str, Any] | None,
                 sources: dict[str, str], best: dict[str, Any] | None, plots: list[str],
                 options: dict[str, Any] | None = None, invocation: dict[str, Any] | None = None) -> SweepRecord:
    """``sweep.json`` of a finished sweep; ``options`` and ``invocation`` are the caller's."""
    from ..device import device_description
    from ..records import SweepRecord, versions

    members = len(setup.grid.members())
    return SweepRecord(
        options=options or {}, definition=folder.definition, grid=setup.grid.as_dict(), members=members, chunk=chunk,
        cluster=cluster,  # this session's, on a cluster
        start_lap_source=setup.start_lap_source, initial_surfaces=sources, best=best, plots=plots,
        device=device_description(setup.device), versions=versions(cluster=cluster is not None),
        wall_s=folder.wall_s,  # computing the chunks, all sessions together
        sessions=folder.sessions, members_per_s=members / folder.wall_s if folder.wall_s > 0 else None,
        invocation=invocation)


def finish_sweep(setup: SweepSetup, folder: WorkFolder, chunk: int, *, cluster: dict[str, Any] | None,
                 sources: dict[str, str],
                 draw: Callable[[Path, SweepPlan, SweepTable], list[Path]] | None = None,
                 options: dict[str, Any] | None = None,
                 invocation: dict[str, Any] | None = None) -> tuple[SweepRecord, dict[str, Any] | None]:
    """The end of a sweep whose every row is in ``folder``: its plots (``draw(folder, grid, table)``,
    e.g. :func:`wbwarp.report.sweep_figures.write_sweep_plots`; none without it), ``sweep.json``
    (:func:`sweep_record`), then the folder published in place of ``DIR``, all held whole against a
    Ctrl-C. The record and the row of the lowest cost (None without targets)."""
    from ..output import write_record
    from ..records import SweepRecord
    from .sweep_table import read_table
    from .workfolder import ROWS

    with interrupts.held():
        table = read_table(folder.path / ROWS)
        plots = draw(folder.path, setup.grid, table) if draw is not None else []
        best = best_row(table)
        record = sweep_record(setup, folder, chunk, cluster=cluster, sources=sources, best=best,
                              plots=[p.name for p in plots], options=options, invocation=invocation)
        write_record(folder.path / SweepRecord.FILE, record.to_dict())
        folder.finish()
    return record, best
