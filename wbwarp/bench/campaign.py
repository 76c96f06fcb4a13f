"""The ``wbwarp bench`` campaign: its sections timed one after another into one report.

:class:`BenchSetup` holds the choices (values, checked with :class:`~wbwarp.errors.FieldError`);
:func:`run_bench` fills a report dict section by section, so that a campaign stopped by
Ctrl-C still holds every section it finished (the ``sections`` list says which), and
:func:`finish` adds the summary tables of whatever was measured.

>>> BenchSetup(seconds=0.0)
Traceback (most recent call last):
    ...
wbwarp.errors.FieldError: seconds 0.0: must be a number in (0, 600]
"""

from __future__ import annotations

import datetime as _dt
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from .. import interrupts
from ..defaults import LANDSCAPE_BYTES
from ..errors import FieldError, ref
from ..output import OutputFile
from ..params import LANDINGS, SCHEMES, ModelOptions

MAX_SECONDS = 600.0
"""Longest timed interval per configuration (s)."""


@dataclass(frozen=True)
class DeviceDefaults:
    """What a campaign times when not told, by device kind."""

    ladder: str
    seconds: float
    fits: tuple[tuple[int, int], ...]
    copy_bytes: int
    landscape: int


CUDA_DEFAULTS = DeviceDefaults("full", 0.5, ((10, 100), (1024, 100)), 1 << 31, 1_000_000)
CPU_DEFAULTS = DeviceDefaults("cpu", 0.2, ((10, 10),), 1 << 27, 256)
"""On the CPU the whole campaign takes about a minute (the CUDA defaults would take about
25 minutes there) and the bandwidth test copies 128 MiB."""


@dataclass(frozen=True)
class BenchSetup:
    """One benchmark campaign; ``None`` means the device's default (:data:`CUDA_DEFAULTS`, :data:`CPU_DEFAULTS`).

    Attributes: ``device`` (``auto``, ``cpu``, ``cuda[:N]``); ``ladder`` (``full``, ``cpu``,
    ``issue12``: the shapes of the step ladder); ``dtypes``, ``schemes``, ``landings`` (what the
    ladder crosses); ``seconds`` (timed seconds per configuration, s); ``fits`` ((particles,
    iterations) of the timed PSO fits); ``thesis_loop`` (thesis-style numpy evaluations timed);
    ``reference`` (time the numpy reference too); ``data`` (lab data folder); ``breakdown``
    (creep-only / saltation-only launches); ``landscape`` (members of the timed landscape, 0:
    none); ``landscape_chunk`` (members per batched simulation); ``peer`` (time PyTorch where present).
    """

    device: str = "auto"
    ladder: str | None = None
    dtypes: tuple[str, ...] = ("float32", "float64")
    schemes: tuple[str, ...] = SCHEMES
    landings: tuple[str, ...] = LANDINGS
    seconds: float | None = None
    fits: tuple[tuple[int, int], ...] | None = None
    thesis_loop: int = 0
    reference: bool = False
    data: Path | None = None
    breakdown: bool = False
    landscape: int | None = None
    landscape_chunk: int = 62_500
    peer: bool = True

    def __post_init__(self) -> None:
        if self.ladder not in (None, "full", "cpu", "issue12"):
            raise FieldError("ladder", self.ladder, "must be full, cpu or issue12")
        if self.seconds is not None and not (math.isfinite(self.seconds) and 0 < self.seconds <= MAX_SECONDS):
            raise FieldError("seconds", self.seconds, f"must be a number in (0, {MAX_SECONDS:g}]")
        for p, i in self.fits or ():
            if p < 1 or i < 1:
                raise FieldError("fits", f"{p}x{i}", "particles and iterations must be >= 1")
        for name in ("landscape", "thesis_loop"):
            value = getattr(self, name)
            if value is not None and value < 0:
                raise FieldError(name, value, "must be >= 0")
        if self.landscape_chunk < 1:
            raise FieldError("landscape_chunk", self.landscape_chunk, "must be >= 1")

    def filled(self, defaults: DeviceDefaults) -> BenchSetup:
        """This setup with ``defaults`` (the device's) wherever it says ``None``."""
        return replace(self, ladder=self.ladder or defaults.ladder,
                       seconds=defaults.seconds if self.seconds is None else self.seconds,
                       fits=defaults.fits if self.fits is None else self.fits,
                       landscape=defaults.landscape if self.landscape is None else self.landscape)


