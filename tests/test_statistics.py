"""Summary statistics and the synthetic likelihood's pieces, against numpy / scipy references."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, filtfilt
from scipy.stats import multivariate_normal

from wbwarp.errors import InputError
from wbwarp.fit.synthetic_likelihood import (
    FlatPrior,
    Moments,
    ensemble_checks,
    ledoit_wolf,
)
from wbwarp.cli.flags import flag
from wbwarp.cli.syntax import parse_statistics
from wbwarp.metrics.amplitude import crest_to_trough
from wbwarp.metrics.statistics import (
    STATISTICS,
    SummaryStatistics,
    octave_bands,
    periodic_crest_to_trough,
    periodic_lowpass,
)


def _ripples(rng: np.random.Generator, rows: int, nx: int) -> np.ndarray:
    """Random ripple-like profiles (rows, nx) mm: a few random sines plus roughness."""
    x = np.arange(nx)
    z = rng.normal(0.0, 0.2, (rows, nx))
    for _ in range(4):
        k = rng.integers(1, 40, rows)[:, None]
        z += rng.uniform(0.5, 4.0, (rows, 1)) * np.sin(2 * np.pi * k * x / nx + rng.uniform(0, 6.3, (rows, 1)))
    return z


@pytest.mark.parametrize("nx", [512, 1000, 4450])
def test_every_statistic_is_invariant_to_a_circular_shift(nx: int) -> None:
    rng = np.random.default_rng(nx)
    z = _ripples(rng, 6, nx)
    stats = SummaryStatistics()
    s = stats(z)
    assert s.shape == (6, stats.size(nx)) and np.all(np.isfinite(s))
    for shift in rng.integers(1, nx, 4):
        np.testing.assert_allclose(stats(np.roll(z, int(shift), axis=-1)), s, rtol=1e-9, atol=1e-9)


def test_the_thesis_amplitude_is_not_shift_invariant_the_periodic_one_is() -> None:
    """The reason for the periodic version: the thesis's open-ended filter and peak search see the seam."""
    z = _ripples(np.random.default_rng(3), 1, 1000)[0]
    shifted = np.roll(z, 333)
    assert abs(crest_to_trough(z) - crest_to_trough(shifted)) > 1e-3
    assert periodic_crest_to_trough(z) == pytest.approx(float(periodic_crest_to_trough(shifted)), rel=1e-12)


def test_band_power_dominant_wavelength_and_rms_of_a_sine() -> None:
    nx, k, amp = 512, 10, 3.0
    z = amp * np.sin(2 * np.pi * k * np.arange(nx) / nx + 0.4)
    stats = SummaryStatistics()
    labels = stats.labels(nx)
    s = dict(zip(labels, stats(z)))
    assert labels[:4] == ["log_power_512-256mm", "log_power_256-128mm", "log_power_128-64mm", "log_power_64-32mm"]
    assert s["log_power_64-32mm"] == pytest.approx(np.log(amp ** 2 / 2), rel=1e-12)   # bins 8..15 hold k = 10
    assert all(s[n] < -50 for n in labels[:3])
    assert s["log_dominant_wavelength"] == pytest.approx(np.log(nx / k), rel=1e-12)
    assert s["log_rms"] == pytest.approx(np.log(amp / np.sqrt(2)), rel=1e-12)


def test_dominant_wavelength_is_the_power_weighted_peak_bin() -> None:
    nx = 512
    x = np.arange(nx)
    z = 2.0 * np.cos(2 * np.pi * 12 * x / nx) + 1.0 * np.cos(2 * np.pi * 13 * x / nx)
    value = SummaryStatistics(("dominant_wavelength",))(z)[0]
    assert value == pytest.approx(np.log(nx / ((12 * 4 + 13 * 1) / 5)), rel=1e-12)


def test_band_powers_add_up_to_the_variance() -> None:
    """Parseval: with bands down to the grid, the bands hold the whole variance (odd nx: no Nyquist bin)."""
    z = _ripples(np.random.default_rng(5), 3, 1023)
    stats = SummaryStatistics(("band_power",), shortest_band_mm=0.5)
    assert octave_bands(1023, 1.0, 0.5)[-1][1] == 512
    np.testing.assert_allclose(np.exp(stats(z)).sum(axis=-1), z.var(axis=-1), rtol=1e-12)


def test_octave_bands_of_the_two_tracks() -> None:
    assert octave_bands(512) == [(1, 2), (2, 4), (4, 8), (8, 16)]
    assert len(octave_bands(4450)) == 7 and SummaryStatistics().size(4450) == 10


