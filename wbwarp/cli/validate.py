"""``wbwarp validate DIR``: fit laps 10, 20, 40 together and predict lap 80, which the fit never saw.

Per speed with a ``laps/`` folder, per model variant (``--fit``, repeatable) and per
training objective, the fit's training cost and held-out cost, next to the thesis's
parameters and pure creep (see :mod:`wbwarp.studies.validate`). Writes ``validate.csv``
(one row per speed and candidate), ``validate.json`` (the record), ``heldout.npz`` (the
measured and predicted held-out profiles) and ``tables.md`` (the per-speed table and the
objectives compared by held-out cost), and prints the tables.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from typing import TYPE_CHECKING

from ..errors import InputError
from ..fit.space import parse_bounds, parse_names
from ..defaults import OBJECTIVES
from ..params import PARAM_NAMES, parse_name_list
from ..studies.protocols import HELDOUT_LAP, TRAIN_LAPS, default_variants
from ..tables import write_rows
from . import common
from ..fit.replicas import SEARCH_REPLICAS
from .protocol import add_grid_options, add_swarm_options, fixed_params, int_list, run_protocol, seed_list
from .score import add_replica_options, parse_band, replicas_from_args

if TYPE_CHECKING:
    from ..studies.validate import ValidateResult, ValidateSetup

ALL_OBJECTIVES = tuple(OBJECTIVES)
PARAM_COLUMNS = tuple(PARAM_NAMES)
COLUMNS = ("speed", "speed_ms", "model", "objective", *PARAM_COLUMNS, "train_cost", "heldout_cost",
           *(f"train_{o}" for o in ALL_OBJECTIVES), *(f"heldout_{o}" for o in ALL_OBJECTIVES), "amplitude_data_mm",
           "amplitude_model_mm", "wavelength_data_mm", "wavelength_model_mm", "fit_source", "seed_spread",
           "neighbour_objective", "neighbour_train_median", "neighbour_heldout_median", "neighbour_heldout_q10",
           "neighbour_heldout_q90", "heldout_expected_cost", "heldout_expected_se")
"""Columns of ``validate.csv`` (the held-out expected cost is empty with ``--replicas 1``)."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="fit laps 10, 20, 40 together and predict the unseen lap 80, per speed",
                       description="Fit each model variant with each objective to the training laps of every "
                       "DIR/<speed>ms/laps/ run (all speeds' swarms in one batch, several seeds, checked against "
                       "pure creep b = 0), then predict the held-out lap. Reports per speed the training and "
                       "held-out cost of each fit, of the thesis's parameters and of pure creep, and compares the "
                       "objectives by the held-out cost.")
    p.add_argument("folder", type=Path, metavar="DIR", help="lab folder with <speed>ms/laps/lapNN.txt")
    g = p.add_argument_group("speeds, laps and grid")
    g.add_argument("--speeds", default=None, metavar="LIST", help="speeds, e.g. 0.78,2.08 (default every <speed>ms/laps/)")
    g.add_argument("--start-lap", type=int, default=5, help="lap of the initial surface (default 5)")
    g.add_argument("--train-laps", default=",".join(map(str, TRAIN_LAPS)), metavar="LIST",
                   help="laps fitted together (default 10,20,40)")
    g.add_argument("--heldout-lap", type=int, default=HELDOUT_LAP, help="lap predicted, never fitted (default 80)")
    add_grid_options(g)
    common.add_model_options(p, lab_only=True)
    f = p.add_argument_group("fits")
    f.add_argument("--fit", action="append", default=None, metavar="NAMES",
                   help=f"a model variant: the parameters fitted, repeatable (default {' and '.join(default_variants())})")
    f.add_argument("--objectives", default=",".join(ALL_OBJECTIVES), metavar="LIST",
                   help=f"training objectives compared (default {','.join(ALL_OBJECTIVES)})")
    f.add_argument("--band", default=None, metavar="LO:HI", help="wavelength band in mm for band/logpsd")
    f.add_argument("--bounds", default=None, help="NAME=lo:hi,... (default: those of wbwarp fit)")
    add_swarm_options(f, "per speed")
    add_replica_options(p, SEARCH_REPLICAS)
    common.add_output_options(p, "validate")
    p.set_defaults(func=run)


