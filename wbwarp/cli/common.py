"""Options shared by the commands that run the model (simulate, score, fit, sweep)."""

from __future__ import annotations

import argparse
import datetime as _dt
import math
import os
from pathlib import Path

import numpy as np

from .. import surfaces
from ..defaults import DEMO as DEMO_PRESET
from ..defaults import D_MAX, SURFACES, THESIS, check_grid, check_steps
from ..errors import InputError, excerpt
from ..grid import Grid
from ..memory import check_host_memory, check_run_time
from ..output import OutputDir, OutputFile, is_wbwarp_recording
from ..params import BACKWARDS, DTYPES, LANDINGS, SCHEME_ALIASES, SCHEMES, ModelOptions, ModelParams, check_representable
from ..profiles import lap_from_name, load_profile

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
        g.add_argument("--c", type=float, default=0.0,
                       help="saltation length per unit slope along travel, cells: L = L0 + b h + c s with "
                            "s = (h[x+1] - h[x-1]) / 2 mm/cell (default 0: the thesis's L = L0 + b h)")
    g.add_argument("--scheme", choices=(*SCHEMES, *SCHEME_ALIASES), default="cellbedform",
                   help="paper (alias saltation-first): saltation then creep; cellbedform (alias creep-first): "
                        "creep, then saltation from the crept field, the thesis code's order (default)")
    g.add_argument("--landing", choices=LANDINGS, default="nearest", help="landing of non-integer jumps (default nearest)")
    g.add_argument("--backward", choices=BACKWARDS, default="clamp", help="negative jumps: clamp to 0 (default) or allow")
    g.add_argument("--dtype", choices=DTYPES, default="float64", help="height precision (default float64)")
    g.add_argument("--device", default="auto", help="auto | cpu | cuda | cuda:N (default auto: CUDA when present)")


def add_output_options(p: argparse.ArgumentParser, command: str) -> None:
    g = p.add_argument_group("output")
    g.add_argument("--out", type=Path, default=None,
                   help=f"output folder (default wbwarp-out/{command}-<date>-<time>); must not exist or be empty")
    g.add_argument("--overwrite", action="store_true", help="replace an existing --out folder (or --rrd file) that wbwarp wrote")
    g.add_argument("--quiet", action="store_true",
                   help="no progress (a bar on a terminal, a line every 30 s in a log); the final line, the result, "
                        "is still printed on stdout")


def add_recording_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("Rerun recording")
    g.add_argument("--rrd", type=Path, default=None, metavar="FILE", help="write a Rerun recording (.rrd) of the run to FILE")
    g.add_argument("--rrd-mesh", action="store_true", help="also log a (decimated) 3-D mesh of the surface")
    g.add_argument("--rrd-max-cells", type=int, default=1_000_000,
                   help="cap on logged cells per surface frame; larger fields are block-averaged (default 1e6)")
    g.add_argument("--rrd-height-range", default=None, metavar="LO:HI",
                   help="colour range of the height field in mm, the same for every lap, e.g. --rrd-height-range=-5:5 "
                        "(default: the range of all heights of the run, so laps compare)")


def output_dir(args: argparse.Namespace, command: str) -> OutputDir:
    """The ``--out`` folder, checked and claimed before the work.

    Without ``--out`` the default ``wbwarp-out/COMMAND-<date>-<time>`` is made unique
    (``-2``, ``-3``... when taken, also by a run started at the same second).
    """
    if args.out is None:
        return OutputDir(default_out(command), args.overwrite, unique=True)
    return OutputDir(args.out, args.overwrite)


def recording_claim(args: argparse.Namespace, dest: OutputDir) -> OutputFile | None:
    """Check ``--rrd`` before the work; claim it unless it lies inside the ``--out`` folder.

    A recording inside ``--out`` is written into the folder's temporary copy and
    published with it; one elsewhere follows the rules of :class:`~wbwarp.output.OutputFile`
    (refused if it exists, unless ``--overwrite`` and wbwarp wrote it).
    """
    if args.rrd is None:
        return None
    from ..extras import require

    require("viz", "--rrd", ("rerun",))
    if args.rrd.suffix != ".rrd":
        raise InputError(f"--rrd {args.rrd}: the file name must end in .rrd")
    if getattr(args, "rrd_max_cells", 1) < 1:
        raise InputError(f"--rrd-max-cells {args.rrd_max_cells}: must be >= 1")
    height_range(args)
    resolved = Path(os.path.realpath(args.rrd))
    if resolved == dest.path:
        raise InputError(f"--rrd {args.rrd}: is the --out folder itself; name a file inside or beside it")
    if resolved.is_relative_to(dest.path):
        return None
    return OutputFile(args.rrd, args.overwrite, option="--rrd", is_ours=is_wbwarp_recording)


