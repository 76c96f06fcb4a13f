"""``wbwarp landscape``: the fitting cost over a grid of two parameters, its basins and confidence region.

Writes ``landscape.npy`` (costs, shape (count of the first parameter, count of the
second)), the same costs as ``landscape.nc`` (a netCDF dataset with the parameters as
coordinates, with units: ``xarray.open_dataset`` reads it), ``basins.csv`` (the distinct local minima, best first), ``landscape.png``
(log-colour heatmap with the best point and the thesis's points marked),
``landscape.json`` (axes, best, basins, the ranges within ``--margin`` of the best,
the thesis points' costs, device, wall time) and, with ``--rrd``, a Rerun recording of
the heatmap. The grid is evaluated in chunks of ``--chunk`` grid points
(:func:`wbwarp.fit.landscape.chunk_costs`); Ctrl-C keeps the finished chunks.

With ``--replicas K`` > 1 (the default, 16) each point's cost is the expected cost over K
replicas (:mod:`wbwarp.fit.replicas`), the default grid is the expected cost's
(:data:`wbwarp.fit.strategy.REPLICA_STEP`: 20 cells of L0 x 2 cells/mm of b on CUDA, 100 x
10 on the CPU), and the listed basins' points are re-scored on ``--fresh-replicas`` fresh
replicas: ``region`` in landscape.json holds those within two combined standard errors of
the best (the 5 % margin region of a single-run landscape is only given with K = 1).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import __version__, interrupts
from ..defaults import LANDSCAPE_MEMBERS, batch_members, default_bounds
from ..errors import ClusterError, InputError, excerpt
from ..memory import check_host_memory
from ..params import PARAM_NAMES, ModelParams
from ..records import SCHEMA_VERSION, invocation, versions
from . import common
from .scheduler import add_scheduler_option, cluster, cluster_address
from .score import add_replica_options, add_target_options, build_problem

if TYPE_CHECKING:
    from ..fit.evaluator import Evaluator
    from ..fit.landscape import Landscape, LandscapeGrid

MAX_AXIS = 10_000_000
"""Most values on one axis (the whole grid is checked against memory and time as well)."""
LANDSCAPE_BYTES = 64
"""Host bytes per landscape point: its cost, and the basin search's temporaries over the grid."""

