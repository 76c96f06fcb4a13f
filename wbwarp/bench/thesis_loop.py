"""The thesis code's way of running a fit evaluation, for timing comparisons.

One numpy simulation per particle on the thesis's 4450 x 40 grid, with index arrays
for the periodic neighbours and a Python loop over x for the landing, then an FFT of the
centre cut. Same update as :mod:`wbwarp.reference` (cellbedform, nearest, clamp).
"""

from __future__ import annotations

import numpy as np


def thesis_style_run(h0: np.ndarray, L0: float, b: float, D: float, Q: float, steps: int) -> np.ndarray:
    """Run ``steps`` laps of one (nx, ny) surface as the thesis code does; returns the
    centre-cut spectrum |FFT| * dx_m (dx = 1 mm)."""
    h = np.array(h0, dtype=np.float64)
    nx, ny = h.shape
    y, x = np.meshgrid(np.arange(ny), np.arange(nx))
    xp, xm, yp, ym = (x + 1) % nx, (x - 1) % nx, (y + 1) % ny, (y - 1) % ny
    dest = np.empty(h.shape)
    for _ in range(steps):
        h = h + D * (-h + 1.0 / 6.0 * (h[xp, y] + h[xm, y] + h[x, yp] + h[x, ym])
                     + 1.0 / 12.0 * (h[xp, yp] + h[xp, ym] + h[xm, yp] + h[xm, ym]))
        L = L0 + b * h
        L[L < 0] = 0
        np.round(L + x, out=dest)
        np.mod(dest, nx, out=dest)
        h = h - Q
        for j in range(nx):
            h[dest[j].astype(np.int32), y[j]] += Q
    cut = h[:, ny // 2] - h[:, ny // 2].mean()
    return np.abs(np.fft.fft(cut)) * 1e-3
