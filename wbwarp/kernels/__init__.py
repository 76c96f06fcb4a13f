"""Warp kernels of the washboard model (and nothing else)."""

from .cells import FIXED_POINT_BITS, count_dtype
from .transport import get_kernels

__all__ = ["FIXED_POINT_BITS", "count_dtype", "get_kernels"]
