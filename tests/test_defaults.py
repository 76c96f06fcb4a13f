"""The one home of defaults and checks: presets, field errors, and the parsers built from them."""

from __future__ import annotations

import pytest

from wbwarp import defaults
from wbwarp.cli import common
from wbwarp.cli.flags import flag
from wbwarp.cli.main import build_parser
from wbwarp.errors import FieldError, InputError
from wbwarp.params import ModelParams


def test_checks_name_the_field() -> None:
    with pytest.raises(FieldError, match=r"^steps -1: must be >= 0$") as info:
        defaults.check_steps(-1)
    assert info.value.field == "steps" and isinstance(info.value, InputError)
    assert info.value.message(flag) == "--steps -1: must be >= 0"
    with pytest.raises(FieldError, match=r"^cut_row 4: must lie in \[0, 3\]"):
        defaults.resolve_cut_row(4, 4)
    assert defaults.resolve_cut_row(None, 5) == 2 and defaults.resolve_cut_row(0, 1) == 0
    for bad, field in (((0, 1, 1.0), "nx"), ((1, 0, 1.0), "ny"), ((1, 1, 0.0), "dx_mm"), ((1, 1, float("nan")), "dx_mm")):
        with pytest.raises(FieldError) as info:
            defaults.check_grid(*bad)
        assert info.value.field == field
    assert flag("dx_mm") == "--dx-mm" and flag("cut_row") == "--cut-row" and flag("D") == "--D"


def test_the_D_range_is_checked_once_for_params_bounds_and_sweeps() -> None:
    from wbwarp.fit.space import ParameterSpace
    from wbwarp.cli.syntax import parse_axis

    with pytest.raises(FieldError, match=r"^D 1\.6: D must stay in \[0, 1\.5\)"):
        ModelParams.broadcast(1, D=1.6)
    with pytest.raises(FieldError, match=r"^bounds D=0:1\.6: D must stay in") as info:
        ParameterSpace.build(("D",), {"D": (0.0, 1.6)}, {"L0": 1.0, "b": 1.0, "Q": 0.2}, 10)
    assert info.value.message(flag).startswith("--bounds D=0:1.6: ")
    with pytest.raises(FieldError, match=r"^vary D=0:1\.5:3: D must stay in"):
        parse_axis("D=0:1.5:3", "--vary")


def test_parsers_take_their_defaults_from_the_presets() -> None:
    parser = build_parser()
    fit = parser.commands["fit"].parse_args([])
    assert (fit.particles, fit.iters, fit.D, fit.Q) == (
        defaults.PSO.particles, defaults.PSO.iters, defaults.THESIS.D, defaults.THESIS.Q)
    # --start-lap is inferred from the --initial file's name; without one it is the thesis's
    profile = parser.commands["fit"].parse_args(["--initial", "lap05.txt"])
    assert fit.start_lap is None and common.inputs(profile).start(0) == (defaults.THESIS.start_lap, "file name lap05.txt")
    assert common.inputs(parser.commands["fit"].parse_args(["--initial", "p.txt"])).start(0)[0] == defaults.THESIS.start_lap
    speeds = parser.commands["speeds"].parse_args(["somewhere"])
    assert (speeds.nx, speeds.ny, speeds.target_lap) == (defaults.THESIS.nx, defaults.THESIS.ny,
                                                         defaults.THESIS_TARGET_LAP)
    helps = " ".join(parser.commands["fit"].format_help().split())
    assert defaults.SYNTHETIC.bounds_text() in helps and defaults.BOUNDS_HELP in helps


def test_one_objective_registry() -> None:
    """Every objective named in defaults has its cost in the registry, a band cost exactly when it uses
    a band, and the registry has no other."""
    from wbwarp.metrics.objectives import REGISTRY, uses_band

    assert tuple(REGISTRY) == defaults.OBJECTIVES
    for name, entry in REGISTRY.items():
        assert entry.info in defaults.OBJECTIVE_INFO and entry.name == name and entry.info.description
        assert (entry.band_cost is not None) == entry.uses_band == uses_band(name)


