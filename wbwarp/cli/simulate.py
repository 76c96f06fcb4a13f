"""``wbwarp simulate``: run the model from a measured or built-in surface and save the results."""

from __future__ import annotations

import argparse
import contextlib
import csv
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import interrupts
from ..defaults import DEMO, THESIS, check_steps
from ..defaults import resolve_cut_row
from ..errors import FieldError, InputError
from ..params import ModelParams
from ..profiles import lap_files_beside, load_profile
from ..progress import bar
from ..records import SimulateRecord, invocation
from . import common

if TYPE_CHECKING:
    from ..continuation import ContinuePoint
    from ..simulation import Simulation


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run the model and save surfaces, profiles and a run record (the default command)",
        description="Run the washboard model. With no options: a built-in random 512 x 64 surface "
        "for 300 laps, which forms ripples within seconds on a laptop CPU.",
    )
    common.add_surface_options(p, "measured profile to start from (x in m, height in mm), extruded across y")
    common.add_model_options(p)
    g = p.add_argument_group("run")
    g.add_argument("--steps", type=int, default=None,
                   help=f"laps to simulate (default {DEMO.steps}; {THESIS.steps} with --initial)")
    g.add_argument("--start-lap", type=int, default=None,
                   help="lap number of the initial surface (default: the lap in the --initial file's name, lapNN "
                        f"or VueltaNN, else {THESIS.start_lap} with --initial and {DEMO.start_lap} without)")
    g.add_argument("--save-every", type=int, default=None,
                   help="save the cut profile every N laps (default: steps/10, and the laps of the measured "
                        "lapNN.txt files beside --initial)")
    g.add_argument("--cut-row", type=int, default=None, help="row (y index) of the saved profile (default ny // 2)")
    f = p.add_argument_group("fields")
    f.add_argument("--fields", type=Path, default=None, metavar="DIR.zarr",
                   help="write the whole height field every --fields-every laps into this Zarr store (dims lap, y, x)")
    f.add_argument("--fields-every", type=int, default=None, metavar="N",
                   help="laps between stored fields (default: --save-every); lap 0 and the last lap are always stored")
    f.add_argument("--fields-keepbits", type=int, default=None, metavar="BITS",
                   help="lossy store (opt-in): keep BITS mantissa bits of each height (BitRound) and compress with zstd "
                        "bit-shuffle; every stored height is within max|h| * 2^-(BITS+1) mm of the simulated one "
                        "(recorded as max_abs_error_mm; default: lossless)")
    g.add_argument("--continue-from", default=None, metavar="STORE.zarr[@LAP]|DIR",
                   help="start from a stored lap of a fields store (default its last) or from a simulate folder's "
                        "final surface: the lap, grid, parameters and options are the run's (give the same model "
                        "options), so N + M laps equal one run of all of them bit for bit")
    common.add_output_options(p, "simulate")
    common.add_recording_options(p)
    p.set_defaults(func=run)


def _write_profiles(path: Path, x_mm: np.ndarray, saved: dict[int, np.ndarray]) -> None:
    steps = sorted(saved)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["x_mm", *(f"step_{s}" for s in steps)])
        columns = [saved[s] for s in steps]
        for i, x in enumerate(x_mm):
            w.writerow([f"{x:.6g}", *(repr(float(c[i])) for c in columns)])


def _open_fields(args: argparse.Namespace, grid: common.Grid, sim: Simulation, steps: int, every: int,
                 start_lap: int, source: str, claim):
    """The ``--fields`` store and its background writer, or (None, None)."""
    if args.fields is None:
        return None, None
    from ..fields import FieldStore, FieldWriter
    from ..simulation import snapshot_steps

    attributes = {"command": "simulate", "initial": source, "start_lap": start_lap, "steps": steps,
                  "fields_every": every, "grid": {"nx": grid.nx, "ny": grid.ny, "dx_mm": grid.dx_mm},
                  "params": sim.params.as_dict(0), "options": sim.options.as_dict(), "seed": args.seed,
                  "device": sim.device, "versions": common.versions(fields=True)}
    laps = [start_lap + s for s in snapshot_steps(steps, every)]
    store = FieldStore.create(args.fields, laps, grid.ny, grid.nx, grid.dx_mm, sim.options.dtype, attributes,
                              overwrite=args.overwrite, keepbits=args.fields_keepbits, claim=claim)
    try:
        return store, FieldWriter(store, sim)
    except BaseException:
        store.abandon()
        raise