def recording_path(args: argparse.Namespace) -> str | None:
    """``--rrd`` as the record stores it: absolute, links resolved (None without one)."""
    return None if args.rrd is None else os.path.realpath(args.rrd)


def open_recorder(args: argparse.Namespace, dx_mm: float, start_lap: int, dest: OutputDir,
                  claim: OutputFile | None):
    """A :class:`wbwarp.viz.Recorder` for ``--rrd`` (inside ``with dest``), or None."""
    if args.rrd is None:
        return None
    from ..viz import Recorder

    path = dest.inside(args.rrd) if claim is None else args.rrd
    return Recorder(path, max_cells=args.rrd_max_cells, mesh=args.rrd_mesh, dx_mm=dx_mm, start_lap=start_lap,
                    claim=claim, command=getattr(args, "command", "simulate"), height_range=height_range(args))


def height_range(args: argparse.Namespace) -> tuple[float, float] | None:
    """``--rrd-height-range LO:HI`` in mm (None without it)."""
    text = getattr(args, "rrd_height_range", None)
    if text is None:
        return None
    lo, sep, hi = str(text).partition(":")
    try:
        low, high = float(lo), float(hi)
    except ValueError:
        low = high = float("nan")
    if not sep or not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise InputError(f"--rrd-height-range {text}: expected LO:HI in mm with finite LO < HI (e.g. -5:5)")
    return low, high


def default_out(command: str) -> Path:
    """``wbwarp-out/COMMAND-<date>-<time>`` (see :func:`output_dir` for how it is made unique)."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("wbwarp-out") / f"{command}-{stamp}"


def lab_or_demo(args: argparse.Namespace, key: str) -> float | int:
    """The default of ``key`` for this run: the lab's with --initial, the demo's otherwise."""
    value = getattr(args, key, None)
    if value is not None:
        return value
    return (LAB if getattr(args, "initial", None) else DEMO)[key]


#: Fewest cells along x: the spectra and the crest-to-trough filter need at least 2.
MIN_NX = 2
#: Host copies of one (ny, nx) float64 surface a run makes besides its batch (building
#: it, its temporaries, the initial and final surfaces saved).
SURFACE_COPIES = 6


def speed_names(text: str | None) -> list[str] | None:
    """``--speeds 0.78,2.08`` as a list of names (``None``: every speed of the folder)."""
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise InputError(f"--speeds {excerpt(text, quote=True)}: names no speed (give e.g. 1.03,2.08)")
    return names


def check_seed(seed: int, pso: bool = False) -> int:
    """``--seed``: what numpy accepts. ``default_rng`` takes any integer >= 0; pyswarms draws
    from numpy's legacy global generator (``pso``), which takes 0 .. 2**32 - 1."""
    if seed < 0:
        raise InputError(f"--seed {seed}: must be >= 0")
    if pso and seed > 2**32 - 1:
        raise InputError(f"--seed {seed}: must be at most 2**32 - 1 = {2**32 - 1} (the PSO's random generator)")
    return seed


def check_run_size(args: argparse.Namespace, grid: Grid, members: int) -> None:
    """Refuse, before anything is allocated, a run of ``members`` surfaces of ``grid`` that
    cannot fit: 32-bit indexing, the device's free memory and the host's."""
    from ..device import resolve_device  # these import Warp: only when a run is checked
    from ..simulation import check_fits, state_bytes

    shape = (int(members), grid.ny, grid.nx)
    what = f"--nx {grid.nx} --ny {grid.ny}" + (f" with {members} members" if members > 1 else "")
    options = options_from_args(args)
    device = resolve_device(args.device)
    try:
        check_fits(shape, options, device)
    except InputError as exc:
        raise InputError(f"{what}: {exc}") from None
    cells = grid.ny * grid.nx
    real = 4 if options.dtype == "float32" else 8
    host = cells * 8 * SURFACE_COPIES + members * cells * (8 + real)
    if device == "cpu":
        host += state_bytes(shape, options.dtype, options.landing)
    check_host_memory(host, what)