@dataclass
class _Campaign:
    """What every section needs: the setup with the device's defaults filled in, and the report."""

    setup: BenchSetup
    device: str
    is_cuda: bool
    copy_Bps: float
    report: dict
    say: Callable[[str], None]


def device_defaults(device: str) -> tuple[str, DeviceDefaults]:
    """The resolved device (``auto`` -> ``cuda:0`` or ``cpu``) and its defaults."""
    import warp as wp

    from ..device import resolve_device

    resolved = resolve_device(device)
    return resolved, CUDA_DEFAULTS if wp.get_device(resolved).is_cuda else CPU_DEFAULTS


def check_resources(setup: BenchSetup) -> None:
    """Refuse, before anything is timed, a landscape or thesis loop that cannot fit or end."""
    from ..defaults import THESIS
    from ..memory import check_host_memory, check_run_time

    device, defaults = device_defaults(setup.device)
    members = setup.filled(defaults).landscape
    check_host_memory(members * LANDSCAPE_BYTES, f"{ref('landscape')} {members}")
    check_run_time(float(members) * THESIS.nx * THESIS.steps, device, f"{ref('landscape')} {members}")
    check_run_time(float(setup.thesis_loop) * THESIS.nx * 40 * THESIS.steps * 1000, "cpu",
                   f"{ref('thesis_loop')} {setup.thesis_loop}")


def run_bench(setup: BenchSetup, report: dict, say: Callable[[str], None] = print,
              versions: dict[str, str] | None = None) -> dict:
    """Time the campaign into ``report`` (filled in place, section by section) and return it.

    ``say`` receives the table's lines as they are measured; ``versions`` (package -> version)
    is recorded as given. ``report["sections"]`` lists the finished sections; a
    :class:`KeyboardInterrupt` leaves the report with those and the rows of the section it
    stopped (each row is a finished measurement).
    """
    import warp as wp

    from ..device import device_description
    from . import throughput

    device, defaults = device_defaults(setup.device)
    is_cuda = wp.get_device(device).is_cuda
    info = device_description(device)
    if is_cuda:
        info["cuda_driver_version"] = wp.get_cuda_driver_version()
    report.update({"date": _dt.datetime.now().isoformat(timespec="seconds"), "device": info, "versions": versions or {},
                   "bytes_per_site_minimum": {"float32": 16, "float64": 24}, "sections": [],
                   "steps": [], "reference": [], "fits": [], "thesis_loop": None})
    copy_Bps = report["copy_bandwidth_Bps"] = throughput.copy_bandwidth(device, nbytes=defaults.copy_bytes)
    say(f"device {info['name']} ({device}); copy bandwidth {copy_Bps / 1e12:.3f} TB/s (read + write)")
    run = _Campaign(setup.filled(defaults), device, is_cuda, copy_Bps, report, say)
    for name, section in SECTIONS:
        section(run)
        if interrupts.requested():  # a Ctrl-C that a section absorbed (e.g. an import cut short): stop here
            break
        report["sections"].append(name)
    return report


def bench_into(setup: BenchSetup, output: OutputFile, say: Callable[[str], None] = print,
               versions: dict[str, str] | None = None) -> tuple[dict, list[str]] | None:
    """Time the campaign (:func:`run_bench`) and write its report, with the summary tables
    (:func:`finish`), through the claimed ``output``; the report and the tables' printed form.

    A Ctrl-C keeps what was measured: the report is written with the finished sections and
    ``interrupted``, any later Ctrl-C held back until it is; stopped before the first figure
    (the copy bandwidth), nothing is written, ``output`` is released and the result is None.
    """
    report: dict = {}
    try:
        run_bench(setup, report, say, versions)
    except KeyboardInterrupt:
        interrupts.note()
    with interrupts.held():
        if "copy_bandwidth_Bps" not in report:
            output.release()
            return None
        tables = finish(report)
        if interrupts.requested():
            report["interrupted"] = True
        output.write_record(report)
        interrupts.kept(output.given)
    return report, tables


def finish(report: dict) -> list[str]:
    """Add the summary tables of what ``report`` measured; their printed form, one string each."""
    from . import summary

    if "steps" not in report:
        return []
    report["issue12"] = summary.issue12_table(report)
    report["issue21"] = summary.issue21_table(report)
    return [summary.format_table(report["issue12"]), summary.format_table(report["issue21"], summary.GOALS21)]


def _rate(r: float) -> str:
    return f"{r / 1e9:8.2f} G" if r >= 1e8 else f"{r / 1e6:8.2f} M"


