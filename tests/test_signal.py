"""Tests of engine.signal: decimation, Welch PSD, band metrics and spectrum comparison."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.errors import InputError
from engine.signal import (
    acceleration_psd,
    band_peak_db,
    band_rms,
    compare_spectra,
    resample_to,
    soft_peak_db,
    welch_density,
)

FS_IN = 10_000.0  # a typical solver output rate [Hz]


def _tone(amplitude: float, f0: float, duration: float = 5.0, fs: float = FS_IN, phase=0.3):
    t = np.arange(round(duration * fs)) / fs
    return amplitude * np.sin(2 * np.pi * f0 * t + phase)


# ---------------------------------------------------------------------------- sine, white


@settings(max_examples=15, deadline=None)
@given(f0=st.floats(110.0, 240.0), amplitude=st.floats(0.01, 100.0))
def test_sine_gives_band_rms_and_peak(f0, amplitude):
    spec = acceleration_psd(_tone(amplitude, f0), FS_IN)
    # Parseval: a sine of amplitude A has RMS A/sqrt(2); the Hann lobe is +-2 bins wide.
    assert band_rms(spec, (100.0, 250.0)) == pytest.approx(amplitude / np.sqrt(2), rel=0.01)
    level, peak_hz = band_peak_db(spec, (100.0, 250.0))
    assert abs(peak_hz - f0) <= spec.resolution_hz / 2 + 1e-9
    # Hann, density scaling: peak = A^2/2 / (1.5 df) times scalloping (0 to -1.42 dB)
    expect = 10 * np.log10(amplitude**2 / 2 / (1.5 * spec.resolution_hz))
    assert expect - 1.5 <= level <= expect + 0.01


def test_white_noise_level_parseval():
    # One-sided PSD of white noise of variance s^2 sampled at fs is 2 s^2/fs.
    rng = np.random.default_rng(11)
    sigma = 2.5
    x = sigma * rng.standard_normal(round(40 * FS_IN))
    spec = acceleration_psd(x, FS_IN)
    m = (spec.f >= 10) & (spec.f <= 690)
    # statistical spread of this mean over seeds is about 0.6 % (measured over 5 seeds)
    assert np.mean(spec.psd[m]) == pytest.approx(2 * sigma**2 / FS_IN, rel=0.03)
    # and the 0-700 Hz band holds 700/5000 of the variance
    assert band_rms(spec, (0.0, 700.0)) ** 2 == pytest.approx(sigma**2 * 700 / 5000, rel=0.03)


def test_white_noise_scatter_matches_the_averages():
    # Per-bin scatter in dB ~ 4.34/sqrt(K_eff) (module docstring).
    x = np.random.default_rng(4).standard_normal(5 * 2000)
    spec = acceleration_psd(x, 2000.0)
    assert spec.n_averages == 17  # 4.5 s after the discard, 0.5 s segments, 50 %
    assert 0.9 * spec.n_averages < spec.equivalent_averages < spec.n_averages
    spread = np.std(spec.psd_db[(spec.f > 20) & (spec.f < 680)])
    assert spread == pytest.approx(spec.scatter_db_per_bin, rel=0.15)


def test_spectrum_records_its_settings():
    spec = acceleration_psd(np.zeros(round(5 * FS_IN)) + 1.0, FS_IN, segment_s=0.25)
    assert spec.resolution_hz == 4.0 and spec.nperseg == 500 and spec.noverlap == 250
    assert spec.f[0] == 0.0 and spec.f[-1] == 700.0
    assert spec.record_s == pytest.approx(4.5)
    assert spec.window == "hann" and spec.fs_analysis == 2000.0
    assert band_peak_db(spec)[0] < -250.0  # a constant leaves no edge transient


# ---------------------------------------------------------------------------- decimation


@settings(max_examples=20, deadline=None)
@given(f_alias=st.floats(1310.0, 4900.0))
def test_decimation_does_not_alias_into_the_band(f_alias):
    # A tone that folds into 0-700 Hz at fs_analysis = 2 kHz is attenuated by > 60 dB.
    fold = abs(f_alias - 2000.0 * round(f_alias / 2000.0))
    if fold > 690.0:
        return
    a = 1.0
    spec = acceleration_psd(_tone(a, f_alias), FS_IN)
    ratio_db = 20 * np.log10(band_rms(spec, (0.0, 700.0)) / (a / np.sqrt(2)))
    assert ratio_db < -60.0


def test_naive_decimation_would_alias():
    # Control for the test above: dropping samples puts the 1850 Hz tone at 150 Hz.
    x = _tone(1.0, 1850.0)
    spec_naive = acceleration_psd(x[::5], 2000.0)
    spec = acceleration_psd(x, FS_IN)
    assert band_peak_db(spec_naive)[1] == pytest.approx(150.0, abs=1.0)
    assert band_peak_db(spec_naive)[0] - band_peak_db(spec)[0] > 60.0


def test_pass_band_is_flat():
    for f0 in (50.0, 400.0, 690.0):
        spec = acceleration_psd(_tone(1.0, f0), FS_IN)
        lo, hi = max(0.0, f0 - 20), min(700.0, f0 + 20)
        assert band_rms(spec, (lo, hi)) == pytest.approx(1 / np.sqrt(2), rel=2e-3)


def test_resample_to_rules():
    x = _tone(1.0, 100.0, duration=1.0)
    y = resample_to(x, FS_IN, 2000.0)
    assert y.size == 2000
    t = np.arange(2000) / 2000.0
    assert np.max(np.abs(y[200:-200] - np.sin(2 * np.pi * 100 * t[200:-200] + 0.3))) < 1e-3
    same = resample_to(x, FS_IN, FS_IN)
    assert np.array_equal(same, x) and same is not x
    assert resample_to(x, FS_IN, 3000.0).size == 3000  # rational 3/10
    with pytest.raises(InputError, match="fs_out"):
        resample_to(x, 2000.0, FS_IN)
    with pytest.raises(InputError, match="fs_out/fs_in"):
        resample_to(x, FS_IN, 10_000.0 / np.pi)
    with pytest.raises(InputError, match="f_pass_hz"):
        resample_to(x, FS_IN, 2000.0, f_pass_hz=1000.0)


# ---------------------------------------------------------------------------- band metrics


@pytest.fixture(scope="module")
def noisy_spectrum():
    rng = np.random.default_rng(2)
    x = rng.standard_normal(round(5 * FS_IN)) + _tone(5.0, 180.0)
    return acceleration_psd(x, FS_IN)


@settings(max_examples=30, deadline=None)
@given(split=st.floats(100.3, 249.7))
def test_band_rms_splits_conserve_power(noisy_spectrum, split):
    whole = band_rms(noisy_spectrum, (100.0, 250.0)) ** 2
    parts = (
        band_rms(noisy_spectrum, (100.0, split)) ** 2
        + band_rms(noisy_spectrum, (split, 250.0)) ** 2
    )
    assert parts == pytest.approx(whole, rel=1e-12)


def test_soft_peak_bounds_and_convergence(noisy_spectrum):
    hard, _ = band_peak_db(noisy_spectrum)
    n = int(np.sum((noisy_spectrum.f >= 100) & (noisy_spectrum.f <= 250)))
    for s in (3.0, 1.0, 0.3):
        soft = soft_peak_db(noisy_spectrum, sharpness_db=s)
        assert hard <= soft <= hard + s * np.log(n)
    assert soft_peak_db(noisy_spectrum, sharpness_db=1e-3) == pytest.approx(hard, abs=1e-2)
    assert soft_peak_db(noisy_spectrum, sharpness_db=3.0) > hard + 0.1  # really smooth


def test_compare_spectra():
    f = np.linspace(0, 700, 351)
    a = 1e-2 / (1 + ((f - 180) / 20) ** 2) + 1e-4
    res = compare_spectra(f, a, a, [(100, 250)])[0]
    assert res.correlation == pytest.approx(1.0) and res.max_abs_dev_db == 0.0
    b = a * 10 ** (-0.3)  # 3 dB lower
    ra, rb = compare_spectra(f, a, b, [(100, 250), (300, 700)])
    assert ra.mean_dev_db == pytest.approx(3.0) and ra.max_abs_dev_db == pytest.approx(3.0)
    assert ra.correlation == pytest.approx(1.0) and ra.n_bins == 76
    assert rb.band_hz == (300.0, 700.0)
    noisy = a * np.exp(np.random.default_rng(0).normal(0, 0.5, f.size))
    rn = compare_spectra(f, a, noisy, [(100, 250)])[0]
    assert 0.5 < rn.correlation < 0.99 and rn.rms_dev_db > 1.0


# ---------------------------------------------------------------------------- validation

_X = np.random.default_rng(0).standard_normal(round(3 * FS_IN))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"segment_s": 5.0}, "segment_s"),
        ({"segment_s": 0.0}, "segment_s"),
        ({"overlap": 1.0}, "overlap"),
        ({"overlap": -0.1}, "overlap"),
        ({"fs_analysis": 1000.0}, "fs_analysis"),
        ({"fs_analysis": 20_000.0}, "fs_analysis"),
        ({"discard_s": 3.5}, "discard_s"),
        ({"discard_s": -1.0}, "discard_s"),
        ({"window": "nonsense"}, "window"),
        ({"f_max": 0.0}, "f_max"),
    ],
)
def test_bad_psd_settings_name_the_field(kwargs, field):
    with pytest.raises(InputError, match=re.escape(field)):
        acceleration_psd(_X, FS_IN, **kwargs)


@pytest.mark.parametrize(
    "band",
    [(300.0, 200.0), (600.0, 800.0), (-10.0, 100.0), (100.1, 100.2), ("a", "b"), (100.0,)],
)
def test_bad_band_names_the_field(noisy_spectrum, band):
    for fn in (band_peak_db, band_rms, soft_peak_db):
        with pytest.raises(InputError, match="band_hz"):
            fn(noisy_spectrum, band)


def test_bad_signal_and_comparison_inputs(noisy_spectrum):
    with pytest.raises(InputError, match="acc"):
        acceleration_psd(np.array([1.0, np.nan, 2.0]), FS_IN)
    with pytest.raises(InputError, match="sharpness_db"):
        soft_peak_db(noisy_spectrum, sharpness_db=0.0)
    f = np.linspace(0, 700, 351)
    a = np.ones_like(f)
    with pytest.raises(InputError, match="psd_b"):
        compare_spectra(f, a, a[:-1], [(100, 250)])
    with pytest.raises(InputError, match=re.escape("bands[1]")):
        compare_spectra(f, a, a, [(100, 250), (650, 900)])
    with pytest.raises(InputError, match="psd_a"):
        compare_spectra(f, 0 * a, a, [(100, 250)])


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(64, 3000),
    nperseg=st.integers(8, 64),
    overlap=st.floats(0.0, 0.9),
    window=st.sampled_from(["hann", "hamming", "boxcar", "blackman"]),
    seed=st.integers(0, 2**31),
)
def test_welch_density_is_scipys_welch(n, nperseg, overlap, window, seed):
    """The vectorized Welch estimate equals scipy.signal.welch (density, one-sided,
    constant detrend) to rounding, odd and even segments, any overlap."""
    from scipy import signal as sps

    y = np.random.default_rng(seed).normal(size=n) + 3.0
    win = sps.get_window(window, nperseg)
    noverlap = min(round(overlap * nperseg), nperseg - 1)
    f, p = welch_density(y, win, 2000.0, noverlap)
    f_s, p_s = sps.welch(y, fs=2000.0, window=win, nperseg=nperseg, noverlap=noverlap,
                         scaling="density")  # fmt: skip
    np.testing.assert_allclose(f, f_s, rtol=1e-14)
    np.testing.assert_allclose(p, p_s, rtol=1e-10, atol=1e-14 * np.max(p_s))


@settings(max_examples=30, deadline=None)
@given(
    n=st.integers(50, 20_000),
    down=st.sampled_from([2, 4, 5, 8]),
    f_pass_frac=st.floats(0.1, 0.45),
    att=st.floats(20.0, 120.0),
    seed=st.integers(0, 2**31),
)
def test_decimation_is_scipys_resample_poly(n, down, f_pass_frac, att, seed):
    """The numpy decimation (no scipy.signal import) gives what the scipy pipeline gives:
    kaiserord + firwin + resample_poly(padtype="line"), to rounding; a ramp with noise,
    so the line extension at the ends matters."""
    from scipy import signal as sps

    x = np.cumsum(np.random.default_rng(seed).normal(size=n)) + 0.3 * np.arange(n)
    fs_in = 10_000.0
    fs_out = fs_in / down
    f_pass = f_pass_frac * fs_out
    f_stop = fs_out - f_pass
    numtaps, beta = sps.kaiserord(att, (f_stop - f_pass) / (fs_in / 2))
    h = sps.firwin(numtaps | 1, (f_pass + f_stop) / 2, window=("kaiser", beta), fs=fs_in)
    want = sps.resample_poly(x, 1, down, window=h, padtype="line")
    got = resample_to(x, fs_in, fs_out, f_pass_hz=f_pass, attenuation_db=att)
    assert got.shape == want.shape
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.max(np.abs(want)))


@pytest.mark.parametrize("n", [8, 9, 1000, 1001])
def test_default_window_is_scipys_hann(n):
    from scipy import signal as sps

    from engine.signal import _window

    np.testing.assert_allclose(_window("hann", n), sps.get_window("hann", n), atol=1e-15)
