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
from typing import TYPE_CHECKING

from ..defaults import HELDOUT_LAP, OBJECTIVES, TRAIN_LAPS
from ..errors import InputError
from ..studies.prediction_defaults import default_variants
from . import common, options
from .protocol import int_list, run_protocol, seed_list
from .syntax import (
    parse_bounds,
    parse_name_list,
    parse_names,
    parse_pso_options,
    parse_speeds,
)

if TYPE_CHECKING:
    from ..studies.validate import ValidateSetup

ALL = tuple(OBJECTIVES)
"""Every objective, the default of ``--objectives``."""


HELP = "fit laps 10, 20, 40 together and predict the unseen lap 80, per speed"

DESCRIPTION = """Fit each model variant with each objective to the training laps of every DIR/<speed>ms/laps/ run (all speeds'
swarms in one batch, several seeds, checked against pure creep b = 0), then predict the held-out lap. Reports
per speed the training and held-out cost of each fit, of the thesis's parameters and of pure creep, and
compares the objectives by the held-out cost."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = options.lab_command(sub, "validate", run, HELP, DESCRIPTION, "lab folder with <speed>ms/laps/lapNN.txt",
                            "speeds, laps and grid", "<speed>ms/laps/", _laps)
    f = p.add_argument_group("fits")
    f.add_argument("--fit", action="append", default=None, metavar="NAMES",
                   help=f"a model variant: the parameters fitted, repeatable (default {' and '.join(default_variants())})")
    f.add_argument("--objectives", default=",".join(ALL), metavar="LIST",
                   help=f"training objectives compared (default {','.join(ALL)})")
    options.add_prediction_fits(p, f, "validate", "", " per speed")


def _laps(g: options.Group) -> None:
    """``--train-laps`` and ``--heldout-lap``, in the group of the speeds and the grid."""
    g.add_argument("--train-laps", default=",".join(map(str, TRAIN_LAPS)), metavar="LIST",
                   help=f"laps fitted together (default {','.join(map(str, TRAIN_LAPS))})")
    g.add_argument("--heldout-lap", type=int, default=HELDOUT_LAP, help=f"lap predicted, never fitted (default {HELDOUT_LAP})")


def _setup(args: argparse.Namespace) -> ValidateSetup:
    from ..studies.validate import ValidateSetup, discover_evolutions

    inputs = common.inputs(args)
    grid = inputs.grid()
    names = parse_speeds(args.speeds)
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
                          objectives, bounds, inputs.lab_values(), inputs.options(), inputs.band,
                          args.device, args.cut_row, args.particles, args.iters, parse_pso_options(args.pso),
                          seed_list(args.seeds), inputs.replica_ensemble(seed_list(args.seeds)[0]))
    for v in variants:
        setup.space(v)
    return setup


def run(args: argparse.Namespace) -> int:
    from ..studies.validate import run_validate, write_validate

    setup = _setup(args)
    return run_protocol(args, "validate", setup.iterations, lambda on_iteration: run_validate(setup, on_iteration),
                        lambda tmp, result, wall: write_validate(tmp, setup, result, common.recorded_options(args)),
                        lambda r: f"{len(setup.runs)} speeds, {len(setup.variants)} variants x "
                                  f"{len(setup.objectives)} objectives")
