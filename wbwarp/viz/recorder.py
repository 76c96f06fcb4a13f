"""One Rerun recording (``.rrd`` file) per wbwarp run.

The recorder takes numpy arrays only; it knows nothing about the simulator or the fitter.
Entity paths and timelines are listed in :mod:`wbwarp.viz.blueprint`. Units: lengths and
heights in mm, laps and iterations as integer sequences.

* Heights are stored as ``float32`` DepthImages with ``meter = 1000`` (depth units per
  metre, i.e. mm). Their colour range (``depth_range``) is one for the whole run, so laps
  compare: ``height_range`` when given (``--rrd-height-range``), else the range of every
  height logged, written as a static component when the recording closes.
* Each command writes under its own application id (:func:`application_id`:
  ``wbwarp-simulate``, ``wbwarp-fit``, ...), so the viewer keeps their layouts apart.
* The global fit (``wbwarp fit``'s default) logs its landscape as an image in grid-step
  coordinates (:meth:`Recorder.log_landscape`), each refinement swarm's particles on top of
  it (:meth:`Recorder.log_swarm`) and each swarm's best cost per iteration.
* A member's field of ``ny * nx > max_cells`` cells is block-averaged by one integer
  factor on both axes (rule in :mod:`wbwarp.viz.mesh`); ``notes/downsampling`` says the
  factor (text, and ``block_factor`` / ``full_shape`` / ``logged_shape`` values).
* Profiles, spectra and metrics use the full-resolution cut row and the project's
  definitions in :mod:`wbwarp.metrics.spectra`: the spectrum is
  :func:`~wbwarp.metrics.spectra.one_sided` (``|FFT_k| * dx_m`` in mm*m, the scale the
  fit objectives compare, against wavelength ``nx dx / k`` mm, ``k = 1 .. nx//2``).
* Metrics per member and lap: ``rms`` (mm, RMS of the mean-removed cut profile),
  ``wavelength_mm`` (:func:`~wbwarp.metrics.spectra.dominant_wavelength` of the cut
  profile), ``total_height`` (sum of all cell heights of the member, mm x cells).
* 2-D views draw y downwards at a 1:1 aspect ratio; each profile and spectrum entity
  carries a static ``Transform3D`` scale ``(1, -profile_exaggeration, 1)`` so curves are
  drawn y-up and stretched vertically. That is display only: the logged points are raw.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from types import TracebackType

import numpy as np
import rerun as rr

from .. import interrupts
from ..errors import InputError
from ..metrics.spectra import dominant_wavelength, one_sided, rms
from ..output import OutputError, OutputFile, say, write_bytes_atomic
from .blueprint import (
    FIT_BEST,
    FIT_BEST_COST,
    FIT_LANDSCAPE,
    FIT_PARTICLES,
    FIT_SWARMS,
    ITERATION,
    LAP,
    NOTES,
    PROFILE_CUT,
    PROFILE_MEASURED,
    SPECTRUM_CUT,
    SPECTRUM_MEASURED,
    Kind,
    default_blueprint,
    member_path,
    surface_path,
)
from .mesh import block_factor, block_mean, surface_mesh

APPLICATION_PREFIX = "wbwarp"
MM_PER_METRE = 1000.0


@contextlib.contextmanager
def named_once_written(recorder: Recorder, kept: Callable[[], bool], named: Callable[[], None]) -> Iterator[Recorder]:
    """``recorder`` for the block of a run whose outputs are kept only once ``kept()`` says so.

    When the block ends (done, by a Ctrl-C or by an error) and the run's outputs are kept, the
    recording is written whole and then, once it is, ``named()`` (e.g. the record naming it),
    the two with Ctrl-C held back: what names the recording never names one that was not
    written. When they are not kept, nothing is written (:meth:`Recorder.discard`): a recording
    never outlives, or replaces a file for, a run that kept nothing. A failed write ends a block
    that was done with its :class:`~wbwarp.errors.InputError`; after a Ctrl-C or an error it is
    said on stderr and the block's own exception goes on.
    """
    try:
        yield recorder
    except BaseException:
        _finish(recorder, kept, named, quiet_failure=True)
        raise
    _finish(recorder, kept, named, quiet_failure=False)


def _finish(recorder: Recorder, kept: Callable[[], bool], named: Callable[[], None], quiet_failure: bool) -> None:
    if not kept():
        recorder.discard()
        return
    with interrupts.held():
        try:
            recorder.close()
        except InputError as err:
            if not quiet_failure:
                raise
            say(f"error: {err}")
            return
        named()


def application_id(command: str) -> str:
    """The Rerun application id of a command's recordings: ``wbwarp-<command>``."""
    return f"{APPLICATION_PREFIX}-{command}"

