"""The simulation driver: a batch of periodic surfaces stepped lap by lap on a Warp device.

Example (four values of L0 on one random track, 100 laps on the CPU)::

    >>> import numpy as np
    >>> from wbwarp import ModelOptions, ModelParams, Simulation, surfaces
    >>> h0 = surfaces.random(nx=512, ny=1, seed=1)  # (1, 512) heights, mm
    >>> params = ModelParams.broadcast(4, L0=[30, 40, 50, 60], b=5.0, D=1.2, Q=0.2)
    >>> sim = Simulation(h0, params, ModelOptions(scheme="paper"), device="cpu")
    >>> sim.run(100)
    >>> profiles = sim.profiles(row=0)  # mm
    >>> profiles.shape
    (4, 512)
    >>> bool(np.allclose(profiles.mean(axis=1), h0.mean()))  # grains move, none is lost
    True
    >>> bool((profiles.std(axis=1) > 5 * h0.std()).all())  # the ripples have grown
    True
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
import warp as wp

from .defaults import check_steps, resolve_cut_row
from .device import available_host_memory, init_warp, resolve_device
from .errors import FieldError, InputError
from .kernels import count_dtype, get_kernels
from .kernels.structs import batch_model, surface_state
from .kernels.track import BLOCK_DIM, get_track_kernel, shared_bytes, shared_limit
from .params import PARAM_NAMES, ModelOptions, ModelParams, check_reach

_NP_DTYPES = {"float32": np.float32, "float64": np.float64}


def as_batch(heights: np.ndarray, members: int) -> np.ndarray:
    """Return ``heights`` as (M, ny, nx): a (ny, nx) or (nx,) surface is repeated per member."""
    h = np.asarray(heights)
    if h.dtype not in (np.float32, np.float64):
        h = h.astype(np.float64)
    if h.ndim == 1:
        h = h[None, :]
    if h.ndim == 2:
        h = np.broadcast_to(h, (members, *h.shape))
    if h.ndim != 3:
        raise InputError(f"initial surface: expected (nx,), (ny, nx) or (M, ny, nx) heights, got shape {h.shape}")
    if h.shape[0] != members:
        raise InputError(f"initial surface has {h.shape[0]} members but the parameters have {members}")
    if min(h.shape[1:]) < 1:
        raise InputError(f"initial surface: ny and nx must be >= 1, got shape {h.shape[1:]}")
    if not np.all(np.isfinite(h)):
        raise InputError("initial surface: heights must be finite (found NaN or inf)")
    return np.ascontiguousarray(h)


#: Cells of one batch at most (the kernels index the flattened batch with 32-bit ints).
MAX_CELLS = 2**31 - 1

#: Laps of one :meth:`Simulation.run` at most (the track kernel counts them in a 32-bit int).
MAX_LAPS = 2**31 - 2


def _largest(h: np.ndarray) -> float:
    """The largest |height| of ``h``, mm."""
    return float(max(h.max(), -h.min()))


def state_bytes(shape: tuple[int, int, int], dtype: str, landing: str) -> int:
    """Device memory a run holds: two height buffers and three landing-count buffers."""
    cells = int(np.prod(shape))
    real = 4 if dtype == "float32" else 8
    count = 8 if landing == "linear" else 4
    return cells * (2 * real + 3 * count)


def check_fits(shape: tuple[int, int, int], options: ModelOptions, device: str) -> None:
    """Refuse, before allocating, a batch that cannot fit in the device's free memory."""
    cells = int(np.prod(shape))
    if cells > MAX_CELLS:
        raise InputError(f"shape {shape[0]} x {shape[1]} x {shape[2]}: {cells} cells exceed the {MAX_CELLS} cells "
                         "of one batch (32-bit indexing); split the members into several batches")
    need = state_bytes(shape, options.dtype, options.landing)
    d = wp.get_device(device)
    free = int(d.free_memory) if d.is_cuda else available_host_memory()
    if need > free:
        raise InputError(
            f"shape {shape[0]} x {shape[1]} x {shape[2]} ({options.dtype}, {options.landing} landing) needs "
            f"{need / 2**30:.1f} GiB on {device}, only {free / 2**30:.1f} GiB free: use fewer members, a smaller grid "
            "or float32"
        )


