"""``wbwarp simulate``: run the model from a measured or built-in surface and save the results."""

from __future__ import annotations

import argparse
import contextlib
import csv
import sys
import time
from pathlib import Path

import numpy as np

from ..device import device_description
from ..metrics.spectra import dominant_wavelength, peak_to_peak, rms
from ..output import atomic_output_dir, write_json
from ..params import ModelParams
from ..profiles import lap_files_beside, load_profile
from ..progress import bar
from ..simulation import Simulation, run_with_snapshots
from . import common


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
    g.add_argument("--steps", type=int, default=None, help="laps to simulate (default 300; 75 with --initial)")
    g.add_argument("--start-lap", type=int, default=None, help="lap number of the initial surface (default 0; 5 with --initial)")
    g.add_argument("--save-every", type=int, default=None, help="save the cut profile every N laps (default: steps/10)")
    g.add_argument("--cut-row", type=int, default=None, help="row (y index) of the saved profile (default ny // 2)")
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


def run(args: argparse.Namespace) -> int:
    grid = common.grid_from_args(args)
    steps = common.check_steps(int(common.lab_or_demo(args, "steps")))
    if args.save_every is not None and args.save_every < 1:
        raise common.InputError(f"--save-every {args.save_every}: must be >= 1")
    save_every = args.save_every or max(1, steps // 10)
    start_lap = args.start_lap if args.start_lap is not None else (5 if args.initial else 0)
    cut_row = grid.ny // 2 if args.cut_row is None else args.cut_row
    if not 0 <= cut_row < grid.ny:
        raise common.InputError(f"--cut-row {cut_row}: must lie in [0, {grid.ny - 1}] for --ny {grid.ny}")
    h0, source = common.initial_surface(args, grid)
    params = ModelParams.broadcast(1, L0=common.lab_or_demo(args, "L0"), b=common.lab_or_demo(args, "b"), D=args.D, Q=args.Q,
                                    c=args.c)
    options = common.options_from_args(args)
    out = args.out or common.default_out("simulate")

    measured = lap_files_beside(args.initial) if args.initial is not None else {}
    recorder = common.open_recorder(args, grid.dx_mm, start_lap)

    def snapshot(step: int, s: Simulation) -> None:
        if recorder is None:
            saved[step] = s.profiles(cut_row)[0].astype(np.float64)
            return
        heights = s.heights()
        saved[step] = heights[0, cut_row].astype(np.float64)
        lap_file = measured.get(start_lap + step)
        recorder.log_surface_frame(step, heights, cut_row,
                                   measured=load_profile(lap_file, grid.nx, grid.dx_mm) if lap_file else None)

    with atomic_output_dir(out, overwrite=args.overwrite) as tmp, recorder or contextlib.nullcontext():
        sim = Simulation(h0, params, options, device=args.device)
        saved: dict[int, np.ndarray] = {}
        progress = bar(steps, "simulate", "lap", quiet=args.quiet)
        interrupted = False
        t0 = time.perf_counter()
        try:
            run_with_snapshots(sim, steps, save_every, on_snapshot=snapshot, on_progress=progress.update)
        except KeyboardInterrupt:
            interrupted = True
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
        record = {
            "command": "simulate",
            "interrupted": interrupted,
            "steps_requested": steps,
            "steps_done": sim.step,
            "start_lap": start_lap,
            "initial": source,
            "grid": {"nx": grid.nx, "ny": grid.ny, "dx_mm": grid.dx_mm},
            "params": params.as_dict(0),
            "options": options.as_dict(),
            "save_every": save_every,
            "cut_row": cut_row,
            "seed": args.seed,
            "rrd": str(args.rrd) if args.rrd else None,
            "device": device_description(sim.device),
            "versions": common.versions(),
            "wall_s": wall,
            "site_updates_per_s": sim.site_count * sim.step / wall if wall > 0 else None,
            "total_height_before_mm": float(h0.sum()),
            "total_height_after_mm": float(final.sum()),
            "final_profile": {
                "rms_mm": float(rms(z)),
                "peak_to_peak_mm": float(peak_to_peak(z)),
                "dominant_wavelength_mm": float(wavelength),
                "dominant_amplitude": float(amplitude),
            },
        }
        write_json(tmp / "run.json", record)
    state = "interrupted after" if interrupted else "done:"
    print(
        f"wbwarp simulate {state} {sim.step} laps of {grid.nx} x {grid.ny} on {sim.device} in {wall:.2f} s; "
        f"dominant wavelength {wavelength:.1f} mm, RMS {rms(z):.3f} mm; results in {out}/",
        file=sys.stderr if interrupted else sys.stdout,
    )
    return 130 if interrupted else 0
