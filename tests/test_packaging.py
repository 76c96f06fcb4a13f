"""pyproject.toml says what is true here: its floors are installed, its Python floor meets
every dependency's, the heavy viewer packages are an extra, and a command that needs a
missing extra says so in one line before its work."""

from __future__ import annotations

import importlib.metadata
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet
from packaging.version import Version

from wbwarp.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _requirements() -> list[Requirement]:
    extras = PROJECT["optional-dependencies"]
    reqs = [Requirement(r) for r in PROJECT["dependencies"]]
    reqs += [Requirement(r) for name, rs in extras.items() for r in rs if not r.startswith("wbwarp")]
    return reqs


@pytest.mark.parametrize("req", _requirements(), ids=str)
def test_each_requirement_is_met_by_the_tested_install(req: Requirement) -> None:
    """Every floor (core and extras) is what the suite runs with: installed and within the range."""
    installed = Version(importlib.metadata.version(req.name))
    assert req.specifier.contains(installed, prereleases=True), f"{req}: {installed} is installed"


def test_the_python_floor_meets_every_dependency() -> None:
    floor = Version(PROJECT["requires-python"].removeprefix(">="))
    assert SpecifierSet(PROJECT["requires-python"]).contains(f"{sys.version_info.major}.{sys.version_info.minor}")
    for req in _requirements():
        needs = importlib.metadata.metadata(req.name).get("Requires-Python")
        if needs:
            assert SpecifierSet(needs).contains(floor), f"{req.name} needs Python {needs}, pyproject says {floor}+"


def test_viewer_packages_are_an_extra() -> None:
    core = {Requirement(r).name for r in PROJECT["dependencies"]}
    assert not core & {"rerun-sdk", "matplotlib", "dask", "distributed", "zarr", "xarray"}
    assert {Requirement(r).name for r in PROJECT["optional-dependencies"]["viz"]} == {"rerun-sdk", "matplotlib"}


@pytest.mark.parametrize(("argv", "module", "extra"), [
    (["sweep", "--nx", "64", "--ny", "1", "--steps", "2", "--vary", "L0=1:2:2", "--quiet"], "matplotlib", "viz"),
    (["simulate", "--nx", "64", "--ny", "1", "--steps", "2", "--quiet", "--rrd", "r.rrd"], "rerun", "viz"),
    (["posterior", "--nx", "64", "--steps", "2", "--quiet"], "corner", "posterior"),
    (["posterior", "--nx", "64", "--steps", "2", "--quiet"], "h5netcdf", "posterior"),  # writes the chain
])
def test_a_missing_extra_is_one_line_before_the_work(argv: list[str], module: str, extra: str, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(sys.modules, module, None)  # what an install without the extra imports
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"needs {module}, which is not installed" in err and f"wbwarp[{extra}]" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_headless_worker_needs_no_viz_extra(tmp_path: Path) -> None:
    """What a Dask worker imports and runs (a sweep chunk) works with matplotlib and rerun absent."""
    import subprocess

    code = ("import sys\nsys.modules['matplotlib'] = None\nsys.modules['rerun'] = None\n"
            "from wbwarp.cli.main import main\n"
            "from wbwarp.cli.main import build_parser\nfrom wbwarp.cli.sweep import _setup\n"
            "from wbwarp.studies import tasks\nfrom wbwarp.studies.sweep import chunks\n"
            "args = build_parser().parse_args(['sweep', '--nx', '64', '--ny', '1', '--steps', '3', "
            "'--vary', 'L0=1:3:2', '--device', 'cpu'])\n"
            "setup = _setup(args)[0]\n"
            "rows, seconds = tasks.sweep_chunk(setup, 'study', next(iter(chunks(setup.grid.members(), 0, 2))))\n"
            "print(len(rows))")
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == ["2"]
