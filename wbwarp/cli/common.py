"""Options shared by the commands that run the model (simulate, score, fit, sweep)."""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib.metadata
import platform
from pathlib import Path

import numpy as np

from .. import surfaces
from ..errors import InputError
from ..grid import Grid
from ..params import BACKWARDS, DTYPES, LANDINGS, SCHEMES, ModelOptions
from ..profiles import load_profile

#: Built-in demo defaults: a random 512 x 64 surface that forms ripples in a few
#: hundred laps. With --initial the defaults become the thesis's lab grid and values.
DEMO = {"nx": 512, "ny": 64, "L0": 40.0, "b": 5.0, "steps": 300}
LAB = {"nx": 4450, "ny": 1, "L0": 4808.85, "b": 50.94, "steps": 75}


def add_surface_options(p: argparse.ArgumentParser, initial_help: str) -> None:
    g = p.add_argument_group("initial surface and grid")
    src = g.add_mutually_exclusive_group()
    src.add_argument("--initial", type=Path, metavar="FILE", help=initial_help)
    src.add_argument("--surface", choices=["flat", "random", "sine"], help="built-in initial surface (default random)")
    g.add_argument("--amplitude-mm", type=float, default=None, help="amplitude of random/sine surfaces, mm (default 1 / 0.5)")
    g.add_argument("--wavelength-mm", type=float, default=50.0, help="wavelength of the sine surface, mm (default 50)")
    g.add_argument("--noise-mm", type=float, default=0.0, help="uniform noise added to flat/sine surfaces, mm (default 0)")
    g.add_argument("--nx", type=int, default=None, help="cells along the travel direction (default 512; 4450 with --initial)")
    g.add_argument("--ny", type=int, default=None, help="cells across the track (default 64; 1 with --initial)")
    g.add_argument("--dx-mm", type=float, default=1.0, help="cell width, mm (default 1)")
    g.add_argument("--seed", type=int, default=0, help="seed of every random choice (default 0)")


def add_model_options(p: argparse.ArgumentParser, with_params: bool = True) -> None:
    g = p.add_argument_group("model")
    if with_params:
        g.add_argument("--L0", type=float, default=None, help="base saltation length, cells (default 40; 4808.85 with --initial)")
        g.add_argument("--b", type=float, default=None, help="saltation length per mm of height, cells/mm (default 5; 50.94 with --initial)")
        g.add_argument("--D", type=float, default=1.2, help="creep rate in [0, 1.5) (default 1.2)")
        g.add_argument("--Q", type=float, default=0.2, help="height ejected per cell and lap, mm (default 0.2)")
        g.add_argument("--c", type=float, default=0.0,
                       help="saltation length per unit slope along travel, cells: L = L0 + b h + c s with "
                            "s = (h[x+1] - h[x-1]) / 2 mm/cell (default 0: the thesis's L = L0 + b h)")
    g.add_argument("--scheme", choices=SCHEMES, default="cellbedform",
                   help="paper: saltation then creep; cellbedform: the thesis code's order (default)")
    g.add_argument("--landing", choices=LANDINGS, default="nearest", help="landing of non-integer jumps (default nearest)")
    g.add_argument("--backward", choices=BACKWARDS, default="clamp", help="negative jumps: clamp to 0 (default) or allow")
    g.add_argument("--dtype", choices=DTYPES, default="float64", help="height precision (default float64)")
    g.add_argument("--device", default="auto", help="auto | cpu | cuda | cuda:N (default auto: CUDA when present)")


def add_output_options(p: argparse.ArgumentParser, command: str) -> None:
    g = p.add_argument_group("output")
    g.add_argument("--out", type=Path, default=None,
                   help=f"output folder (default wbwarp-out/{command}-<date>-<time>); must not exist or be empty")
    g.add_argument("--overwrite", action="store_true", help="replace an existing non-empty --out folder")
    g.add_argument("--quiet", action="store_true", help="no progress bar")


