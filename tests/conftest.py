"""Shared fixtures: the lab data beside the project and the device of the kernel tests.

Tests that read the lab data (fixtures ``lab_dir`` / ``seed_ref_dir``) are marked
``slow`` here, as are (by their own decorator) the tests that start subprocesses, so
``pytest -m "not slow"`` is a quick unit run; plain ``pytest`` runs everything.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _data_dir() -> Path:
    env = os.environ.get("WBWARP_DATA")
    return Path(env) if env else ROOT.parent / "shared" / "data"


DATA_DIR = _data_dir()
LAB_DIR = DATA_DIR / "ibagon2023" / "density1740_mass1200"
SEED_REF_DIR = DATA_DIR / "seed_reference" / "2.08ms_L0_4808.85_b_50.94"
LAB_FIXTURES = {"lab_dir", "seed_ref_dir", "data_dir"}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if LAB_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def device() -> str:
    """Device the kernel tests run on: ``WBWARP_TEST_DEVICE=cuda`` runs them on a GPU (default cpu)."""
    return os.environ.get("WBWARP_TEST_DEVICE", "cpu")


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """``../shared/data`` (or ``$WBWARP_DATA``); skips the test when it is absent."""
    if not DATA_DIR.is_dir():
        pytest.skip(f"data not found at {DATA_DIR} (set WBWARP_DATA to ../shared/data)")
    return DATA_DIR


@pytest.fixture(scope="session")
def lab_dir() -> Path:
    """The Ibagon et al. (2023) profiles; skips the test when the data is absent."""
    if not LAB_DIR.is_dir():
        pytest.skip(f"lab data not found at {LAB_DIR} (set WBWARP_DATA to ../shared/data)")
    return LAB_DIR


@pytest.fixture(scope="session")
def seed_ref_dir() -> Path:
    """The thesis code's published output; skips the test when it is absent."""
    if not SEED_REF_DIR.is_dir():
        pytest.skip(f"seed reference not found at {SEED_REF_DIR} (set WBWARP_DATA)")
    return SEED_REF_DIR
