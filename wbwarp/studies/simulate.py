"""The simulate driver: a :class:`SimulateSetup` of values in, a :class:`SimulateOutcome` out (no argparse).

:func:`run_simulation` runs the laps of one surface, keeps the cut profile every
``save_every`` laps (and at the measured laps), optionally stores the whole height field
in a Zarr store (:mod:`wbwarp.fields`) and logs frames to a Rerun recorder, then writes
``initial.npy``, ``final.npy`` and ``profiles.csv`` into a folder. A Ctrl-C stops the
laps after the last finished one (:mod:`wbwarp.interrupts`): the finished laps are saved,
the store is closed marked incomplete, and the outcome is ``interrupted``.

Example (a small random track on the CPU)::

    >>> import tempfile
    >>> from pathlib import Path
    >>> from wbwarp import surfaces
    >>> from wbwarp.params import ModelParams
    >>> from wbwarp.studies.simulate import SimulateSetup, run_simulation
    >>> h0 = surfaces.random(128, 2, amplitude_mm=1.0, seed=0)
    >>> setup = SimulateSetup(h0, ModelParams.broadcast(1, L0=20.0, b=4.0, D=1.2, Q=0.2), steps=30,
    ...                       save_every=10, device="cpu")
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     outcome = run_simulation(setup, Path(folder))
    ...     sorted(p.name for p in Path(folder).iterdir())
    ['final.npy', 'initial.npy', 'profiles.csv']
    >>> outcome.steps_done, sorted(outcome.profiles), outcome.final.shape
    (30, [0, 10, 20, 30], (2, 128))
"""

from __future__ import annotations

import csv
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import interrupts
from ..defaults import DEMO, check_steps, resolve_cut_row
from ..errors import FieldError, ref
from ..params import ModelOptions, ModelParams
from ..profiles import lap_files_beside, load_profile

if TYPE_CHECKING:
    from ..records import SimulateRecord
    from ..simulation import Simulation
    from .inputs import RunInputs

SIMULATE_FILES = ("initial.npy", "final.npy", "profiles.csv")
"""What :func:`run_simulation` writes into its folder."""


