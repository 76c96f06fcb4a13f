"""``wbwarp simulate``: parse the options -> :class:`~wbwarp.studies.simulate.SimulateSetup` -> the driver -> write."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from ..defaults import DEMO, THESIS
from ..errors import InputError
from ..progress import bar
from ..records import SimulateRecord, invocation
from . import common, options

if TYPE_CHECKING:
    from ..studies.simulate import SimulateOutcome


HELP = "run the model and save surfaces, profiles and a run record (the default command)"

DESCRIPTION = """Run the washboard model. With no options: a built-in random 512 x 64 surface for 300 laps, which forms ripples
within seconds on a laptop CPU."""

KEEPBITS_HELP = """lossy store (opt-in): keep BITS mantissa bits of each height (BitRound) and compress with zstd
bit-shuffle; every stored height is within max|h| * 2^-(BITS+1) mm of the simulated one (recorded as
max_abs_error_mm; default: lossless)"""

CONTINUE_HELP = """start from a stored lap of a fields store (default its last) or from a simulate folder's final
surface: the lap, grid, parameters and options are the run's (give the same model options), so N + M laps equal
one run of all of them bit for bit"""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = options.command(sub, "simulate", run, help=HELP, description=DESCRIPTION)
    options.add_surface_options(p, "measured profile to start from (x in m, height in mm), extruded across y")
    options.add_model_options(p)
    g = p.add_argument_group("run")
    g.add_argument("--steps", type=int, default=None,
                   help=f"laps to simulate (default {DEMO.steps}; {THESIS.steps} with --initial)")
    options.add_start_lap(g, f"{THESIS.start_lap} with --initial and {DEMO.start_lap} without")
    g.add_argument("--save-every", type=int, default=None,
                   help="save the cut profile every N laps (default: steps/10, and the laps of the measured "
                        "lapNN.txt files beside --initial)")
    options.add_cut_row(g)
    f = p.add_argument_group("fields")
    f.add_argument("--fields", type=Path, default=None, metavar="DIR.zarr",
                   help="write the whole height field every --fields-every laps into this Zarr store (dims lap, y, x)")
    f.add_argument("--fields-every", type=int, default=None, metavar="N",
                   help="laps between stored fields (default: --save-every); lap 0 and the last lap are always stored")
    f.add_argument("--fields-keepbits", type=int, default=None, metavar="BITS", help=KEEPBITS_HELP)
    g.add_argument("--continue-from", default=None, metavar="STORE.zarr[@LAP]|DIR", help=CONTINUE_HELP)
    options.add_output_options(p, "simulate")
    options.add_recording_options(p)


def run(args: argparse.Namespace) -> int:
    from ..studies.simulate import check_apart, run_simulation, simulate_setup

    setup = simulate_setup(common.inputs(args), args.save_every, args.fields, args.fields_every, args.fields_keepbits,
                           args.continue_from)
    dest = common.output_dir(args, "simulate")
    fields_claim = rrd_claim = None
    try:
        check_apart(dest.path, args.fields, args.rrd)  # before the store is claimed: an overlap is named as such
        rrd_claim = common.recording_claim(args, dest)
        if args.fields is not None:
            from ..fields import FieldsClaim

            fields_claim = FieldsClaim(args.fields, args.overwrite)
    except InputError:  # nothing claimed stays claimed
        for claim in (rrd_claim, dest):
            if claim is not None:
                claim.release()
        raise
    initial_file = str(Path(args.initial).resolve()) if args.initial is not None else None

    latest: list[SimulateOutcome] = []

    def keep(outcome: SimulateOutcome, rrd: str | None = None) -> None:
        progress.close()
        latest[:] = [outcome]
        record = outcome.record(invocation=invocation(args, "simulate"), rrd=rrd, initial_file=initial_file)
        dest.record(SimulateRecord.FILE, record.to_dict())

    with dest as tmp, common.recording(args, setup.dx_mm, setup.start_lap, dest, rrd_claim,
                                       lambda rrd: keep(latest[0], rrd)) as recorder:
        progress = bar(setup.steps, "simulate", "lap", quiet=args.quiet)
        outcome = run_simulation(setup, tmp, recorder=recorder, on_progress=progress.update,
                                 fields_claim=fields_claim, overwrite=args.overwrite, on_saved=keep)
    return common.finish(outcome.summary_lines(dest.shown, args.rrd)[0], outcome.interrupted)