def _check_apart(args: argparse.Namespace, out: Path) -> None:
    """Refuse, before the work, a ``--fields`` store that is ``--out`` or overlaps it, and a ``--rrd`` inside the store."""
    if args.fields is None:
        return
    store = Path(os.path.realpath(args.fields))
    if store == out or store.is_relative_to(out) or out.is_relative_to(store):
        raise InputError(f"--fields {args.fields}: is the --out folder or overlaps it; name a store beside it")
    if args.rrd is not None and Path(os.path.realpath(args.rrd)).is_relative_to(store):
        raise InputError(f"--rrd {args.rrd}: lies inside the --fields store {args.fields}; name a file beside it")


def _continue_point(args: argparse.Namespace) -> ContinuePoint | None:
    """``--continue-from``: the surface and its run, its grid put into ``args`` (a differing
    --nx, --ny, --dx-mm or --start-lap refused)."""
    if args.continue_from is None:
        return None
    if args.initial is not None or args.surface is not None:
        raise InputError("--continue-from: not with --initial or --surface (it names the initial surface)")
    from ..continuation import load_continue_point

    point = load_continue_point(args.continue_from)
    for name in ("nx", "ny"):
        given = getattr(args, name)
        if given is not None and given != point.grid[name]:
            raise InputError(f"--{name} {given}: the run continued has {name} {point.grid[name]} (drop --{name})")
        setattr(args, name, int(point.grid[name]))
    if args.dx_mm != point.grid["dx_mm"]:
        raise InputError(f"--dx-mm {args.dx_mm:g}: the run continued has dx_mm {point.grid['dx_mm']:g} "
                         f"(give --dx-mm {point.grid['dx_mm']:g})")
    if args.start_lap is not None and args.start_lap != point.lap:
        raise InputError(f"--start-lap {args.start_lap}: the surface continued from is lap {point.lap} (drop --start-lap)")
    return point


def _check_same_model(point: ContinuePoint, params: ModelParams, options) -> None:
    """Refuse continuing with other parameters or options than the run continued."""
    from ..continuation import mismatches

    differ = mismatches(point, params.as_dict(0), options.as_dict())
    if differ:
        raise InputError(f"--continue-from: the run continued ({point.source}) used {', '.join(differ)}; give the "
                         "same model options to continue it (or --initial for a new run)")


