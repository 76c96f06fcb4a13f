"""``wbwarp sweep``: the model over a grid (or one parameter at a time) of L0, b, D, Q and initial surfaces.

Members run as batched simulations of ``--chunk`` members. With ``--initial FILE
--target FILE@LAP`` each member is scored with the fitting objective; without targets
the sweep runs ``--steps`` laps and records profile metrics only. Results:
``sweep.csv`` (one row per member), ``sweep.json`` (options, grid, device, versions,
wall time) and ``cost.png`` / ``amplitude.png`` / ``wavelength.png``. An interrupted
sweep keeps its rows in ``DIR.partial/`` and continues with ``--resume`` (see
:mod:`wbwarp.studies.workfolder`).
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import interrupts, surfaces
from ..defaults import DEMO, SURFACES, THESIS, check_steps, resolve_cut_row
from ..device import device_description, resolve_device
from ..errors import ClusterError, InputError
from ..output import OutputDir, write_record
from ..params import ModelParams
from ..profiles import load_profile
from ..progress import bar
from ..records import SweepRecord, invocation, versions
from ..studies.grid import SweepGrid, parse_initials, parse_vary
from ..studies.workfolder import ROWS, WorkFolder, work_path
from . import common
from .scheduler import add_scheduler_option, cluster, cluster_address
from .score import add_target_options, parse_band

if TYPE_CHECKING:
    from ..studies.sweep import SweepSetup
    from ..studies.sweep_plots import SweepTable


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run the model over a grid of parameters and initial surfaces",
                       description="Vary L0, b, D, Q, c (a full grid, or one at a time around --L0 --b --D --Q --c) and the "
                       "initial surface, as batched simulations; score each member against --target profiles when "
                       "given. Writes sweep.csv, sweep.json and heatmaps (two varied parameters) or curves (one).")
    common.add_surface_options(p, "measured initial profile (the lap --start-lap surface); needed by --target and "
                                  "--vary-initial measured")
    common.add_model_options(p)
    add_target_options(p)
    g = p.add_argument_group("sweep")
    g.add_argument("--vary", action="append", default=[], metavar="NAME=LO:HI:COUNT",
                   help="vary L0, b, D, Q or c over COUNT values from LO to HI (linspace; repeatable, a full grid)")
    g.add_argument("--one-at-a-time", action="store_true",
                   help="vary each --vary parameter alone, the others at --L0 --b --D --Q --c, instead of a full grid")
    g.add_argument("--vary-initial", default=None, metavar="LIST",
                   help="initial surfaces, any of measured,flat,random (measured needs --initial; random is scaled "
                        "to its RMS); every parameter set runs from each")
    g.add_argument("--steps", type=int, default=None,
                   help=f"laps without --target (default {DEMO.steps}; {THESIS.steps} with --initial); with targets "
                        "they come from the targets")
    g.add_argument("--chunk", type=int, default=None,
                   help="members per batched simulation (default: as many as keep a batch under 5e7 cells)")
    g.add_argument("--resume", action="store_true",
                   help="continue the interrupted sweep in DIR.partial (run the same command again with --resume)")
    add_scheduler_option(p)
    common.add_output_options(p, "sweep")
    p.set_defaults(func=run)


def _digest(a: np.ndarray) -> str:
    """A short fingerprint of a surface or target, so --resume notices a changed input file."""
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()[:16]


def _surfaces(args: argparse.Namespace, grid: common.Grid,
              names: tuple[str, ...] | None) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Initial surfaces (ny, nx) in mm by name, and where each came from."""
    from ..metrics.spectra import rms

    if names is None:
        h, source = common.initial_surface(args, grid)
        name = "measured" if args.initial else (args.surface or SURFACES.surface)
        return {name: h}, {name: source}
    if args.surface is not None:
        raise InputError("--surface: not with --vary-initial (which names the initial surfaces)")
    measured = None if args.initial is None else surfaces.extrude(load_profile(args.initial, grid.nx, grid.dx_mm), grid.ny)
    out: dict[str, np.ndarray] = {}
    sources: dict[str, str] = {}
    for name in names:
        if name == "measured":
            if measured is None:
                raise InputError("--vary-initial measured: needs --initial FILE")
            out[name], sources[name] = measured, f"file {Path(args.initial).resolve()}"
        elif name == "flat":
            out[name] = surfaces.flat(grid.nx, grid.ny, noise_mm=args.noise_mm, seed=args.seed)
            sources[name] = f"built-in flat noise_mm={args.noise_mm:g}"
        elif measured is None:
            amplitude = SURFACES.amplitude_mm("random", args.amplitude_mm)
            out[name] = surfaces.random(grid.nx, grid.ny, amplitude_mm=amplitude, seed=args.seed)
            sources[name] = f"built-in random amplitude_mm={amplitude:g}"
        else:
            z = surfaces.random(grid.nx, grid.ny, amplitude_mm=SURFACES.random_amplitude_mm, seed=args.seed)
            out[name] = z * (rms(measured.ravel()) / rms(z.ravel()))
            sources[name] = f"built-in random scaled to the RMS of {args.initial} ({rms(measured.ravel()):.4g} mm)"
    return out, sources


