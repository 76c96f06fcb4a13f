"""``wbwarp bench``: throughput ladder, bandwidth fraction and fit timings; a table and JSON."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from .. import interrupts
from ..bench.campaign import CPU_DEFAULTS, CUDA_DEFAULTS, BenchSetup
from ..errors import InputError
from ..output import OutputFile
from ..params import LANDINGS, SCHEMES
from . import common, options


def _fits_text(fits: tuple[tuple[int, int], ...]) -> str:
    return ",".join(f"{p}x{i}" for p, i in fits)


HELP = "measure step throughput, bandwidth and fit speed (table + JSON)"

DESCRIPTION = """Time the batched step over a ladder of shapes, dtypes, schemes and landings, the achieved fraction of the copy
bandwidth measured in the same run, the fit workload on both transport kernels, and whole PSO fits; print a
table and write JSON. On the CPU the defaults take about a minute; on CUDA a few minutes."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = options.command(sub, "bench", run, help=HELP, description=DESCRIPTION)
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
                   help=f"timed seconds per configuration (default {CUDA_DEFAULTS.seconds} on CUDA, "
                        f"{CPU_DEFAULTS.seconds} on the CPU)")
    p.add_argument("--fits", default=None, help="PARTICLESxITERS fits to time end to end, '' for none (default "
                   f"{_fits_text(CUDA_DEFAULTS.fits)} on CUDA, {_fits_text(CPU_DEFAULTS.fits)} on the CPU)")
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


def run(args: argparse.Namespace) -> int:
    """Time the campaign; write the report (also, with what was finished, after a Ctrl-C)."""
    from ..bench import campaign
    from ..records import versions

    setup = BenchSetup(
        device=args.device, ladder=args.ladder, dtypes=tuple(args.dtypes.split(",")),
        schemes=tuple(args.schemes.split(",")), landings=tuple(args.landings.split(",")), seconds=args.seconds,
        fits=None if args.fits is None else tuple(_fit_spec(s) for s in filter(None, args.fits.split(","))),
        thesis_loop=args.thesis_loop, reference=args.reference, breakdown=args.breakdown, landscape=args.landscape,
        landscape_chunk=args.landscape_chunk, peer=args.peer == "auto",
        data=args.data or Path(os.environ.get("WBWARP_DATA", Path.cwd().parent / "shared" / "data")))
    campaign.check_resources(setup)
    out = args.out or common.default_out("bench").with_suffix(".json")
    output = OutputFile(out, args.overwrite, option="--out")  # checked and claimed before the benchmark runs
    done = campaign.bench_into(setup, output, say=lambda line: print(line, flush=True), versions=versions())
    if done is None:  # stopped before the first figure was measured: nothing to keep
        return 0
    report, tables = done
    for table in tables:
        print(table)
    print(f"wrote {out}" + (f" (interrupted; finished sections: {', '.join(report['sections']) or 'none'})"
                            if interrupts.requested() else ""))
    return 0


def _fit_spec(spec: str) -> tuple[int, int]:
    """``"10x100"`` -> (10, 100) (``--fits``)."""
    try:
        p, i = (int(v) for v in spec.lower().split("x"))
    except ValueError:
        raise InputError(f"--fits {spec}: expected PARTICLESxITERS") from None
    return p, i
