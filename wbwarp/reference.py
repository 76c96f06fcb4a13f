"""Plain numpy (float64) reference of the washboard model, one member at a time or batched.

This is the specification the Warp kernels are tested against, and the baseline the
benchmarks time. It favours clarity over speed: every step is written as MODEL.md
states it. Arrays are ``h[m, y, x]`` (mm); parameters are arrays of length M.
"""

from __future__ import annotations

import numpy as np

from .params import ModelOptions, ModelParams


def creep(h: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Relax ``h`` (M, ny, nx) by gravity with rate ``D`` (M,), periodic in x and y.

    h + D * (-h + 1/6 * (4 nearest neighbours) + 1/12 * (4 diagonal neighbours)),
    summed in the order of the thesis code.
    """
    xp = np.roll(h, -1, axis=2)
    xm = np.roll(h, 1, axis=2)
    yp = np.roll(h, -1, axis=1)
    ym = np.roll(h, 1, axis=1)
    pp = np.roll(xp, -1, axis=1)
    pm = np.roll(xp, 1, axis=1)
    mp = np.roll(xm, -1, axis=1)
    mm = np.roll(xm, 1, axis=1)
    nn = xp + xm + yp + ym
    nnn = pp + pm + mp + mm
    d = D[:, None, None]
    return h + d * (-h + 1.0 / 6.0 * nn + 1.0 / 12.0 * nnn)


def slope(h: np.ndarray) -> np.ndarray:
    """Local slope along travel of ``h`` (M, ny, nx): (h[x+1] - h[x-1]) / 2, periodic.

    mm of height per cell (mm/mm on the 1 mm lab grid): the centred difference, zero at
    crests and troughs, positive where the surface rises in the direction of travel.
    """
    return 0.5 * (np.roll(h, -1, axis=2) - np.roll(h, 1, axis=2))


def jump_length(source: np.ndarray, params: ModelParams, backward: str, height: np.ndarray) -> np.ndarray:
    """Saltation length L = L0 + b * source + c * slope(height) (cells).

    ``source`` is ``height`` less the scheme's lift; the slope term is added only when
    some member has ``c != 0`` (so ``c = 0`` gives the thesis's bits). Clamped at 0 for
    ``backward='clamp'``.
    """
    L = params.L0[:, None, None] + params.b[:, None, None] * source
    if params.has_slope:
        L = L + params.c[:, None, None] * slope(height)
    if backward == "clamp":
        L = np.where(L < 0, 0.0, L)
    return L


def deposits(L: np.ndarray, landing: str) -> np.ndarray:
    """Number of Q-units landing in each cell when every cell jumps by ``L`` along x.

    ``nearest`` and ``floor`` round the landing position x + L (as the thesis code);
    ``linear`` splits by the fraction of L itself, so every source of a flat surface
    splits alike.
    """
    m_count, ny, nx = L.shape
    m, y, x = np.indices(L.shape)
    dep = np.zeros(L.shape)
    if landing == "linear":
        whole = np.floor(L)
        w = L - whole
        lo_idx = np.mod(x + whole, nx).astype(np.int64)
        np.add.at(dep, (m, y, lo_idx), 1.0 - w)
        np.add.at(dep, (m, y, np.mod(lo_idx + 1, nx)), w)
        return dep
    target = x + L
    dest = np.round(target) if landing == "nearest" else np.floor(target)
    np.add.at(dep, (m, y, np.mod(dest, nx).astype(np.int64)), 1.0)
    return dep


def saltation(h: np.ndarray, source: np.ndarray, params: ModelParams, options: ModelOptions) -> np.ndarray:
    """Every cell of ``h`` gives up Q, which lands at x + L(source, slope of h)."""
    Q = params.Q[:, None, None]
    dep = deposits(jump_length(source, params, options.backward, h), options.landing)
    return h - Q + Q * dep


def step(h: np.ndarray, params: ModelParams, options: ModelOptions) -> np.ndarray:
    """One wheel pass (lap) for a batch ``h`` (M, ny, nx), float64."""
    if options.scheme == "paper":
        lifted = h - params.Q[:, None, None]
        return creep(saltation(h, lifted, params, options), params.D)
    crept = creep(h, params.D)
    return saltation(crept, crept, params, options)


def run(h: np.ndarray, params: ModelParams, options: ModelOptions, steps: int) -> np.ndarray:
    """``steps`` laps from ``h`` (M, ny, nx) or (ny, nx); returns a new float64 array."""
    out = np.array(h, dtype=np.float64)
    single = out.ndim == 2
    if single:
        out = out[None]
    for _ in range(steps):
        out = step(out, params, options)
    return out[0] if single else out


def landing_margin(h: np.ndarray, params: ModelParams, options: ModelOptions, steps: int) -> float:
    """Smallest distance (cells) of any landing position to a rounding boundary over a run.

    For ``nearest`` the boundaries are the half-integers, for ``floor`` the integers
    (``linear`` has none: returns inf). A float32 run can only be compared cell by cell
    with this float64 reference when the margin exceeds the float32 error of x + L.
    """
    if options.landing == "linear":
        return float("inf")
    out = np.array(h, dtype=np.float64)
    margin = float("inf")
    nx = out.shape[-1]
    x = np.arange(nx)
    for _ in range(steps):
        height = out if options.scheme == "paper" else creep(out, params.D)
        source = height - params.Q[:, None, None] if options.scheme == "paper" else height
        t = x + jump_length(source, params, options.backward, height)
        frac = t - np.floor(t)
        dist = np.abs(frac - 0.5) if options.landing == "nearest" else np.minimum(frac, 1.0 - frac)
        margin = min(margin, float(dist.min()))
        out = step(out, params, options)
    return margin