def _extremes(grid: SweepGrid) -> ModelParams:
    """Two members holding every parameter's smallest and largest value in the sweep."""
    values = {n: [v] for n, v in grid.base.items()}
    for axis in grid.axes:
        values[axis.name] += [axis.lo, axis.hi]
    return ModelParams.broadcast(2, **{n: np.array([min(v), max(v)]) for n, v in values.items()})


def _setup(args: argparse.Namespace) -> tuple[SweepSetup, common.Grid, dict[str, str], int]:
    """The sweep, its surface grid, where each initial surface came from and the members per
    batch, every size and parameter checked before anything large is allocated."""
    from ..fit.problem import parse_target
    from ..metrics.amplitude import crest_to_trough
    from ..metrics.objectives import MultiTargetObjective
    from ..metrics.spectra import DETERMINISTIC
    from ..studies.sweep import SweepSetup, default_chunk

    initials = parse_initials(args.vary_initial) if args.vary_initial is not None else None
    start, start_source = common.start_lap(args, default=THESIS.start_lap)
    grid = common.grid_from_args(args)
    objective = None
    if args.target:
        if args.initial is None:
            raise InputError("--initial FILE is required with --target")
        targets = [parse_target(t, grid.nx, grid.dx_mm, start)[1] for t in args.target]
        objective = MultiTargetObjective(targets, args.objective, grid.dx_mm, parse_band(args.band), planner=DETERMINISTIC)
        steps = max(objective.laps) - start
        if args.steps is not None and args.steps != steps:
            raise InputError(f"--steps {args.steps}: the targets need {steps} laps from --start-lap (drop --steps)")
    else:
        steps = check_steps(int(common.lab_or_demo(args, "steps")))
    base = {"L0": float(common.lab_or_demo(args, "L0")), "b": float(common.lab_or_demo(args, "b")),
            "D": float(args.D), "Q": float(args.Q), "c": float(args.c)}
    names = initials or ("measured" if args.initial else (args.surface or SURFACES.surface),)
    sweep_grid = SweepGrid(tuple(parse_vary(v) for v in args.vary), args.one_at_a_time, base, names)
    chunk = default_chunk(grid.ny, grid.nx) if args.chunk is None else args.chunk
    if chunk < 1:
        raise InputError(f"--chunk {chunk}: must be >= 1")
    common.check_run_size(args, grid, min(chunk, sweep_grid.points_per_initial))
    found, sources = _surfaces(args, grid, initials)
    labels = {a.name: f"--vary {a.name}" for a in sweep_grid.axes}
    for h in found.values():
        common.check_params(_extremes(sweep_grid), args, h, steps, labels)
    cut_row = resolve_cut_row(args.cut_row, grid.ny)
    for h in found.values():
        crest_to_trough(h[cut_row], grid.dx_mm)  # refuses a grid too short for the amplitude filter
    setup = SweepSetup(sweep_grid, found, common.options_from_args(args), resolve_device(args.device), cut_row,
                       grid.dx_mm, steps, start, objective, start_source)
    return setup, grid, sources, chunk


def _definition(args: argparse.Namespace, setup: SweepSetup, grid: common.Grid) -> dict:
    """Every option that shapes the rows: a resumed sweep must match it."""
    return {
        "grid": setup.grid.as_dict(), "surface_grid": vars(grid), "steps": setup.steps, "start_lap": setup.start_lap,
        "cut_row": setup.cut_row, "options": setup.options.as_dict(), "device": setup.device, "seed": args.seed,
        "initial": None if args.initial is None else str(args.initial), "surface": args.surface,
        "amplitude_mm": args.amplitude_mm, "wavelength_mm": args.wavelength_mm, "noise_mm": args.noise_mm,
        "surfaces_sha256": {k: _digest(v) for k, v in setup.surfaces.items()},
        "targets": list(args.target), "objective": args.objective if args.target else None,
        "band": args.band if args.target else None,
        "targets_sha256": [_digest(t.profile) for t in setup.objective.targets] if setup.objective else [],
    }


def _best(table: SweepTable) -> dict | None:
    """The row of the lowest cost (None without targets)."""
    if not table.has_cost:
        return None
    k = int(np.nanargmin(table.columns["cost"]))
    return {"member": k, "initial": table.initial[k], **{n: float(c[k]) for n, c in table.columns.items()}}