#: Transport kernels a Simulation can run (``kernel=``): ``auto`` chooses (:func:`choose_kernel`).
KERNELS = ("auto", "global", "track")


def choose_kernel(shape: tuple[int, int, int], options: ModelOptions, device: str, requested: str = "auto",
                  variant: bool = False) -> str:
    """The transport kernel a run uses: ``track`` (shared memory, all laps of a member in one
    block, :mod:`wbwarp.kernels.track`) or ``global`` (one thread per cell and lap).

    ``auto`` takes ``track`` for ny = 1 tracks whose tiles fit one block's shared memory
    (:func:`wbwarp.kernels.track.shared_bytes`), on CUDA and on the CPU alike (where it
    is 3-5x faster than the global kernel on the fit workload, benchmarks/NOTES.md),
    ``global`` otherwise. ``variant`` (a global-kernel variant was asked for: the
    9-point stencil or the landing pass) keeps ``global``. An explicit ``track`` that
    cannot run is refused.
    """
    if requested not in KERNELS:
        raise InputError(f"kernel {requested!r}: must be one of {', '.join(KERNELS)}")
    fits = shape[1] == 1 and shared_bytes(shape[2], options.dtype, options.landing) <= shared_limit(device)
    if requested == "track":
        if not fits or variant:
            raise InputError(f"kernel 'track': needs ny = 1 and a track whose tiles fit one block's shared memory "
                             f"({shared_limit(device)} B on {device}), and neither the 9-point stencil nor the "
                             f"landing pass; got shape {shape} {options.dtype} {options.landing}")
        return "track"
    if requested == "global" or variant:
        return "global"
    return "track" if fits else "global"