def _steps(run: _Campaign) -> None:
    """The step ladder: every wanted (shape, dtype, scheme, landing), skipped where it cannot fit."""
    import warp as wp

    from ..simulation import state_bytes
    from . import throughput

    s = run.setup
    ladder = {"full": throughput.LADDER, "cpu": throughput.CPU_LADDER, "issue12": throughput.ISSUE12_LADDER}[
        s.ladder]
    configs = [c for c in itertools.product(ladder, s.dtypes, s.schemes, s.landings) if throughput.wanted(c[0], c[1], c[3])]
    run.say(f"{'shape':>20} {'dtype':>7} {'scheme':>11} {'landing':>7} {'kernel':>6} {'site-upd/s':>11} {'GB/s':>8} "
            f"{'of bound':>8} {'state GiB':>9}")
    run.say(f"{len(configs)} step configurations of {run.setup.seconds:g} s each, then {len(s.fits)} fit(s)")
    free = wp.get_device(run.device).free_memory if run.is_cuda else None
    for shape, dtype, scheme, landing in configs:
        need = state_bytes(shape, dtype, landing)
        if free is not None and need > 0.9 * free or (not run.is_cuda and need > 4 * 2**30):
            run.say(f"{shape!s:>20} {dtype:>7} {scheme:>11} {landing:>7}  skipped: needs {need / 2**30:.1f} GiB")
            continue
        r = throughput.time_steps(shape, ModelOptions(scheme, landing, "clamp", dtype), run.device, run.setup.seconds, run.copy_Bps)
        run.report["steps"].append(throughput.as_row(r))
        run.say(f"{shape!s:>20} {dtype:>7} {scheme:>11} {landing:>7} {r.kernel:>6} {_rate(r.site_updates_per_s):>11} "
                f"{r.achieved_GBps:8.1f} {100 * (r.bound_fraction or 0):7.1f}% {need / 2**30:9.2f}")


def _breakdown(run: _Campaign) -> None:
    """Creep-only and saltation-only launches on one large shape (``breakdown``)."""
    from . import throughput

    if not run.setup.breakdown:
        return
    shape = (1, 8192, 8192) if run.is_cuda else (1, 512, 512)
    seconds = throughput.breakdown(shape, "float32", run.device)
    run.report["breakdown"] = {"shape": shape, "seconds_per_launch": seconds}
    run.say(f"breakdown (float32, {shape}): " + ", ".join(
        f"{k} {v * 1e3:.3f} ms ({shape[1] * shape[2] / v / 1e9:.1f} G/s)" for k, v in seconds.items()))


def _reference(run: _Campaign) -> None:
    """The float64 numpy reference on the small shapes (``reference``)."""
    from . import throughput

    if not run.setup.reference:
        return
    for shape in throughput.CPU_LADDER[:3]:
        rate = throughput.time_reference(shape)
        run.report["reference"].append({"shape": shape, "site_updates_per_s": rate})
        run.say(f"numpy reference {shape}: {_rate(rate)} site-updates/s")


def _fits(run: _Campaign) -> None:
    """Whole PSO fits of the thesis problem; on CUDA also the largest with the host's pyFFTW spectra."""
    from . import fits

    specs = run.setup.fits
    runs = [(p, i, "auto") for p, i in specs]
    if run.is_cuda and specs:
        runs.append((max(p for p, _ in specs), 10, "host"))
    for p, i, spectra in runs:
        f = fits.time_fit(p, i, run.setup.data, run.device, spectra)
        run.report["fits"].append(f)
        share = ", ".join(f"{k} {100 * v:.0f}%" for k, v in f["share"].items())
        run.say(f"fit {p} x {i} (spectra on {f['spectra']}): {f['wall_s']:.2f} s, {f['evaluations_per_s']:.0f} "
                f"evaluations/s, best cost {f['best_cost']:.3f} ({share})")


