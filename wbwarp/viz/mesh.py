"""Reduced copies of height fields for recordings: block means and triangle meshes.

A field of ``ny x nx`` cells is reduced by one integer factor ``f`` on both axes (square
blocks keep the aspect ratio): the smallest ``f >= 1`` with
``ceil(ny / f) * ceil(nx / f) <= max_cells``. Each output cell is the mean of the cells
of its ``f x f`` block; blocks on the last row or column hold fewer cells when ``f``
does not divide the axis, and are the mean of the cells they hold.
"""

from __future__ import annotations

import math

import numpy as np


def block_factor(ny: int, nx: int, max_cells: int) -> int:
    """Smallest integer factor ``f`` with ``ceil(ny/f) * ceil(nx/f) <= max_cells``."""
    if max_cells < 1:
        raise ValueError(f"max_cells must be >= 1, got {max_cells}")
    f = max(1, math.ceil(math.sqrt(ny * nx / max_cells)))
    while math.ceil(ny / f) * math.ceil(nx / f) > max_cells:
        f += 1
    return f


def block_mean(field: np.ndarray, f: int) -> np.ndarray:
    """Mean of ``f x f`` blocks over the last two axes of ``field`` (float64 result).

    Edge blocks that hold fewer than ``f x f`` cells are the mean of the cells they hold.
    """
    ny, nx = field.shape[-2:]
    iy, ix = np.arange(0, ny, f), np.arange(0, nx, f)
    sums = np.add.reduceat(np.add.reduceat(field.astype(np.float64), iy, axis=-2), ix, axis=-1)
    counts = np.outer(np.diff(np.append(iy, ny)), np.diff(np.append(ix, nx)))
    return sums / counts


def block_centres_mm(n: int, f: int, dx_mm: float) -> np.ndarray:
    """Centre coordinates (mm) of the blocks of ``f`` cells along an axis of ``n`` cells."""
    starts = np.arange(0, n, f)
    ends = np.minimum(starts + f, n)
    return (starts + ends - 1) / 2.0 * dx_mm


def grid_triangles(ny: int, nx: int) -> np.ndarray:
    """Triangle indices ``(2*(ny-1)*(nx-1), 3)`` of a row-major ``ny x nx`` vertex grid."""
    idx = np.arange(ny * nx, dtype=np.uint32).reshape(ny, nx)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    return np.concatenate([np.stack([a, c, b], axis=1), np.stack([b, c, d], axis=1)])


def surface_mesh(heights_mm: np.ndarray, dx_mm: float, max_vertices: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices, triangles and vertex normals of a height field, decimated by block means.

    ``heights_mm`` is ``(ny, nx)`` in mm on cells ``dx_mm`` apart; the result has at most
    ``max_vertices`` vertices ``(x, y, z)`` in mm (x along columns, y along rows, z up).
    """
    f = block_factor(*heights_mm.shape, max_vertices)
    z = block_mean(heights_mm, f)
    y = block_centres_mm(heights_mm.shape[0], f, dx_mm)
    x = block_centres_mm(heights_mm.shape[1], f, dx_mm)
    xx, yy = np.meshgrid(x, y)
    vertices = np.stack([xx, yy, z], axis=-1).reshape(-1, 3).astype(np.float32)
    return vertices, grid_triangles(*z.shape), _normals(z, x, y)


def _normals(z: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Unit upward normals ``(-dz/dx, -dz/dy, 1)`` of a gridded surface, one per vertex."""
    dzdy = np.gradient(z, y, axis=0) if z.shape[0] > 1 else np.zeros_like(z)
    dzdx = np.gradient(z, x, axis=1) if z.shape[1] > 1 else np.zeros_like(z)
    n = np.stack([-dzdx, -dzdy, np.ones_like(z)], axis=-1).reshape(-1, 3)
    return (n / np.linalg.norm(n, axis=1, keepdims=True)).astype(np.float32)