def test_self_check_verdict() -> None:
    known = {"L0": 40.0, "b": 5.0}
    good = defaults.SYNTHETIC.verdict(known, {"L0": 41.0, "b": 5.7}, ("L0", "b"))
    assert good["passed"] and good["relative_errors"]["L0"] == pytest.approx(0.025)
    bad = defaults.SYNTHETIC.verdict(known, {"L0": 43.0, "b": 5.0}, ("L0", "b"))
    assert not bad["passed"] and bad["tolerance"] == {"L0": 0.05, "b": 0.15}


def _library_defaults() -> dict[str, dict[str, object]]:
    """Per command, the library's default of each field an option of the same name feeds."""
    import dataclasses
    import inspect

    from wbwarp.studies import (fitting, joint, landscape, posterior, posterior_study, simulate, speeds, speeds_study,
                                sweep_study, validate)
    from wbwarp.studies.inputs import RunInputs
    from wbwarp.studies.prediction_defaults import shared_names

    def of(*callables) -> dict[str, object]:
        found: dict[str, object] = {}
        for c in callables:
            if dataclasses.is_dataclass(c):
                found |= {f.name: f.default for f in dataclasses.fields(c) if f.default is not dataclasses.MISSING}
            else:
                found |= {n: p.default for n, p in inspect.signature(c).parameters.items()
                          if p.default is not inspect.Parameter.empty}
        return found

    inputs = of(RunInputs)
    lab = inputs | {f.name: getattr(RunInputs().lab(), f.name) for f in dataclasses.fields(RunInputs)} | {
        "start_lap": RunInputs().start(defaults.THESIS.start_lap)[0]}
    return {"speeds": lab | of(speeds.study_setup) | of(speeds_study.speeds_search), "simulate": inputs | of(simulate.simulate_setup), "score": inputs,
            "fit": inputs | of(fitting.fit_setup), "landscape": inputs | of(landscape.landscape_setup),
            "sweep": inputs | of(sweep_study.sweep_setup),
            "posterior": of(posterior.PosteriorSetup) | of(posterior_study.posterior_setup) | inputs,
            "validate": lab | of(validate.validate_setup),
            "joint": lab | of(joint.joint_setup) | {"shared": shared_names()}}  # shared None: shared_names()


def test_the_command_line_defaults_are_the_library_defaults() -> None:
    """An option left out means what the library's field left out means: the same default (None leaves
    the choice to the library, e.g. the lab's or the demo's L0, or the study's replicas)."""
    from wbwarp.cli.main import build_parser

    parser, library = build_parser(), _library_defaults()
    compared, differ = 0, []
    for command, fields in library.items():
        for action in parser.commands[command]._actions:
            if action.dest not in fields or action.dest in ("fit", "sample", "statistics"):
                continue  # fit/sample/statistics: text a parser reads (L0,b), checked as such below
            if action.dest == "replicas" and fields["replicas"] is None:  # the library's None: the study's K
                from wbwarp.fit.replicas import SEARCH_REPLICAS

                searched = ("fit", "landscape", "speeds", "validate", "joint")
                fields = fields | {"replicas": SEARCH_REPLICAS if command in searched else None}
            compared += 1
            expected = fields[action.dest]
            if isinstance(action.default, str) and isinstance(expected, tuple):  # a list the option types: 10,20,40
                expected = ",".join(map(str, expected))
            if action.default != expected:
                differ.append(f"{command} {action.option_strings[0]}: {action.default!r} vs {expected!r}")
    assert not differ, "\n".join(differ)
    assert compared > 40
    assert parser.commands["fit"].parse_args([]).fit == ",".join(library["fit"]["fit"])
    assert parser.commands["posterior"].parse_args([]).statistics == ",".join(library["posterior"]["statistics"])