def _setup(args: argparse.Namespace) -> ValidateSetup:
    from ..fit.pso import parse_pso_options
    from ..studies.validate import ValidateSetup, discover_evolutions

    grid = common.grid_from_args(args)
    names = common.speed_names(args.speeds)
    train = tuple(sorted(int_list(args.train_laps, "--train-laps")))
    runs = discover_evolutions(args.folder, args.start_lap, train, args.heldout_lap, names)
    variants = list(dict.fromkeys(parse_names(v) for v in (args.fit or default_variants())))
    objectives = list(parse_name_list(args.objectives, tuple(sorted(OBJECTIVES)), "--objectives", "objective"))
    bounds = parse_bounds(args.bounds)
    fitted = {n for v in variants for n in v}
    extra = set(bounds) - fitted
    if extra:
        raise InputError(f"--bounds: {', '.join(sorted(extra))} is not fitted by any --fit variant")
    if args.cut_row is not None and not 0 <= args.cut_row < grid.ny:
        raise InputError(f"--cut-row {args.cut_row}: must lie in [0, {grid.ny - 1}] for --ny {grid.ny}")
    setup = ValidateSetup(runs, grid.nx, grid.ny, grid.dx_mm, args.start_lap, train, args.heldout_lap, variants,
                          objectives, bounds, fixed_params(args), common.options_from_args(args), parse_band(args.band),
                          args.device, args.cut_row, args.particles, args.iters, parse_pso_options(args.pso),
                          seed_list(args.seeds), replicas_from_args(args, seed_list(args.seeds)[0]))
    for v in variants:
        setup.space(v)
    if args.particles < 1 or args.iters < 1:
        raise InputError(f"--particles {args.particles} / --iters {args.iters}: must be >= 1")
    return setup


def tables(setup: ValidateSetup, result: ValidateResult) -> str:
    """``tables.md``: table (a) for each objective, then table (b)."""
    from ..studies.validate import objective_summary, table_objectives, table_per_speed

    parts = []
    for objective in setup.objectives:
        parts.append(f"### Training laps {','.join(map(str, setup.train_laps))}, held-out lap {setup.heldout_lap}: "
                     f"objective {objective}\n\n{table_per_speed(result.rows, objective)}\n")
    parts.append(f"### Objectives compared by held-out cost (lap {setup.heldout_lap}, summed over "
                 f"{len(setup.runs)} speeds)\n\n{table_objectives(objective_summary(result.rows))}\n")
    return "\n".join(parts)


def _record(args: argparse.Namespace, setup: ValidateSetup, result: ValidateResult) -> dict:
    from ..device import device_description, resolve_device
    from ..studies.validate import objective_summary

    return {
        "command": "validate",
        "interrupted": result.interrupted,
        "options": {k: v for k, v in vars(args).items() if k != "func"},
        "speeds": [{"speed": r.name, "speed_ms": r.speed_ms, "initial": r.initial, "heldout": r.heldout,
                    "train": {str(k): v for k, v in r.train.items()}} for r in setup.runs],
        "start_lap": setup.start_lap,
        "train_laps": list(setup.train_laps),
        "heldout_lap": setup.heldout_lap,
        "variants": [",".join(v) for v in setup.variants],
        "objectives": setup.objectives,
        "fixed": setup.fixed,
        "bounds": {",".join(v): {n: [float(lo), float(hi)] for n, lo, hi in
                                 zip(setup.space(v).names, setup.space(v).lower, setup.space(v).upper)}
                   for v in setup.variants},
        "fit_budget": {"particles": setup.particles, "iters": setup.iters, "seeds": setup.seeds, "pso": setup.pso,
                       "strategy": "lockstep PSO per seed, best of seeds, then the pure-creep point b = 0"},
        "grid": {"nx": setup.nx, "ny": setup.ny, "dx_mm": setup.dx_mm},
        "model_options": setup.options.as_dict(),
        "rows": result.rows,
        "objective_summary": objective_summary(result.rows),
        "device": device_description(resolve_device(setup.device)),
    }


def run(args: argparse.Namespace) -> int:
    from ..studies.validate import run_validate

    setup = _setup(args)

    def write(tmp: Path, result: ValidateResult, wall: float) -> tuple[str, dict]:
        write_rows(tmp / "validate.csv", result.rows, COLUMNS)
        np.savez(tmp / "heldout.npz", measured=result.measured, predicted=result.predicted)
        return tables(setup, result), _record(args, setup, result)

    return run_protocol(args, "validate", setup.iterations, lambda on_iteration: run_validate(setup, on_iteration),
                        write, lambda r: f"{len(setup.runs)} speeds, {len(setup.variants)} variants x "
                                         f"{len(setup.objectives)} objectives")
