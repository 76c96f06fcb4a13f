"""``wbwarp bench``: throughput ladder, bandwidth fraction and fit timings; a table and JSON."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from ..device import resolve_device
from ..errors import InputError
from ..output import OutputFile
from ..params import LANDINGS, SCHEMES
from . import common


CUDA_DEFAULTS = {"ladder": "full", "seconds": 0.5, "fits": "10x100,1024x100", "copy_bytes": 1 << 31}
CPU_DEFAULTS = {"ladder": "cpu", "seconds": 0.2, "fits": "10x10", "copy_bytes": 1 << 27}
"""Defaults by device: on the CPU the whole benchmark takes about a minute (the CUDA
defaults would take about 25 minutes there) and the bandwidth test copies 128 MiB."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="measure step throughput, bandwidth and fit speed (table + JSON)",
                       description="Time the batched step over a ladder of shapes, dtypes, schemes and landings, the "
                       "achieved fraction of the copy bandwidth measured in the same run, the fit workload on both "
                       "transport kernels, and whole PSO fits; print a table and write JSON. On the CPU the defaults take about a minute; on CUDA a few minutes.")
    p.add_argument("--device", default="auto", help="auto | cpu | cuda | cuda:N (default auto)")
    p.add_argument("--ladder", choices=["full", "cpu", "issue12"], default=None,
                   help="shapes to time: full (up to 32768 x 32768), cpu (small shapes) or issue12 (only the shapes of "
                        "issue 12's table) (default: full on CUDA, cpu on the CPU)")
    p.add_argument("--dtypes", default="float32,float64", help="height precisions to time, comma-separated "
                   "(default float32,float64)")
    p.add_argument("--schemes", default=",".join(SCHEMES), help=f"step orders to time (default {','.join(SCHEMES)})")
    p.add_argument("--landings", default=",".join(LANDINGS),
                   help=f"landings of non-integer jumps to time (default {','.join(LANDINGS)})")
    p.add_argument("--seconds", type=float, default=None,
                   help=f"timed seconds per configuration (default {CUDA_DEFAULTS['seconds']} on CUDA, "
                        f"{CPU_DEFAULTS['seconds']} on the CPU)")
    p.add_argument("--fits", default=None, help="PARTICLESxITERS fits to time end to end, '' for none (default "
                   f"{CUDA_DEFAULTS['fits']} on CUDA, {CPU_DEFAULTS['fits']} on the CPU)")
    p.add_argument("--thesis-loop", type=int, default=0, help="time N thesis-style numpy evaluations (4450 x 40)")
    p.add_argument("--reference", action="store_true", help="also time the numpy reference on each small shape")
    p.add_argument("--data", type=Path, default=None, help="lab data folder (default $WBWARP_DATA or ../shared/data)")
    p.add_argument("--breakdown", action="store_true", help="time creep-only / saltation-only launches on a large shape")
    p.add_argument("--landscape", type=int, default=None,
                   help="members of the timed L0 x b landscape of the thesis problem (default 1e6 on CUDA, 256 on the "
                        "CPU; 0: none)")
    p.add_argument("--landscape-chunk", type=int, default=62_500, help="members per batched simulation of the landscape")
    p.add_argument("--peer", choices=["auto", "none"], default="auto",
                   help="time the same lap in PyTorch (roll + scatter_add) when torch is present (default auto)")
    p.add_argument("--out", "--json", dest="out", type=Path, default=None, metavar="FILE.json",
                   help="output JSON (default wbwarp-out/bench-<date>-<time>.json; --json is the old name)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file that wbwarp wrote")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import warp as wp

    from ..bench import throughput
    from ..bench.suite import BenchSetup, run_suite

    device = resolve_device(args.device)
    is_cuda = wp.get_device(device).is_cuda
    defaults = CUDA_DEFAULTS if is_cuda else CPU_DEFAULTS
    seconds = defaults["seconds"] if args.seconds is None else args.seconds
    members = args.landscape if args.landscape is not None else (1_000_000 if is_cuda else 256)
    _check_sizes(seconds, members, args, device)
    fit_specs = [_fit_spec(s) for s in filter(None, (defaults["fits"] if args.fits is None else args.fits).split(","))]
    out = args.out or common.default_out("bench").with_suffix(".json")
    output = OutputFile(out, args.overwrite, option="--out")  # checked and claimed before the benchmark runs
    ladder = {"full": throughput.LADDER, "cpu": throughput.CPU_LADDER, "issue12": throughput.ISSUE12_LADDER}[
        args.ladder or defaults["ladder"]]
    data = args.data or Path(os.environ.get("WBWARP_DATA", Path.cwd().parent / "shared" / "data"))
    setup = BenchSetup(device, tuple(ladder), tuple(args.dtypes.split(",")), tuple(args.schemes.split(",")),
                       tuple(args.landings.split(",")), seconds, tuple(fit_specs), data, members, args.landscape_chunk,
                       args.thesis_loop, args.reference, args.breakdown, args.peer == "auto",
                       int(defaults["copy_bytes"]))
    output.write_record(run_suite(setup))
    print(f"wrote {out}")
    return 0


MAX_SECONDS = 600.0
"""Longest timed interval per configuration (s)."""


def _check_sizes(seconds: float, members: int, args: argparse.Namespace, device: str) -> None:
    """Refuse, before anything is timed, seconds and sizes that cannot run or cannot end."""
    from ..defaults import THESIS
    from ..memory import check_host_memory, check_run_time

    if not (math.isfinite(seconds) and 0 < seconds <= MAX_SECONDS):
        raise InputError(f"--seconds {seconds}: must be a number in (0, {MAX_SECONDS:g}]")
    if members < 0:
        raise InputError(f"--landscape {members}: must be >= 0")
    if args.landscape_chunk < 1:
        raise InputError(f"--landscape-chunk {args.landscape_chunk}: must be >= 1")
    if args.thesis_loop < 0:
        raise InputError(f"--thesis-loop {args.thesis_loop}: must be >= 0")
    check_host_memory(members * 64, f"--landscape {members}")
    check_run_time(float(members) * THESIS.nx * THESIS.steps, device, f"--landscape {members}")
    check_run_time(float(args.thesis_loop) * THESIS.nx * 40 * THESIS.steps * 1000, "cpu", f"--thesis-loop {args.thesis_loop}")


def _fit_spec(spec: str) -> tuple[int, int]:
    """``"10x100"`` -> (10, 100) (``--fits``)."""
    try:
        p, i = (int(v) for v in spec.lower().split("x"))
    except ValueError:
        raise InputError(f"--fits {spec}: expected PARTICLESxITERS") from None
    if p < 1 or i < 1:
        raise InputError(f"--fits {spec}: particles and iterations must be >= 1")
    return p, i
