"""The lattice a run lives on: cells along the travel (nx), across (ny), and their width."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Grid:
    """``nx`` cells along the travel direction, ``ny`` across, each ``dx_mm`` mm wide."""

    nx: int
    ny: int
    dx_mm: float = 1.0
