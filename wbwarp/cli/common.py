"""Options shared by the commands that run the model (simulate, score, fit, sweep)."""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib.metadata
import platform
from pathlib import Path

import numpy as np

from .. import surfaces
from ..defaults import DEMO as DEMO_PRESET
from ..defaults import D_MAX, SURFACES, THESIS, check_grid, check_steps
from ..errors import InputError
from ..grid import Grid
from ..params import BACKWARDS, DTYPES, LANDINGS, SCHEMES, ModelOptions
from ..profiles import load_profile

__all__ = ["DEMO", "LAB", "InputError", "check_steps"]

#: Built-in demo defaults (:data:`wbwarp.defaults.DEMO`); with --initial the defaults
#: become the thesis's lab grid and values (:data:`wbwarp.defaults.THESIS`).
DEMO = DEMO_PRESET.as_dict()
LAB = THESIS.as_dict()


def add_surface_options(p: argparse.ArgumentParser, initial_help: str) -> None:
    g = p.add_argument_group("initial surface and grid")
    src = g.add_mutually_exclusive_group()
    src.add_argument("--initial", type=Path, metavar="FILE", help=initial_help)
    src.add_argument("--surface", choices=["flat", "random", "sine"],
                     help=f"built-in initial surface (default {SURFACES.surface})")
    g.add_argument("--amplitude-mm", type=float, default=None, help="amplitude of random/sine surfaces, mm "
                   f"(default {SURFACES.random_amplitude_mm:g} / {SURFACES.sine_amplitude_mm:g})")
    g.add_argument("--wavelength-mm", type=float, default=SURFACES.sine_wavelength_mm,
                   help=f"wavelength of the sine surface, mm (default {SURFACES.sine_wavelength_mm:g})")
    g.add_argument("--noise-mm", type=float, default=SURFACES.noise_mm,
                   help=f"uniform noise added to flat/sine surfaces, mm (default {SURFACES.noise_mm:g})")
    g.add_argument("--nx", type=int, default=None,
                   help=f"cells along the travel direction (default {DEMO['nx']}; {LAB['nx']} with --initial)")
    g.add_argument("--ny", type=int, default=None,
                   help=f"cells across the track (default {DEMO['ny']}; {LAB['ny']} with --initial)")
    g.add_argument("--dx-mm", type=float, default=LAB["dx_mm"], help=f"cell width, mm (default {LAB['dx_mm']:g})")
    g.add_argument("--seed", type=int, default=0, help="seed of every random choice (default 0)")


def add_model_options(p: argparse.ArgumentParser, with_params: bool = True, lab_only: bool = False) -> None:
    """Model parameters and options; ``lab_only``: the command always starts from lab files
    (L0 and b default to the thesis's values, whatever else is given)."""
    g = p.add_argument_group("model")
    if with_params:
        def default(name: str) -> str:
            return f"{LAB[name]:g}, the thesis's" if lab_only else f"{DEMO[name]:g}; {LAB[name]:g} with --initial"

        g.add_argument("--L0", type=float, default=None, help=f"base saltation length, cells (default {default('L0')})")
        g.add_argument("--b", type=float, default=None,
                       help=f"saltation length per mm of height, cells/mm (default {default('b')})")
        g.add_argument("--D", type=float, default=LAB["D"], help=f"creep rate in [0, {D_MAX:g}) (default {LAB['D']:g})")
        g.add_argument("--Q", type=float, default=LAB["Q"],
                       help=f"height ejected per cell and lap, mm (default {LAB['Q']:g})")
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
    return Grid(*check_grid(int(lab_or_demo(args, "nx")), int(lab_or_demo(args, "ny")), args.dx_mm))


def initial_surface(args: argparse.Namespace, grid: Grid) -> tuple[np.ndarray, str]:
    """The initial surface (ny, nx) in mm and a one-line description of where it came from."""
    if args.initial is not None:
        profile = load_profile(args.initial, grid.nx, grid.dx_mm)
        return surfaces.extrude(profile, grid.ny), f"file {Path(args.initial).resolve()}"
    name = args.surface or SURFACES.surface
    opts: dict[str, float] = {}
    if name == "random":
        opts["amplitude_mm"] = SURFACES.amplitude_mm(name, args.amplitude_mm)
    elif name == "sine":
        opts["amplitude_mm"] = SURFACES.amplitude_mm(name, args.amplitude_mm)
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