@dataclass(frozen=True)
class SimulateSetup:
    """One run, as values.

    ``initial``: the initial surface (ny, nx), mm; ``params``: one member's L0 (cells), b
    (cells/mm), D, Q (mm) and c (cells); ``steps``: laps; ``dx_mm``: cell width, mm;
    ``save_every``: laps between saved cut profiles (None: ``steps // 10``, at least 1);
    ``cut_row``: row of the cut profile (None: ``ny // 2``); ``measured``: lap -> measured
    profile file (drawn beside the model in a recording; with ``save_every`` None their laps
    are saved too); ``start_lap``: the lap of ``initial``; ``fields``: a Zarr store of the
    whole field every ``fields_every`` laps (None: ``save_every``), lossy with
    ``fields_keepbits`` mantissa bits; ``seed``, ``initial_source``, ``start_lap_source``:
    what the record says of where the surface and its lap came from.
    """

    initial: np.ndarray
    params: ModelParams
    options: ModelOptions = field(default_factory=ModelOptions)
    steps: int = DEMO.steps
    dx_mm: float = 1.0
    save_every: int | None = None
    cut_row: int | None = None
    measured: dict[int, Path] = field(default_factory=dict)
    start_lap: int = 0
    device: str = "auto"
    fields: Path | None = None
    fields_every: int | None = None
    fields_keepbits: int | None = None
    seed: int = 0
    initial_source: str = "array"
    start_lap_source: str = "default"

    def __post_init__(self) -> None:
        check_steps(self.steps)
        if self.save_every is not None and self.save_every < 1:
            raise FieldError("save_every", self.save_every, "must be >= 1")
        if self.fields_every is not None and self.fields_every < 1:
            raise FieldError("fields_every", self.fields_every, "must be >= 1")
        if self.fields is not None:
            from ..fields import check_keepbits

            check_keepbits(self.fields_keepbits, self.options.dtype)
        resolve_cut_row(self.cut_row, self.ny)

    @property
    def ny(self) -> int:
        return int(self.initial.shape[0])

    @property
    def nx(self) -> int:
        return int(self.initial.shape[1])

    @property
    def every(self) -> int:
        """Laps between saved cut profiles."""
        return self.save_every or max(1, self.steps // 10)

    @property
    def row(self) -> int:
        """The cut profile's row."""
        return resolve_cut_row(self.cut_row, self.ny)

    @property
    def measured_steps(self) -> list[int]:
        """Steps (laps after ``start_lap``) of the measured profiles saved too (none with ``save_every``)."""
        return [lap - self.start_lap for lap in self.measured] if self.save_every is None else []

    @property
    def field_steps(self) -> list[int]:
        """Steps at which the whole field is stored (none without ``fields``)."""
        from ..simulation import snapshot_steps

        return snapshot_steps(self.steps, self.fields_every or self.every) if self.fields is not None else []



def simulate_setup(inputs: RunInputs, save_every: int | None = None, fields: Path | None = None,
                   fields_every: int | None = None, fields_keepbits: int | None = None,
                   continue_from: str | None = None) -> SimulateSetup:
    """The run of ``inputs`` as a :class:`SimulateSetup`, every value checked before anything large is
    allocated; ``continue_from`` (``STORE.zarr[@LAP]`` or a simulate folder, :mod:`wbwarp.continuation`)
    starts from a stored surface, whose grid, lap, parameters and options the run must share."""
    from ..continuation import check_same_grid, check_same_model, load_continue_point

    point = None
    if continue_from is not None:
        if inputs.initial is not None or inputs.surface is not None:
            raise FieldError("continue_from", None, f"not with {ref('initial')} or {ref('surface')} (it names the "
                             "initial surface)")
        point = load_continue_point(continue_from)
        check_same_grid(point, inputs.nx, inputs.ny, inputs.dx_mm, inputs.start_lap)
        inputs = replace(inputs, nx=int(point.grid["nx"]), ny=int(point.grid["ny"]))
    grid = inputs.grid()
    steps = check_steps(int(inputs.lab_or_demo("steps")))
    for name, value in (("fields_every", fields_every), ("fields_keepbits", fields_keepbits)):
        if fields is None and value is not None:
            raise FieldError(name, None, f"needs {ref('fields')} DIR.zarr")
    if point is None:
        start_lap, start_lap_source = inputs.start(default=DEMO.start_lap)
        h0, source = inputs.initial_surface(grid)
    else:
        start_lap, start_lap_source = point.lap, "continue_from"
        h0, source = point.heights.astype(np.float64), point.source
    params = ModelParams.broadcast(1, **inputs.model_values())
    inputs.check_params(params, h0, steps)
    if point is not None:
        check_same_model(point, params.as_dict(0), inputs.options().as_dict())
    return SimulateSetup(h0, params, inputs.options(), steps, grid.dx_mm, save_every, inputs.cut_row,
                         lap_files_beside(inputs.initial) if inputs.initial is not None else {}, start_lap,
                         inputs.device, fields, fields_every, fields_keepbits, inputs.seed, source, start_lap_source)


@dataclass
class SimulateOutcome:
    """What a run made: the final surface (ny, nx) and the cut profiles by step, mm; ``fields``:
    what the store holds (None without one); the laps done, the device, wall seconds."""

    setup: SimulateSetup
    final: np.ndarray
    profiles: dict[int, np.ndarray]
    steps_done: int
    device: str
    site_count: int
    wall_s: float
    fields: dict[str, Any] | None = None
    interrupted: bool = False

    @property
    def final_profile(self) -> np.ndarray:
        """The final cut profile, mm."""
        return self.final[self.setup.row]

    def summary_lines(self, folder: object, rrd: object = None) -> list[str]:
        """What the end of the run says: its state, laps, size, device and time, the final profile's
        dominant wavelength and RMS, and where the results (``folder``) and recording (``rrd``) are."""
        from ..metrics.spectra import dominant_wavelength, rms

        z, s = self.final_profile, self.setup
        state = "interrupted after" if self.interrupted else "done:"
        return [f"wbwarp simulate {state} {self.steps_done} laps of {s.nx} x {s.ny} on {self.device} in "
                f"{self.wall_s:.2f} s; dominant wavelength {dominant_wavelength(z - z.mean(), s.dx_mm)[0]:.1f} mm, "
                f"RMS {rms(z):.3f} mm; results in {folder}/" + (f", recording in {rrd}" if rrd else "")]

    def record(self, *, invocation: dict[str, Any] | None = None, rrd: str | None = None,
               initial_file: str | None = None) -> SimulateRecord:
        """``run.json``; the arguments are what only the caller knows (command line, recording, initial file)."""
        from ..device import device_description
        from ..metrics.spectra import dominant_wavelength, peak_to_peak, rms
        from ..records import SimulateRecord, versions

        s, z = self.setup, self.final_profile
        wavelength, amplitude = dominant_wavelength(z - z.mean(), s.dx_mm)
        return SimulateRecord(
            interrupted=self.interrupted, steps_requested=s.steps, steps_done=self.steps_done, start_lap=s.start_lap,
            start_lap_source=s.start_lap_source, initial=s.initial_source, initial_file=initial_file,
            grid={"nx": s.nx, "ny": s.ny, "dx_mm": s.dx_mm}, params=s.params.as_dict(0), options=s.options.as_dict(),
            save_every=s.every, saved_steps=sorted(self.profiles), cut_row=s.row, seed=s.seed, rrd=rrd,
            fields=self.fields, device=device_description(self.device), versions=versions(fields=s.fields is not None),
            wall_s=self.wall_s,
            site_updates_per_s=self.site_count * self.steps_done / self.wall_s if self.wall_s > 0 else None,
            total_height_before_mm=float(s.initial.sum()), total_height_after_mm=float(self.final.sum()),
            final_profile={"rms_mm": float(rms(z)), "peak_to_peak_mm": float(peak_to_peak(z)),
                           "dominant_wavelength_mm": float(wavelength), "dominant_amplitude": float(amplitude)},
            invocation=invocation)


def write_profiles(path: Path, x_mm: np.ndarray, saved: dict[int, np.ndarray]) -> None:
    """``profiles.csv``: ``x_mm`` and one column ``step_N`` per saved step, heights in mm (full precision)."""
    steps = sorted(saved)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["x_mm", *(f"step_{s}" for s in steps)])
        columns = [saved[s] for s in steps]
        for i, x in enumerate(x_mm):
            w.writerow([f"{x:.6g}", *(repr(float(c[i])) for c in columns)])


