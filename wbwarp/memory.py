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


SITE_UPDATES_PER_S = {"cpu": 2e9, "cuda": 2e12}
"""Site updates (cells x laps) per second assumed when refusing work that cannot end: faster
than wbwarp reaches on either device (it measures about 2e8 on a laptop CPU and 1e11 on an
H100), so the estimate is a lower bound on the time."""
MAX_RUN_S = 86_400.0
"""Longest run accepted (s, at :data:`SITE_UPDATES_PER_S`): one day."""


def check_run_time(site_updates: float, device: str, what: str) -> None:
    """Refuse, before running, work of ``site_updates`` cell-laps that would take longer than
    :data:`MAX_RUN_S` even at the optimistic :data:`SITE_UPDATES_PER_S` of ``device``."""
    rate = SITE_UPDATES_PER_S["cuda" if str(device).startswith("cuda") else "cpu"]
    seconds = float(site_updates) / rate
    if seconds > MAX_RUN_S:
        raise InputError(f"{what}: needs {float(site_updates):.3g} cell-laps, at least {seconds / 86_400:.3g} days "
                         f"even at {rate:.0e} per s on {device}; use fewer laps, members or cells")