# Anchors of matplotlib's viridis colour map (dark purple -> yellow), 8-bit RGB.
_VIRIDIS = np.array(
    [[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141],
     [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37]],
    dtype=np.float64,
)  # fmt: skip
# matplotlib's tab10, one colour per ensemble member (cycled).
_MEMBER_COLOURS = np.array(
    [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
     [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207]],
    dtype=np.uint8,
)  # fmt: skip
_MEASURED_COLOUR = np.array([235, 235, 235], dtype=np.uint8)
_NOT_FINITE_COLOUR = np.array([128, 128, 128], dtype=np.uint8)


class Recorder:
    """Writes one run to ``path`` (a ``.rrd`` file), through its own ``RecordingStream``.

    Use as a context manager: leaving the block writes the file, also when the block
    raises or is interrupted (Ctrl-C), so everything logged before stays readable. The
    recording is encoded in memory (Rerun's binary stream; about 4 bytes per logged cell
    and frame) and written at :meth:`close` through a temporary file renamed into place,
    so ``path`` is never half written, and a failed write (full disk, ``ulimit -f``)
    raises :class:`~wbwarp.output.OutputError` instead of hanging in a flush. The default blueprint (:func:`~wbwarp.viz.blueprint.default_blueprint`) is
    sent with the first surface frame (``simulate``) or fit iteration (``fit``).

    Parameters
    ----------
    path:
        The recording to write (parent folders are created); replaced if it exists.
    claim:
        An :class:`~wbwarp.output.OutputFile` for ``path`` taken before the work (the CLI's
        ``--rrd``): the file is then written through it, so it is checked again and never
        replaces a file that wbwarp did not write.
    max_cells:
        Most cells per logged height field and member; larger fields are block-averaged.
    mesh:
        Also log ``surface[/m<k>]/mesh``, a Mesh3D of the surface.
    mesh_max_cells:
        Most vertices of that mesh (the surface is block-averaged down to it).
    dx_mm:
        Cell size in mm (x and y).
    start_lap:
        Laps given to the log methods count from the start of this run; the ``lap``
        timeline shows ``start_lap + lap`` (a run resumed at lap 500 passes 500).
    command:
        The wbwarp command recording (its application id, :func:`application_id`).
    height_range:
        (low, high) mm of the height colour map for every frame; None: the range of all
        heights logged in the run.
    profile_exaggeration:
        Vertical exaggeration of the profile and spectrum views (display only).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        max_cells: int = 1_000_000,
        mesh: bool = False,
        mesh_max_cells: int = 65_536,
        dx_mm: float = 1.0,
        start_lap: int = 0,
        profile_exaggeration: float = 50.0,
        claim: OutputFile | None = None,
        command: str = "simulate",
        height_range: tuple[float, float] | None = None,
    ) -> None:
        if max_cells < 1 or mesh_max_cells < 4:
            raise ValueError(f"need max_cells >= 1 and mesh_max_cells >= 4, got {max_cells}, {mesh_max_cells}")
        if not dx_mm > 0 or not profile_exaggeration > 0:
            raise ValueError(f"dx_mm and profile_exaggeration must be > 0, got {dx_mm}, {profile_exaggeration}")
        if height_range is not None and not (np.isfinite(height_range).all() and height_range[0] < height_range[1]):
            raise ValueError(f"height_range must be finite (low, high) with low < high, got {height_range}")
        self.path = Path(path)
        self.max_cells = max_cells
        self.mesh = mesh
        self.mesh_max_cells = mesh_max_cells
        self.dx_mm = float(dx_mm)
        self.start_lap = start_lap
        self.profile_exaggeration = float(profile_exaggeration)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._claim = claim
        self.height_range = None if height_range is None else (float(height_range[0]), float(height_range[1]))
        self._seen_range = [np.inf, -np.inf]
        self._height_paths: set[str] = set()
        self._landscape: tuple[tuple[str, ...], tuple[np.ndarray, ...]] | None = None
        self._stream = rr.RecordingStream(application_id(command))
        self._binary = self._stream.binary_stream()
        self._stream.send_recording_name(self.path.stem)
        self._blueprint_sent = False
        self._kind: Kind | None = None
        self._static_done: set[str] = set()
        self._downsampling: tuple[int, int, int] | None = None
        self._closed = False

    # -- lifetime -------------------------------------------------------------------

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            self.close()
        except OutputError as err:
            if exc_type is None:
                raise
            say(f"error: {err}")  # the block's own exception goes on

    def discard(self) -> None:
        """Write nothing: the logged data is dropped and a claim given up (the file is left as it was)."""
        if self._closed:
            return
        self._closed = True
        self._stream.disconnect()
        self._binary.read(flush=False)  # drained, so rerun does not warn of dropped data
        if self._claim is not None:
            self._claim.release()

    def close(self) -> None:
        """Write everything logged to the file (footer included); idempotent.

        Raises :class:`~wbwarp.output.OutputError` when the file cannot be written.
        """
        if self._closed:
            return
        self._closed = True
        self._log_height_range()
        self._stream.disconnect()
        data = self._binary.read(flush=False) or b""
        if self._claim is not None:
            self._claim.write_bytes(data)
        else:
            write_bytes_atomic(self.path, data)

    # -- simulation -----------------------------------------------------------------

    def log_surface_frame(
        self, lap: int, heights: np.ndarray, cut_row: int, measured: np.ndarray | None = None
    ) -> None:
        """Log one frame at ``lap``: every member's surface, cut profile, spectrum, metrics.

        ``heights`` is ``(M, ny, nx)`` in mm; ``cut_row`` the row (``0 <= cut_row < ny``)
        whose profile along x is drawn and measured; ``measured`` an optional measured
        profile in mm on cells ``dx_mm`` apart, logged as ``profile/measured``.
        """
        heights = _check_heights(heights, cut_row)
        members, ny, nx = heights.shape
        self._begin("simulate", members)
        if self._kind != "simulate" and f"{NOTES}/best_run" not in self._static_done:
            self._static_done.add(f"{NOTES}/best_run")
            self._note("best_run", "The best run's evolution (tab 'best run') is on the lap timeline: pick `lap` in "
                       "the time panel to play its cut profile against the measured one.")
        self._stream.set_time(LAP, sequence=self.start_lap + lap)
        f = block_factor(ny, nx, self.max_cells)
        self._note_downsampling(ny, nx, f)
        for k in range(members):
            self._log_member(k, members, heights[k], cut_row, f)
        if measured is not None:
            self._log_measured(measured)

    def log_measured(self, lap: int, profile: np.ndarray) -> None:
        """Log a measured profile (mm, cells ``dx_mm`` apart) and its spectrum at ``lap``."""
        self._check_open()
        self._stream.set_time(LAP, sequence=self.start_lap + lap)
        self._log_measured(profile)

    def _log_member(self, k: int, members: int, field: np.ndarray, cut_row: int, f: int) -> None:
        image = np.ascontiguousarray(field if f == 1 else block_mean(field, f), dtype=np.float32)
        path = surface_path("height", k, members)
        if np.isfinite(image).any():
            self._seen_range = [min(self._seen_range[0], float(np.nanmin(image))),
                                max(self._seen_range[1], float(np.nanmax(image)))]
        self._height_paths.add(path)
        self._stream.log(path, rr.DepthImage(image, meter=MM_PER_METRE, colormap="viridis"))
        if self.mesh:
            self._log_mesh(surface_path("mesh", k, members), field)
        profile = field[cut_row].astype(np.float64)
        colour = _MEMBER_COLOURS[k % len(_MEMBER_COLOURS)]
        label = "simulated" if members == 1 else f"m{k}"
        wavelength, amplitude = one_sided(profile, self.dx_mm)
        self._log_curve(member_path(PROFILE_CUT, k, members), self._x_mm(profile.size), profile, colour, label)
        self._log_curve(member_path(SPECTRUM_CUT, k, members), wavelength, amplitude, colour, label)
        metrics = {
            "rms": rms(profile),
            "wavelength_mm": dominant_wavelength(profile, self.dx_mm)[0],
            "total_height": float(field.sum(dtype=np.float64)),
        }
        for name, value in metrics.items():
            self._log_scalar(member_path(f"metrics/{name}", k, members), value, colour, label)

    def _log_mesh(self, path: str, field: np.ndarray) -> None:
        vertices, triangles, normals = surface_mesh(field, self.dx_mm, self.mesh_max_cells)
        colours = viridis(_unit_interval(vertices[:, 2]))
        self._stream.log(
            path,
            rr.Mesh3D(
                vertex_positions=vertices, triangle_indices=triangles, vertex_normals=normals, vertex_colors=colours
            ),
        )

    def _log_measured(self, profile: np.ndarray) -> None:
        profile = np.asarray(profile, dtype=np.float64)
        if profile.ndim != 1 or profile.size < 2:
            raise ValueError(f"measured profile must be 1-D with >= 2 samples, got shape {profile.shape}")
        wavelength, amplitude = one_sided(profile, self.dx_mm)
        self._log_curve(PROFILE_MEASURED, self._x_mm(profile.size), profile, _MEASURED_COLOUR, "measured")
        self._log_curve(SPECTRUM_MEASURED, wavelength, amplitude, _MEASURED_COLOUR, "measured")

    def _x_mm(self, n: int) -> np.ndarray:
        return np.arange(n) * self.dx_mm

    def _log_curve(self, path: str, x: np.ndarray, y: np.ndarray, colour: np.ndarray, label: str) -> None:
        self._once(path, rr.Transform3D(scale=[1.0, -self.profile_exaggeration, 1.0]))
        self._stream.log(path, rr.LineStrips2D([np.column_stack([x, y])], colors=[colour], labels=[label]))

    def _note_downsampling(self, ny: int, nx: int, f: int) -> None:
        if self._downsampling == (ny, nx, f):
            return
        self._downsampling = (ny, nx, f)
        shape = [-(-ny // f), -(-nx // f)]
        if f == 1:
            text = f"Surface heights: {ny} x {nx} cells per member, logged at full resolution."
        else:
            text = (
                f"Surface heights: {ny} x {nx} cells per member, block-averaged by {f} x {f} cells "
                f"to {shape[0]} x {shape[1]} (max_cells = {self.max_cells}; edge blocks average "
                "the cells they hold). Profiles, spectra and metrics use the full-resolution field."
            )
        self._note("downsampling", text, block_factor=f, full_shape=[ny, nx], logged_shape=shape)

    # -- fit ------------------------------------------------------------------------

    def log_fit_iteration(
        self,
        iteration: int,
        positions: np.ndarray,
        costs: np.ndarray,
        names: list[str],
        best_cost: float,
        best: dict[str, float],
    ) -> None:
        """Log one fit iteration: best cost, the particles and the best parameters.

        ``positions`` is ``(n_particles, d)`` in the units of the fitted parameters
        ``names`` (``d == len(names)``), ``costs`` is ``(n_particles,)``. The particles
        are drawn at their first two parameters (a 1-D fit draws cost on y), coloured by
        cost within the iteration: yellow lowest (best), purple highest, grey not finite.
        """
        positions = np.asarray(positions, dtype=np.float64)
        costs = np.asarray(costs, dtype=np.float64)
        if positions.ndim != 2 or positions.shape[1] != len(names) or costs.shape != (positions.shape[0],):
            raise ValueError(
                f"need positions (n, {len(names)}) and costs (n,), got {positions.shape} and {costs.shape}"
            )
        self._begin("fit", 1)
        self._note_fit_axes(names)
        self._stream.set_time(ITERATION, sequence=iteration)
        self._stream.log(FIT_BEST_COST, rr.Scalars(float(best_cost)))
        xy = positions[:, :2] if len(names) >= 2 else np.column_stack([positions[:, 0], costs])
        shown = np.isfinite(xy).all(axis=1)
        self._stream.log(FIT_PARTICLES, rr.Points2D(xy[shown], colors=cost_colours(costs)[shown]))
        for i, (name, value) in enumerate(best.items()):
            colour = _MEMBER_COLOURS[i % len(_MEMBER_COLOURS)]
            self._log_scalar(f"{FIT_BEST}/{rr.escape_entity_path_part(name)}", float(value), colour, name)

    def _note_fit_axes(self, names: list[str]) -> None:
        """Say once which parameters the particle view's axes show."""
        if f"{NOTES}/fit_axes" in self._static_done:
            return
        self._static_done.add(f"{NOTES}/fit_axes")
        y = names[1] if len(names) >= 2 else "cost"
        hidden = f" ({len(names) - 2} more parameters not drawn)" if len(names) > 2 else ""
        text = (
            f"fit/particles: x = {names[0]}, y = {y}{hidden}. Colour = cost within the iteration: "
            "yellow lowest (best), purple highest, grey not finite."
        )
        self._note("fit_axes", text, parameters=list(names))

    # -- global fit -----------------------------------------------------------------

    def log_landscape(self, costs: np.ndarray, axes: tuple[np.ndarray, np.ndarray], names: tuple[str, str]) -> None:
        """Log a 2-D landscape: ``costs`` (len(axes[0]), len(axes[1])) on the regular grids
        ``axes`` of parameters ``names``, as an image (x: ``names[0]``, y: ``names[1]``, one
        pixel a grid point, colour log10 cost: yellow lowest, grey not finite), static.

        The map's coordinates are grid steps (pixel centres at 0, 1, ...); :meth:`log_swarm`
        draws particles on the same grid, and ``notes/landscape`` gives the axes' values.
        """
        costs = np.asarray(costs, dtype=np.float64)
        axes = tuple(np.asarray(a, dtype=np.float64) for a in axes)
        if len(names) != 2 or costs.shape != tuple(a.size for a in axes) or min(costs.shape) < 2:
            raise ValueError(f"need costs (n1, n2) with n1, n2 >= 2 on two axes, got {costs.shape} and "
                             f"{[a.size for a in axes]}")
        self._begin("global-fit", 1)
        self._landscape = (tuple(names), axes)
        finite = np.isfinite(costs) & (costs > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            level = np.where(finite, np.log10(np.where(finite, costs, 1.0)), np.nan)
        colours = np.tile(_NOT_FINITE_COLOUR, (costs.size, 1))
        if finite.any():
            colours[finite.ravel()] = viridis(1.0 - _unit_interval(level[finite]))
        image = colours.reshape(*costs.shape, 3).transpose(1, 0, 2)  # rows: names[1], columns: names[0]
        self._stream.log(FIT_LANDSCAPE, rr.Transform3D(translation=[-0.5, -0.5, 0.0]),
                         rr.Image(np.ascontiguousarray(image), color_model="RGB"), static=True)
        lines = [f"{n}: {a[0]:g} .. {a[-1]:g}, {a.size} values, step {(a[-1] - a[0]) / (a.size - 1):g}"
                 for n, a in zip(names, axes)]
        text = ("fit/map: the landscape, x = grid step of " + names[0] + ", y = grid step of " + names[1]
                + " (value = lo + step x index); colour = log10 cost, yellow lowest, grey not finite. "
                "Refinement swarms are drawn on it.\n" + "\n".join(lines))
        self._note("landscape", text, names=list(names), lo=[float(a[0]) for a in axes],
                   hi=[float(a[-1]) for a in axes], count=[int(a.size) for a in axes])

    def log_swarm(self, swarm: int, iteration: int, positions: np.ndarray, costs: np.ndarray, names: list[str]) -> None:
        """Log refinement swarm ``swarm``'s particles at ``iteration``: positions (n, d) in the
        parameters ``names``, costs (n,); drawn on the landscape's grid when one was logged
        (at its two parameters), else at the first two parameters."""
        positions = np.asarray(positions, dtype=np.float64)
        costs = np.asarray(costs, dtype=np.float64)
        if positions.ndim != 2 or positions.shape[1] != len(names) or costs.shape != (positions.shape[0],):
            raise ValueError(f"need positions (n, {len(names)}) and costs (n,), got {positions.shape} and "
                             f"{costs.shape}")
        self._begin("global-fit", 1)
        self._stream.set_time(ITERATION, sequence=iteration)
        xy = self._map_xy(positions, list(names))
        shown = np.isfinite(xy).all(axis=1)
        colour = _MEMBER_COLOURS[swarm % len(_MEMBER_COLOURS)]
        self._stream.log(f"{FIT_SWARMS}/swarm{swarm}", rr.Points2D(xy[shown], colors=[colour], radii=[0.4],
                                                                   labels=[f"swarm {swarm}"] * int(shown.sum())))

    def log_swarm_cost(self, swarm: int, iteration: int, best_cost: float) -> None:
        """Log refinement swarm ``swarm``'s best cost so far at ``iteration`` (``fit/best_cost/swarm<k>``)."""
        self._begin("global-fit", 1)
        self._stream.set_time(ITERATION, sequence=iteration)
        colour = _MEMBER_COLOURS[swarm % len(_MEMBER_COLOURS)]
        self._log_scalar(f"{FIT_BEST_COST}/swarm{swarm}", float(best_cost), colour, f"swarm {swarm}")

    def log_best_cost(self, iteration: int, best_cost: float) -> None:
        """Log the fit's overall best cost at ``iteration`` (``fit/best_cost``)."""
        self._check_open()
        self._stream.set_time(ITERATION, sequence=iteration)
        self._stream.log(FIT_BEST_COST, rr.Scalars(float(best_cost)))

    def _map_xy(self, positions: np.ndarray, names: list[str]) -> np.ndarray:
        """The first two parameters of ``positions`` in the landscape's grid steps (raw without one)."""
        if self._landscape is None or len(names) < 2:
            return positions[:, :2] if len(names) >= 2 else np.column_stack([positions[:, 0], np.zeros(len(positions))])
        grid_names, axes = self._landscape
        out = []
        for name, axis in zip(grid_names, axes):
            step = (axis[-1] - axis[0]) / (axis.size - 1)
            out.append((positions[:, names.index(name)] - axis[0]) / step)
        return np.column_stack(out)

    # -- shared ---------------------------------------------------------------------

    def _log_height_range(self) -> None:
        """One colour range for every height frame of the run (static: it holds for all laps)."""
        lo_hi = self.height_range or (tuple(self._seen_range) if self._seen_range[0] <= self._seen_range[1] else None)
        if lo_hi is None:
            return
        lo, hi = lo_hi
        for path in sorted(self._height_paths):
            self._stream.log(path, rr.DepthImage.from_fields(depth_range=(lo, hi if hi > lo else lo + 1.0)),
                             static=True)

    def _begin(self, kind: Kind, members: int) -> None:
        """Refuse a closed recorder; send the default blueprint on the first frame."""
        self._check_open()
        if self._blueprint_sent:
            return
        self._blueprint_sent = True
        self._kind = kind
        self._stream.send_blueprint(default_blueprint(kind, members, self.mesh))
        if kind == "simulate":
            self._note_display()

    def _note_display(self) -> None:
        """Say how the profile and spectrum views are stretched (display only)."""
        text = (
            f"Profile and spectrum views are drawn y-up with a vertical exaggeration of "
            f"{self.profile_exaggeration:g} (each curve's Transform3D scale); the logged values "
            "are raw (profiles mm, spectra mm*m)."
        )
        self._note("display", text, profile_exaggeration=self.profile_exaggeration)

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"recorder for {self.path} is closed")

    def _log_scalar(self, path: str, value: float, colour: np.ndarray, label: str) -> None:
        self._once(path, rr.SeriesLines(colors=[colour], names=[label]))
        self._stream.log(path, rr.Scalars(value))

    def _once(self, path: str, archetype: rr.AsComponents) -> None:
        """Log a static archetype (style, transform) the first time ``path`` is used."""
        if path not in self._static_done:
            self._static_done.add(path)
            self._stream.log(path, archetype, static=True)

    def _note(self, topic: str, text: str, **values: object) -> None:
        extra = [rr.AnyValues(**values)] if values else []
        self._stream.log(f"{NOTES}/{topic}", rr.TextDocument(text), *extra, static=True)


