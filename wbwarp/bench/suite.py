"""The benchmark suite: step throughput over a ladder of shapes, the copy bandwidth, kernel variants,
the fit workload, whole fits, a landscape, a PyTorch peer; one report (no argparse).

:func:`run_suite` times what a :class:`BenchSetup` names on its device and tells each result as a
line (``say``, print-like) as it comes; the report is the JSON ``wbwarp bench`` writes.
"""

from __future__ import annotations

import datetime as _dt
import itertools
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..device import device_description
from ..params import ModelOptions
from ..records import versions


@dataclass(frozen=True)
class BenchSetup:
    """What to time: ``device`` (resolved, e.g. ``cuda:0``); ``ladder``: the (members, ny, nx) shapes
    of the step; ``dtypes``, ``schemes``, ``landings`` timed on each; ``seconds`` per configuration;
    ``fits``: (particles, iterations) of whole PSO fits; ``thesis_loop``: thesis-style numpy
    evaluations; ``reference``: the numpy reference too; ``data``: the lab data folder; ``breakdown``:
    creep-only / saltation-only launches; ``landscape``: members of the timed landscape (0: none) in
    chunks of ``landscape_chunk``; ``peer``: the PyTorch peer; ``copy_bytes``: of the bandwidth test."""

    device: str
    ladder: tuple[tuple[int, int, int], ...]
    dtypes: tuple[str, ...]
    schemes: tuple[str, ...]
    landings: tuple[str, ...]
    seconds: float
    fits: tuple[tuple[int, int], ...]
    data: Path
    landscape: int
    landscape_chunk: int = 62_500
    thesis_loop: int = 0
    reference: bool = False
    breakdown: bool = False
    peer: bool = True
    copy_bytes: int = 1 << 27


def _fmt_rate(r: float) -> str:
    return f"{r / 1e9:8.2f} G" if r >= 1e8 else f"{r / 1e6:8.2f} M"