def _variants(run: _Campaign) -> None:
    """The kernel variants: stencil and landing-pass choices on a thin and a wide shape."""
    from . import throughput

    run.report["variants"] = []
    thin, wide = ((1000, 1, 4450), (4, 4096, 4096)) if run.is_cuda else ((10, 1, 4450), (1, 512, 512))
    for shape, dtype, stencil, landing_pass in ((thin, "float64", "auto", False), (thin, "float64", "9-point", False),
                                                (thin, "float64", "auto", True), (wide, "float32", "auto", False),
                                                (wide, "float32", "auto", True)):
        r = throughput.as_row(throughput.time_steps(shape, ModelOptions(dtype=dtype), run.device, run.setup.seconds,
                                                    run.copy_Bps, stencil, landing_pass))
        run.report["variants"].append(r)
        run.say(f"kernel variant {shape} {dtype} {r['kernel']} kernel, stencil {stencil}, landing "
                f"{'own pass' if landing_pass else 'fused'}: {_rate(r['site_updates_per_s'])} site-updates/s, "
                f"{100 * (r['bound_fraction'] or 0):.1f}% of bound")


def _fit_workload(run: _Campaign) -> None:
    """The fit workload on the track and global kernels, and the track kernel's shared-memory bound."""
    from . import fit_workload

    run.report["fit_workload"] = {"runs": [], "shared_memory_bound": {}}
    for shape, dtype, kernel, block in fit_workload.configurations(run.is_cuda):
        r = fit_workload.time_runs(shape, dtype, run.device, kernel, run.setup.seconds, block_dim=block)
        run.report["fit_workload"]["runs"].append(r)
        run.say(f"fit workload {tuple(shape)} {dtype} nearest, runs of {r['laps_per_run']} laps, {r['kernel']} kernel"
                + (f" (block {r['block_dim']})" if r["block_dim"] else "") + f": {_rate(r['site_updates_per_s'])} "
                "site-updates/s" + ("" if r["same_bits_as_global"] is not False else
                                    "  NOT the global kernel's bits: left out of the table"))
    for dtype in ("float32", "float64"):
        bound = fit_workload.shared_memory_bound(dtype, "nearest", run.device)
        run.report["fit_workload"]["shared_memory_bound"][dtype] = bound
        if bound:
            run.say(f"track kernel shared-memory bound, {dtype} nearest: {_rate(bound['site_updates_per_s'])} "
                    f"site-updates/s ({bound['derivation']})")


def _landscape(run: _Campaign) -> None:
    """An L0 x b landscape of the thesis problem (``landscape`` members, 0: none)."""
    from . import landscape

    members = run.setup.landscape
    if not members:
        return
    ls = run.report["landscape"] = landscape.time_landscape(members, run.setup.data, run.device, run.setup.landscape_chunk)
    run.say(f"landscape {ls['members']} members x {ls['laps']} laps (chunks of {ls['chunk']}, spectra on "
            f"{ls['spectra']}): {ls['wall_s']:.2f} s, {_rate(ls['site_updates_per_s'])} site-updates/s, "
            f"best cost {ls['best_cost']:.3f}")


def _peer(run: _Campaign) -> None:
    """The same lap in PyTorch (roll + scatter_add) where torch is present (``peer``)."""
    from . import torch_peer

    if not run.setup.peer:
        return
    rows = [torch_peer.time_torch_step(shape, "float32" if shape[1] > 1 else "float64", run.device, run.setup.seconds)
            for shape in ((1000, 1, 4450), (4, 4096, 4096))]
    rows.append(torch_peer.time_torch_step((1000, 1, 4450), "float32", run.device, run.setup.seconds))
    run.report["peer"] = rows
    for r in rows:
        run.say("pytorch peer: " + (r["skipped"] if "skipped" in r else
                f"{tuple(r['shape'])} {r['dtype']}: {_rate(r['site_updates_per_s'])} site-updates/s "
                f"(torch {r['torch']}, max error vs reference {r['max_error_vs_reference_mm']:.1e} mm)"))


def _thesis_loop(run: _Campaign) -> None:
    """Thesis-style numpy evaluations (``thesis_loop``), scaled to the thesis's 1000."""
    from . import fits

    if not run.setup.thesis_loop:
        return
    loop = run.report["thesis_loop"] = fits.time_thesis_loop(run.setup.data, run.setup.thesis_loop)
    run.say(f"thesis-style loop: {loop['seconds_per_evaluation']:.2f} s per evaluation, "
            f"{loop['scaled_to_1000_s']:.0f} s scaled to 1000")


SECTIONS: tuple[tuple[str, Callable[[_Campaign], None]], ...] = (
    ("steps", _steps), ("breakdown", _breakdown), ("reference", _reference), ("fits", _fits),
    ("variants", _variants), ("fit_workload", _fit_workload), ("landscape", _landscape), ("peer", _peer),
    ("thesis_loop", _thesis_loop))
"""The campaign's sections in the order they run."""