def _open_fields(setup: SimulateSetup, sim: Simulation, overwrite: bool, claim: Any):
    """The fields store and its background writer, or (None, None)."""
    if setup.fields is None:
        return None, None
    from ..fields import FieldStore, FieldWriter
    from ..records import versions

    every = setup.fields_every or setup.every
    attributes = {"command": "simulate", "initial": setup.initial_source, "start_lap": setup.start_lap,
                  "steps": setup.steps, "fields_every": every,
                  "grid": {"nx": setup.nx, "ny": setup.ny, "dx_mm": setup.dx_mm}, "params": sim.params.as_dict(0),
                  "options": sim.options.as_dict(), "seed": setup.seed, "device": sim.device,
                  "versions": versions(fields=True)}
    laps = [setup.start_lap + s for s in setup.field_steps]
    store = FieldStore.create(setup.fields, laps, setup.ny, setup.nx, setup.dx_mm, sim.options.dtype, attributes,
                              overwrite=overwrite, keepbits=setup.fields_keepbits, claim=claim)
    try:
        return store, FieldWriter(store, sim)
    except BaseException:
        store.abandon()
        raise


def _close_fields(setup: SimulateSetup, store: Any, writer: Any, overwrite: bool) -> dict[str, Any] | None:
    """Finish the store (its frames so far) and say what it holds."""
    if store is None:
        return None
    try:
        frames = writer.close()
        error = writer.max_abs_error_mm()
        store.finish(frames, overwrite, {"max_abs_error_mm": error})
    except BaseException:
        store.abandon()
        raise
    return {"path": str(Path(setup.fields).resolve()), "every": setup.fields_every or setup.every, "frames": frames,
            "complete": frames == len(store.laps), "chunks": list(store.chunks),
            "shards": None if store.plan.shards is None else list(store.plan.shards),
            "keepbits": setup.fields_keepbits, "max_abs_error_mm": error}


