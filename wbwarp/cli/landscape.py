"""``wbwarp landscape``: the fitting cost over a grid of two parameters, its basins and confidence region.

Writes ``landscape.npy`` (costs, shape (count of the first parameter, count of the
second)), the same costs as ``landscape.nc`` (a netCDF dataset with the parameters as
coordinates, with units: ``xarray.open_dataset`` reads it), ``basins.csv`` (the distinct local minima, best first), ``landscape.png``
(log-colour heatmap with the best point and the thesis's points marked),
``landscape.json`` (axes, best, basins, the ranges within ``--margin`` of the best,
the thesis points' costs, device, wall time) and, with ``--rrd``, a Rerun recording of
the heatmap. The grid is evaluated in chunks of ``--chunk`` members
(:func:`wbwarp.fit.landscape.chunk_costs`); Ctrl-C keeps the finished chunks.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from typing import TYPE_CHECKING

import numpy as np

from .. import __version__
from ..defaults import LANDSCAPE_MEMBERS, batch_members, default_bounds
from ..errors import ClusterError, InputError
from ..params import PARAM_NAMES, ModelParams
from ..records import SCHEMA_VERSION, invocation
from . import common
from .scheduler import add_scheduler_option, cluster, cluster_address
from .score import add_target_options, build_problem

if TYPE_CHECKING:
    from ..fit.evaluator import Evaluator
    from ..fit.landscape import Landscape, LandscapeGrid

DEFAULT_B_COUNT = 101
"""Default count of b values: 0 to 100 cells/mm in steps of 1."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("landscape", help="the fitting cost over a grid of two parameters: basins, confidence region, heatmap",
                       description="Evaluate the objective on a grid of two parameters (default L0 at one cell of "
                       "resolution over the default fit bounds, -nx/4 to 1.6 nx, x b from 0 to 100 in steps of 1), in "
                       "batched chunks. Lists the distinct local minima and the ranges within --margin of the best. "
                       "The default grid is about 831 500 runs: meant for a GPU; on a CPU give coarser --x/--y.")
    common.add_surface_options(p, "measured initial profile (the lap --start-lap surface)")
    common.add_model_options(p)
    add_target_options(p)
    g = p.add_argument_group("landscape")
    g.add_argument("--x", default=None, metavar="NAME=LO:HI:COUNT",
                   help="first parameter (default L0=-nx/4:1.6nx at one cell: 8233 values on the lab track)")
    g.add_argument("--y", default=None, metavar="NAME=LO:HI:COUNT", help="second parameter (default b=0:100:101)")
    g.add_argument("--chunk", type=int, default=None, help="members per batched simulation (default: 5e7 cells a batch, "
                                                            "at most 8192 members)")
    g.add_argument("--basins", type=int, default=10, help="distinct local minima listed (default 10)")
    g.add_argument("--separation", type=int, default=2, help="grid steps between two distinct minima (default 2)")
    g.add_argument("--margin", type=float, default=0.05, help="confidence region: relative cost margin (default 0.05)")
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
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi) or count < 2:
        raise InputError(f"{option} {text}: need finite LO < HI and COUNT >= 2")
    return name, np.linspace(lo, hi, count)


def default_axes(nx: int) -> tuple[tuple[str, np.ndarray], tuple[str, np.ndarray]]:
    """L0 at one cell over the default bounds, b from 0 to 100 in steps of 1."""
    lo, hi = default_bounds(nx)["L0"]
    return ("L0", np.arange(np.ceil(lo), np.floor(hi) + 1.0)), ("b", np.linspace(0.0, 100.0, DEFAULT_B_COUNT))


def _grid(args: argparse.Namespace, nx: int, fixed: dict[str, float]) -> LandscapeGrid:
    from ..fit.landscape import LandscapeGrid

    dx, dy = default_axes(nx)
    x = parse_axis(args.x, "--x") if args.x else dx
    y = parse_axis(args.y, "--y") if args.y else dy
    if x[0] == y[0]:
        raise InputError(f"--x/--y: both name {x[0]}; choose two different parameters")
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
    from ..device import device_description
    from ..fit.evaluator import Evaluator
    from ..fit.landscape import compute_landscape
    from ..output import write_bytes_atomic, write_record
    from ..progress import bar

    address = cluster_address(args)  # checked first, and the cluster reached below before any folder is made
    if not args.target or args.initial is None:
        raise InputError("--initial FILE and --target FILE@LAP are required")
    if args.basins < 1 or args.separation < 0 or not (0 < args.margin < 1):
        raise InputError("--basins must be >= 1, --separation >= 0 and --margin in (0, 1)")
    problem = build_problem(args)
    fixed = {"L0": common.lab_or_demo(args, "L0"), "b": common.lab_or_demo(args, "b"), "D": args.D, "Q": args.Q}
    grid = _grid(args, problem.grid.nx, fixed)
    cells = problem.grid.nx * problem.grid.ny
    chunk = batch_members(cells, LANDSCAPE_MEMBERS) if args.chunk is None else args.chunk
    chunks = grid.chunk_count(chunk)
    evaluator = Evaluator(problem, device=args.device)
    workers = None
    with cluster(address) as client:
        dest = common.output_dir(args, "landscape")
        rrd_claim = common.recording_claim(args, dest)
        with dest as tmp:
            progress = bar(grid.members, "landscape", "run", quiet=args.quiet)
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
            thesis = [] if landscape.interrupted else _thesis_points(problem, evaluator, grid, args.initial)
            if np.isfinite(landscape.costs).any():
                from ..fit.plots import landscape_figure

                landscape_figure(tmp / "landscape.png", landscape, basins, thesis)
                if args.rrd is not None:
                    data = _record_rrd(landscape)
                    if rrd_claim is not None:
                        rrd_claim.write_bytes(data)
                    else:
                        write_bytes_atomic(dest.inside(args.rrd), data)
            record = {
                "command": "landscape", "interrupted": landscape.interrupted,
                "axes": {n: {"lo": float(a[0]), "hi": float(a[-1]), "count": int(a.size)}
                         for n, a in zip(grid.names, grid.axes)},
                "fixed": grid.fixed, "evaluations": landscape.evaluations, "members": grid.members, "chunk": chunk,
                "chunks": chunks, "basins": basins,
                "confidence_region": landscape.confidence_region(args.margin) if np.isfinite(landscape.costs).any() else None,
                "thesis_points": thesis, "objective": args.objective, "steps": problem.steps,
                "initial": problem.initial_source, "targets": list(problem.target_sources), "grid": vars(problem.grid),
                "options": problem.options.as_dict(), "device": device_description(evaluator.device_used),
                "timings_s": vars(evaluator.timings), "versions": common.versions(cluster=address is not None),
                "rrd": common.recording_path(args), "scheduler": address, "cluster": workers,
                "schema_version": SCHEMA_VERSION, "invocation": invocation(args, "landscape"),
            }
            write_record(tmp / "landscape.json", record)
    state = "interrupted" if landscape.interrupted else "done"
    best = f"best cost {basins[0]['cost']:.6g} at " + ", ".join(f"{n}={basins[0][n]:.6g}" for n in grid.names) \
        if basins else "no cost"
    print(f"wbwarp landscape {state}: {landscape.evaluations} of {grid.members} runs, {best}; results in {dest.shown}/",
          file=sys.stderr if landscape.interrupted else sys.stdout)
    return 130 if landscape.interrupted else 0
