"""Fitting objectives against straightforward numpy implementations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbwarp.errors import InputError
from wbwarp.metrics import objectives
from wbwarp.metrics.objectives import MultiTargetObjective, Target, default_band
from wbwarp.profiles import load_profile

NX = 4450


def cost_of(name: str, measured: np.ndarray, simulated: np.ndarray, dx_mm: float = 1.0,
            band: object = None) -> np.ndarray:
    """One target's cost per simulated row, through the library's :class:`MultiTargetObjective`."""
    objective = MultiTargetObjective([Target(measured, 1)], name, dx_mm, band)  # type: ignore[arg-type]
    return objective.cost({1: simulated})


def direct(measured: np.ndarray, simulated: np.ndarray, dx_mm: float = 1.0) -> np.ndarray:
    return cost_of("direct", measured, simulated, dx_mm)


def weighted(measured: np.ndarray, simulated: np.ndarray, dx_mm: float = 1.0) -> np.ndarray:
    return cost_of("weighted", measured, simulated, dx_mm)


def band(measured: np.ndarray, simulated: np.ndarray, dx_mm: float = 1.0, *, band: object = None) -> np.ndarray:
    return cost_of("band", measured, simulated, dx_mm, band)


def logpsd(measured: np.ndarray, simulated: np.ndarray, dx_mm: float = 1.0, *, band: object = None) -> np.ndarray:
    return cost_of("logpsd", measured, simulated, dx_mm, band)


OBJECTIVES = {"direct": direct, "weighted": weighted, "band": band, "logpsd": logpsd}


# --- reference implementations, one profile at a time, as the thesis wrote them ---


def ref_spectrum(z: np.ndarray, dx_mm: float = 1.0) -> np.ndarray:
    return np.abs(np.fft.fft(z)) * (dx_mm / 1000)


def ref_direct(meas: np.ndarray, sim: np.ndarray, dx_mm: float = 1.0) -> float:
    diff = ref_spectrum(meas, dx_mm) - ref_spectrum(sim - np.mean(sim), dx_mm)
    return float(np.sum(diff ** 2))


def ref_weighted(meas: np.ndarray, sim: np.ndarray, dx_mm: float = 1.0) -> float:
    fft_exp = ref_spectrum(meas, dx_mm)
    peak_index = np.argmax(fft_exp)
    margin = int(0.1 * len(fft_exp))
    start_index = max(0, peak_index - margin)
    end_index = min(len(fft_exp), peak_index + margin)
    diff = fft_exp - ref_spectrum(sim - np.mean(sim), dx_mm)
    diff[start_index:end_index] *= 2
    return float(np.sum(diff ** 2))


def ref_band_bins(nx: int, dx_mm: float, lo: float, hi: float) -> list[int]:
    return [k for k in range(1, nx // 2 + 1) if lo <= nx * dx_mm / k <= hi]


def ref_band(meas: np.ndarray, sim: np.ndarray, dx_mm: float, lo: float, hi: float) -> float:
    bins = ref_band_bins(len(meas), dx_mm, lo, hi)
    a, b = ref_spectrum(meas, dx_mm), ref_spectrum(sim - np.mean(sim), dx_mm)
    return float(np.mean([(a[k] - b[k]) ** 2 for k in bins]))


def ref_logpsd(meas: np.ndarray, sim: np.ndarray, dx_mm: float, lo: float, hi: float) -> float:
    bins = ref_band_bins(len(meas), dx_mm, lo, hi)
    p_meas = ref_spectrum(meas, dx_mm)[bins] ** 2
    p_sim = ref_spectrum(sim - np.mean(sim), dx_mm)[bins] ** 2
    floor = 1e-12 * p_meas.max()
    return float(np.mean((np.log10(p_meas + floor) - np.log10(p_sim + floor)) ** 2))


def ref_default_band(meas: np.ndarray, dx_mm: float) -> tuple[float, float]:
    s = ref_spectrum(meas, dx_mm)
    k = 1 + int(np.argmax(s[1:len(meas) // 2 + 1]))
    peak = len(meas) * dx_mm / k
    return 0.5 * peak, 2.0 * peak


# --- synthetic profiles -------------------------------------------------------------


def _ripples(rng: np.random.Generator, m: int, nx: int = NX) -> np.ndarray:
    """M rippled profiles with random wavelength, amplitude, phase, noise and offset."""
    x = np.arange(nx, dtype=np.float64)
    lam = rng.uniform(200, 700, size=(m, 1))
    amp = rng.uniform(1, 10, size=(m, 1))
    phase = rng.uniform(0, 2 * np.pi, size=(m, 1))
    z = amp * np.sin(2 * np.pi * x / lam + phase) + rng.normal(0, 0.5, size=(m, nx))
    return z + rng.uniform(-20, 20, size=(m, 1))


@pytest.fixture(scope="module")
def case() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(42)
    measured = _ripples(rng, 1)[0]
    measured -= measured.mean()
    measured += 0.05  # prepared profiles keep a small DC term, as the thesis's do
    return measured, _ripples(rng, 7)


def test_registry() -> None:
    """The library registers exactly the objectives the reference implementations here cover."""
    assert sorted(objectives.REGISTRY) == sorted(OBJECTIVES)
    with pytest.raises(InputError, match="unknown objective"):
        objectives.registered("nope")


def test_compared_band_is_the_objectives_window() -> None:
    """``weighted``: the doubled window's wavelengths around the measured peak; ``band``: the default band;
    ``direct``: none."""
    nx, k = 1000, 25
    measured = np.sin(2 * np.pi * k * np.arange(nx) / nx)
    lo, hi = objectives.compared_band("weighted", measured)
    assert (lo, hi) == pytest.approx((nx / (k + 100), nx / 1))  # margin int(0.1 nx) = 100 > k: up to bin 1
    assert objectives.compared_band("band", measured) == pytest.approx((0.5 * nx / k, 2 * nx / k))
    assert objectives.compared_band("direct", measured) is None


def test_direct_matches_reference(case: tuple[np.ndarray, np.ndarray]) -> None:
    meas, sim = case
    ref = [ref_direct(meas, row) for row in sim]
    np.testing.assert_allclose(direct(meas, sim), ref, rtol=1e-11)
    assert direct(meas, sim).shape == (7,)


def test_weighted_matches_reference(case: tuple[np.ndarray, np.ndarray]) -> None:
    meas, sim = case
    ref = [ref_weighted(meas, row) for row in sim]
    np.testing.assert_allclose(weighted(meas, sim), ref, rtol=1e-11)


@pytest.mark.parametrize("dx_mm", [1.0, 0.5])
def test_band_objectives_match_reference(case: tuple[np.ndarray, np.ndarray],
                                         dx_mm: float) -> None:
    meas, sim = case
    lo, hi = 150.0, 900.0
    np.testing.assert_allclose(band(meas, sim, dx_mm, band=(lo, hi)),
                               [ref_band(meas, row, dx_mm, lo, hi) for row in sim], rtol=1e-11)
    np.testing.assert_allclose(logpsd(meas, sim, dx_mm, band=(lo, hi)),
                               [ref_logpsd(meas, row, dx_mm, lo, hi) for row in sim], rtol=1e-9)


def test_default_band_is_an_octave_either_side_of_the_peak(
        case: tuple[np.ndarray, np.ndarray]) -> None:
    meas, sim = case
    lo, hi = ref_default_band(meas, 1.0)
    assert default_band(meas, 1.0) == pytest.approx((lo, hi))
    np.testing.assert_allclose(band(meas, sim), band(meas, sim, band=(lo, hi)), rtol=1e-14)
    np.testing.assert_allclose(logpsd(meas, sim), logpsd(meas, sim, band=(lo, hi)), rtol=1e-14)


@pytest.mark.parametrize("name", sorted(OBJECTIVES))
def test_batch_equals_loop_of_single_rows(case: tuple[np.ndarray, np.ndarray],
                                          name: str) -> None:
    meas, sim = case
    fn = OBJECTIVES[name]
    batch = fn(meas, sim)
    loop = np.concatenate([fn(meas, row[np.newaxis, :]) for row in sim])
    np.testing.assert_allclose(batch, loop, rtol=1e-12)


@pytest.mark.parametrize("name", sorted(OBJECTIVES))
def test_simulated_mean_is_removed_and_phase_ignored(case: tuple[np.ndarray, np.ndarray],
                                                     name: str) -> None:
    meas, sim = case
    fn = OBJECTIVES[name]
    moved = np.roll(sim, 123, axis=1) + 5.0
    np.testing.assert_allclose(fn(meas, moved), fn(meas, sim), rtol=1e-9)


def test_measured_mean_is_not_removed(case: tuple[np.ndarray, np.ndarray]) -> None:
    meas, sim = case
    shifted = meas + 1.0
    dc = NX * 1.0e-3  # the DC bin grows by nx * 1 mm * dx_m
    expected = direct(meas, sim) + (ref_spectrum(meas)[0] + dc) ** 2 - ref_spectrum(meas)[0] ** 2
    np.testing.assert_allclose(direct(shifted, sim), expected, rtol=1e-9)


def test_float32_simulation_is_accepted(case: tuple[np.ndarray, np.ndarray]) -> None:
    meas, sim = case
    np.testing.assert_allclose(direct(meas, sim.astype(np.float32)), direct(meas, sim),
                               rtol=1e-4)


# --- the weighted margin rule --------------------------------------------------------


@pytest.mark.parametrize("nx, k, start, end", [
    (100, 5, 0, 15),      # window clipped at bin 0
    (100, 30, 20, 40),    # interior window, margin int(0.1 * 100) = 10
    (57, 20, 15, 25),     # margin int(5.7) = 5
    (4450, 10, 0, 455),   # the thesis grid: margin 445
])
def test_weighted_doubles_the_window_around_the_first_peak(nx: int, k: int, start: int,
                                                           end: int) -> None:
    x = np.arange(nx)
    meas = np.cos(2 * np.pi * k * x / nx)  # peaks at bins k and nx - k; argmax picks k
    sim = np.zeros((1, nx))
    s = ref_spectrum(meas)
    expected = np.sum(s ** 2) + 3 * np.sum(s[start:end] ** 2)
    assert weighted(meas, sim)[0] == pytest.approx(expected, rel=1e-12)
    assert direct(meas, sim)[0] == pytest.approx(np.sum(s ** 2), rel=1e-12)


def test_weighted_window_clipped_at_the_end() -> None:
    nx = 100
    meas = np.zeros(nx)
    meas[0] = 1.0  # flat spectrum: argmax is bin 0, window [0, 10)
    sim = np.zeros((1, nx))
    assert weighted(meas, sim)[0] == pytest.approx(nx * 1e-6 + 3 * 10 * 1e-6, rel=1e-12)


# --- logpsd properties ----------------------------------------------------------------


def test_logpsd_costs_a_scale_factor_as_its_log(case: tuple[np.ndarray, np.ndarray]) -> None:
    meas, _ = case
    sim = np.stack([meas, 2 * meas, 0.1 * meas])
    np.testing.assert_allclose(logpsd(meas, sim), [0.0, (2 * np.log10(2)) ** 2, 4.0],
                               rtol=1e-6, atol=1e-20)


def test_objectives_prefer_the_right_wavelength() -> None:
    x = np.arange(NX, dtype=np.float64)
    meas = 5 * np.sin(2 * np.pi * x / 445)
    sim = np.stack([5 * np.sin(2 * np.pi * x / lam + 1.0) for lam in (445, 494.4, 371)])
    for name, fn in OBJECTIVES.items():
        costs = fn(meas, sim)
        assert np.argmin(costs) == 0, name


# --- errors ---------------------------------------------------------------------------


def test_unknown_objective_names_the_field(case: tuple[np.ndarray, np.ndarray]) -> None:
    with pytest.raises(InputError, match="^objective: unknown objective 'spectral'"):
        MultiTargetObjective([Target(case[0], 1)], "spectral")


def test_band_binds_only_to_band_objectives(case: tuple[np.ndarray, np.ndarray]) -> None:
    meas, sim = case
    with pytest.raises(InputError, match="^band: only applies"):
        MultiTargetObjective([Target(meas, 1)], "direct", band=(100.0, 1000.0))


@pytest.mark.parametrize("bad", [(500.0, 500.0), (600.0, 100.0), (0.0, 100.0),
                                 (-5.0, 100.0), (1.0, 1.5), (1e5, 1e6), (1.0,), "wide",
                                 (float("nan"), 10.0)])
def test_bad_bands_name_the_field(case: tuple[np.ndarray, np.ndarray], bad: object) -> None:
    meas, sim = case
    for fn in (band, logpsd):
        with pytest.raises(InputError, match="^band: ") as info:
            fn(meas, sim, band=bad)
        assert "\n" not in str(info.value)


def test_shape_mismatch_names_the_argument(case: tuple[np.ndarray, np.ndarray]) -> None:
    meas, sim = case
    with pytest.raises(InputError, match="^simulated: "):
        direct(meas, sim[:, :100])
    with pytest.raises(InputError, match="^measured: "):
        direct(sim, sim)


# --- several targets --------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(OBJECTIVES))
def test_multi_target_is_the_weighted_sum(name: str) -> None:
    rng = np.random.default_rng(7)
    meas = {lap: z - z.mean() for lap, z in zip((20, 40, 80), _ripples(rng, 3))}
    sims = {lap: _ripples(rng, 5) for lap in (20, 40, 80)}
    weights = {20: 0.5, 40: 1.0, 80: 2.0}
    multi = MultiTargetObjective([Target(meas[lap], lap, weights[lap]) for lap in meas], name)

    def reference(lap: int) -> np.ndarray:
        if name in ("direct", "weighted"):
            ref = ref_direct if name == "direct" else ref_weighted
            return np.array([ref(meas[lap], row) for row in sims[lap]])
        lo, hi = ref_default_band(meas[lap], 1.0)
        ref = ref_band if name == "band" else ref_logpsd
        return np.array([ref(meas[lap], row, 1.0, lo, hi) for row in sims[lap]])

    expected = sum(weights[lap] * reference(lap) for lap in meas)
    assert multi.laps == (20, 40, 80)
    # weighted: numpy's FFT may round the peak's mirror bin one ulp higher, moving the window
    # by one bin (see the module docstring of wbwarp.metrics.objectives): about 1e-7 of the cost
    np.testing.assert_allclose(multi.cost(sims), expected, rtol=1e-6 if name == "weighted" else 1e-11)


def test_multi_target_transforms_only_the_simulated_profiles(
        monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(8)
    meas = _ripples(rng, 2)
    multi = MultiTargetObjective([Target(meas[0], 40), Target(meas[1], 80)], "band",
                                 band=(100.0, 1000.0))
    calls: list[tuple[int, ...]] = []
    real = objectives.half_spectrum

    def counting(z: np.ndarray, *args: object, **kwargs: object) -> np.ndarray:
        calls.append(np.shape(z))
        return real(z, *args, **kwargs)

    monkeypatch.setattr(objectives, "half_spectrum", counting)
    multi.cost({40: _ripples(rng, 3), 80: _ripples(rng, 3)})
    assert calls == [(3, NX), (3, NX)]


def test_multi_target_errors() -> None:
    z = np.zeros(NX)
    with pytest.raises(InputError, match="^targets: "):
        MultiTargetObjective([])
    with pytest.raises(InputError, match="^targets: weight"):
        MultiTargetObjective([Target(z, 80, weight=0.0)])
    with pytest.raises(InputError, match="^objective: "):
        MultiTargetObjective([Target(z, 80)], "nope")
    with pytest.raises(InputError, match="^band: "):
        MultiTargetObjective([Target(z, 80)], "direct", band=(1.0, 2.0))
    multi = MultiTargetObjective([Target(z, 80)])
    with pytest.raises(ValueError, match="no profiles for target lap 80"):
        multi.cost({40: np.zeros((1, NX))})


# --- the thesis's data -------------------------------------------------------------------


def test_thesis_costs_on_the_published_profile(lab_dir: Path, seed_ref_dir: Path) -> None:
    """Both thesis costs of the published lap-80 output against the measured lap 80.

    The printed profile (rounded parameters L0 = 4808.85, b = 50.94, 4 decimals) gives
    direct = 174.42, not the log's 139.536 at L0 = 4808.84625969, b = 50.93852038: the
    rounding of L0 and b moves landings, so the log's figure needs the simulator.

    ``weighted`` agrees to 1e-6 only: numpy's FFT makes |X[4441]| exceed |X[9]| by one
    rounding step (1.8e-12), so its argmax picks the negative-frequency twin of the
    peak, whose clipped window holds bin 454 instead of the DC bin. Our spectrum is
    exactly symmetric and picks k = 9; the tie-break is rounding noise of the FFT
    library, not part of the thesis's rule.
    """
    meas = load_profile(lab_dir / "2.08ms" / "lap80.txt", NX, 1.0)
    sim = np.loadtxt(seed_ref_dir / "lap80.txt")[np.newaxis, :]
    assert direct(meas, sim)[0] == pytest.approx(ref_direct(meas, sim[0]), rel=1e-12)
    assert weighted(meas, sim)[0] == pytest.approx(ref_weighted(meas, sim[0]), rel=1e-5)
    assert direct(meas, sim)[0] == pytest.approx(174.42, abs=0.01)
