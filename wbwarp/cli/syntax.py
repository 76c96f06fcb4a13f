"""The command line's own syntax: ``FILE@LAP``, ``NAME=lo:hi,...``, ``k=v,...`` and name lists.

Each parser turns an option's text into the values the library takes (paths and laps,
dicts, tuples, :class:`~wbwarp.studies.sweep_plan.Axis`) and refuses text it cannot read,
quoting it. What the values must satisfy is checked by the library, once (the bounds
by :func:`wbwarp.fit.space.check_bounds`, an axis by :class:`~wbwarp.studies.sweep_plan.Axis`,
the swarm's coefficients by :func:`wbwarp.defaults.check_coefficients`); its error is
shown here with the text as it was typed (:func:`as_typed`).

Light at import time (the standard library and wbwarp's light modules only), as
:mod:`wbwarp.cli.main` asks of the modules its parser imports.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from ..defaults import PSO, check_coefficients
from ..errors import FieldError, InputError, excerpt
from ..params import PARAM_NAMES, check_names

if TYPE_CHECKING:
    from ..studies.sweep_plan import Axis


@contextlib.contextmanager
def as_typed(text: str) -> Iterator[None]:
    """A :class:`FieldError` raised within shows its value as ``text``, as the option was typed."""
    try:
        yield
    except FieldError as exc:
        raise FieldError(exc.field, text, exc.problem) from None


def parse_name_list(text: str, allowed: tuple[str, ...], option: str, noun: str) -> tuple[str, ...]:
    """``"a,b"`` -> ("a", "b") for the option ``option`` (``--fit``), refusing an empty list,
    unknown names and repeats (:func:`wbwarp.params.check_names`)."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    return check_names(option.removeprefix("--").replace("-", "_"), names, allowed, noun, shown=text)


def parse_names(text: str) -> tuple[str, ...]:
    """``"L0,b"`` -> ("L0", "b"), refusing unknown or repeated names (``--fit``)."""
    return parse_name_list(text, PARAM_NAMES, "--fit", "parameter")


def assignments(text: str, option: str, expected: str) -> Iterator[tuple[str, str, str]]:
    """``"a=1,b=2"`` -> ("a", "1", "a=1"), ("b", "2", "b=2"): each item's name, value text and the item
    itself, for the option ``option``; an item without ``=`` is refused as not ``expected`` (the syntax
    wanted), a name given twice as such."""
    seen: set[str] = set()
    for item in text.split(","):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            raise InputError(f"{option} {excerpt(item)}: expected {expected}")
        if name in seen:
            raise InputError(f"{option} {excerpt(text)}: {name} is given twice")
        seen.add(name)
        yield name, value, item


def parse_bounds(text: str | None) -> dict[str, tuple[float, float]]:
    """``"L0=0:4450,b=0:80"`` -> {"L0": (0, 4450), "b": (0, 80)} (``--bounds``)."""
    from ..fit.space import check_bounds

    out: dict[str, tuple[float, float]] = {}
    for name, rng, item in assignments(text, "--bounds", "NAME=lo:hi") if text else ():
        if ":" not in rng:
            raise InputError(f"--bounds {excerpt(item)}: expected NAME=lo:hi")
        lo_s, hi_s = rng.split(":", 1)
        if name in PARAM_NAMES:
            try:
                lo, hi = float(lo_s), float(hi_s)
            except ValueError:
                raise InputError(f"--bounds {excerpt(item)}: lo and hi must be numbers") from None
        else:
            lo = hi = 0.0
        with as_typed(excerpt(item)):
            out[name] = check_bounds(name, lo, hi)
    return out


def parse_pso_options(text: str | None) -> dict[str, float]:
    """``"c1=0.5,c2=0.3,w=0.9"`` -> dict (``--pso``); missing keys take the thesis's values."""
    opts = dict(PSO.coefficients)
    expected = "c1=, c2= or w= followed by a number"
    for key, value, item in assignments(text, "--pso", expected) if text else ():
        if key not in PSO.coefficients:
            raise InputError(f"--pso {excerpt(item)}: expected {expected}")
        try:
            opts[key] = float(value)
        except ValueError:
            raise InputError(f"--pso {excerpt(item)}: {excerpt(value)} is not a number") from None
        with as_typed(excerpt(item)):
            check_coefficients(opts)
    return opts


