"""Amplitude spectra of height profiles, with pyFFTW plans made once per shape.

Profiles are heights in mm on a uniform grid of spacing ``dx_mm`` along the track,
given as one profile ``(nx,)`` or a batch ``(M, nx)`` (one profile per row). The
thesis's spectrum is ``S = |FFT(z)| * dx_m`` (units mm * m, ``dx_m = dx_mm / 1000``),
two-sided, all ``nx`` bins in numpy.fft.fft order (bin ``k`` has wavelength
``nx * dx_mm / k`` mm, and ``S[k] == S[nx - k]`` for a real profile).

Planning: :class:`SpectrumPlanner` keeps one real-to-complex FFTW plan per
``(n_rows, nx, dtype)`` on SIMD-aligned buffers and reuses it, so a batch of M profiles
is one FFTW call. Plans are made with ``FFTW_ESTIMATE``: it chooses by a fixed
heuristic, so the same inputs give the same bits in every process. ``FFTW_MEASURE``
chooses by timing candidates, so two processes can pick different plans and round
differently (the same fit would give different bits from run to run, which wbwarp does
not accept without saved wisdom). Measured (``benchmarks/fft_planners.py``, float64,
one thread, 2 shared cores; ``benchmarks/fft_cpu.txt``): at the lab's nx = 4450 =
2 x 5^2 x 89 no plan beats numpy's pocketfft. 10 rows: numpy 1.29 ms, ESTIMATE 2.01 ms,
MEASURE 1.28 ms; 1024 rows: 137, 194 and 144 ms. The prime factor 89 has no FFTW
codelet, so FFTW's best plan does the same generic work pocketfft does, and MEASURE's
0.4 s of planning per shape and process buys parity at most; a second thread only adds
contention on this machine. pyFFTW stays for its batched plan and as the design asks,
at ESTIMATE for the bits; the studies whose bits must not depend on the batch use
:data:`DETERMINISTIC` (numpy) anyway.
Wisdom
stays in FFTW's process-wide store across plans; :meth:`SpectrumPlanner.export_wisdom`
and :meth:`SpectrumPlanner.import_wisdom` move it in and out.
"""

from __future__ import annotations

import sys
import threading

import numpy as np

from wbwarp.device import usable_cpu_count
from wbwarp.errors import InputError


def _import_pyfftw():
    """``import pyfftw`` without the Dask interface it loads when Dask is installed.

    wbwarp never uses ``pyfftw.interfaces.dask_fft``, and a command run without
    ``--scheduler`` must not import Dask: hiding ``dask.array.fft`` while pyfftw loads
    makes its optional import fail quietly, as on a machine without Dask.
    """
    hide = "dask.array.fft" not in sys.modules
    if hide:
        sys.modules["dask.array.fft"] = None  # type: ignore[assignment]
    try:
        import pyfftw
    finally:
        if hide:
            del sys.modules["dask.array.fft"]
    return pyfftw


pyfftw = _import_pyfftw()

_COMPLEX_OF = {np.dtype(np.float32): np.complex64, np.dtype(np.float64): np.complex128}


def _as_profiles(z: np.ndarray) -> np.ndarray:
    """Return ``z`` as a float32 or float64 array of shape (nx,) or (M, nx)."""
    arr = np.asarray(z)
    if np.iscomplexobj(arr):
        raise InputError("z: profiles must be real heights (mm), got a complex array")
    if arr.ndim not in (1, 2) or arr.shape[-1] < 2:
        raise InputError(f"z: expected shape (nx,) or (M, nx) with nx >= 2, got {arr.shape}")
    if arr.dtype not in _COMPLEX_OF:
        arr = arr.astype(np.float64)
    return arr


def _check_dx(dx_mm: float) -> float:
    if not (np.isfinite(dx_mm) and dx_mm > 0):
        raise InputError(f"dx_mm: grid spacing must be a positive number of mm, got {dx_mm}")
    return float(dx_mm)


