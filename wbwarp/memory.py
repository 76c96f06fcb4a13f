"""Host memory: how much is available, and refusing work that cannot fit before allocating it.

Every size check on the host goes through :func:`available_host_bytes`, so the way the
free memory is found (``/proc/meminfo``, ``sysconf``, or none) lives in one place.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import InputError


def _meminfo_available(path: Path = Path("/proc/meminfo")) -> int | None:
    """``MemAvailable`` of Linux's /proc/meminfo in bytes (free + reclaimable cache), or None."""
    try:
        for line in path.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _sysconf_available() -> int | None:
    """Free physical pages times the page size (POSIX ``sysconf``), or None where unsupported."""
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def available_host_bytes() -> int | None:
    """Bytes of host memory a new allocation can use, or None when the platform does not say."""
    found = _meminfo_available()
    return found if found is not None else _sysconf_available()


def check_host_memory(need_bytes: int, what: str) -> None:
    """Refuse, before allocating, work needing ``need_bytes`` of host memory that is not available.

    ``what`` names the options that set the size (it starts the one-line message).
    Where the available memory is unknown the check passes.
    """
    free = available_host_bytes()
    if free is not None and need_bytes > free:
        raise InputError(f"{what}: needs about {need_bytes / 2**30:.1f} GiB of memory, only "
                         f"{free / 2**30:.1f} GiB available here; use a smaller size")
