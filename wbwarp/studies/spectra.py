"""Spectra whose bits do not depend on the process: numpy's FFT behind the planner interface.

The fitting objectives use pyFFTW plans made with ``FFTW_MEASURE``, which picks its
algorithm by timing it; two processes can therefore round a cost differently in the last
bits (measured: spectra of the same 512-point profile differ between runs). A sweep that
is interrupted and resumed in another process must reproduce the rows of an uninterrupted
run bit for bit, so its metrics use :class:`NumpyPlanner`: ``numpy.fft.rfft`` (pocketfft,
no timing-based planning), whose result for a row does not depend on the other rows of
the batch either.
"""

from __future__ import annotations

import numpy as np

from ..metrics.spectra import SpectrumPlanner


class NumpyPlanner(SpectrumPlanner):
    """A :class:`SpectrumPlanner` computing ``|rfft(z)|`` with numpy (deterministic, row by row)."""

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
"""The planner of the studies' metrics."""
