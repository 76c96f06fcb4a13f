"""Refusing work that cannot fit in host memory, before allocating it.

Every host-size check goes through :func:`check_host_memory`; how the available memory
is found is :func:`wbwarp.device.available_host_memory`'s job.
"""

from __future__ import annotations

from .device import available_host_memory
from .errors import InputError


def check_host_memory(need_bytes: int, what: str) -> None:
    """Refuse, before allocating, work needing ``need_bytes`` of host memory that is not available.

    ``what`` names the options that set the size (it starts the one-line message).
    """
    free = available_host_memory()
    if need_bytes > free:
        raise InputError(f"{what}: needs about {need_bytes / 2**30:.1f} GiB of memory, only "
                         f"{free / 2**30:.1f} GiB available here; use a smaller size")
