"""``wbwarp joint DIR``: one law across speeds against per-speed free fits.

Every speed of DIR (``<speed>ms/lapSS.txt`` -> ``lapTT.txt``) is fitted freely (its own
L0 and shared-law names), then each law (L0 = a0 + a1 v, or a0 + a1 v^2, with b and c
shared) is fitted to all speeds at once, every speed a member of one batch (see
:mod:`wbwarp.studies.joint`). Writes ``joint.csv`` (one row per speed), ``models.csv``
(cost, k, AIC, BIC per model), ``joint.json`` (the record, with the onset answer),
``profiles.npz`` (measured and predicted target-lap profiles) and ``tables.md``.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from ..defaults import check_target_lap
from ..errors import InputError
from ..params import PARAM_NAMES
from ..studies.prediction_defaults import LAWS, shared_names
from . import common, options
from .protocol import run_protocol, seed_list
from .syntax import parse_bounds, parse_name_list, parse_pso_options, parse_speeds

if TYPE_CHECKING:
    from ..studies.joint import JointSetup


HELP = "one law L0(v) with shared b (and c) across all speeds, against free fits"

DESCRIPTION = """Fit every speed of DIR freely, then laws of the wheel speed v for L0 (linear: a0 + a1 v; kinetic: a0 + a1 v^2)
with the other parameters shared, all speeds in one batch. Compares the models by total cost, AIC and BIC, and
answers whether a law reproduces the washboard onset between 1.03 and 1.29 m/s."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = options.lab_command(sub, "joint", run, HELP, DESCRIPTION, "lab folder with <speed>ms/ subfolders",
                            "speeds and grid", "<speed>ms/")
    f = p.add_argument_group("fits")
    f.add_argument("--shared", default=",".join(shared_names()), metavar="NAMES",
                   help=f"parameters one value for all speeds under a law (default {','.join(shared_names())})")
    f.add_argument("--laws", default=",".join(LAWS), metavar="LIST",
                   help="laws of L0: linear (a0 + a1 v), kinetic (a0 + a1 v^2) (default both)")
    options.add_objective(f)
    options.add_prediction_fits(p, f, "joint", " for L0 and the shared names", "")


def _setup(args: argparse.Namespace) -> JointSetup:
    from ..fit.space import ParameterSpace
    from ..studies.joint import JointSetup
    from ..studies.speeds import StudySetup, discover

    check_target_lap(args.target_lap, args.start_lap)
    inputs = common.inputs(args)
    grid = inputs.grid()
    names = parse_speeds(args.speeds)
    runs = discover(args.folder, args.start_lap, args.target_lap, names)
    if len(runs) < 3:
        raise InputError(f"--speeds: a law of two coefficients needs at least 3 speeds, got {len(runs)}")
    shared = parse_name_list(args.shared, tuple(n for n in PARAM_NAMES if n != "L0"), "--shared", "parameter")
    laws = list(parse_name_list(args.laws, tuple(LAWS), "--laws", "law"))
    fitted = ("L0", *shared)
    fixed = inputs.lab_values()
    space = ParameterSpace.build(fitted, parse_bounds(args.bounds), {k: v for k, v in fixed.items() if k not in fitted},
                                 grid.nx)
    study = StudySetup(runs, grid.nx, grid.ny, grid.dx_mm, args.start_lap, args.target_lap, space,
                       inputs.options(), args.objective, inputs.band, args.device, args.cut_row,
                       inputs.replica_ensemble(seed_list(args.seeds)[0]))
    return JointSetup(study, laws, args.particles, args.iters, parse_pso_options(args.pso), seed_list(args.seeds))


def run(args: argparse.Namespace) -> int:
    from ..studies.joint import run_joint, write_joint

    setup = _setup(args)
    return run_protocol(args, "joint", setup.iterations, lambda on_iteration: run_joint(setup, on_iteration),
                        lambda tmp, result, wall: write_joint(tmp, setup, result, common.recorded_options(args)),
                        lambda r: f"{len(setup.study.runs)} speeds, free fits and {len(setup.laws)} laws")
