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
from typing import TYPE_CHECKING

from ..errors import InputError
from ..defaults import HELDOUT_LAP, OBJECTIVES, THESIS, TRAIN_LAPS
from .syntax import parse_bounds, parse_name_list, parse_names, parse_pso_options
from ..studies.prediction_defaults import default_variants
from . import common
from .protocol import add_fit_tail, add_grid_options, fixed_params, int_list, run_protocol, seed_list
from .score import parse_band, replicas_from_args

if TYPE_CHECKING:
    from ..studies.validate import ValidateSetup

ALL = tuple(OBJECTIVES)
"""Every objective, the default of ``--objectives``."""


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
    g.add_argument("--start-lap", type=int, default=THESIS.start_lap,
                   help=f"lap of the initial surface (default {THESIS.start_lap})")
    g.add_argument("--train-laps", default=",".join(map(str, TRAIN_LAPS)), metavar="LIST",
                   help="laps fitted together (default 10,20,40)")
    g.add_argument("--heldout-lap", type=int, default=HELDOUT_LAP, help=f"lap predicted, never fitted (default {HELDOUT_LAP})")
    add_grid_options(g)
    common.add_model_options(p, lab_only=True)
    f = p.add_argument_group("fits")
    f.add_argument("--fit", action="append", default=None, metavar="NAMES",
                   help=f"a model variant: the parameters fitted, repeatable (default {' and '.join(default_variants())})")
    f.add_argument("--objectives", default=",".join(ALL), metavar="LIST",
                   help=f"training objectives compared (default {','.join(ALL)})")
    add_fit_tail(p, f, "validate", "NAME=lo:hi,... (default: those of wbwarp fit)", "per speed")
    p.set_defaults(func=run)


def _setup(args: argparse.Namespace) -> ValidateSetup:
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
    setup = ValidateSetup(runs, grid.nx, grid.ny, grid.dx_mm, args.start_lap, train, args.heldout_lap, variants,
                          objectives, bounds, fixed_params(args), common.options_from_args(args), parse_band(args.band),
                          args.device, args.cut_row, args.particles, args.iters, parse_pso_options(args.pso),
                          seed_list(args.seeds), replicas_from_args(args, seed_list(args.seeds)[0]))
    for v in variants:
        setup.space(v)
    return setup


def run(args: argparse.Namespace) -> int:
    from ..studies.validate import run_validate, write_validate

    setup = _setup(args)
    options = {k: v for k, v in vars(args).items() if k != "func"}
    return run_protocol(args, "validate", setup.iterations, lambda on_iteration: run_validate(setup, on_iteration),
                        lambda tmp, result, wall: write_validate(tmp, setup, result, options),
                        lambda r: f"{len(setup.runs)} speeds, {len(setup.variants)} variants x "
                                  f"{len(setup.objectives)} objectives")