def _run_on_cluster(client, address: str, setup: SweepSetup, todo: list, asked: int | None, largest: int,
                    folder: WorkFolder, progress) -> tuple[int, dict]:
    """The members ``todo`` as Dask tasks of one chunk each, their rows added to ``folder`` in
    member order as they arrive. Returns the chunk size used and what the cluster did
    (workers at the start, seen and lost, and the seconds its workers spent on the chunks).
    Without ``--chunk`` the members are cut into at least 4 chunks per worker (at most
    ``largest`` members each)."""
    from .. import distributed
    from ..studies import tasks
    from ..studies.sweep import chunks

    watch = distributed.WorkerWatch(client)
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

    distributed.map_in_order(client, tasks.sweep_chunk, setup, parts, add,
                             on_done=lambda k: progress.update(len(parts[k])), watch=watch)
    return chunk, {"scheduler": address, **watch.as_dict(), "tasks": len(parts), "worker_compute_s": compute[0]}


def run(args: argparse.Namespace) -> int:
    from ..extras import require

    require("viz", "wbwarp sweep (its figures)", ("matplotlib",))
    from ..studies.sweep import CSV_HEADER, ChunkRunner, check_rows, chunk_params, chunks, format_rows

    address = cluster_address(args)  # checked first, and the cluster reached below before any folder is made
    if args.resume and args.out is None:
        raise InputError("--resume: give --out DIR, the folder of the interrupted sweep")
    setup, grid, sources, chunk = _setup(args)
    if args.resume:
        WorkFolder.check_resumable(args.out)
    members = setup.grid.members()
    cluster_record = None
    with cluster(address) as client:
        dest = common.output_dir(args, "sweep")
        folder = WorkFolder.open(dest, CSV_HEADER, _definition(args, setup, grid), args.resume,
                                 lambda rows, path: check_rows(rows, members, setup.objective is not None, path))
        progress = bar(len(members), "sweep", "member", quiet=args.quiet)
        progress.update(len(folder.rows))

        def kept() -> str:
            return f"{len(folder.rows)} of {len(members)} members done, rows kept in {work_path(dest.shown) / ROWS}"

        try:
            if client is None:
                runner = ChunkRunner(setup)
                for part in chunks(members, len(folder.rows), chunk):
                    t0 = time.perf_counter()
                    final, costs = runner(part[0].initial, chunk_params(part))
                    with interrupts.held():  # the chunk's rows and state are saved whole
                        folder.add(format_rows(part, final, costs, setup.dx_mm), time.perf_counter() - t0)
                    progress.update(len(part))
            else:
                chunk, cluster_record = _run_on_cluster(client, address, setup, members[len(folder.rows):], args.chunk,
                                                        chunk, folder, progress)
        except KeyboardInterrupt:
            progress.close()
            print(f"wbwarp sweep interrupted: {kept()}; run the same command with "
                  "--resume to continue", file=sys.stderr)
            return 130
        except ClusterError as exc:
            progress.close()
            raise InputError(f"--scheduler {address}: {exc}; {kept()}; run the same "
                             "command with --resume to continue (on a working cluster, or without --scheduler)") from None
    progress.close()
    with interrupts.held():  # every row is done: the plots, the record and the publication come whole
        return _finish(args, setup, folder, dest, members, chunk, cluster_record, address, sources)


def _finish(args: argparse.Namespace, setup: SweepSetup, folder: WorkFolder, dest: OutputDir, members: list,
            chunk: int, cluster_record: dict | None, address: str | None, sources: dict[str, str]) -> int:
    """Plots and ``sweep.json`` of a finished sweep, then its folder published."""
    from ..studies.sweep_plots import read_table, write_sweep_plots

    table = read_table(folder.path / ROWS)
    plots = write_sweep_plots(folder.path, setup.grid, table)
    best = _best(table)
    record = SweepRecord(
        options={k: v for k, v in vars(args).items() if k != "func"},
        definition=folder.definition,
        grid=setup.grid.as_dict(),
        members=len(members),
        chunk=chunk,
        cluster=cluster_record,  # this session's, with --scheduler
        start_lap_source=setup.start_lap_source,
        initial_surfaces=sources,
        best=best,
        plots=[p.name for p in plots],
        device=device_description(setup.device),
        versions=versions(cluster=address is not None),
        wall_s=folder.wall_s,  # computing the chunks, all sessions together
        sessions=folder.sessions,
        members_per_s=len(members) / folder.wall_s if folder.wall_s > 0 else None,
        invocation=invocation(args, "sweep"),
    )
    write_record(folder.path / SweepRecord.FILE, record.to_dict())
    folder.finish()
    summary = f"lowest cost {best['cost']:.6g} at member {best['member']}; " if best else ""
    print(f"wbwarp sweep done: {len(members)} members in {folder.wall_s:.2f} s on {setup.device}; "
          f"{summary}results in {dest.shown}/")
    return 0