def run(args: argparse.Namespace) -> int:
    from ..device import device_description
    from ..metrics.spectra import dominant_wavelength, peak_to_peak, rms
    from ..simulation import Simulation, run_with_snapshots, snapshot_steps

    point = _continue_point(args)
    grid = common.grid_from_args(args)
    steps = check_steps(int(common.lab_or_demo(args, "steps")))
    if args.save_every is not None and args.save_every < 1:
        raise FieldError("save_every", args.save_every, "must be >= 1")
    save_every = args.save_every or max(1, steps // 10)
    if point is None:
        start_lap, start_lap_source = common.start_lap(args, default=DEMO.start_lap)
    else:
        start_lap, start_lap_source = point.lap, "--continue-from"
    cut_row = resolve_cut_row(args.cut_row, grid.ny)
    if args.fields is None and args.fields_every is not None:
        raise InputError("--fields-every: needs --fields DIR.zarr")
    if args.fields_every is not None and args.fields_every < 1:
        raise InputError(f"--fields-every {args.fields_every}: must be >= 1")
    fields_every = args.fields_every or save_every
    if args.fields is not None:
        from ..fields import check_keepbits

        check_keepbits(args.fields_keepbits, args.dtype)
    elif args.fields_keepbits is not None:
        raise InputError("--fields-keepbits: needs --fields DIR.zarr")
    if point is None:
        h0, source = common.initial_surface(args, grid)
    else:
        h0, source = point.heights.astype(np.float64), point.source
    params = ModelParams.broadcast(1, L0=common.lab_or_demo(args, "L0"), b=common.lab_or_demo(args, "b"), D=args.D, Q=args.Q,
                                    c=args.c)
    common.check_params(params, args, h0, steps)
    options = common.options_from_args(args)
    if point is not None:
        _check_same_model(point, params, options)
    dest = common.output_dir(args, "simulate")
    fields_claim = None
    try:
        _check_apart(args, dest.path)  # before the store is claimed: an overlap is named as such
        if args.fields is not None:
            from ..fields import FieldsClaim

            fields_claim = FieldsClaim(args.fields, args.overwrite)
    except InputError:
        dest.release()
        raise
    rrd_claim = common.recording_claim(args, dest)

    measured = lap_files_beside(args.initial) if args.initial is not None else {}
    measured_steps = [lap - start_lap for lap in measured] if args.save_every is None else []

    profile_steps = set(snapshot_steps(steps, save_every, measured_steps))
    field_steps = snapshot_steps(steps, fields_every) if args.fields is not None else []

    def snapshot(step: int, s: Simulation) -> None:
        if writer is not None and step in field_steps:
            writer.capture()
        if step not in profile_steps:
            return
        if recorder is None:
            saved[step] = s.profiles(cut_row)[0].astype(np.float64)
            return
        heights = s.heights()
        saved[step] = heights[0, cut_row].astype(np.float64)
        lap_file = measured.get(start_lap + step)
        recorder.log_surface_frame(step, heights, cut_row,
                                   measured=load_profile(lap_file, grid.nx, grid.dx_mm) if lap_file else None)

    with dest as tmp:
        recorder = common.open_recorder(args, grid.dx_mm, start_lap, dest, rrd_claim)
        with recorder or contextlib.nullcontext():
            sim = Simulation(h0, params, options, device=args.device)
            saved: dict[int, np.ndarray] = {}
            progress = bar(steps, "simulate", "lap", quiet=args.quiet)
            interrupted = False
            store = writer = None
            t0 = time.perf_counter()
            try:
                with interrupts.held():  # the store is made whole (or not at all) before the laps run
                    store, writer = _open_fields(args, grid, sim, steps, fields_every, start_lap, source,
                                                  fields_claim)
                run_with_snapshots(sim, steps, save_every, on_snapshot=snapshot, on_progress=progress.update,
                                   extra=[*measured_steps, *field_steps])
            except KeyboardInterrupt:
                interrupted = True
            except BaseException:
                if store is not None:
                    try:
                        writer.close()
                    finally:
                        store.abandon()
                raise
            with interrupts.held():  # saving the finished laps: a Ctrl-C now waits for the record
                fields = None
                if store is not None:
                    try:
                        frames = writer.close()
                        error = writer.max_abs_error_mm()
                        store.finish(frames, args.overwrite, {"max_abs_error_mm": error})
                    except BaseException:
                        store.abandon()
                        raise
                    fields = {"path": str(Path(args.fields).resolve()), "every": fields_every, "frames": frames,
                              "complete": frames == len(store.laps), "chunks": list(store.chunks),
                              "shards": None if store.plan.shards is None else list(store.plan.shards),
                              "keepbits": args.fields_keepbits, "max_abs_error_mm": error}
                sim.synchronize()
                wall = time.perf_counter() - t0
                progress.close()
                final = sim.heights()[0].astype(np.float64)
                np.save(tmp / "initial.npy", h0)
                np.save(tmp / "final.npy", final)
                if sim.step not in saved:
                    saved[sim.step] = final[cut_row].copy()
                x_mm = np.arange(grid.nx) * grid.dx_mm
                _write_profiles(tmp / "profiles.csv", x_mm, saved)
                z = final[cut_row]
                wavelength, amplitude = dominant_wavelength(z - z.mean(), grid.dx_mm)
                record = SimulateRecord(
                    interrupted=interrupted,
                    steps_requested=steps,
                    steps_done=sim.step,
                    start_lap=start_lap,
                    start_lap_source=start_lap_source,
                    initial=source,
                    initial_file=str(Path(args.initial).resolve()) if args.initial is not None else None,
                    grid={"nx": grid.nx, "ny": grid.ny, "dx_mm": grid.dx_mm},
                    params=params.as_dict(0),
                    options=options.as_dict(),
                    save_every=save_every,
                    saved_steps=sorted(saved),
                    cut_row=cut_row,
                    seed=args.seed,
                    rrd=common.recording_path(args),
                    fields=fields,
                    device=device_description(sim.device),
                    versions=common.versions(fields=args.fields is not None),
                    wall_s=wall,
                    site_updates_per_s=sim.site_count * sim.step / wall if wall > 0 else None,
                    total_height_before_mm=float(h0.sum()),
                    total_height_after_mm=float(final.sum()),
                    final_profile={
                        "rms_mm": float(rms(z)),
                        "peak_to_peak_mm": float(peak_to_peak(z)),
                        "dominant_wavelength_mm": float(wavelength),
                        "dominant_amplitude": float(amplitude),
                    },
                    invocation=invocation(args, "simulate"),
                )
                dest.record(SimulateRecord.FILE, record.to_dict())
    state = "interrupted after" if interrupted else "done:"
    print(
        f"wbwarp simulate {state} {sim.step} laps of {grid.nx} x {grid.ny} on {sim.device} in {wall:.2f} s; "
        f"dominant wavelength {wavelength:.1f} mm, RMS {rms(z):.3f} mm; results in {dest.shown}/"
        + (f", recording in {args.rrd}" if args.rrd else ""),
        file=sys.stderr if interrupted else sys.stdout,
    )
    return 130 if interrupted else 0
