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

from ..studies.prediction_defaults import LAWS, SHAREABLE, shared_names
from . import common, options
from .protocol import int_list, run_protocol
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
    from ..studies.joint import joint_setup

    return joint_setup(common.inputs(args), args.folder, args.target_lap, parse_speeds(args.speeds),
                       parse_name_list(args.shared, SHAREABLE, "--shared", "parameter"),
                       parse_name_list(args.laws, tuple(LAWS), "--laws", "law"), parse_bounds(args.bounds),
                       args.particles, args.iters, parse_pso_options(args.pso), int_list(args.seeds, "--seeds"))


def run(args: argparse.Namespace) -> int:
    from ..studies.joint import run_joint, write_joint

    setup = _setup(args)
    return run_protocol(args, "joint", setup.iterations, lambda on_iteration: run_joint(setup, on_iteration),
                        lambda tmp, result, *recorded: write_joint(tmp, setup, result, *recorded),
                        lambda r: f"{len(setup.study.runs)} speeds, free fits and {len(setup.laws)} laws")