# -- colours and ranges ----------------------------------------------------------------


def viridis(t: np.ndarray) -> np.ndarray:
    """8-bit RGB ``(n, 3)`` of viridis at ``t`` in [0, 1] (0 dark purple, 1 yellow)."""
    grid = np.linspace(0.0, 1.0, len(_VIRIDIS))
    return np.stack([np.interp(t, grid, _VIRIDIS[:, c]) for c in range(3)], axis=-1).round().astype(np.uint8)


def cost_colours(costs: np.ndarray) -> np.ndarray:
    """Colours ``(n, 3)`` by cost: lowest yellow, highest dark purple, not finite grey."""
    finite = np.isfinite(costs)
    colours = np.tile(_NOT_FINITE_COLOUR, (costs.size, 1))
    if finite.any():
        colours[finite] = viridis(1.0 - _unit_interval(costs[finite]))
    return colours


def _unit_interval(values: np.ndarray) -> np.ndarray:
    """Map values linearly onto [0, 1] (all zeros when they are all equal)."""
    lo, hi = float(values.min()), float(values.max())
    return (values - lo) / (hi - lo) if hi > lo else np.zeros_like(values, dtype=np.float64)


def _check_heights(heights: np.ndarray, cut_row: int) -> np.ndarray:
    heights = np.asarray(heights)
    if heights.ndim != 3 or min(heights.shape) < 1:
        raise ValueError(f"heights must be (M, ny, nx) with M, ny, nx >= 1, got shape {heights.shape}")
    if not 0 <= cut_row < heights.shape[1]:
        raise ValueError(f"cut_row {cut_row} outside 0..{heights.shape[1] - 1}")
    return heights
