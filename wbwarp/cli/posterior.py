"""``wbwarp posterior``: the posterior of L0 and b (or any parameters) by synthetic likelihood, with emcee.

See :mod:`wbwarp.studies.posterior` for the sampler and :mod:`wbwarp.fit.synthetic_likelihood`
for the likelihood. Without ``--initial/--target``, like ``fit``, a synthetic self-check:
the 'measurement' is one replica of known parameters (stored as ``known``), and the check
passes when each known value lies within its 90 % interval.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from .. import interrupts
from ..defaults import SHORTEST_BAND_MM, STATISTICS
from ..errors import InputError
from ..params import PARAM_NAMES
from ..progress import bar
from ..studies.posterior_study import MAX_STEPS, REPLICAS, SELF_CHECK, WALKERS
from . import common, options
from .syntax import parse_point

if TYPE_CHECKING:
    from ..studies.posterior import PosteriorSetup
    from ..studies.posterior_study import PosteriorOutcome

HELP = "posterior of L0, b (credible intervals) by synthetic likelihood and emcee"

DESCRIPTION = """Sample the posterior of the model's parameters given measured profiles: Wood's synthetic likelihood of
phase-insensitive statistics over replica ensembles, flat priors over the bounds, emcee's ensemble sampler
(all walkers x replicas one batch). Without --initial/--target: a synthetic self-check with known parameters."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = options.command(sub, "posterior", run, help=HELP, description=DESCRIPTION)
    options.add_scored_run_options(p, repeated="the statistics of every lap are combined", scored=False)
    g = p.add_argument_group("posterior")
    options.add_synthetic_steps(g)
    options.add_parameters(g, "--sample", "sample")
    options.add_bounds(g, before="the flat prior's box, ", synthetic=True)
    src = g.add_mutually_exclusive_group()
    src.add_argument("--start", default=None, metavar="L0=..,b=..",
                     help="centre of the walkers' start ball (default: the expected-cost fit's best via --from-fit; "
                          "else --L0/--b, i.e. the thesis's 2.08 m/s set with --initial; the known values in the "
                          "self-check)")
    src.add_argument("--from-fit", type=Path, default=None, metavar="DIR",
                     help="start from the best point of a wbwarp fit folder (its fit.json)")
    g.add_argument("--replicas", type=int, default=None,
                   help=f"replicas K per evaluation (default {REPLICAS}; {SELF_CHECK['replicas']} in the self-check)")
    options.add_replica_noise(g)
    g.add_argument("--walkers", type=int, default=None,
                   help=f"emcee walkers, even, >= 2 x parameters (default {WALKERS})")
    g.add_argument("--max-steps", type=int, default=None,
                   help=f"step budget (default {MAX_STEPS}; {SELF_CHECK['max_steps']} in the self-check; with --resume "
                        "the recorded one)")
    g.add_argument("--check-every", type=int, default=100, help="steps between convergence checks (default 100)")
    g.add_argument("--rhat-max", type=float, default=1.01, help="stop when every R-hat < this (default 1.01) ...")
    g.add_argument("--ess-min", type=float, default=400.0, help="... and every bulk ESS >= this (default 400)")
    g.add_argument("--moves", choices=("stretch", "de"), default="stretch",
                   help="emcee proposal: stretch (its default) or de (differential evolution 80 %% + snooker 20 %%)")
    g.add_argument("--ball", type=float, default=0.01,
                   help="sd of the start ball, as a fraction of the prior's width (default 0.01)")
    g.add_argument("--statistics", default=",".join(STATISTICS),
                   help=f"summary statistics, any of {','.join(STATISTICS)} (default all)")
    g.add_argument("--shortest-band-mm", type=float, default=SHORTEST_BAND_MM,
                   help=f"short edge of the shortest octave band of band_power, mm (default {SHORTEST_BAND_MM:g})")
    g.add_argument("--check-repeats", type=int, default=8,
                   help="ensembles of K replicas at the start point for the normality and conditioning checks "
                        "(default 8)")
    g.add_argument("--resume", type=Path, default=None, metavar="DIR",
                   help="continue the chain of a posterior folder (its options are reused; --max-steps may raise the "
                        "budget); the result goes to --out")
    options.add_output_options(p, "posterior")
    p.set_defaults(objective="direct", band=None)


