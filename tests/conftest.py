"""Shared fixtures: the lab data beside the project and small helpers."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _data_dir() -> Path:
    env = os.environ.get("WBWARP_DATA")
    return Path(env) if env else ROOT.parent / "shared" / "data"


DATA_DIR = _data_dir()

#: Device the kernel tests run on: ``WBWARP_TEST_DEVICE=cuda`` runs them on a GPU.
DEVICE = os.environ.get("WBWARP_TEST_DEVICE", "cpu")
LAB_DIR = DATA_DIR / "ibagon2023" / "density1740_mass1200"
SEED_REF_DIR = DATA_DIR / "seed_reference" / "2.08ms_L0_4808.85_b_50.94"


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
