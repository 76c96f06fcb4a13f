"""wbwarp imports and runs without the Linux-only calls (macOS, Windows): their fallbacks."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from wbwarp import device
from wbwarp.params import ModelOptions


def test_cpu_count_without_sched_getaffinity(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    monkeypatch.delattr(os, "process_cpu_count", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 3)
    assert device.usable_cpu_count() == 3
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert device.usable_cpu_count() == 1


def test_cpu_count_uses_the_affinity_mask_where_present(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delattr(os, "process_cpu_count", raising=False)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 2}, raising=False)
    assert device.usable_cpu_count() == 2


def test_spectrum_planner_without_sched_getaffinity(monkeypatch: pytest.MonkeyPatch) -> None:
    from wbwarp.metrics.spectra import SpectrumPlanner, amplitude_spectrum

    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    monkeypatch.delattr(os, "process_cpu_count", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    planner = SpectrumPlanner()
    assert planner.threads == 2
    z = np.random.default_rng(3).normal(size=64)
    np.testing.assert_allclose(amplitude_spectrum(z, 1.0, planner=planner), np.abs(np.fft.fft(z)) / 1000.0, atol=1e-12)


@pytest.mark.skipif(not Path("/proc/meminfo").is_file(), reason="Linux: compares with /proc/meminfo")
def test_available_memory_is_memavailable_not_the_free_pages() -> None:
    """The host check reads what a new allocation can get (MemAvailable), not MemFree."""
    def meminfo() -> dict[str, int]:
        rows = (line.split() for line in Path("/proc/meminfo").read_text().splitlines())
        return {r[0].rstrip(":"): int(r[1]) * 1024 for r in rows if len(r) >= 2}

    before = meminfo()
    got = device.available_host_memory()
    after = meminfo()
    lo, hi = sorted((before["MemAvailable"], after["MemAvailable"]))
    assert lo - 64 * 2**20 <= got <= hi + 64 * 2**20  # other processes move it a little meanwhile
    assert before["MemAvailable"] >= before["MemFree"]


def test_memory_check_refuses_what_the_fallback_says_cannot_fit(monkeypatch: pytest.MonkeyPatch) -> None:
    from wbwarp.errors import InputError
    from wbwarp.simulation import check_fits, state_bytes

    need = state_bytes((1, 64, 64), "float64", "nearest")
    monkeypatch.setattr("wbwarp.simulation.available_host_memory", lambda: need - 1)
    with pytest.raises(InputError, match="GiB on cpu"):
        check_fits((1, 64, 64), ModelOptions(), "cpu")
    monkeypatch.setattr("wbwarp.simulation.available_host_memory", lambda: need)
    check_fits((1, 64, 64), ModelOptions(), "cpu")