def _resumed_args(args: argparse.Namespace) -> argparse.Namespace:
    """The recorded run's options, writing to this run's --out, with this run's --max-steps if given."""
    from ..records import PosteriorRecord, load_record
    from .rerun import replay_args

    folder = Path(args.resume)
    record = load_record(folder)
    if not isinstance(record, PosteriorRecord):
        raise InputError(f"--resume {folder}: not a wbwarp posterior folder (no posterior.json)")
    replay = replay_args(record, folder, args.out, args.quiet, args.overwrite)
    replay.resume = folder
    if args.max_steps is not None:
        replay.max_steps = args.max_steps
    elif replay.max_steps is None:
        replay.max_steps = record.sampler.get("max_steps")
    return replay


def _setup(args: argparse.Namespace) -> tuple[PosteriorSetup, dict[str, float] | None, str]:
    """The options as a :class:`~wbwarp.studies.posterior.PosteriorSetup`, the known values of the
    self-check (None with measured targets) and where the start point came from."""
    from ..studies.posterior_study import posterior_setup
    from .syntax import parse_bounds, parse_name_list, parse_statistics

    names = parse_name_list(args.sample, PARAM_NAMES, "--sample", "parameter")
    return posterior_setup(common.inputs(args), names, parse_bounds(args.bounds),
                           start=parse_point(args.start, names) if args.start else None, from_fit=args.from_fit,
                           walkers=args.walkers, max_steps=args.max_steps,
                           statistics=parse_statistics(args.statistics), shortest_band_mm=args.shortest_band_mm,
                           check_repeats=args.check_repeats, check_every=args.check_every, rhat_max=args.rhat_max,
                           ess_min=args.ess_min, ball=args.ball, moves=args.moves)


def run(args: argparse.Namespace) -> int:
    import warnings

    from ..extras import require
    from ..records import PosteriorRecord, invocation
    from ..report.posterior_figures import write_corner
    from ..studies.posterior_study import previous_result, run_posterior_study

    require("posterior", "wbwarp posterior")  # h5netcdf too: the chain is written with it
    warnings.filterwarnings("ignore", category=FutureWarning, module="arviz")
    resumed_from = None
    if args.resume:  # wbwarp rerun replays a posterior folder with resume=False
        resumed_from = Path(args.resume).resolve()
        args = _resumed_args(args)
    setup, known, start_source = _setup(args)
    previous = previous_result(resumed_from, setup.space.names) if resumed_from is not None else None
    dest = common.output_dir(args, "posterior")
    with dest as tmp:
        progress = bar(setup.max_steps, "posterior", "step", quiet=args.quiet)
        if previous is not None:
            progress.update(previous.steps)

        def on_step(done: int, budget: int, info: dict) -> None:
            post = {"accept": f"{info['acceptance']:.2f}"}
            if info["check"]:
                s = info["check"]["summary"]
                post["rhat"] = f"{max(v['r_hat'] for v in s.values()):.3f}" if s else "-"
                post["ess"] = f"{min(v['ess'] for v in s.values()):.0f}" if s else "-"
            progress.set_postfix(post, refresh=False)
            progress.update(1)

        def keep(outcome: PosteriorOutcome) -> None:
            progress.close()
            dest.record(PosteriorRecord.FILE, outcome.record(synthetic=known is not None,
                                                             invocation=invocation(args, "posterior")).to_dict())

        outcome = run_posterior_study(setup, tmp, previous=previous, known=known,
                                      start_source=start_source, resumed_from=resumed_from, on_step=on_step,
                                      on_record=keep)
        if outcome.result.steps >= 4 and not interrupts.requested():
            write_corner(tmp, outcome)
    *lines, done = outcome.summary_lines(dest.shown)
    return common.finish(done, outcome.result.interrupted, before=tuple(lines))
