"""Warp kernels of the washboard model (and nothing else)."""

from .transport import FIXED_POINT_BITS, count_dtype, get_kernels

__all__ = ["FIXED_POINT_BITS", "count_dtype", "get_kernels"]