def test_periodic_lowpass_is_filtfilt_away_from_the_ends() -> None:
    """On a periodic signal tiled three times, filtfilt's middle copy is the periodic filter's output."""
    z = _ripples(np.random.default_rng(7), 1, 600)[0] + np.random.default_rng(8).normal(0, 1.0, 600)
    b, a = butter(5, 2.0 / 5.0, btype="low")
    reference = filtfilt(b, a, np.tile(z, 3))[600:1200]
    np.testing.assert_allclose(periodic_lowpass(z), reference, atol=1e-9)


def test_the_periodic_amplitude_of_a_sine_is_twice_its_amplitude() -> None:
    z = 2.5 * np.sin(2 * np.pi * 4 * np.arange(1000) / 1000 + 1.1)
    assert periodic_crest_to_trough(z) == pytest.approx(5.0, rel=1e-3)
    assert periodic_crest_to_trough(z) == pytest.approx(crest_to_trough(z), rel=1e-3)


def test_parse_statistics() -> None:
    assert parse_statistics("rms,band_power") == ("band_power", "rms")
    assert parse_statistics(",".join(STATISTICS)) == STATISTICS
    for bad in ("", "rms,rms", "wavelet"):
        with pytest.raises(InputError, match="^statistics") as info:
            parse_statistics(bad)
        assert info.value.message(flag).startswith(f"--statistics {bad}: ")


def _ledoit_wolf_reference(y: np.ndarray) -> float:
    """Ledoit & Wolf (2004), Lemma 3.2-3.4, with the per-sample outer products written out."""
    k, d = y.shape
    s = sum(np.outer(v, v) for v in y) / k
    m = np.trace(s) / d
    delta = np.linalg.norm(s - m * np.eye(d), "fro") ** 2 / d
    beta = sum(np.linalg.norm(np.outer(v, v) - s, "fro") ** 2 for v in y) / (k ** 2 * d)
    return min(beta, delta) / delta


def test_ledoit_wolf_matches_the_reference_on_random_samples() -> None:
    rng = np.random.default_rng(11)
    for k, d in ((8, 7), (16, 11), (64, 4)):
        y = rng.normal(size=(5, k, d)) @ rng.normal(size=(d, d))
        y -= y.mean(axis=1, keepdims=True)
        np.testing.assert_allclose(ledoit_wolf(y), [_ledoit_wolf_reference(v) for v in y], rtol=1e-10)


def test_shrinkage_falls_with_more_replicas() -> None:
    rng = np.random.default_rng(12)
    cov = np.array([[1.0, 0.8, 0.0], [0.8, 1.0, 0.3], [0.0, 0.3, 1.0]])
    few = Moments.of(rng.multivariate_normal(np.zeros(3), cov, size=(20, 8))).shrinkage.mean()
    many = Moments.of(rng.multivariate_normal(np.zeros(3), cov, size=(20, 2000))).shrinkage.mean()
    assert many < 0.05 < few


def test_log_density_is_scipys_multivariate_normal() -> None:
    rng = np.random.default_rng(13)
    sims = rng.normal(size=(4, 16, 5)) * [1.0, 10.0, 0.1, 3.0, 1.0] + [0, 5, 1, 0, -2]
    s = rng.normal(size=5)
    m = Moments.of(sims)
    expected = [multivariate_normal(m.mean[i], m.cov[i]).logpdf(s) for i in range(4)]
    np.testing.assert_allclose(m.log_density(s), expected, rtol=1e-10)
    raw = Moments.of(sims, shrink=False)
    np.testing.assert_allclose(raw.cov, [np.cov(v, rowvar=False) for v in sims], rtol=1e-10)


def test_flat_prior() -> None:
    prior = FlatPrior(("L0", "b"), np.array([10.0, 1.0]), np.array([100.0, 10.0]))
    lp = prior.log_prob(np.array([[50.0, 5.0], [5.0, 5.0], [50.0, 10.5], [np.nan, 5.0]]))
    assert lp[0] == pytest.approx(-np.log(90 * 9)) and np.all(np.isneginf(lp[1:]))


def test_ensemble_checks_on_normal_and_skewed_samples() -> None:
    rng = np.random.default_rng(14)
    labels = [f"s{j}" for j in range(4)]
    normal = ensemble_checks(rng.normal(size=(256, 4)), np.zeros(8), labels, 32)
    assert normal["near_normal"] and normal["well_conditioned"]
    assert normal["mahalanobis"]["mean_d2"] == pytest.approx(4 * 255 / 256)   # sum of d2 is (n - 1) d exactly
    skewed = ensemble_checks(rng.exponential(size=(256, 4)), np.zeros(8), labels, 32)
    assert not skewed["near_normal"]
    flat = ensemble_checks(np.ones((256, 4)), np.zeros(8), labels, 32)
    assert not flat["near_normal"] and "does not vary" in flat["note"]
