"""Reading and resampling measured profiles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbwarp.cli.flags import flag
from wbwarp.errors import InputError
from wbwarp.profiles import (
    MeasuredProfile,
    load_profile,
    read_profile,
    resample_profile,
)

SPEEDS = ["0.52ms", "0.78ms", "1.03ms", "1.29ms", "1.55ms", "2.08ms", "2.61ms", "3.15ms"]


def _write(tmp_path: Path, text: str, name: str = "p.txt", newline: str = "\n") -> Path:
    path = tmp_path / name
    path.write_bytes(text.replace("\n", newline).encode())
    return path


def _error(path: Path) -> str:
    with pytest.raises(InputError) as info:
        read_profile(path)
    message = str(info.value)
    assert "\n" not in message
    return message


# --- parsing ---------------------------------------------------------------------


@pytest.mark.parametrize("sep", ["\t", ",", " ", "   ", ", ", " \t "])
def test_each_separator(tmp_path: Path, sep: str) -> None:
    path = _write(tmp_path, f"x{sep}z\n0.001{sep}-0.5\n0.002{sep}1.25\n0.004{sep}2e-1\n")
    p = read_profile(path)
    assert isinstance(p, MeasuredProfile)
    assert p.path == path
    np.testing.assert_array_equal(p.x_m, [0.001, 0.002, 0.004])
    np.testing.assert_array_equal(p.z_mm, [-0.5, 1.25, 0.2])
    assert p.x_m.dtype == np.float64 and p.z_mm.dtype == np.float64


def test_header_is_optional(tmp_path: Path) -> None:
    with_header = read_profile(_write(tmp_path, "x\tzg centrado\n0.0\t1.0\n0.5\t2.0\n", "a.txt"))
    without = read_profile(_write(tmp_path, "0.0\t1.0\n0.5\t2.0\n", "b.txt"))
    np.testing.assert_array_equal(with_header.x_m, without.x_m)
    np.testing.assert_array_equal(with_header.z_mm, without.z_mm)
    assert without.x_m.size == 2  # the numeric first line is data, not a header


def test_windows_line_endings_and_trailing_blank_lines(tmp_path: Path) -> None:
    path = _write(tmp_path, "x\tz\n0.0\t1.0\n0.001\t2.0\n\n  \n\n", newline="\r\n")
    p = read_profile(path)
    np.testing.assert_array_equal(p.z_mm, [1.0, 2.0])


def test_span_mm(tmp_path: Path) -> None:
    p = read_profile(_write(tmp_path, "0.25\t0\n1.5\t0\n4.0\t0\n"))
    assert p.span_mm == pytest.approx(3750.0)


# --- read errors -----------------------------------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.txt"
    assert _error(path) == f"{path}: no such file"


def test_directory(tmp_path: Path) -> None:
    message = _error(tmp_path)
    assert message.startswith(f"{tmp_path}: ") and "directory" in message


@pytest.mark.parametrize("text", ["", "\n\n", "  \r\n"])
def test_empty_file(tmp_path: Path, text: str) -> None:
    path = _write(tmp_path, text)
    assert _error(path) == f"{path}: file is empty"


def test_wrong_column_count_names_line(tmp_path: Path) -> None:
    lines = ["x\tz"] + [f"0.{i:03d}\t1.0" for i in range(1, 16)] + ["0.5\t1.0\t3.0"]
    path = _write(tmp_path, "\n".join(lines) + "\n")
    assert _error(path) == (
        f"{path}:17: expected 2 numbers (x in m, height in mm), got '0.5\\t1.0\\t3.0'"
    )


def test_single_column_names_line(tmp_path: Path) -> None:
    path = _write(tmp_path, "x\tz\n0.0\t1.0\n0.1\n0.2\t1.0\n")
    assert _error(path).startswith(f"{path}:3: expected 2 numbers")


def test_non_numeric_value_names_line(tmp_path: Path) -> None:
    lines = ["x\tz"] + [f"0.{i:03d}\t1.0" for i in range(1, 16)] + ["abc 1.0"]
    path = _write(tmp_path, "\n".join(lines) + "\n")
    assert _error(path) == (
        f"{path}:17: expected 2 numbers (x in m, height in mm), got 'abc 1.0'"
    )


def test_non_numeric_value_without_header(tmp_path: Path) -> None:
    path = _write(tmp_path, "0.0\t1.0\n0.1\t1.0\n0.2\tx\n")
    assert _error(path).startswith(f"{path}:3: expected 2 numbers")


def test_blank_line_in_the_middle_names_line(tmp_path: Path) -> None:
    path = _write(tmp_path, "x\tz\n0.0\t1.0\n\n0.2\t1.0\n")
    assert _error(path).startswith(f"{path}:3: expected 2 numbers")


def test_windows_line_endings_keep_line_numbers(tmp_path: Path) -> None:
    path = _write(tmp_path, "x\tz\n0.0\t1.0\n0.1\t1.0\n0.2\toops\n", newline="\r\n")
    assert _error(path).startswith(f"{path}:4: ")


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "NaN"])
@pytest.mark.parametrize("column", [0, 1])
def test_non_finite_names_line(tmp_path: Path, bad: str, column: int) -> None:
    row = [bad, "1.0"] if column == 0 else ["0.3", bad]
    path = _write(tmp_path, "x\tz\n0.0\t1.0\n0.1\t1.0\n0.2\t1.0\n" + "\t".join(row) + "\n")
    message = _error(path)
    assert message.startswith(f"{path}:5: ") and "not finite" in message


@pytest.mark.parametrize("text,count", [("x\tz\n", 0), ("x\tz\n0.0\t1.0\n", 1), ("0.0\t1.0\n", 1)])
def test_fewer_than_two_points(tmp_path: Path, text: str, count: int) -> None:
    path = _write(tmp_path, text)
    assert _error(path) == f"{path}: need at least 2 data points, got {count}"


@pytest.mark.parametrize("header", [True, False])
@pytest.mark.parametrize("bad_x", ["0.15", "0.2"])  # going back, and a repeated x
def test_x_not_increasing_names_line(tmp_path: Path, header: bool, bad_x: str) -> None:
    text = "0.0\t1.0\n0.1\t1.0\n0.2\t1.0\n" + f"{bad_x}\t1.0\n0.3\t1.0\n"
    path = _write(tmp_path, ("x\tz\n" if header else "") + text)
    message = _error(path)
    line = 5 if header else 4
    assert message == f"{path}:{line}: x must increase strictly, got {bad_x} m after 0.2 m"


# --- resampling ------------------------------------------------------------------


def _profile(x_m: list[float], z_mm: list[float]) -> MeasuredProfile:
    return MeasuredProfile(Path("synthetic.txt"), np.array(x_m), np.array(z_mm))


def test_resample_matches_hand_computation() -> None:
    # x starts at 0.5 m; heights mean (1 + 3 + 2 + 6) / 4 = 3
    p = _profile([0.5, 0.5015, 0.503, 0.504], [1.0, 3.0, 2.0, 6.0])
    z = resample_profile(p, nx=5, dx_mm=1.0)
    # x (mm from start) = 0, 1.5, 3, 4 ; z - mean = -2, 0, -1, 3
    expected = [-2.0, -2.0 + 2.0 * (1 / 1.5), 0.0 + (-1.0) * (0.5 / 1.5), -1.0, 3.0]
    np.testing.assert_allclose(z, expected, rtol=0, atol=1e-12)
    assert z.shape == (5,) and z.dtype == np.float64


def test_resample_with_other_cell_size() -> None:
    p = _profile([0.0, 0.002, 0.004], [0.0, 4.0, 2.0])  # mean 2
    z = resample_profile(p, nx=3, dx_mm=1.5)
    # x = 0, 1.5, 3.0 mm on segments (0,-2)-(2,2)-(4,0)
    np.testing.assert_allclose(z, [-2.0, 1.0, 1.0], rtol=0, atol=1e-12)


def test_resample_exact_fit_is_accepted() -> None:
    p = _profile([0.0, 0.004], [0.0, 4.0])
    np.testing.assert_allclose(resample_profile(p, nx=5), [-2, -1, 0, 1, 2], atol=1e-12)


def test_resample_refuses_short_profile_with_suggested_nx() -> None:
    p = _profile(np.linspace(0.001, 4.460, 4460), np.zeros(4460))  # covers 4459.0 mm, a sample per mm
    with pytest.raises(InputError) as info:
        resample_profile(p, nx=5000)
    assert info.value.message(flag) == (
        "synthetic.txt: profile covers 4459.0 mm but a grid of nx=5000 cells of 1 mm "
        "needs 4999.0 mm; use --nx 4460 or less"
    )
    assert str(info.value).endswith("; use nx 4460 or less")
    assert resample_profile(p, nx=4460).shape == (4460,)  # the suggestion fits
    with pytest.raises(InputError):
        resample_profile(p, nx=4461)


def test_resample_refusal_suggestion_with_other_cell_size() -> None:
    p = _profile([0.0, 0.010], [0.0, 1.0])  # 10 mm: cells of 3 mm fit 4 points (0..9 mm)
    with pytest.raises(InputError, match=r"of 3 mm needs 12\.0 mm; use nx 4 or less$"):
        resample_profile(p, nx=5, dx_mm=3.0)


@pytest.mark.parametrize("nx", [0, -3])
def test_resample_rejects_bad_nx(nx: int) -> None:
    with pytest.raises(InputError, match=r"^nx "):
        resample_profile(_profile([0.0, 1.0], [0.0, 1.0]), nx=nx)


@pytest.mark.parametrize("dx", [0.0, -1.0, float("nan"), float("inf")])
def test_resample_rejects_bad_dx(dx: float) -> None:
    with pytest.raises(InputError, match=r"^dx_mm "):
        resample_profile(_profile([0.0, 1.0], [0.0, 1.0]), nx=10, dx_mm=dx)


def test_load_profile_reads_and_resamples(tmp_path: Path) -> None:
    path = _write(tmp_path, "x\tz\n0.010\t0.0\n0.012\t2.0\n0.014\t4.0\n")
    np.testing.assert_allclose(load_profile(path, nx=5), [-2, -1, 0, 1, 2], atol=1e-12)


# --- the lab files ---------------------------------------------------------------


def test_real_lab_file(lab_dir: Path) -> None:
    path = lab_dir / "2.08ms" / "lap05.txt"
    p = read_profile(path)
    assert p.x_m.size > 4000 and 4450 < p.span_mm < 4470
    z = load_profile(path, nx=4450)
    assert z.shape == (4450,) and z.dtype == np.float64
    assert np.all(np.isfinite(z))
    # the thesis recipe, written out: mean removed, x in mm from 0, linear interpolation
    x_mm = p.x_m * 1000 - p.x_m.min() * 1000
    expected = np.interp(np.arange(4450), x_mm, p.z_mm - p.z_mm.mean())
    np.testing.assert_array_equal(z, expected)
    assert 0.01 < np.std(z) < 10  # heights are millimetres, not metres or microns


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("lap", ["lap05.txt", "lap80.txt"])
def test_all_speeds_resample_at_4450(lab_dir: Path, speed: str, lap: str) -> None:
    z = load_profile(lab_dir / speed / lap, nx=4450)
    assert z.shape == (4450,)
    assert np.all(np.isfinite(z))
