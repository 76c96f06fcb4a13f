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
from ..studies.prediction_defaults import default_variants
from . import common, options
from .protocol import int_list, run_protocol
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
    from ..studies.validate import validate_setup

    variants = [parse_names(v) for v in args.fit] if args.fit else None
    return validate_setup(common.inputs(args), args.folder, parse_speeds(args.speeds),
                          int_list(args.train_laps, "--train-laps"), args.heldout_lap, variants,
                          parse_name_list(args.objectives, tuple(sorted(OBJECTIVES)), "--objectives", "objective"),
                          parse_bounds(args.bounds), args.particles, args.iters, parse_pso_options(args.pso),
                          int_list(args.seeds, "--seeds"))


def run(args: argparse.Namespace) -> int:
    from ..studies.validate import run_validate, write_validate

    setup = _setup(args)
    return run_protocol(args, "validate", setup.iterations, lambda on_iteration: run_validate(setup, on_iteration),
                        lambda tmp, result, *recorded: write_validate(tmp, setup, result, *recorded),
                        lambda r: f"{len(setup.runs)} speeds, {len(setup.variants)} variants x "
                                  f"{len(setup.objectives)} objectives")