def check_apart(out: Path, fields: Path | None, rrd: Path | None = None) -> None:
    """Refuse a fields store that is the output folder ``out`` or overlaps it, and a recording ``rrd``
    inside the store (links resolved)."""
    if fields is None:
        return
    store, out = Path(os.path.realpath(fields)), Path(os.path.realpath(out))
    if store == out or store.is_relative_to(out) or out.is_relative_to(store):
        raise FieldError("fields", fields, f"is the {ref('out')} folder or overlaps it; name a store beside it")
    if rrd is not None and Path(os.path.realpath(rrd)).is_relative_to(store):
        raise FieldError("rrd", rrd, f"lies inside the {ref('fields')} store {fields}; name a file beside it")


def run_simulation(setup: SimulateSetup, folder: Path, *, recorder: Any = None,
                   on_progress: Callable[[int], None] | None = None, fields_claim: Any = None,
                   overwrite: bool = False, on_saved: Callable[[SimulateOutcome], None] | None = None
                   ) -> SimulateOutcome:
    """Run ``setup`` and write ``initial.npy``, ``final.npy`` and ``profiles.csv`` into ``folder``.

    ``recorder``: a :class:`wbwarp.viz.Recorder` the saved laps are logged to (with the
    measured profile of that lap); ``on_progress(n)``: ``n`` more laps done; ``fields_claim``
    and ``overwrite``: how the fields store takes its place (:class:`wbwarp.fields.FieldsClaim`);
    ``on_saved(outcome)``: called once the files are written, before a held-back Ctrl-C is
    raised (e.g. to write the record). A Ctrl-C during the laps ends them: what finished is
    saved and the outcome is ``interrupted``. ``folder`` must exist and hold none of the three files.
    """
    from ..output import check_unwritten
    from ..simulation import Simulation, run_with_snapshots, snapshot_steps

    folder = check_unwritten(folder, SIMULATE_FILES)
    check_apart(folder, setup.fields)

    row = setup.row
    profile_steps = set(snapshot_steps(setup.steps, setup.every, setup.measured_steps))
    field_steps = set(setup.field_steps)
    saved: dict[int, np.ndarray] = {}
    store = writer = None

    def snapshot(step: int, s: Simulation) -> None:
        if writer is not None and step in field_steps:
            writer.capture()
        if step not in profile_steps:
            return
        if recorder is None:
            saved[step] = s.profiles(row)[0].astype(np.float64)
            return
        heights = s.heights()
        saved[step] = heights[0, row].astype(np.float64)
        lap_file = setup.measured.get(setup.start_lap + step)
        recorder.log_surface_frame(step, heights, row,
                                   measured=load_profile(lap_file, setup.nx, setup.dx_mm) if lap_file else None)

    sim = Simulation(setup.initial, setup.params, setup.options, device=setup.device)
    interrupted = False
    t0 = time.perf_counter()
    try:
        with interrupts.held():  # the store is made whole (or not at all) before the laps run
            store, writer = _open_fields(setup, sim, overwrite, fields_claim)
        run_with_snapshots(sim, setup.steps, setup.every, on_snapshot=snapshot, on_progress=on_progress,
                           extra=[*setup.measured_steps, *field_steps])
    except KeyboardInterrupt:
        interrupted = True
    except BaseException:
        if store is not None:
            try:
                writer.close()
            finally:
                store.abandon()
        raise
    with interrupts.held():  # saving the finished laps: a Ctrl-C now waits for them
        fields = _close_fields(setup, store, writer, overwrite)
        sim.synchronize()
        wall = time.perf_counter() - t0
        final = sim.heights()[0].astype(np.float64)
        np.save(folder / "initial.npy", setup.initial)
        np.save(folder / "final.npy", final)
        if sim.step not in saved:
            saved[sim.step] = final[row].copy()
        write_profiles(folder / "profiles.csv", np.arange(setup.nx) * setup.dx_mm, saved)
        outcome = SimulateOutcome(setup, final, saved, sim.step, sim.device, sim.site_count, wall, fields, interrupted)
        if on_saved is not None:
            on_saved(outcome)
    return outcome