DEFAULT_B_COUNT = 101
"""Default count of b values: 0 to 100 cells/mm in steps of 1."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("landscape", help="the fitting cost over a grid of two parameters: basins, confidence region, heatmap",
                       description="Evaluate the objective on a grid of two parameters over the default fit bounds "
                       "(L0 -nx/4 to 1.6 nx, b 0 to 100), in batched chunks. With --replicas K > 1 (default 16) each "
                       "point is the expected cost over K replicas, on a grid of 20 cells of L0 x 2 cells/mm of b on "
                       "CUDA (100 x 10 on the CPU), and the basins are re-scored on fresh replicas: their statistical "
                       "region is reported. With --replicas 1: the plain cost at one cell of L0 x 1 cell/mm of b on "
                       "CUDA (831 500 runs), every 50 cells x 5 cells/mm on the CPU (166 x 21), and the ranges within "
                       "--margin of the best.")
    common.add_surface_options(p, "measured initial profile (the lap --start-lap surface)")
    common.add_model_options(p)
    add_target_options(p)
    g = p.add_argument_group("landscape")
    g.add_argument("--x", default=None, metavar="NAME=LO:HI:COUNT",
                   help="first parameter (default L0 over -nx/4:1.6nx: with replicas every 20 cells on CUDA, 100 on "
                        "the CPU; with --replicas 1 every cell on CUDA, 50 on the CPU)")
    g.add_argument("--y", default=None, metavar="NAME=LO:HI:COUNT",
                   help="second parameter (default b over 0:100: with replicas every 2 on CUDA, 10 on the CPU; with "
                        "--replicas 1 every 1 on CUDA, 5 on the CPU)")
    g.add_argument("--chunk", type=int, default=None,
                   help="grid points per batched simulation (default: 5e7 cells a batch, at most 8192 members on CUDA, "
                        "256 on the CPU, a point being K members, so the bar moves and Ctrl-C keeps finished chunks)")
    g.add_argument("--basins", type=int, default=10, help="distinct local minima listed (default 10)")
    g.add_argument("--separation", type=int, default=2, help="grid steps between two distinct minima (default 2)")
    g.add_argument("--margin", type=float, default=0.05, help="confidence region: relative cost margin (default 0.05)")
    from ..fit.replicas import FRESH_REPLICAS, SEARCH_REPLICAS

    r = add_replica_options(p, SEARCH_REPLICAS)
    r.add_argument("--fresh-replicas", type=int, default=FRESH_REPLICAS,
                   help=f"fresh replicas on which the basins are re-scored for the region (default {FRESH_REPLICAS})")
    add_scheduler_option(p)
    common.add_output_options(p, "landscape")
    g2 = p.add_argument_group("Rerun recording")
    g2.add_argument("--rrd", type=Path, default=None, metavar="FILE", help="also write the heatmap as a Rerun recording")
    p.set_defaults(func=run)


def parse_axis(text: str, option: str) -> tuple[str, np.ndarray]:
    """``NAME=LO:HI:COUNT`` -> (name, linspace values)."""
    name, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or len(parts) != 3:
        raise InputError(f"{option} {text}: expected NAME=LO:HI:COUNT (e.g. L0=-1000:7000:801)")
    if name not in PARAM_NAMES:
        raise InputError(f"{option} {text}: unknown parameter {name!r} (choose from {', '.join(PARAM_NAMES)})")
    try:
        lo, hi, count = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise InputError(f"{option} {text}: LO and HI must be numbers and COUNT an integer") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi and np.isfinite(hi - lo)) or count < 2:
        raise InputError(f"{option} {excerpt(text)}: need finite LO < HI (HI - LO finite too) and COUNT >= 2")
    if count > MAX_AXIS:
        raise InputError(f"{option} {excerpt(text)}: COUNT {count} is more than {MAX_AXIS} values on one axis")
    return name, np.linspace(lo, hi, count)


def default_axes(nx: int, step: dict[str, float] | None = None) -> tuple[tuple[str, np.ndarray], tuple[str, np.ndarray]]:
    """L0 and b over the default bounds: every ``step`` (cells, cells/mm; an entry of
    :data:`~wbwarp.fit.strategy.REPLICA_STEP` or :data:`~wbwarp.fit.strategy.COARSE_STEP`), else at one
    cell of L0 and b in steps of 1 (the default on CUDA with one replica)."""
    lo, hi = default_bounds(nx)["L0"]
    if step is None:
        return ("L0", np.arange(np.ceil(lo), np.floor(hi) + 1.0)), ("b", np.linspace(0.0, 100.0, DEFAULT_B_COUNT))
    b_lo, b_hi = default_bounds(nx)["b"]
    return (("L0", np.linspace(lo, hi, int(np.ceil((hi - lo) / step["L0"])) + 1)),
            ("b", np.linspace(b_lo, b_hi, int(np.ceil((b_hi - b_lo) / step["b"])) + 1)))


def _grid(args: argparse.Namespace, nx: int, fixed: dict[str, float], fine: bool) -> LandscapeGrid:
    from ..fit.landscape import LandscapeGrid
    from ..fit.strategy import COARSE_STEP, REPLICA_STEP, GlobalSettings

    if args.replicas > 1:
        step = REPLICA_STEP[GlobalSettings.for_device(args.device, args.replicas).resolution]
    else:
        step = None if fine else COARSE_STEP
    dx, dy = default_axes(nx, step)
    x = parse_axis(args.x, "--x") if args.x else dx
    y = parse_axis(args.y, "--y") if args.y else dy
    if x[0] == y[0]:
        raise InputError(f"--x/--y: both name {x[0]}; choose two different parameters")
    members = x[1].size * y[1].size
    check_host_memory(members * LANDSCAPE_BYTES, f"--x/--y ({x[1].size} x {y[1].size} points)")
    rest = {k: v for k, v in fixed.items() if k not in (x[0], y[0])}
    ModelParams.broadcast(1, **rest, **{x[0]: x[1][0], y[0]: y[1][0]})
    return LandscapeGrid((x[0], y[0]), (x[1], y[1]), rest)


def _thesis_points(problem, evaluator: Evaluator, grid: LandscapeGrid, initial: Path | None) -> list[dict]:
    """The published thesis sets for this speed (by the initial file's folder), scored here."""
    from ..fit.thesis import published_sets
    from ..studies.amplitude_growth import speed_of

    speed = speed_of(initial) if initial is not None else None
    sets = published_sets(speed) if speed else {}
    if not sets or set(grid.names) != {"L0", "b"}:
        return []
    labels = list(sets)
    params = ModelParams.broadcast(len(labels), **grid.fixed, L0=[sets[k]["L0"] for k in labels],
                                   b=[sets[k]["b"] for k in labels])
    costs = evaluator.costs(params)
    return [{"label": k, "speed": speed, **sets[k], "cost": float(c)} for k, c in zip(labels, costs)]


def _write_basins(path: Path, landscape: Landscape, count: int, separation: int) -> list[dict]:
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


def _record_rrd(landscape: Landscape) -> bytes:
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


def _region(problem, evaluator: Evaluator, landscape: Landscape, basins: list[dict], args: argparse.Namespace) -> dict:
    """The listed basins' points on fresh replicas, and those within two combined SE of the best."""
    from ..fit.expected import best_candidate, region, rescore
    from ..fit.replicas import fresh_seed
    from ..fit.space import ParameterSpace

    names = landscape.grid.names
    space = ParameterSpace(names, np.array([a[0] for a in landscape.grid.axes]),
                           np.array([a[-1] for a in landscape.grid.axes]), dict(landscape.grid.fixed))
    fresh = evaluator.replicas.fresh(args.fresh_replicas, fresh_seed(args.seed))
    points = [(f"basin {b['rank']}", np.array([b[n] for n in names]), b["cost"]) for b in basins]
    candidates = rescore(evaluator, points, space, fresh)
    best = best_candidate(candidates)
    return {**region(candidates, names), "best": {"source": best.source, **best.position},
            "expected_cost": best.expected.as_dict(), "candidates_scored": [c.as_dict() for c in candidates]}


def _on_cluster(client, problem, grid: LandscapeGrid, chunk: int, device: str, progress) -> tuple[Landscape, dict]:
    """The landscape's chunks as Dask tasks (the same chunks as here, so the same costs), and
    the workers seen and lost; Ctrl-C keeps every chunk finished, as :func:`compute_landscape` does."""
    from .. import distributed
    from ..fit.landscape import Landscape
    from ..studies import tasks

    flat = np.full(grid.members, np.nan)

    def arrived(k: int, costs: np.ndarray) -> None:
        members = grid.chunk_members(k, chunk)
        flat[members] = costs
        progress.update(members.size)

    interrupted = False
    watch = distributed.WorkerWatch(client)
    progress.set_description(f"landscape on {watch.started} Dask worker{'s' if watch.started != 1 else ''}")
    try:
        distributed.map_unordered(client, tasks.landscape_chunk, (problem, grid, chunk, device),
                                  range(grid.chunk_count(chunk)), arrived, watch)
    except KeyboardInterrupt:
        interrupted = True
    return Landscape(grid, flat.reshape(grid.shape), interrupted), watch.as_dict()


def run(args: argparse.Namespace) -> int:
    from ..extras import require

    require("viz", "wbwarp landscape (its figures)", ("matplotlib",))
    from ..device import device_description, resolve_device
    from ..fit.evaluator import Evaluator
    from ..fit.strategy import CHUNK
    from ..fit.landscape import compute_landscape
    from ..output import write_bytes_atomic, written_whole
    from ..progress import bar

    address = cluster_address(args)  # checked first, and the cluster reached below before any folder is made
    if not args.target or args.initial is None:
        raise InputError("--initial FILE and --target FILE@LAP are required")
    if args.basins < 1 or args.separation < 0 or not (0 < args.margin < 1):
        raise InputError("--basins must be >= 1, --separation >= 0 and --margin in (0, 1)")
    problem = build_problem(args)
    fixed = {"L0": common.lab_or_demo(args, "L0"), "b": common.lab_or_demo(args, "b"), "D": args.D, "Q": args.Q}
    fine = resolve_device(args.device).startswith("cuda")
    grid = _grid(args, problem.grid.nx, fixed, fine)
    cells = problem.grid.nx * problem.grid.ny
    chunk = max(1, batch_members(cells, LANDSCAPE_MEMBERS if fine else CHUNK) // args.replicas) \
        if args.chunk is None else args.chunk
    chunks = grid.chunk_count(chunk)
    common.check_run_size(args, problem.grid, min(chunk, grid.members))
    common.check_laps_time(args, problem.grid, grid.members, problem.steps, "--x/--y")
    evaluator = Evaluator(problem, device=args.device)
    workers = None
    with cluster(address) as client:
        dest = common.output_dir(args, "landscape")
        rrd_claim = common.recording_claim(args, dest)
        with dest as tmp:
            progress = bar(grid.members, "landscape", "point", quiet=args.quiet)
            if client is None:
                landscape = compute_landscape(evaluator, grid, chunk, 0, lambda _k, m: progress.update(m.size))
            else:
                try:
                    landscape, workers = _on_cluster(client, problem, grid, chunk, args.device, progress)
                except ClusterError as exc:
                    progress.close()
                    raise ClusterError(f"--scheduler {address}: {exc}; the landscape was not written (it has no "
                                       "--resume): run the command again on a working cluster, or without "
                                       "--scheduler") from None
            progress.close()
            np.save(tmp / "landscape.npy", landscape.costs)
            write_netcdf(tmp / "landscape.nc", landscape, args.objective)
            basins = _write_basins(tmp / "basins.csv", landscape, args.basins, args.separation)
            thesis: list[dict] = []
            noisy = not evaluator.replicas.plain
            stat_region = None

            def record() -> dict:
                return {
                    "command": "landscape", "interrupted": landscape.interrupted,
                    "axes": {n: {"lo": float(a[0]), "hi": float(a[-1]), "count": int(a.size)}
                             for n, a in zip(grid.names, grid.axes)},
                    "fixed": grid.fixed, "evaluations": landscape.evaluations, "members": grid.members,
                    "chunk": chunk, "chunks": chunks, "basins": basins,
                    "confidence_region": landscape.confidence_region(args.margin)
                    if np.isfinite(landscape.costs).any() and not noisy else None,
                    "replicas": evaluator.replicas.as_dict(), "region": stat_region,
                    "thesis_points": thesis, "objective": args.objective, "steps": problem.steps,
                    "initial": problem.initial_source, "targets": list(problem.target_sources),
                    "grid": vars(problem.grid), "options": problem.options.as_dict(),
                    "device": device_description(evaluator.device_used), "timings_s": vars(evaluator.timings),
                    "versions": versions(cluster=address is not None),
                    "rrd": common.recording_path(args), "scheduler": address, "cluster": workers,
                    "schema_version": SCHEMA_VERSION, "invocation": invocation(args, "landscape"),
                }

            dest.record("landscape.json", record())  # the costs first: a Ctrl-C from here keeps them
            if not landscape.interrupted and not interrupts.requested():
                thesis = _thesis_points(problem, evaluator, grid, args.initial)
                dest.record("landscape.json", record())
            if noisy and basins and not landscape.interrupted and not interrupts.requested():
                stat_region = _region(problem, evaluator, landscape, basins, args)
                dest.record("landscape.json", record())
            if np.isfinite(landscape.costs).any() and not interrupts.requested():
                from ..fit.plots import landscape_figure

                with written_whole(tmp / "landscape.png") as part:
                    landscape_figure(part, landscape, basins, thesis)
                if args.rrd is not None:
                    data = _record_rrd(landscape)
                    if rrd_claim is not None:
                        rrd_claim.write_bytes(data)
                    else:
                        write_bytes_atomic(dest.inside(args.rrd), data)
    state = "interrupted" if landscape.interrupted else "done"
    best = f"best cost {basins[0]['cost']:.6g} at " + ", ".join(f"{n}={basins[0][n]:.6g}" for n in grid.names) \
        if basins else "no cost"
    print(f"wbwarp landscape {state}: {landscape.evaluations} of {grid.members} runs, {best}; results in {dest.shown}/",
          file=sys.stderr if landscape.interrupted else sys.stdout)
    return 130 if landscape.interrupted else 0
