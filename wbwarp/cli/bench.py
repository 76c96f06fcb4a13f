"""``wbwarp bench``: throughput ladder, bandwidth fraction and fit timings; a table and JSON."""

from __future__ import annotations

import argparse
import datetime as _dt
import itertools
import math
import os
import sys
from pathlib import Path

from ..device import device_description, resolve_device
from ..errors import InputError
from ..output import OutputFile
from ..records import versions
from ..params import LANDINGS, SCHEMES, ModelOptions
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


def _fmt_rate(r: float) -> str:
    return f"{r / 1e9:8.2f} G" if r >= 1e8 else f"{r / 1e6:8.2f} M"


def run(args: argparse.Namespace) -> int:
    import warp as wp

    from ..bench import fit_workload, fits, landscape, summary, throughput, torch_peer
    from ..simulation import state_bytes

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
    copy_Bps = throughput.copy_bandwidth(device, nbytes=int(defaults["copy_bytes"]))
    info = device_description(device)
    if is_cuda:
        info["cuda_driver_version"] = wp.get_cuda_driver_version()
    report = {"date": _dt.datetime.now().isoformat(timespec="seconds"), "device": info, "versions": versions(),
              "copy_bandwidth_Bps": copy_Bps, "bytes_per_site_minimum": {"float32": 16, "float64": 24},
              "steps": [], "reference": [], "fits": [], "thesis_loop": None}
    print(f"device {info['name']} ({device}); copy bandwidth {copy_Bps / 1e12:.3f} TB/s (read + write)")
    print(f"{'shape':>20} {'dtype':>7} {'scheme':>11} {'landing':>7} {'kernel':>6} {'site-upd/s':>11} {'GB/s':>8} "
          f"{'of bound':>8} {'state GiB':>9}")
    free = wp.get_device(device).free_memory if is_cuda else None
    configs = [c for c in itertools.product(ladder, args.dtypes.split(","), args.schemes.split(","), args.landings.split(","))
               if throughput.wanted(c[0], c[1], c[3])]
    print(f"{len(configs)} step configurations of {seconds:g} s each, then {len(fit_specs)} fit(s)", flush=True)
    for shape, dtype, scheme, landing in configs:
        opts = ModelOptions(scheme, landing, "clamp", dtype)
        need = state_bytes(shape, dtype, landing)
        if free is not None and need > 0.9 * free or (not is_cuda and need > 4 * 2**30):
            print(f"{str(shape):>20} {dtype:>7} {scheme:>11} {landing:>7}  skipped: needs {need / 2**30:.1f} GiB")
            continue
        r = throughput.time_steps(shape, opts, device, seconds, copy_Bps)
        report["steps"].append(throughput.as_row(r))
        print(f"{str(shape):>20} {dtype:>7} {scheme:>11} {landing:>7} {r.kernel:>6} {_fmt_rate(r.site_updates_per_s):>11} "
              f"{r.achieved_GBps:8.1f} {100 * (r.bound_fraction or 0):7.1f}% {need / 2**30:9.2f}", flush=True)
    if args.breakdown:
        shape = (1, 8192, 8192) if is_cuda else (1, 512, 512)
        report["breakdown"] = {"shape": shape, "seconds_per_launch": throughput.breakdown(shape, "float32", device)}
        print("breakdown (float32, " + str(shape) + "): " + ", ".join(
            f"{k} {v * 1e3:.3f} ms ({shape[1] * shape[2] / v / 1e9:.1f} G/s)" for k, v in report["breakdown"]["seconds_per_launch"].items()))
    if args.reference:
        for shape in throughput.CPU_LADDER[:3]:
            rate = throughput.time_reference(shape)
            report["reference"].append({"shape": shape, "site_updates_per_s": rate})
            print(f"numpy reference {shape}: {_fmt_rate(rate)} site-updates/s")
    runs = [(p, i, "auto") for p, i in fit_specs]
    if is_cuda and fit_specs:
        runs.append((max(p for p, _ in fit_specs), 10, "host"))  # the host pyFFTW path, same run, for the split
    for p, i, spectra in runs:
        if sys.stdout.isatty():
            print(f"fit {p} x {i}: running ...", end="\r", flush=True)
        f = fits.time_fit(p, i, data, device, spectra)
        report["fits"].append(f)
        share = ", ".join(f"{k} {100 * v:.0f}%" for k, v in f["share"].items())
        print(f"fit {p} x {i} (spectra on {f['spectra']}): {f['wall_s']:.2f} s, {f['evaluations_per_s']:.0f} "
              f"evaluations/s, best cost {f['best_cost']:.3f} ({share})", flush=True)
    report["variants"] = []
    thin, wide = ((1000, 1, 4450), (4, 4096, 4096)) if is_cuda else ((10, 1, 4450), (1, 512, 512))
    for shape, dtype, stencil, landing_pass in ((thin, "float64", "auto", False), (thin, "float64", "9-point", False),
                                                (thin, "float64", "auto", True), (wide, "float32", "auto", False),
                                                (wide, "float32", "auto", True)):
        r = throughput.as_row(throughput.time_steps(shape, ModelOptions(dtype=dtype), device, seconds, copy_Bps,
                                                    stencil, landing_pass))
        report["variants"].append(r)
        print(f"kernel variant {shape} {dtype} {r['kernel']} kernel, stencil {stencil}, landing "
              f"{'own pass' if landing_pass else 'fused'}: "
              f"{_fmt_rate(r['site_updates_per_s'])} site-updates/s, {100 * (r['bound_fraction'] or 0):.1f}% of bound",
              flush=True)
    report["fit_workload"] = {"runs": [], "shared_memory_bound": {}}
    for shape, dtype, kernel, block in fit_workload.configurations(is_cuda):
        r = fit_workload.time_runs(shape, dtype, device, kernel, seconds, block_dim=block)
        report["fit_workload"]["runs"].append(r)
        print(f"fit workload {tuple(shape)} {dtype} nearest, runs of {r['laps_per_run']} laps, {r['kernel']} kernel"
              + (f" (block {r['block_dim']})" if r["block_dim"] else "") + f": {_fmt_rate(r['site_updates_per_s'])} "
              "site-updates/s" + ("" if r["same_bits_as_global"] is not False else
                                  "  NOT the global kernel's bits: left out of the table"), flush=True)
    for dtype in ("float32", "float64"):
        bound = fit_workload.shared_memory_bound(dtype, "nearest", device)
        report["fit_workload"]["shared_memory_bound"][dtype] = bound
        if bound:
            print(f"track kernel shared-memory bound, {dtype} nearest: {_fmt_rate(bound['site_updates_per_s'])} "
                  f"site-updates/s ({bound['derivation']})")
    if members:
        report["landscape"] = landscape.time_landscape(members, data, device, args.landscape_chunk)
        ls = report["landscape"]
        print(f"landscape {ls['members']} members x {ls['laps']} laps (chunks of {ls['chunk']}, spectra on "
              f"{ls['spectra']}): {ls['wall_s']:.2f} s, {_fmt_rate(ls['site_updates_per_s'])} site-updates/s, "
              f"best cost {ls['best_cost']:.3f}", flush=True)
    if args.peer == "auto":
        report["peer"] = [torch_peer.time_torch_step(shape, "float32" if shape[1] > 1 else "float64", device, seconds)
                          for shape in ((1000, 1, 4450), (4, 4096, 4096))]
        report["peer"].append(torch_peer.time_torch_step((1000, 1, 4450), "float32", device, seconds))
        for r in report["peer"]:
            print("pytorch peer: " + (r["skipped"] if "skipped" in r else
                  f"{tuple(r['shape'])} {r['dtype']}: {_fmt_rate(r['site_updates_per_s'])} site-updates/s "
                  f"(torch {r['torch']}, max error vs reference {r['max_error_vs_reference_mm']:.1e} mm)"))
    if args.thesis_loop:
        report["thesis_loop"] = fits.time_thesis_loop(data, args.thesis_loop)
        print(f"thesis-style loop: {report['thesis_loop']['seconds_per_evaluation']:.2f} s per evaluation, "
              f"{report['thesis_loop']['scaled_to_1000_s']:.0f} s scaled to 1000")
    report["issue12"] = summary.issue12_table(report)
    print(summary.format_table(report["issue12"]))
    report["issue21"] = summary.issue21_table(report)
    print(summary.format_table(report["issue21"], summary.GOALS21))
    output.write_record(report)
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