class Simulation:
    """M periodic surfaces ``h[m, y, x]`` (mm) evolving under saltation and creep.

    One call of :meth:`run_one_step` is one wheel pass (lap) for every member, done as
    a single fused kernel launch whatever M is. Buffers are allocated once here and
    reused; nothing is copied to the host unless heights or profiles are asked for.

    Parameters
    ----------
    heights:
        Initial surface(s), mm: (nx,), (ny, nx) (shared by all members) or (M, ny, nx).
    params:
        Per-member L0 (cells), b (cells/mm), D (-), Q (mm), c (cells); see :class:`ModelParams`.
    options:
        Scheme, landing, backward jumps and dtype; see :class:`ModelOptions`.
    device:
        ``auto`` (CUDA when present), ``cpu``, ``cuda`` or ``cuda:N``.
    stencil:
        ``auto`` uses the 3-point creep specialisation when ny = 1 (same bits, fewer
        loads); ``9-point`` forces the general kernel (for benchmarks and tests).
    landing_pass:
        apply the pending landing once per cell in its own pass before each transport
        launch (which then reads plain heights) instead of at every neighbour read:
        the same bits, one more pass (see benchmarks/NOTES.md for which is faster).
    kernel:
        ``auto`` (:func:`choose_kernel`), ``global`` or ``track`` (all laps of a ny = 1
        member in one block's shared memory, one launch per :meth:`run`; the same bits).
        :attr:`kernel_name` says which one runs.
    track_block_dim:
        threads per block of the track kernel (for benchmarks; the CPU runs a block as
        one thread unless ``wp.config.enable_cpu_blocks`` is set).

    Parameters and heights that the dtype cannot hold, or whose run would overflow it or
    land grains in the wrong cell (:func:`wbwarp.params.check_representable`), are refused
    with a :class:`~wbwarp.errors.FieldError` here, at :meth:`reset` and at :meth:`run` (for
    the laps run so far).
    """

    def __init__(
        self,
        heights: np.ndarray,
        params: ModelParams,
        options: ModelOptions | None = None,
        device: str = "auto",
        stencil: str = "auto",
        landing_pass: bool = False,
        kernel: str = "auto",
        track_block_dim: int = BLOCK_DIM,
    ) -> None:
        if stencil not in ("auto", "9-point"):
            raise InputError(f"stencil {stencil!r}: must be 'auto' or '9-point'")
        init_warp()
        self.stencil = stencil
        self.landing_pass = landing_pass
        self.options = options or ModelOptions()
        self.params = params
        self.device = resolve_device(device)
        h0 = as_batch(heights, params.members)
        self.shape: tuple[int, int, int] = tuple(int(s) for s in h0.shape)  # type: ignore[assignment]
        self._np_dtype = _NP_DTYPES[self.options.dtype]
        self._h_max = self._check_reach(params, _largest(h0))
        #: The transport kernel this run uses: ``global`` or ``track``.
        self.kernel_name = choose_kernel(self.shape, self.options, self.device, kernel,
                                         variant=stencil != "auto" or landing_pass)
        if not 1 <= track_block_dim <= 1024:
            raise InputError(f"track_block_dim {track_block_dim}: must lie in [1, 1024]")
        self.track_block_dim = track_block_dim
        self._select_kernels()
        check_fits(self.shape, self.options, self.device)
        counts_t = count_dtype(self.options.landing)
        real = wp.float32 if self.options.dtype == "float32" else wp.float64
        self._initial = h0.astype(self._np_dtype)
        self._initial_dev: wp.array | None = None
        with wp.ScopedDevice(self.device):
            self._g = [wp.array(self._initial, dtype=real), wp.zeros(self.shape, dtype=real)]
            self._n = [wp.zeros(self.shape, dtype=counts_t) for _ in range(3)]
            self._par = {k: wp.array(getattr(params, k).astype(self._np_dtype), dtype=real) for k in PARAM_NAMES}
            self._rows: dict[int, tuple[wp.array, wp.array | None]] = {}
        self._flat_n = [a.reshape(-1) for a in self._n]
        # The kernels' struct arguments, built once over buffers that are only ever overwritten
        # in place (captured graphs keep their pointers); the states: :meth:`_state_of`.
        self._model = batch_model(self.options.dtype, **self._par, lift=self.options.scheme == "paper",
                                  clamp=self.options.backward == "clamp")
        self._states = [surface_state(self.options.dtype, self.options.landing, self._g[k % 2].reshape(-1),
                                      self._flat_n[k % 3]) for k in range(self.GRAPH_CYCLE)]
        self._reset_counters()
        self.use_graphs = wp.get_device(self.device).is_cuda

    def _select_kernels(self) -> None:
        """The kernels for the options, with the slope term only when some c != 0."""
        slope = self.params.has_slope
        if getattr(self, "_slope", None) != slope:
            self._slope = slope
            k = get_kernels(self.options.dtype, self.options.landing, slope,
                            thin=self.shape[1] == 1 and self.stencil == "auto")
            self._step_kernel, self._materialize = k.transport_step, k.materialize
            self._cut_profile, self._apply_landing = k.cut_profile, k.apply_landing
            self._track = (get_track_kernel(self.options.dtype, self.options.landing, slope, self.shape[2],
                                            self.track_block_dim)
                           if self.kernel_name == "track" else None)
            self._graphs: dict[tuple[int, int], object] = {}

    def _reset_counters(self) -> None:
        self._launches = 0
        self.step = 0

    #: Buffers rotate with period lcm(2, 3) = 6 launches: captured graphs hold a multiple.
    GRAPH_CYCLE = 6
    #: Launches per replay, longest first: long graphs amortise the per-replay host cost
    #: (which dominates small batches), 6-launch graphs take the rest.
    GRAPH_LENGTHS = (48, 6)

    def reset(self, heights: np.ndarray | None = None, params: ModelParams | None = None) -> None:
        """Start again from lap 0, reusing the buffers.

        ``heights`` replaces the initial surface ((ny, nx) shared, or (M, ny, nx)); without
        it the run restarts from the previous initial surface (kept on the device after
        the first reset). ``params`` replaces the parameters (same M).
        """
        if params is not None and params.members != self.members:
            raise InputError(f"reset: {params.members} parameter sets for a batch of {self.members}")
        h0 = None if heights is None else as_batch(heights, self.members)
        h_max = self._h_max if h0 is None else _largest(h0)
        if h0 is not None or params is not None:  # checked once, before anything changes
            self._check_reach(params or self.params, h_max)
        if h0 is not None:
            self._h_max = h_max
            self._initial = h0.astype(self._np_dtype)
            self._initial_dev = None
        if self._initial_dev is None:
            self._initial_dev = wp.array(self._initial, dtype=self._g[0].dtype, device=self.device)
        wp.copy(self._g[0], self._initial_dev)
        if params is not None:
            for k, arr in self._par.items():
                arr.assign(getattr(params, k).astype(self._np_dtype))
            self.params = params
            self._select_kernels()
        for n in self._n:
            n.zero_()
        self._reset_counters()

    # -- stepping ---------------------------------------------------------------

    @property
    def members(self) -> int:
        return self.shape[0]

    @property
    def site_count(self) -> int:
        """Cells updated per step, all members together."""
        return int(np.prod(self.shape))

    def launch_flags(self, k: int) -> tuple[int, int, int]:
        """``(pending, do_creep, do_saltation)`` of launch ``k`` (see :meth:`run_one_step`)."""
        if self.options.scheme == "paper":
            return (0, 0, 1) if k == 0 else (1, 1, 1)
        return int(k > 0), 1, 1

    def launch_inputs(self, k: int, flags: tuple[int, int, int] | None = None) -> list:
        """The positional arguments of launch ``k`` of the transport kernel.

        Buffers rotate with ``k``: from the state of launch ``k`` (heights ``g[k % 2]``,
        pending landing ``n[k % 3]``) into that of launch ``k + 1`` (``g[(k + 1) % 2]``,
        landing counted into ``n[(k + 1) % 3]``), ``n[(k + 2) % 3]`` cleared; the model
        struct holds the parameters. ``flags`` overrides ``(pending, do_creep,
        do_saltation)`` (default :meth:`launch_flags`); benchmarks use it to time parts of
        the kernel.
        """
        pending, do_creep, do_saltation = self.launch_flags(k) if flags is None else flags
        if self.landing_pass:
            pending = 0  # applied by launch()'s landing pass
        return [self._state_of(k), self._state_of(k + 1), self._flat_n[(k + 2) % 3], self._model,
                self.shape[2], self.shape[1], pending, do_creep, do_saltation]

    def launch(self, k: int, flags: tuple[int, int, int] | None = None, block_dim: int | None = None) -> None:
        """Queue launch ``k`` (one pass over every cell of the batch); changes no counter."""
        if self.landing_pass and (self.launch_flags(k) if flags is None else flags)[0]:
            cells = self.shape[1] * self.shape[2]
            wp.launch(self._apply_landing, dim=self.site_count, inputs=[self._state_of(k), self._model, cells],
                      device=self.device)
        wp.launch(self._step_kernel, dim=self.site_count, inputs=self.launch_inputs(k, flags), device=self.device,
                  block_dim=block_dim)

    def run_one_step(self) -> None:
        """Advance every member by one lap.

        Launch ``k`` of the transport kernel does, per cell (``u`` the height it writes):

        ============================  ======================  =====================  =======================
        lap                           launch ``k``            pending landing        then
        ============================  ======================  =====================  =======================
        cellbedform, lap 1            0                       none                   creep, count saltation
        cellbedform, lap j > 1        j - 1                   apply lap j-1's        creep, count saltation
        paper, lap 1                  0, then 1               none; then lap 1's     saltation; creep, count
        paper, lap j > 1              j                       apply lap j-1's        creep, count saltation
        ============================  ======================  =====================  =======================

        "count saltation" adds every cell's grain to the landing counts of the next launch;
        the heights read back (:meth:`heights`) apply the landing still pending. A paper
        lap j is therefore "saltation of lap j, creep of lap j", its creep done in launch j
        together with the saltation count of lap j + 1. Arguments of launch k:
        :meth:`launch_inputs`.
        """
        if self.options.scheme == "paper" and self._launches == 0:
            self.launch(0)
            self._launches += 1
        self.launch(self._launches)
        self._launches += 1
        self.step += 1

    def _check_reach(self, params: ModelParams, h_max: float) -> float:
        """``h_max``, the largest |height| (mm) of a surface of this run's shape, checked with ``params``
        to be representable in the dtype over one lap."""
        check_reach(params, self.options.dtype, h_max, self.site_count, self.shape[2], 0)
        return h_max

    def run(self, steps: int) -> None:
        """Advance ``steps`` laps (``steps`` >= 0; the run's heights must stay representable)."""
        check_steps(steps)
        if steps > MAX_LAPS:
            raise FieldError("steps", steps, f"must be <= {MAX_LAPS} (laps are counted in 32-bit integers)")
        check_reach(self.params, self.options.dtype, self._h_max, self.site_count, self.shape[2], self.step + steps)
        self._advance(steps)

    def _run_track(self, steps: int) -> None:
        """``steps`` laps as one launch of the track kernel: launches ``k0 .. k1 - 1`` of the
        global kernel (:meth:`run_one_step`'s table) done in shared memory, leaving heights
        and pending counts where launch ``k1 - 1`` would (:meth:`launch_inputs`)."""
        k0 = self._launches
        k1 = k0 + steps + int(self.options.scheme == "paper" and k0 == 0)
        pending, do_creep, _ = self.launch_flags(k0)
        wp.launch_tiled(self._track, dim=[self.members],
                        inputs=[self._state_of(k0), self._state_of(k1), self._model, k1 - k0, pending, do_creep],
                        block_dim=self.track_block_dim, device=self.device)
        self._launches = k1
        self.step += steps

    def _advance(self, steps: int) -> None:
        """``steps`` laps: one track-kernel launch, or global-kernel launches of which, on CUDA,
        the steady part replays captured graphs (:data:`GRAPH_LENGTHS`)."""
        if self._track is not None:
            if steps > 0:
                self._run_track(steps)
            return
        while steps > 0 and (self._launches == 0 or not self.use_graphs or steps < 2 * self.GRAPH_CYCLE):
            self.run_one_step()
            steps -= 1
        for length in self.GRAPH_LENGTHS:
            cycles, steps = divmod(steps, length)
            if cycles:
                graph = self._graph(self._launches % self.GRAPH_CYCLE, length)
                for _ in range(cycles):
                    wp.capture_launch(graph)
                self._launches += cycles * length
                self.step += cycles * length
        for _ in range(steps):
            self.run_one_step()

    def _graph(self, phase: int, length: int) -> object:
        """The captured graph of ``length`` steady-state steps starting at buffer phase ``phase``."""
        if (phase, length) not in self._graphs:
            first = phase + self.GRAPH_CYCLE  # any steady-state launch index of this phase
            with wp.ScopedCapture(device=self.device) as capture:
                for k in range(first, first + length):
                    self.launch(k)
            self._graphs[phase, length] = capture.graph
        return self._graphs[phase, length]

    def synchronize(self) -> None:
        """Wait for queued launches (for timing)."""
        wp.synchronize_device(self.device)

    # -- reading back -------------------------------------------------------------

    def _state_of(self, k: int) -> Any:
        """The state struct launch ``k`` reads: heights ``g[k % 2]``, pending counts ``n[k % 3]``."""
        return self._states[k % self.GRAPH_CYCLE]

    def _state(self) -> tuple[Any, int]:
        """The current state struct and ``pending``: whether its height is g - Q + Q n (else g)."""
        k = self._launches
        return self._state_of(k), int(self.options.scheme == "cellbedform" and k > 0)

    def _rows_buffers(self, rows: int) -> tuple[wp.array, wp.array | None]:
        """Device buffer for ``rows`` materialised rows, and on CUDA a pinned host twin."""
        if rows not in self._rows:
            shape = (self.members, rows, self.shape[2])
            dev = wp.zeros(shape, dtype=self._g[0].dtype, device=self.device)
            host = wp.zeros(shape, dtype=dev.dtype, device="cpu", pinned=True) if wp.get_device(self.device).is_cuda else None
            self._rows[rows] = (dev, host)
        return self._rows[rows]

    def materialize(self, out: wp.array, row0: int = 0) -> None:
        """Queue the heights (mm) of rows ``row0 .. row0 + out.shape[1] - 1`` into ``out``
        (M, rows, nx) on this device; on CUDA the launch is asynchronous (stream order)."""
        state, pending = self._state()
        wp.launch(self._materialize, dim=out.shape, inputs=[state, self._model, pending, self.shape[1], row0, out],
                  device=self.device)

    def _read_rows(self, row0: int, rows: int) -> np.ndarray:
        out, host = self._rows_buffers(rows)
        self.materialize(out, row0)
        if host is None:
            return out.numpy().copy()
        wp.copy(host, out)
        wp.synchronize_device(self.device)
        return host.numpy().copy()

    def cut_profiles_into(self, out: wp.array, row: int | None = None) -> None:
        """Write the cut profiles at ``row`` (default ny // 2) as float64 into ``out[:M, :nx]``
        on the device (no host copy; ``out`` is a 2-D float64 array of at least (M, nx))."""
        row = self._checked_row(row)
        if out.ndim != 2 or out.shape[0] < self.members or out.shape[1] < self.shape[2] or out.dtype != wp.float64:
            raise ValueError(f"cut_profiles_into: need a float64 array of at least {(self.members, self.shape[2])}")
        state, pending = self._state()
        wp.launch(self._cut_profile, dim=(self.members, self.shape[2]),
                  inputs=[state, self._model, pending, self.shape[1], self.shape[2], row, out],
                  device=self.device)

    def _checked_row(self, row: int | None) -> int:
        return resolve_cut_row(row, self.shape[1])

    def heights(self) -> np.ndarray:
        """All heights (M, ny, nx), mm, in the simulation's dtype (a host copy)."""
        return self._read_rows(0, self.shape[1])

    def profiles(self, row: int | None = None) -> np.ndarray:
        """The cut profiles along x at row ``row`` (default ny // 2): (M, nx), mm.

        Only the cut rows are copied to the host.
        """
        return self._read_rows(self._checked_row(row), 1)[:, 0, :]

    def total_height(self) -> np.ndarray:
        """Sum of heights of each member (M,), mm (float64 sum on the host)."""
        return self.heights().astype(np.float64).sum(axis=(1, 2))