def run_suite(setup: BenchSetup, say: Callable[..., None] = print) -> dict[str, Any]:
    """Time everything ``setup`` names; ``say`` (print-like) is told each result's line. The report."""
    import warp as wp

    from . import fit_workload, fits, landscape, summary, throughput, torch_peer
    from ..simulation import state_bytes

    device = setup.device
    is_cuda = wp.get_device(device).is_cuda
    copy_Bps = throughput.copy_bandwidth(device, nbytes=setup.copy_bytes)
    info = device_description(device)
    if is_cuda:
        info["cuda_driver_version"] = wp.get_cuda_driver_version()
    report = {"date": _dt.datetime.now().isoformat(timespec="seconds"), "device": info, "versions": versions(),
              "copy_bandwidth_Bps": copy_Bps, "bytes_per_site_minimum": {"float32": 16, "float64": 24},
              "steps": [], "reference": [], "fits": [], "thesis_loop": None}
    say(f"device {info['name']} ({device}); copy bandwidth {copy_Bps / 1e12:.3f} TB/s (read + write)")
    say(f"{'shape':>20} {'dtype':>7} {'scheme':>11} {'landing':>7} {'kernel':>6} {'site-upd/s':>11} {'GB/s':>8} "
          f"{'of bound':>8} {'state GiB':>9}")
    free = wp.get_device(device).free_memory if is_cuda else None
    configs = [c for c in itertools.product(setup.ladder, setup.dtypes, setup.schemes, setup.landings)
               if throughput.wanted(c[0], c[1], c[3])]
    say(f"{len(configs)} step configurations of {setup.seconds:g} s each, then {len(setup.fits)} fit(s)", flush=True)
    for shape, dtype, scheme, landing in configs:
        opts = ModelOptions(scheme, landing, "clamp", dtype)
        need = state_bytes(shape, dtype, landing)
        if free is not None and need > 0.9 * free or (not is_cuda and need > 4 * 2**30):
            say(f"{str(shape):>20} {dtype:>7} {scheme:>11} {landing:>7}  skipped: needs {need / 2**30:.1f} GiB")
            continue
        r = throughput.time_steps(shape, opts, device, setup.seconds, copy_Bps)
        report["steps"].append(throughput.as_row(r))
        say(f"{str(shape):>20} {dtype:>7} {scheme:>11} {landing:>7} {r.kernel:>6} {_fmt_rate(r.site_updates_per_s):>11} "
              f"{r.achieved_GBps:8.1f} {100 * (r.bound_fraction or 0):7.1f}% {need / 2**30:9.2f}", flush=True)
    if setup.breakdown:
        shape = (1, 8192, 8192) if is_cuda else (1, 512, 512)
        report["breakdown"] = {"shape": shape, "seconds_per_launch": throughput.breakdown(shape, "float32", device)}
        say("breakdown (float32, " + str(shape) + "): " + ", ".join(
            f"{k} {v * 1e3:.3f} ms ({shape[1] * shape[2] / v / 1e9:.1f} G/s)" for k, v in report["breakdown"]["seconds_per_launch"].items()))
    if setup.reference:
        for shape in throughput.CPU_LADDER[:3]:
            rate = throughput.time_reference(shape)
            report["reference"].append({"shape": shape, "site_updates_per_s": rate})
            say(f"numpy reference {shape}: {_fmt_rate(rate)} site-updates/s")
    runs = [(p, i, "auto") for p, i in setup.fits]
    if is_cuda and setup.fits:
        runs.append((max(p for p, _ in setup.fits), 10, "host"))  # the host pyFFTW path, same run, for the split
    for p, i, spectra in runs:
        if sys.stdout.isatty():
            say(f"fit {p} x {i}: running ...", end="\r", flush=True)
        f = fits.time_fit(p, i, setup.data, device, spectra)
        report["fits"].append(f)
        share = ", ".join(f"{k} {100 * v:.0f}%" for k, v in f["share"].items())
        say(f"fit {p} x {i} (spectra on {f['spectra']}): {f['wall_s']:.2f} s, {f['evaluations_per_s']:.0f} "
              f"evaluations/s, best cost {f['best_cost']:.3f} ({share})", flush=True)
    report["variants"] = []
    thin, wide = ((1000, 1, 4450), (4, 4096, 4096)) if is_cuda else ((10, 1, 4450), (1, 512, 512))
    for shape, dtype, stencil, landing_pass in ((thin, "float64", "auto", False), (thin, "float64", "9-point", False),
                                                (thin, "float64", "auto", True), (wide, "float32", "auto", False),
                                                (wide, "float32", "auto", True)):
        r = throughput.as_row(throughput.time_steps(shape, ModelOptions(dtype=dtype), device, setup.seconds, copy_Bps,
                                                    stencil, landing_pass))
        report["variants"].append(r)
        say(f"kernel variant {shape} {dtype} {r['kernel']} kernel, stencil {stencil}, landing "
              f"{'own pass' if landing_pass else 'fused'}: "
              f"{_fmt_rate(r['site_updates_per_s'])} site-updates/s, {100 * (r['bound_fraction'] or 0):.1f}% of bound",
              flush=True)
    report["fit_workload"] = {"runs": [], "shared_memory_bound": {}}
    for shape, dtype, kernel, block in fit_workload.configurations(is_cuda):
        r = fit_workload.time_runs(shape, dtype, device, kernel, setup.seconds, block_dim=block)
        report["fit_workload"]["runs"].append(r)
        say(f"fit workload {tuple(shape)} {dtype} nearest, runs of {r['laps_per_run']} laps, {r['kernel']} kernel"
              + (f" (block {r['block_dim']})" if r["block_dim"] else "") + f": {_fmt_rate(r['site_updates_per_s'])} "
              "site-updates/s" + ("" if r["same_bits_as_global"] is not False else
                                  "  NOT the global kernel's bits: left out of the table"), flush=True)
    for dtype in ("float32", "float64"):
        bound = fit_workload.shared_memory_bound(dtype, "nearest", device)
        report["fit_workload"]["shared_memory_bound"][dtype] = bound
        if bound:
            say(f"track kernel shared-memory bound, {dtype} nearest: {_fmt_rate(bound['site_updates_per_s'])} "
                  f"site-updates/s ({bound['derivation']})")
    if setup.landscape:
        report["landscape"] = landscape.time_landscape(setup.landscape, setup.data, device, setup.landscape_chunk)
        ls = report["landscape"]
        say(f"landscape {ls['members']} members x {ls['laps']} laps (chunks of {ls['chunk']}, spectra on "
              f"{ls['spectra']}): {ls['wall_s']:.2f} s, {_fmt_rate(ls['site_updates_per_s'])} site-updates/s, "
              f"best cost {ls['best_cost']:.3f}", flush=True)
    if setup.peer:
        report["peer"] = [torch_peer.time_torch_step(shape, "float32" if shape[1] > 1 else "float64", device, setup.seconds)
                          for shape in ((1000, 1, 4450), (4, 4096, 4096))]
        report["peer"].append(torch_peer.time_torch_step((1000, 1, 4450), "float32", device, setup.seconds))
        for r in report["peer"]:
            say("pytorch peer: " + (r["skipped"] if "skipped" in r else
                  f"{tuple(r['shape'])} {r['dtype']}: {_fmt_rate(r['site_updates_per_s'])} site-updates/s "
                  f"(torch {r['torch']}, max error vs reference {r['max_error_vs_reference_mm']:.1e} mm)"))
    if setup.thesis_loop:
        report["thesis_loop"] = fits.time_thesis_loop(setup.data, setup.thesis_loop)
        say(f"thesis-style loop: {report['thesis_loop']['seconds_per_evaluation']:.2f} s per evaluation, "
              f"{report['thesis_loop']['scaled_to_1000_s']:.0f} s scaled to 1000")
    report["issue12"] = summary.issue12_table(report)
    say(summary.format_table(report["issue12"]))
    report["issue21"] = summary.issue21_table(report)
    say(summary.format_table(report["issue21"], summary.GOALS21))
    return report
