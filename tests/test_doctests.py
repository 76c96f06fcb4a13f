"""The examples in the public API's docstrings run, as written (real Warp runs on the CPU)."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ("wbwarp.simulation", "wbwarp.fit.problem", "wbwarp.fit.evaluator", "wbwarp.fit.replicas",
           "wbwarp.studies.fitting", "wbwarp.studies.simulate", "wbwarp.studies.inputs")
"""Modules whose docstring examples are part of the documentation."""


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0 and result.attempted > 0, f"{name}: {result}"