def snapshot_steps(steps: int, every: int | None, extra: Iterable[int] = ()) -> list[int]:
    """Steps at which a run saves: 0, every ``every`` steps, the ``extra`` steps within the run, and the last."""
    marks = set(range(0, steps + 1, every)) if every else {0}
    marks.update(s for s in extra if 0 <= s <= steps)
    marks.add(steps)
    return sorted(marks)


def run_with_snapshots(
    sim: Simulation,
    steps: int,
    every: int | None,
    on_snapshot: Callable[[int, Simulation], None],
    on_progress: Callable[[int], None] | None = None,
    extra: Iterable[int] = (),
) -> None:
    """Run ``steps`` laps, calling ``on_snapshot(step, sim)`` at each of :func:`snapshot_steps`
    (every ``every`` steps and at the ``extra`` steps).

    ``on_progress(n)`` is told of every ``n`` laps done (for progress bars). A
    KeyboardInterrupt propagates after the last completed snapshot, so the caller can
    keep what was saved; ``sim.step`` tells how far the run got.
    """
    start = sim.step
    chunk = max(1, steps // 200)
    for mark in snapshot_steps(steps, every, extra):
        while sim.step - start < mark:
            n = min(chunk, mark - (sim.step - start))
            sim.run(n)
            if on_progress is not None:
                on_progress(n)
        on_snapshot(mark, sim)