def check_laps_time(args: argparse.Namespace, grid: Grid, members: int, laps: int, option: str) -> None:
    """Refuse, before running, ``laps`` laps of ``members`` surfaces of ``grid`` that cannot end
    in a sane time (:func:`wbwarp.memory.check_run_time`); ``option`` set the laps."""
    from ..device import resolve_device

    what = f"{option} ({laps} laps of {members} x {grid.ny} x {grid.nx} cells)"
    check_run_time(float(laps) * members * grid.ny * grid.nx, resolve_device(args.device), what)


def grid_from_args(args: argparse.Namespace, members: int = 1) -> Grid:
    """The grid of ``--nx --ny --dx-mm``, refused before allocation when ``members``
    surfaces of it cannot fit (see :func:`check_run_size`)."""
    if int(lab_or_demo(args, "nx")) < MIN_NX:
        raise InputError(f"--nx {lab_or_demo(args, 'nx')}: must be >= {MIN_NX}")
    nx, ny, dx_mm = check_grid(int(lab_or_demo(args, "nx")), int(lab_or_demo(args, "ny")), args.dx_mm)
    if not math.isfinite(nx * dx_mm * 2):
        raise InputError(f"--dx-mm {dx_mm:g}: the track, nx x dx = {nx} x {dx_mm:g} mm, is not a finite length")
    if hasattr(args, "seed"):
        check_seed(args.seed)
    grid = Grid(nx, ny, dx_mm)
    check_run_size(args, grid, members)
    return grid


def start_lap(args: argparse.Namespace, default: int) -> tuple[int, str]:
    """The lap of the initial surface and where that number came from.

    ``--start-lap`` when given; else the lap in the name of ``--initial`` (``lap20.txt``,
    ``Vuelta05.txt``); else the thesis's (5) with ``--initial`` and ``default`` without.
    """
    if args.start_lap is not None:
        if args.start_lap < 0:
            raise InputError(f"--start-lap {args.start_lap}: must be >= 0")
        return int(args.start_lap), "--start-lap"
    initial = getattr(args, "initial", None)
    if initial is not None:
        lap = lap_from_name(initial)
        if lap is not None:
            return lap, f"file name {Path(initial).name}"
        return THESIS.start_lap, f"default with --initial (the thesis's lap {THESIS.start_lap})"
    return default, "default"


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


def check_params(params: ModelParams, args: argparse.Namespace, initial: np.ndarray, steps: int,
                 sources: dict[str, str] | None = None) -> None:
    """Refuse parameters that overflow or break landing in the run's ``--dtype`` over ``steps``
    laps from ``initial`` (:func:`wbwarp.params.check_representable`; ``sources``: the field
    that set a parameter, ``{"L0": "vary"}``); the surface is named by its ``--initial`` file
    when it has one."""
    surface = str(args.initial) if getattr(args, "initial", None) is not None else "initial surface"
    check_representable(params, args.dtype, initial, steps, sources, surface)


def synthetic_case(args: argparse.Namespace, members: int) -> tuple[int, str, Grid, np.ndarray, str, int, dict[str, float]]:
    """The synthetic self-check's set-up shared by ``fit`` and ``posterior``: start lap and its source, the
    grid (``--nx``/``--ny`` default to the self-check's), the initial surface and its source, the laps and
    the known parameters (``--L0``/``--b`` default to the self-check's), checked for ``members`` members."""
    from ..defaults import SYNTHETIC

    start, start_source = start_lap(args, default=THESIS.start_lap)
    args.nx = SYNTHETIC.nx if args.nx is None else args.nx
    args.ny = SYNTHETIC.ny if args.ny is None else args.ny
    grid = grid_from_args(args, members)
    initial, source = initial_surface(args, grid)
    steps = check_steps(args.steps if args.steps is not None else SYNTHETIC.steps)
    if steps < 1:
        raise InputError("--steps: the synthetic case needs at least 1 lap")
    known = {"L0": SYNTHETIC.L0 if args.L0 is None else args.L0, "b": SYNTHETIC.b if args.b is None else args.b,
             "D": args.D, "Q": args.Q, "c": args.c}
    check_params(ModelParams.broadcast(1, **known), args, initial, steps)
    return start, start_source, grid, initial, source, steps, known
