"""Warp initialisation, device selection and portable host facts (CPU count, free memory).

Warp is imported by the functions that need it, not when this module is imported, so
that ``wbwarp --help`` stays fast. :func:`usable_cpu_count` and
:func:`available_host_memory` work on Linux, macOS and Windows (where Warp's CPU
backend also runs): the CPU count uses the Linux-only affinity call where present, the
memory psutil's portable figure.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

from .errors import FieldError, ref

_initialised = False


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence native stderr (Warp's 'no CUDA driver' notice on CPU-only machines)."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def init_warp() -> None:
    """Initialise Warp once, quietly."""
    global _initialised
    if _initialised:
        return
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    with _quiet_stderr():
        wp.init()
    _initialised = True


def cuda_count() -> int:
    """Number of CUDA devices Warp sees."""
    import warp as wp

    init_warp()
    return wp.get_cuda_device_count()


def resolve_device(name: str = "auto") -> str:
    """Map ``auto | cpu | cuda | cuda:N`` to a Warp device name, checking it exists."""
    name = (name or "auto").strip().lower()
    n = cuda_count()
    if name == "auto":
        return "cuda:0" if n > 0 else "cpu"
    if name == "cpu":
        return "cpu"
    if name == "cuda" or name.startswith("cuda:"):
        if n == 0:
            raise FieldError("device", name, f"no CUDA device is available here (use {ref('device')} cpu or auto)")
        if name == "cuda":
            return "cuda:0"
        idx = name.split(":", 1)[1]
        if not idx.isdigit():
            raise FieldError("device", name, "expected cuda:N with N a device number")
        if int(idx) >= n:
            raise FieldError("device", name, f"only {n} CUDA device(s) here (cuda:0..cuda:{n - 1})")
        return f"cuda:{int(idx)}"
    raise FieldError("device", f"{name!r}", "unknown device (use auto, cpu, cuda or cuda:N)")


def device_description(device: str) -> dict[str, str | int | None]:
    """Name and memory of a Warp device, for run records."""
    import warp as wp

    d = wp.get_device(device)
    info: dict[str, str | int | None] = {"device": device, "name": d.name}
    if d.is_cuda:
        info["total_memory_bytes"] = int(d.total_memory)
        info["arch"] = int(d.arch)
    return info


def usable_cpu_count() -> int:
    """CPUs this process may run on: its affinity mask on Linux, else ``os.cpu_count()`` (>= 1)."""
    process_cpu_count = getattr(os, "process_cpu_count", None)  # Python >= 3.13, every platform
    if process_cpu_count is not None:
        return max(1, process_cpu_count() or 1)
    affinity = getattr(os, "sched_getaffinity", None)  # Linux
    if affinity is not None:
        return max(1, len(affinity(0)))
    return max(1, os.cpu_count() or 1)


def available_host_memory() -> int:
    """Host memory available to a new allocation now, bytes: psutil's ``available`` (on Linux
    ``MemAvailable``: free pages plus the page cache and buffers the kernel can reclaim; the
    equivalent figure on macOS and Windows), not the free pages alone."""
    import psutil

    return int(psutil.virtual_memory().available)
