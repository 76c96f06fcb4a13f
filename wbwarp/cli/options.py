"""The option groups of the commands, each declared once.

A command builds its parser from these groups (:func:`command`, then ``add_*``); a group
that two commands describe a little differently takes the few words that differ as
parameters. Reading the parsed values is :mod:`wbwarp.cli.common`'s job, their syntax
:mod:`wbwarp.cli.syntax`'s.

Light at import time (the standard library and wbwarp's light modules only), as
:mod:`wbwarp.cli.main` asks of the modules its parser imports.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from ..defaults import (
    BOUNDS_HELP,
    D_MAX,
    DEMO,
    OBJECTIVES,
    PSO,
    SURFACES,
    SYNTHETIC,
    THESIS,
    THESIS_TARGET_LAP,
)
from ..params import BACKWARDS, DTYPES, LANDINGS, SCHEME_ALIASES, SCHEMES

Group = argparse._ArgumentGroup
MEASURED_INITIAL = "measured initial profile (the lap --start-lap surface)"
"""``--initial`` of the commands that score the model against measured targets."""


def command(sub: argparse._SubParsersAction, name: str, run: Callable[[argparse.Namespace], int], help: str,
            description: str, folder: str | None = None) -> argparse.ArgumentParser:
    """The parser of ``wbwarp NAME``, running ``run``; ``folder``: the help of its ``DIR`` argument."""
    p = sub.add_parser(name, help=help, description=description)
    if folder is not None:
        p.add_argument("folder", type=Path, metavar="DIR", help=folder)
    p.set_defaults(func=run)
    return p


def add_scored_run_options(p: argparse.ArgumentParser, initial_help: str = MEASURED_INITIAL,
                           repeated: str = "several laps combine into one cost", scored: bool = True) -> None:
    """The options of a command that runs the model from an initial surface against targets:
    :func:`add_surface_options`, :func:`add_model_options`, :func:`add_target_options`."""
    add_surface_options(p, initial_help)
    add_model_options(p)
    add_target_options(p, repeated, scored)


def add_surface_options(p: argparse.ArgumentParser, initial_help: str = MEASURED_INITIAL) -> None:
    """The initial surface (a file or a built-in one) and the grid: ``--initial`` ... ``--seed``."""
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
                   help=f"cells along the travel direction (default {DEMO.nx}; {THESIS.nx} with --initial)")
    g.add_argument("--ny", type=int, default=None,
                   help=f"cells across the track (default {DEMO.ny}; {THESIS.ny} with --initial)")
    g.add_argument("--dx-mm", type=float, default=THESIS.dx_mm, help=f"cell width, mm (default {THESIS.dx_mm:g})")
    g.add_argument("--seed", type=int, default=0, help="seed of every random choice (default 0)")


def add_model_options(p: argparse.ArgumentParser, with_params: bool = True, lab_only: bool = False) -> None:
    """Model parameters and options; ``lab_only``: the command always starts from lab files
    (L0 and b default to the thesis's values, whatever else is given)."""
    g = p.add_argument_group("model")
    if with_params:
        def default(name: str) -> str:
            lab = getattr(THESIS, name)
            return f"{lab:g}, the thesis's" if lab_only else f"{getattr(DEMO, name):g}; {lab:g} with --initial"

        g.add_argument("--L0", type=float, default=None, help=f"base saltation length, cells (default {default('L0')})")
        g.add_argument("--b", type=float, default=None,
                       help=f"saltation length per mm of height, cells/mm (default {default('b')})")
        g.add_argument("--D", type=float, default=THESIS.D, help=f"creep rate in [0, {D_MAX:g}) (default {THESIS.D:g})")
        g.add_argument("--Q", type=float, default=THESIS.Q,
                       help=f"height ejected per cell and lap, mm (default {THESIS.Q:g})")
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
    """``--out``, ``--overwrite`` and ``--quiet``."""
    g = p.add_argument_group("output")
    g.add_argument("--out", type=Path, default=None,
                   help=f"output folder (default wbwarp-out/{command}-<date>-<time>); must not exist or be empty")
    g.add_argument("--overwrite", action="store_true", help="replace an existing --out folder (or --rrd file) that wbwarp wrote")
    g.add_argument("--quiet", action="store_true",
                   help="no progress (a bar on a terminal, a line every 30 s in a log); the final line, the result, "
                        "is still printed on stdout")


def add_recording_options(p: argparse.ArgumentParser) -> None:
    """``--rrd`` and how the run is recorded in it."""
    g = p.add_argument_group("Rerun recording")
    g.add_argument("--rrd", type=Path, default=None, metavar="FILE", help="write a Rerun recording (.rrd) of the run to FILE")
    g.add_argument("--rrd-mesh", action="store_true", help="also log a (decimated) 3-D mesh of the surface")
    g.add_argument("--rrd-max-cells", type=int, default=1_000_000,
                   help="cap on logged cells per surface frame; larger fields are block-averaged (default 1e6)")
    g.add_argument("--rrd-height-range", default=None, metavar="LO:HI",
                   help="colour range of the height field in mm, the same for every lap, e.g. --rrd-height-range=-5:5 "
                        "(default: the range of all heights of the run, so laps compare)")


def add_start_lap(g: Group, otherwise: str = f"{THESIS.start_lap}, the thesis's") -> None:
    """``--start-lap``: by default the lap in the ``--initial`` file's name, else ``otherwise``."""
    g.add_argument("--start-lap", type=int, default=None,
                   help="lap of the initial surface (default: the lap in the --initial file's name, lapNN or "
                        f"VueltaNN, else {otherwise})")


def add_cut_row(g: Group) -> None:
    g.add_argument("--cut-row", type=int, default=None, help="row (y index) of the simulated profile (default ny // 2)")


def add_objective(g: Group) -> None:
    g.add_argument("--objective", choices=sorted(OBJECTIVES), default="direct",
                   help="cost function (default direct, the thesis's)")


def add_band(g: Group) -> None:
    g.add_argument("--band", default=None, metavar="LO:HI",
                   help="wavelength band in mm for band/logpsd (default 0.5-2 x the measured peak wavelength)")


def add_target_options(p: argparse.ArgumentParser, repeated: str = "several laps combine into one cost",
                       scored: bool = True) -> Group:
    """``--target FILE@LAP`` (repeatable; ``repeated`` says how the laps combine), ``--start-lap``,
    ``--cut-row`` and, where the command scores with an objective (``scored``), ``--objective`` and ``--band``."""
    g = p.add_argument_group("targets and objective" if scored else "targets")
    g.add_argument("--target", action="append", default=[], metavar="FILE@LAP",
                   help=f"measured profile after lap LAP (repeatable: {repeated})")
    add_start_lap(g)
    if scored:
        add_objective(g)
        add_band(g)
    add_cut_row(g)
    return g


def add_synthetic_steps(g: Group) -> None:
    """``--steps`` of a command whose laps come from its targets, or are the self-check's."""
    g.add_argument("--steps", type=int, default=None, help=f"laps of the synthetic case (default {SYNTHETIC.steps}; "
                   "with --target the laps come from the targets)")


def add_parameters(g: Group, option: str = "--fit", verb: str = "fit") -> None:
    """``--fit`` (or ``--sample``): the parameters the command varies."""
    g.add_argument(option, default="L0,b", help=f"parameters to {verb}, any of L0,b,D,Q,c (default L0,b; the others "
                   "stay at --L0 ... --c)")


def add_bounds(g: Group, before: str = "", after: str = "", default: str = BOUNDS_HELP, synthetic: bool = False) -> None:
    """``--bounds NAME=lo:hi,...``, its help with ``before`` and ``after`` the syntax; ``synthetic``:
    the command's self-check has bounds of its own."""
    tail = f"; in the synthetic self-check {SYNTHETIC.bounds_text()}" if synthetic else ""
    g.add_argument("--bounds", default=None, help=f"{before}NAME=lo:hi,...{after} (default {default}{tail})")


def add_replica_options(p: argparse.ArgumentParser, default: int) -> Group:
    """``--replicas``, ``--replica-noise-mm``: the ensemble whose mean cost is scored (see wbwarp.fit.replicas)."""
    g = p.add_argument_group("replicas (the expected cost of a chaotic model)")
    g.add_argument("--replicas", type=int, default=default,
                   help=f"K replicas per candidate: the cost is the mean over K runs whose initial surface gets "
                        f"independent Gaussian noise (1: one plain run; default {default})")
    add_replica_noise(g, ", on the plateau 1e-4..5e-2 mm where the expectation does not depend on it")
    return g


def add_replica_noise(g: Group, note: str = "") -> None:
    """``--replica-noise-mm``; ``note`` follows its default in the help."""
    from ..fit.replicas import REPLICA_NOISE_MM

    g.add_argument("--replica-noise-mm", type=float, default=REPLICA_NOISE_MM,
                   help=f"sd of the replicas' initial noise, mm (default {REPLICA_NOISE_MM:g}{note})")


def add_fresh_replicas(g: Group, help: str) -> None:
    from ..fit.replicas import FRESH_REPLICAS

    g.add_argument("--fresh-replicas", type=int, default=FRESH_REPLICAS, help=f"{help} (default {FRESH_REPLICAS})")


def add_expected_cost_options(p: argparse.ArgumentParser) -> None:
    """``--replicas``, ``--replica-noise-mm``, ``--fresh-replicas``, ``--regime`` of the expected-cost fit."""
    from ..fit.replicas import PROBE_REPLICAS, REGIMES, SEARCH_REPLICAS

    g = add_replica_options(p, SEARCH_REPLICAS)
    add_fresh_replicas(g, "N fresh replicas (another seed) on which the best point of every basin is re-scored; the "
                          "answer is the lowest fresh expected cost")
    g.add_argument("--regime", choices=REGIMES, default="auto",
                   help=f"auto: {PROBE_REPLICAS} replicas at the first pass's best decide whether the problem is "
                        "chaotic (expected cost over --replicas) or regular (one plain run is exact); or force one")


def add_swarm_options(g: Group, particles: int, iters: int, prefix: str, per: str = "", seeds: bool = False) -> None:
    """``--particles`` (``per`` says per what), ``--iters``, ``--seeds`` (``seeds``) and ``--pso``, each
    help starting with ``prefix``."""
    thesis = ", the thesis's" if (particles, iters) == (PSO.particles, PSO.iters) else ""
    g.add_argument("--particles", type=int, default=particles,
                   help=f"{prefix}swarm size{per} (default {particles}{thesis})")
    g.add_argument("--iters", type=int, default=iters,
                   help=f"{prefix}iterations{' per seed' if seeds else ''} (default {iters}{thesis})")
    if seeds:
        from ..studies.prediction_defaults import SEEDS

        text = ",".join(map(str, SEEDS))
        g.add_argument("--seeds", default=text, metavar="LIST", help=f"PSO seeds, best kept, spread reported (default {text})")
    g.add_argument("--pso", default=None,
                   help=f"c1=..,c2=..,w=.. of every swarm (default {PSO.coefficients_text()}, the thesis's)")


def add_strategy_options(g: Group) -> None:
    """``--method`` and the budgets of the global strategy and of plain PSO."""
    from ..fit.strategy import REPLICA_REFINE, GlobalSettings

    d = GlobalSettings()
    rp, ri = REPLICA_REFINE["replica-coarse"]
    fp, fi = REPLICA_REFINE["replica-fine"]
    g.add_argument("--method", choices=("global", "pso"), default=None,
                   help="global: a coarse landscape over the bounds, then PSO swarms in its best basins (default with "
                        "measured targets and at most two fitted parameters); pso: one GlobalBestPSO over the bounds, "
                        "the thesis's method (default of the synthetic self-check and of three or more fitted parameters)")
    g.add_argument("--coarse", default=None, metavar="NxM",
                   help="global: landscape points per fitted parameter, e.g. 166x21 (default on the CPU one per 50 cells "
                        "of L0, 5 cells/mm of b, 0.15 of D, 0.1 mm of Q: 166x21 for L0,b on the lab track; on CUDA one "
                        "per cell of L0 and 1 cell/mm of b, 8234x101, at most 1e6 points)")
    g.add_argument("--basins", type=int, default=None, help=f"global: basins refined (default {d.basins})")
    g.add_argument("--box", type=float, default=None,
                   help=f"global: half-width of a basin's swarm bounds, in landscape steps (default {d.box:g})")
    g.add_argument("--refine-particles", type=int, default=None,
                   help=f"global: particles per basin swarm (default {d.particles}; on the expected cost {rp} on the "
                        f"CPU, {fp} on CUDA)")
    g.add_argument("--refine-iters", type=int, default=None,
                   help=f"global: PSO iterations per basin (default {d.iters}; on the expected cost {ri} on the CPU, "
                        f"{fi} on CUDA)")
    add_swarm_options(g, PSO.particles, PSO.iters, "pso: ")


def lab_command(sub: argparse._SubParsersAction, name: str, run: Callable[[argparse.Namespace], int], help: str,
                description: str, folder: str, title: str, subfolder: str,
                laps: Callable[[Group], None] | None = None) -> argparse.ArgumentParser:
    """The parser of a command over the speeds of a lab folder (:func:`command`), with
    :func:`add_lab_options` and the model's options (L0 and b the thesis's by default)."""
    p = command(sub, name, run, help, description, folder)
    add_lab_options(p, title, subfolder, laps)
    add_model_options(p, lab_only=True)
    return p


def add_lab_options(p: argparse.ArgumentParser, title: str, subfolder: str,
                    laps: Callable[[Group], None] | None = None) -> Group:
    """The speeds of a lab folder and the lab grid: ``--speeds``, ``--start-lap``, the laps
    (``laps(group)``; default ``--target-lap``), ``--nx``, ``--ny``, ``--dx-mm``, ``--cut-row``."""
    g = p.add_argument_group(title)
    g.add_argument("--speeds", default=None, metavar="LIST",
                   help=f"speeds, e.g. 1.03,1.29 (default every {subfolder})")
    g.add_argument("--start-lap", type=int, default=THESIS.start_lap,
                   help=f"lap of the initial surface lapSS.txt (default {THESIS.start_lap})")
    if laps is None:
        g.add_argument("--target-lap", type=int, default=THESIS_TARGET_LAP,
                       help=f"lap of the target lapTT.txt (default {THESIS_TARGET_LAP})")
    else:
        laps(g)
    g.add_argument("--nx", type=int, default=THESIS.nx, help=f"cells along the track (default {THESIS.nx})")
    g.add_argument("--ny", type=int, default=THESIS.ny, help=f"cells across (default {THESIS.ny})")
    g.add_argument("--dx-mm", type=float, default=THESIS.dx_mm, help=f"cell width, mm (default {THESIS.dx_mm:g})")
    add_cut_row(g)
    return g


def add_prediction_fits(p: argparse.ArgumentParser, f: Group, command: str, bounded: str, per: str) -> None:
    """The options that end validate's and joint's fits: --band, --bounds (of the ``bounded``
    parameters), the swarms (``per`` what), the replicas, the output."""
    from ..fit.replicas import SEARCH_REPLICAS
    from ..studies.prediction_defaults import ITERS, PARTICLES

    add_band(f)
    add_bounds(f, after=bounded, default="those of wbwarp fit")
    add_swarm_options(f, PARTICLES, ITERS, "PSO ", per, seeds=True)
    add_replica_options(p, SEARCH_REPLICAS)
    add_output_options(p, command)


def add_scheduler_options(p: argparse.ArgumentParser) -> None:
    """``--scheduler`` or ``--scheduler-file``: the Dask cluster the chunks run on."""
    g = p.add_argument_group("cluster (needs the cluster extra)")
    where = g.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run the chunks as Dask tasks: 'local' (a cluster of one worker per GPU, or per CPU core, "
                            "on this machine), the address of a running scheduler (tcp://host:8786), or 'config' "
                            "(Dask's scheduler-address: $DASK_SCHEDULER_ADDRESS or ~/.config/dask/); results are the "
                            "same bits as without (default: run here, without Dask)")
    where.add_argument("--scheduler-file", type=Path, default=None, metavar="FILE",
                       help="as --scheduler, the address read from the JSON file `dask scheduler --scheduler-file "
                            "FILE` wrote")