class SpectrumPlanner:
    """A cache of real-to-complex FFTW plans keyed by ``(n_rows, nx, dtype)``.

    Each plan owns SIMD-aligned input ``(n_rows, nx)`` and output
    ``(n_rows, nx // 2 + 1)`` buffers and transforms along the last axis. A lock
    serialises planning and execution (an FFTW plan's buffers are shared state), so
    one planner may be used from several threads of one process.
    """

    def __init__(self, threads: int | None = None, effort: str = "FFTW_ESTIMATE") -> None:
        """``threads``: FFTW threads per plan (default: the CPUs this process may use)."""
        self.threads = threads if threads is not None else usable_cpu_count()
        self.effort = effort
        self._plans: dict[tuple[int, int, np.dtype], pyfftw.FFTW] = {}
        self._lock = threading.Lock()

    @property
    def n_plans(self) -> int:
        """The number of plans made so far."""
        return len(self._plans)

    def plan(self, n_rows: int, nx: int, dtype: np.dtype | type) -> pyfftw.FFTW:
        """Return the plan for ``n_rows`` profiles of ``nx`` points, making it once."""
        key = (int(n_rows), int(nx), np.dtype(dtype))
        with self._lock:
            return self._plan_locked(key)

    def _plan_locked(self, key: tuple[int, int, np.dtype]) -> pyfftw.FFTW:
        plan = self._plans.get(key)
        if plan is None:
            n_rows, nx, dtype = key
            src = pyfftw.empty_aligned((n_rows, nx), dtype=dtype)
            dst = pyfftw.empty_aligned((n_rows, nx // 2 + 1), dtype=_COMPLEX_OF[dtype])
            plan = pyfftw.FFTW(src, dst, axes=(-1,), direction="FFTW_FORWARD",
                               flags=(self.effort,), threads=self.threads)
            self._plans[key] = plan
        return plan

    def rfft_magnitude(self, z: np.ndarray, centre: bool = False) -> np.ndarray:
        """``|rfft(z)|`` along the last axis: shape (..., nx // 2 + 1), dtype of ``z``.

        ``centre`` removes each row's mean on the way into the plan's input buffer.
        """
        arr = _as_profiles(z)
        rows = arr.reshape(-1, arr.shape[-1])
        with self._lock:
            plan = self._plan_locked((rows.shape[0], rows.shape[1], rows.dtype))
            if centre:
                np.subtract(rows, rows.mean(axis=-1, keepdims=True), out=plan.input_array)
            else:
                plan.input_array[...] = rows
            plan.execute()
            mag = np.abs(plan.output_array)
        return mag.reshape(arr.shape[:-1] + (mag.shape[-1],))

    @staticmethod
    def export_wisdom() -> tuple[bytes, bytes, bytes]:
        """FFTW's accumulated wisdom (double, single, long double), for saving."""
        return pyfftw.export_wisdom()

    @staticmethod
    def import_wisdom(wisdom: tuple[bytes, bytes, bytes]) -> tuple[bool, bool, bool]:
        """Load wisdom from :meth:`export_wisdom`; returns success per precision."""
        return pyfftw.import_wisdom(wisdom)


PLANNER = SpectrumPlanner()
"""The process-wide planner used when a function is given no ``planner``."""


class NumpyPlanner(SpectrumPlanner):
    """A :class:`SpectrumPlanner` computing ``|rfft(z)|`` with numpy: each row's bits depend
    on nothing else.

    FFTW plans (even ``FFTW_ESTIMATE`` ones, which give the same bits from run to run) are
    made per batch shape and may use several threads, so a profile's spectrum can round
    differently in a batch of another size. A sweep that is interrupted and resumed with
    other chunks must reproduce an uninterrupted run's rows bit for bit, so its metrics use
    ``numpy.fft.rfft`` (pocketfft), row by row independent of the batch.
    """

    def __init__(self) -> None:
        super().__init__(threads=1)

    def __reduce__(self) -> str:
        """Pickled by name (it holds no state but a lock): a Dask worker uses its own :data:`DETERMINISTIC`."""
        return "DETERMINISTIC"

    def rfft_magnitude(self, z: np.ndarray, centre: bool = False) -> np.ndarray:
        """``|rfft(z)|`` along the last axis (float64): shape (..., nx // 2 + 1);
        ``centre`` removes each row's mean first."""
        rows = np.asarray(z, dtype=np.float64)
        if centre:
            rows = rows - rows.mean(axis=-1, keepdims=True)
        return np.abs(np.fft.rfft(rows, axis=-1))


DETERMINISTIC = NumpyPlanner()
"""The planner of the studies' metrics (batch-independent bits)."""


def _planner(planner: SpectrumPlanner | None) -> SpectrumPlanner:
    return PLANNER if planner is None else planner


def half_spectrum(z: np.ndarray, dx_mm: float = 1.0, planner: SpectrumPlanner | None = None,
                  centre: bool = False) -> np.ndarray:
    """Bins 0 .. nx // 2 of the thesis's spectrum ``|FFT(z)| * dx_m`` (mm * m).

    ``centre`` removes each row's mean first (one pass, straight into the FFT buffer).
    """
    dx_m = _check_dx(dx_mm) / 1000.0
    half = _planner(planner).rfft_magnitude(z, centre=centre)
    half *= dx_m
    return half


def amplitude_spectrum(z: np.ndarray, dx_mm: float = 1.0,
                       planner: SpectrumPlanner | None = None) -> np.ndarray:
    """The thesis's two-sided spectrum ``|FFT(z)| * dx_m`` (mm * m), all nx bins.

    Same bin order as ``numpy.fft.fft``; shape and float dtype of ``z``. The mean is
    not removed here (callers prepare the profile). Computed from one rfft and the
    conjugate symmetry ``|X[k]| == |X[nx - k]|`` of a real profile.
    """
    dx_m = _check_dx(dx_mm) / 1000.0
    half = _planner(planner).rfft_magnitude(z)
    nx = np.shape(z)[-1]
    mirrored = half[..., 1:(nx + 1) // 2][..., ::-1]
    return np.concatenate([half, mirrored], axis=-1) * dx_m


def wavelengths_mm(nx: int, dx_mm: float = 1.0) -> np.ndarray:
    """Wavelengths (mm) of the positive-frequency bins k = 1 .. nx // 2: ``nx*dx/k``."""
    return nx * _check_dx(dx_mm) / np.arange(1, nx // 2 + 1)


def one_sided(z: np.ndarray, dx_mm: float = 1.0,
              planner: SpectrumPlanner | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(wavelength_mm, amplitude)`` for bins k = 1 .. nx // 2, for plots and metrics.

    ``wavelength_mm`` has shape (nx // 2,), decreasing; ``amplitude`` is
    ``|FFT(z)[k]| * dx_m`` (mm * m, the scale of :func:`amplitude_spectrum`, not
    doubled), shape (..., nx // 2).
    """
    dx_m = _check_dx(dx_mm) / 1000.0
    nx = np.shape(z)[-1]
    half = _planner(planner).rfft_magnitude(z)
    return wavelengths_mm(nx, dx_mm), half[..., 1:nx // 2 + 1] * dx_m


def dominant_wavelength(z: np.ndarray, dx_mm: float = 1.0,
                        planner: SpectrumPlanner | None = None
                        ) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Wavelength (mm) and amplitude (mm * m) of the strongest bin k >= 1, per row.

    The bin is the first maximum of ``|FFT(z)|`` over k = 1 .. nx // 2; the wavelength
    is ``nx * dx_mm / k``. Floats for a 1-D profile, arrays of shape (M,) for (M, nx).
    """
    lam, amp = one_sided(z, dx_mm, planner)
    k = np.argmax(amp, axis=-1)
    peak = np.take_along_axis(amp, np.expand_dims(k, -1), axis=-1)[..., 0]
    if np.ndim(z) == 1:
        return float(lam[k]), float(peak)
    return lam[k], peak


def rms(z: np.ndarray) -> np.ndarray | float:
    """Root-mean-square height (mm) of each mean-removed profile (row)."""
    arr = _as_profiles(z)
    out = np.sqrt(np.mean((arr - arr.mean(axis=-1, keepdims=True)) ** 2, axis=-1))
    return float(out) if arr.ndim == 1 else out


def peak_to_peak(z: np.ndarray) -> np.ndarray | float:
    """Highest minus lowest height (mm) of each profile (row)."""
    arr = _as_profiles(z)
    out = np.ptp(arr, axis=-1)
    return float(out) if arr.ndim == 1 else out