def parse_coarse(text: str | None) -> tuple[int, ...] | None:
    """``--coarse 166x21`` -> landscape points per fitted parameter (None without it)."""
    if text is None:
        return None
    try:
        return tuple(int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--coarse {text}: expected counts like 166x21") from None


def parse_target(text: str) -> tuple[Path, int]:
    """``FILE@LAP`` (``--target``) -> the file and the lap after which it was measured."""
    path_s, sep, lap_s = text.rpartition("@")
    if not sep or not path_s:
        raise InputError(f"--target {excerpt(text)}: expected FILE@LAP (e.g. lap80.txt@80)")
    try:
        return Path(path_s), int(lap_s)
    except ValueError:
        raise InputError(f"--target {excerpt(text)}: lap {excerpt(lap_s, quote=True)} is not an integer") from None


def parse_speeds(text: str | None) -> list[str] | None:
    """``--speeds 0.78,2.08`` as a list of names (``None``: every speed of the folder)."""
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise InputError(f"--speeds {excerpt(text, quote=True)}: names no speed (give e.g. 1.03,2.08)")
    return names


def parse_axis(text: str, option: str) -> Axis:
    """``"L0=100:4400:64"`` -> Axis of ``count`` values from lo to hi (``--vary``, and ``--x``/``--y`` of
    ``wbwarp landscape``: NAME=lo:hi:count), its error naming ``option``."""
    from ..studies.sweep_plan import Axis

    name, sep, spec = text.partition("=")
    fields = spec.split(":")
    if not sep or len(fields) != 3:
        raise InputError(f"{option} {excerpt(text)}: expected NAME=lo:hi:count (e.g. L0=100:4400:64)")
    try:
        lo, hi = float(fields[0]), float(fields[1])
    except ValueError:
        raise InputError(f"{option} {excerpt(text)}: lo and hi must be numbers") from None
    try:
        count = int(fields[2])
    except ValueError:
        raise InputError(f"{option} {excerpt(text)}: count {excerpt(fields[2], quote=True)} is not an integer") from None
    return Axis(name.strip(), lo, hi, count, field=option.removeprefix("--"), text=excerpt(text))


def parse_initials(text: str) -> tuple[str, ...]:
    """``"measured,flat,random"`` -> names (``--vary-initial``)."""
    from ..studies.sweep_plan import INITIALS

    return parse_name_list(text, INITIALS, "--vary-initial", "surface")


def parse_statistics(text: str) -> tuple[str, ...]:
    """``"band_power,rms"`` -> ("band_power", "rms") in :data:`~wbwarp.defaults.STATISTICS` order (``--statistics``)."""
    from ..metrics.statistics import check_statistics

    with as_typed(text):
        return check_statistics(tuple(n.strip() for n in text.split(",") if n.strip()))


def parse_band(text: str | None) -> tuple[float, float] | None:
    """``"0.5:2"`` -> (0.5, 2.0), a wavelength band in mm (``--band``; None without one)."""
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in text.split(":"))
    except ValueError:
        raise InputError(f"--band {text}: expected LO:HI in mm") from None
    if not (0 < lo < hi):
        raise InputError(f"--band {text}: need 0 < LO < HI (mm)")
    return lo, hi


def parse_point(text: str, names: tuple[str, ...]) -> dict[str, float]:
    """``"L0=40,b=5"`` -> {"L0": 40.0, "b": 5.0}, a value for each of ``names`` (``--start``)."""
    out: dict[str, float] = {}
    expected = f"NAME=value,... with names among {', '.join(PARAM_NAMES)}"
    for name, value, item in assignments(text, "--start", expected):
        if name not in PARAM_NAMES:
            raise InputError(f"--start {excerpt(item)}: expected {expected}")
        try:
            out[name] = float(value)
        except ValueError:
            raise InputError(f"--start {excerpt(item)}: {excerpt(value, quote=True)} is not a number") from None
    missing = [n for n in names if n not in out]
    if missing:
        raise InputError(f"--start {excerpt(text)}: give a value for every sampled parameter ({', '.join(missing)} missing)")
    return out
