"""``wbwarp speeds DIR``: fit every wheel speed of a lab folder.

By default each speed is fitted by the expected-cost protocol of ``wbwarp fit`` (K = 16
replicas, fresh re-scoring, region; :func:`wbwarp.studies.speeds.run_expected_study`);
with ``--replicas 1`` all speeds' swarms are members of one batched simulation per
iteration on the plain cost (see :mod:`wbwarp.studies.speeds`). Writes ``speeds.csv`` (one row per speed), ``speeds.json``
(options, per-speed fits and histories, summary, device, versions, wall time of the
batched job) and ``speeds.png``, and prints the table.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from typing import TYPE_CHECKING

from .. import interrupts
from ..progress import bar
from ..records import SpeedsRecord, invocation
from . import common, options
from .fit import strategy_budget
from .scheduler import cluster, cluster_address
from .syntax import parse_speeds

if TYPE_CHECKING:
    from ..studies.speeds import StudySetup
    from ..studies.speeds_study import SpeedsOutcome, SpeedsSearch


HELP = "fit L0, b for every wheel speed of a lab folder (expected cost over replicas)"

DESCRIPTION = """Fit the model to each wheel speed's run (DIR/<speed>ms/lapSS.txt -> lapTT.txt) as `wbwarp fit` does: the
expected cost over --replicas replicas where the speed is chaotic, re-scored on fresh replicas beside the
thesis's sets. With --replicas 1 the plain cost, all speeds' swarms batched into one simulation per iteration.
Does L0 track the speed, and does the model reproduce the washboard onset between 1.03 and 1.29 m/s?"""

LOST = "the study was not written (it has no --resume): run the command again on a working cluster, or without --scheduler"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = options.lab_command(sub, "speeds", run, HELP, DESCRIPTION, "lab folder with <speed>ms/ subfolders",
                            "speeds and grid", "<speed>ms/")
    f = p.add_argument_group("fit")
    options.add_objective(f)
    options.add_band(f)
    options.add_parameters(f)
    options.add_bounds(f)
    options.add_strategy_options(f)
    f.add_argument("--seed", type=int, default=0,
                   help="seed of every swarm and replica (default 0: each speed as `wbwarp fit --seed 0`)")
    options.add_expected_cost_options(p)
    options.add_scheduler_options(p)
    options.add_output_options(p, "speeds")


def _setup(args: argparse.Namespace) -> tuple[StudySetup, SpeedsSearch]:
    """The study of the options and how its speeds are fitted (:func:`~wbwarp.studies.speeds_study.speeds_search`)."""
    from ..studies.speeds import study_setup
    from ..studies.speeds_study import speeds_search
    from .syntax import parse_bounds, parse_names, parse_pso_options

    pso, budget = parse_pso_options(args.pso), strategy_budget(args)  # the text first, then the values
    study = study_setup(common.inputs(args), args.folder, args.target_lap, parse_names(args.fit),
                        parse_bounds(args.bounds), parse_speeds(args.speeds), args.particles)
    on_cluster = args.scheduler is not None or args.scheduler_file is not None
    return study, speeds_search(study, args.method, budget, args.particles, args.iters, pso, args.seed, args.regime,
                                args.fresh_replicas, on_cluster)


def run(args: argparse.Namespace) -> int:
    from ..extras import require

    require("viz", "wbwarp speeds (its figures)", ("matplotlib",))
    from ..report.speeds_figures import write_speeds_figure
    from ..studies.speeds_study import run_speeds

    address = cluster_address(args)  # checked first, and the cluster reached below before any folder is made
    study, search = _setup(args)
    with cluster(address, LOST) as client:  # checked and reached before any folder is made
        dest = common.output_dir(args, "speeds")
        with dest as tmp:
            outcome = run_speeds(study, search, client=client,
                                 bar=lambda total, desc, unit: bar(total, desc, unit, quiet=args.quiet))

            def keep(outcome: SpeedsOutcome) -> None:
                record = outcome.record(options=common.recorded_options(args),
                                        invocation=invocation(args, "speeds"), scheduler=address)
                dest.record(SpeedsRecord.FILE, record.to_dict())

            try:
                with interrupts.held():  # every speed is fitted: a Ctrl-C now waits for the table and the record
                    outcome.write_table(tmp)
                    keep(outcome)
                if not interrupts.requested():
                    write_speeds_figure(tmp, outcome)
            except KeyboardInterrupt:  # the figure is left out, and the record says so
                outcome = replace(outcome, result=replace(outcome.result, interrupted=True))
                keep(outcome)
    table, done = outcome.summary_lines(dest.shown)
    return common.finish(done, outcome.result.interrupted, before=(table,))
