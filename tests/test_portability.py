"""wbwarp imports and runs without the Linux-only calls (macOS, Windows): their fallbacks."""

from __future__ import annotations

import os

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


def test_memory_without_avphys_pages_falls_back_to_physical_size(monkeypatch: pytest.MonkeyPatch) -> None:
    names = {k: v for k, v in os.sysconf_names.items() if k != "SC_AVPHYS_PAGES"}
    monkeypatch.setattr(os, "sysconf_names", names)
    real = os.sysconf

    def sysconf(name: str) -> int:
        if name == "SC_AVPHYS_PAGES":
            raise ValueError("unrecognized configuration name")  # as on macOS
        return real(name)

    monkeypatch.setattr(os, "sysconf", sysconf)
    assert device.available_host_memory() == real("SC_PHYS_PAGES") * real("SC_PAGE_SIZE")


def test_memory_without_sysconf_is_unknown_and_the_check_is_skipped(monkeypatch: pytest.MonkeyPatch) -> None:
    from wbwarp.simulation import check_fits

    monkeypatch.delattr(os, "sysconf", raising=False)
    monkeypatch.setattr(os, "sysconf_names", {})
    assert device.available_host_memory() is None  # no ctypes.windll here either
    check_fits((1, 4, 8), ModelOptions(), "cpu")


def test_memory_check_refuses_what_the_fallback_says_cannot_fit(monkeypatch: pytest.MonkeyPatch) -> None:
    from wbwarp.errors import InputError
    from wbwarp.simulation import check_fits, state_bytes

    need = state_bytes((1, 64, 64), "float64", "nearest")
    monkeypatch.setattr("wbwarp.simulation.available_host_memory", lambda: need - 1)
    with pytest.raises(InputError, match="GiB on cpu"):
        check_fits((1, 64, 64), ModelOptions(), "cpu")
    monkeypatch.setattr("wbwarp.simulation.available_host_memory", lambda: need)
    check_fits((1, 64, 64), ModelOptions(), "cpu")
