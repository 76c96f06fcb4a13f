"""Reading the options that the commands running the model share into the library's values.

The options themselves are declared in :mod:`wbwarp.cli.options`; what a value must satisfy
is checked by the library that takes it (the grid and the run's size by :mod:`wbwarp.run_size`).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import surfaces
from ..defaults import DEMO, SYNTHETIC, THESIS, check_steps, resolve_cut_row
from ..errors import InputError, excerpt
from ..grid import Grid
from ..output import OutputDir, OutputFile, is_wbwarp_recording
from ..params import PARAM_NAMES, ModelOptions, ModelParams, check_representable
from ..profiles import lap_from_name

if TYPE_CHECKING:
    from ..fit.problem import Problem
    from ..fit.space import ParameterSpace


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


def recorded_options(args: argparse.Namespace) -> dict:
    """Every parsed option, as a record's ``options`` stores them."""
    return {k: v for k, v in vars(args).items() if k != "func"}


def default_out(command: str) -> Path:
    """``wbwarp-out/COMMAND-<date>-<time>`` (see :func:`output_dir` for how it is made unique)."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("wbwarp-out") / f"{command}-{stamp}"


def lab_or_demo(args: argparse.Namespace, key: str) -> float | int:
    """The default of ``key`` for this run: the lab's with --initial, the demo's otherwise."""
    value = getattr(args, key, None)
    if value is not None:
        return value
    return getattr(THESIS if getattr(args, "initial", None) else DEMO, key)


def is_synthetic(args: argparse.Namespace) -> bool:
    """Whether the options ask for the synthetic self-check (no ``--initial``, no ``--target``)."""
    return args.initial is None and not args.target


def model_values(args: argparse.Namespace) -> dict[str, float]:
    """The five model parameters of the options, L0 and b defaulting as :func:`lab_or_demo` says."""
    return {"L0": lab_or_demo(args, "L0"), "b": lab_or_demo(args, "b"), "D": args.D, "Q": args.Q, "c": args.c}


def lab_values(args: argparse.Namespace) -> dict[str, float]:
    """Every model parameter's value of a lab command (``lab_only``): the options, L0 and b defaulting to the lab's."""
    return {n: getattr(THESIS, n) if getattr(args, n, None) is None else getattr(args, n) for n in PARAM_NAMES}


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
    """Refuse, before anything is allocated, a run of ``members`` surfaces of ``grid`` that cannot
    fit on ``--device`` (:func:`wbwarp.run_size.check_run_size`)."""
    from ..device import resolve_device  # these import Warp: only when a run is checked
    from ..run_size import check_run_size as check

    check(grid, members, options_from_args(args), resolve_device(args.device))


def check_laps_time(args: argparse.Namespace, grid: Grid, members: int, laps: int, option: str) -> None:
    """Refuse, before running, ``laps`` laps of ``members`` surfaces of ``grid`` that cannot end
    in a sane time on ``--device``; ``option`` set the laps."""
    from ..device import resolve_device
    from ..run_size import check_laps_time as check

    check(grid, members, laps, resolve_device(args.device), option)


def grid_from_args(args: argparse.Namespace, members: int = 1) -> Grid:
    """The grid of ``--nx --ny --dx-mm`` (:func:`wbwarp.run_size.checked_grid`), refused before
    allocation when ``members`` surfaces of it cannot fit (see :func:`check_run_size`)."""
    from ..run_size import checked_grid

    grid = checked_grid(int(lab_or_demo(args, "nx")), int(lab_or_demo(args, "ny")), args.dx_mm)
    if hasattr(args, "seed"):
        check_seed(args.seed)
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
    """The options' initial surface (ny, nx) in mm and where it came from (:func:`wbwarp.surfaces.initial_surface`)."""
    return surfaces.initial_surface(grid, args.initial, args.surface, args.amplitude_mm, args.wavelength_mm,
                                    args.noise_mm, args.seed)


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


def replicas_from_args(args: argparse.Namespace, seed: int | None = None):
    """The search ensemble of the options, its noise seeded by ``seed`` (default ``--seed``); one plain run
    without the options."""
    from ..fit.replicas import Replicas

    return Replicas(getattr(args, "replicas", 1), getattr(args, "replica_noise_mm", 0.0),
                    args.seed if seed is None else seed)


def _target_lap(text: str) -> int:
    """The lap of ``FILE@LAP`` (0 where it is not an integer: :func:`parse_target` says so)."""
    try:
        return int(str(text).rpartition("@")[2])
    except ValueError:
        return 0


def build_problem(args: argparse.Namespace, members: int = 1) -> Problem:
    """The options' values as a :class:`~wbwarp.fit.problem.Problem` (the lab's grid by
    default); the grid is refused when ``members`` surfaces of it cannot fit."""
    from ..fit.problem import Problem
    from .syntax import parse_band, parse_target

    if args.initial is not None and not args.target:
        raise InputError("--target FILE@LAP is required with --initial")
    if args.target and args.initial is None:
        raise InputError("--initial FILE is required with --target")
    start, start_source = start_lap(args, default=THESIS.start_lap)
    grid = grid_from_args(args, members)
    initial, source = initial_surface(args, grid)
    laps = max(_target_lap(t) for t in args.target) - start
    check_laps_time(args, grid, members, laps, "--target")
    targets = [parse_target(t, grid.nx, grid.dx_mm, start) for t in args.target]
    problem = Problem.from_lab(initial, [(t.profile, t.lap) for _, t in targets], grid, start_lap=start,
                               objective=args.objective, band=parse_band(args.band), options=options_from_args(args),
                               cut_row=resolve_cut_row(args.cut_row, grid.ny))
    return replace(problem, initial_source=source, target_sources=tuple(str(Path(p).resolve()) for p, _ in targets),
                   start_lap_source=start_source).with_replicas(replicas_from_args(args))


def measured_problem(args: argparse.Namespace, members: int) -> Problem:
    """:func:`build_problem` of a command whose ``--steps`` is only the synthetic case's: a
    ``--steps`` other than the targets' laps is refused."""
    problem = build_problem(args, members)
    if args.steps is not None and args.steps != problem.steps:
        raise InputError(f"--steps {args.steps}: the targets need {problem.steps} laps from --start-lap (drop --steps)")
    return problem


def bounded_space(args: argparse.Namespace, names: tuple[str, ...], bounds: dict[str, tuple[float, float]],
                  fixed: dict[str, float], nx: int, initial: np.ndarray, steps: int) -> ParameterSpace:
    """The space of ``names`` within ``bounds``, the others at ``fixed``, its corners refused where they
    overflow over ``steps`` laps from ``initial`` (each bound named by its field, ``bounds``)."""
    from ..fit.space import ParameterSpace

    space = ParameterSpace.build(names, bounds, {k: v for k, v in fixed.items() if k not in names}, nx)
    check_params(space.to_params(np.stack([space.lower, space.upper])), args, initial, steps,
                 {n: "bounds" for n in space.names})
    return space


def problem_space(args: argparse.Namespace, names: tuple[str, ...], bounds: dict[str, tuple[float, float]],
                  problem: Problem, known: dict[str, float] | None) -> ParameterSpace:
    """The space of ``names`` over ``problem``: the self-check's (``known``) bounds and values unless
    given, else ``bounds`` and the options' values (:func:`bounded_space`)."""
    if known is not None and not args.bounds:
        bounds = {k: v for k, v in SYNTHETIC.bounds.items() if k in names}
    fixed = known if known is not None else model_values(args)
    return bounded_space(args, names, bounds, fixed, problem.grid.nx, problem.initial, problem.steps)