def add_recording_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("Rerun recording")
    g.add_argument("--rrd", type=Path, default=None, metavar="FILE", help="write a Rerun recording (.rrd) of the run to FILE")
    g.add_argument("--rrd-mesh", action="store_true", help="also log a (decimated) 3-D mesh of the surface")
    g.add_argument("--rrd-max-cells", type=int, default=1_000_000,
                   help="cap on logged cells per surface frame; larger fields are block-averaged (default 1e6)")


def open_recorder(args: argparse.Namespace, dx_mm: float, start_lap: int):
    """A :class:`wbwarp.viz.Recorder` for ``--rrd``, or None."""
    if args.rrd is None:
        return None
    if args.rrd.suffix != ".rrd":
        raise InputError(f"--rrd {args.rrd}: the file name must end in .rrd")
    if args.rrd_max_cells < 1:
        raise InputError(f"--rrd-max-cells {args.rrd_max_cells}: must be >= 1")
    from ..viz import Recorder

    return Recorder(args.rrd, max_cells=args.rrd_max_cells, mesh=args.rrd_mesh, dx_mm=dx_mm, start_lap=start_lap)


def default_out(command: str) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("wbwarp-out") / f"{command}-{stamp}"
    out, k = base, 1
    while out.exists():
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out


def lab_or_demo(args: argparse.Namespace, key: str) -> float | int:
    """The default of ``key`` for this run: the lab's with --initial, the demo's otherwise."""
    value = getattr(args, key, None)
    if value is not None:
        return value
    return (LAB if getattr(args, "initial", None) else DEMO)[key]


def grid_from_args(args: argparse.Namespace) -> Grid:
    nx, ny = int(lab_or_demo(args, "nx")), int(lab_or_demo(args, "ny"))
    if nx < 1:
        raise InputError(f"--nx {nx}: must be >= 1")
    if ny < 1:
        raise InputError(f"--ny {ny}: must be >= 1")
    if not np.isfinite(args.dx_mm) or args.dx_mm <= 0:
        raise InputError(f"--dx-mm {args.dx_mm}: must be > 0")
    return Grid(nx, ny, float(args.dx_mm))


def initial_surface(args: argparse.Namespace, grid: Grid) -> tuple[np.ndarray, str]:
    """The initial surface (ny, nx) in mm and a one-line description of where it came from."""
    if args.initial is not None:
        profile = load_profile(args.initial, grid.nx, grid.dx_mm)
        return surfaces.extrude(profile, grid.ny), f"file {Path(args.initial).resolve()}"
    name = args.surface or "random"
    opts: dict[str, float] = {}
    if name == "random":
        opts["amplitude_mm"] = 1.0 if args.amplitude_mm is None else args.amplitude_mm
    elif name == "sine":
        opts["amplitude_mm"] = 0.5 if args.amplitude_mm is None else args.amplitude_mm
        opts["wavelength_mm"] = args.wavelength_mm
        opts["noise_mm"] = args.noise_mm
    else:
        opts["noise_mm"] = args.noise_mm
    h = surfaces.builtin_surface(name, grid.nx, grid.ny, dx_mm=grid.dx_mm, seed=args.seed, **opts)
    return h, f"built-in {name} " + ", ".join(f"{k}={v:g}" for k, v in opts.items())


def options_from_args(args: argparse.Namespace) -> ModelOptions:
    return ModelOptions(scheme=args.scheme, landing=args.landing, backward=args.backward, dtype=args.dtype)


def versions() -> dict[str, str]:
    """Versions of wbwarp and of the packages that shape its numbers."""
    out = {"python": platform.python_version()}
    for dist in ("wbwarp", "warp-lang", "numpy", "pyfftw", "pyswarms", "rerun-sdk"):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def check_steps(steps: int) -> int:
    if steps < 0:
        raise InputError(f"--steps {steps}: must be >= 0")
    return steps
