"""``wbwarp score``: the objective at given parameters, as one JSON object on stdout."""

from __future__ import annotations

import argparse
import json

from ..errors import InputError
from ..output import plain
from ..params import ModelParams
from . import common, options


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = options.command(sub, "score", run, help="evaluate the fitting objective at given parameters (JSON on stdout)",
                        description="Run the model at the given parameters and print the objective as JSON.")
    options.add_scored_run_options(p)


def run(args: argparse.Namespace) -> int:
    from ..studies.score import score

    if not args.target:
        raise InputError("--target FILE@LAP is required (and --initial FILE)")
    inputs = common.inputs(args)
    problem = inputs.problem()
    params = ModelParams.broadcast(1, **inputs.model_values())
    inputs.check_params(params, problem.initial, problem.steps)
    print(json.dumps(plain(score(problem, params, args.device)), allow_nan=False))  # strict JSON: a cost not finite is null
    return 0
