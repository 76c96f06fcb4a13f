"""``wbwarp score``: the objective at given parameters, as one JSON object on stdout."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from dataclasses import replace
from typing import TYPE_CHECKING

from ..defaults import OBJECTIVES, THESIS, resolve_cut_row
from ..errors import InputError
from ..output import plain
from ..params import ModelParams
from . import common

if TYPE_CHECKING:
    from ..fit.problem import Problem


def add_target_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("targets and objective")
    g.add_argument("--target", action="append", default=[], metavar="FILE@LAP",
                   help="measured profile after lap LAP (repeatable: several laps combine into one cost)")
    g.add_argument("--start-lap", type=int, default=None,
                   help="lap of the initial surface (default: the lap in the --initial file's name, lapNN or "
                        f"VueltaNN, else {THESIS.start_lap}, the thesis's)")
    g.add_argument("--objective", choices=sorted(OBJECTIVES), default="direct", help="cost function (default direct, the thesis's)")
    g.add_argument("--band", default=None, metavar="LO:HI",
                   help="wavelength band in mm for band/logpsd (default 0.5-2 x the measured peak wavelength)")
    g.add_argument("--cut-row", type=int, default=None, help="row of the simulated profile (default ny // 2)")


def add_replica_options(p: argparse.ArgumentParser, default: int) -> argparse._ArgumentGroup:
    """``--replicas``, ``--replica-noise-mm``: the ensemble whose mean cost is scored (see wbwarp.fit.replicas)."""
    from ..fit.replicas import REPLICA_NOISE_MM

    g = p.add_argument_group("replicas (the expected cost of a chaotic model)")
    g.add_argument("--replicas", type=int, default=default,
                   help=f"K replicas per candidate: the cost is the mean over K runs whose initial surface gets "
                        f"independent Gaussian noise (1: one plain run; default {default})")
    g.add_argument("--replica-noise-mm", type=float, default=REPLICA_NOISE_MM,
                   help=f"sd of the replicas' initial noise, mm (default {REPLICA_NOISE_MM:g}, on the plateau "
                        "1e-4..5e-2 mm where the expectation does not depend on it)")
    return g


def replicas_from_args(args: argparse.Namespace, seed: int | None = None):
    """The search ensemble of the options, its noise seeded by ``seed`` (default ``--seed``); one plain run
    without the options."""
    from ..fit.replicas import Replicas

    return Replicas(getattr(args, "replicas", 1), getattr(args, "replica_noise_mm", 0.0),
                    args.seed if seed is None else seed)


def parse_band(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in text.split(":"))
    except ValueError:
        raise InputError(f"--band {text}: expected LO:HI in mm") from None
    if not (0 < lo < hi):
        raise InputError(f"--band {text}: need 0 < LO < HI (mm)")
    return lo, hi


def _target_lap(text: str) -> int:
    """The lap of ``FILE@LAP`` (0 where it is not an integer: :func:`parse_target` says so)."""
    try:
        return int(str(text).rpartition("@")[2])
    except ValueError:
        return 0


def build_problem(args: argparse.Namespace, members: int = 1) -> Problem:
    """The options' values as a :class:`~wbwarp.fit.problem.Problem` (the lab's grid by
    default); the grid is refused when ``members`` surfaces of it cannot fit."""
    from ..fit.problem import Problem
    from .syntax import parse_target

    if args.initial is not None and not args.target:
        raise InputError("--target FILE@LAP is required with --initial")
    if args.target and args.initial is None:
        raise InputError("--initial FILE is required with --target")
    start, start_source = common.start_lap(args, default=THESIS.start_lap)
    grid = common.grid_from_args(args, members)
    initial, source = common.initial_surface(args, grid)
    laps = max(_target_lap(t) for t in args.target) - start
    common.check_laps_time(args, grid, members, laps, "--target")
    targets = [parse_target(t, grid.nx, grid.dx_mm, start) for t in args.target]
    problem = Problem.from_lab(initial, [(t.profile, t.lap) for _, t in targets], grid, start_lap=start,
                               objective=args.objective, band=parse_band(args.band), options=common.options_from_args(args),
                               cut_row=resolve_cut_row(args.cut_row, grid.ny))
    return replace(problem, initial_source=source, target_sources=tuple(str(Path(p).resolve()) for p, _ in targets),
                   start_lap_source=start_source).with_replicas(replicas_from_args(args))


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("score", help="evaluate the fitting objective at given parameters (JSON on stdout)",
                       description="Run the model at the given parameters and print the objective as JSON.")
    common.add_surface_options(p, "measured initial profile (the lap --start-lap surface)")
    common.add_model_options(p)
    add_target_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..studies.score import score

    if not args.target:
        raise InputError("--target FILE@LAP is required (and --initial FILE)")
    problem = build_problem(args)
    values = {"L0": common.lab_or_demo(args, "L0"), "b": common.lab_or_demo(args, "b"), "D": args.D, "Q": args.Q, "c": args.c}
    params = ModelParams.broadcast(1, **values)
    common.check_params(params, args, problem.initial, problem.steps)
    print(json.dumps(plain(score(problem, params, args.device)), allow_nan=False))  # strict JSON: a cost not finite is null
    return 0
