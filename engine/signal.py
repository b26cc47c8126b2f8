"""Signal analysis of the piston-rod acceleration: resampling, Welch PSD, band metrics.

Pipeline (:func:`acceleration_psd`): the integrator's samples at ``fs_in`` are
decimated to ``fs_analysis`` with a Kaiser-window FIR (:func:`resample_to`), the first
``discard_s`` (start transient, command fade-in) is dropped, and Welch's method
(:func:`welch_density`, the estimate of ``scipy.signal.welch``) gives the one-sided
PSD [(m/s^2)^2/Hz], returned for 0..``f_max``. The vibration level is
:func:`band_peak_db` (the highest PSD bin inside the band, dB re 1 (m/s^2)^2/Hz);
:func:`band_rms` integrates the PSD over the band.

Sampling rule. Samples must come from the solver's dense output at ``fs_in >=
fs_analysis``: anything above ``fs_in/2`` in the continuous solution has already aliased
when it was sampled, and no later filter can undo that (the load-cell mode sits in the
kHz range, so sample at >= 10 kHz). :func:`resample_to` therefore refuses to up-sample.

Choosing the defaults (resolution against averages). With Welch averaging of ``K``
segments, the estimate of one PSD bin is chi-square with about ``2 K_eff`` degrees of
freedom, so its standard deviation in dB is about ``10/ln(10) / sqrt(K_eff) = 4.34 /
sqrt(K_eff)`` dB (delta method). For a Hann window at 50 % overlap Welch (1967) gives
``K_eff ~ K / 1.06``; :class:`Spectrum` reports both ``n_averages`` and
``equivalent_averages`` computed from the actual window. The band peak is a maximum
over correlated bins of one record and is also biased upward by the noise; the
seed-to-seed scatter must be measured on the model (at >= 5 seeds), the numbers below
only set the scale. Resolution ``df = 1/segment_s`` has to resolve the mode that makes
the peak: a mode at 150 Hz with damping ratio 0.05 is 15 Hz wide (half power), a Hann
window smears over about ``1.5 df``. Record of 5, 10 or 20 s, 0.5 s discarded, Hann,
50 % overlap (K and the per-bin scatter from :class:`Spectrum` on white noise):

    segment_s  df     K: 5 / 10 / 20 s   dB per bin: 5 / 10 / 20 s
    0.25 s     4 Hz   35 / 75 / 155      0.75 / 0.52 / 0.36
    0.5 s      2 Hz   17 / 37 / 77       1.08 / 0.73 / 0.51
    1.0 s      1 Hz    8 / 18 / 38       1.57 / 1.05 / 0.72

Bias of the peak of that 15 Hz wide mode from the Hann smearing: -0.34, -0.10, -0.03 dB
at 0.25, 0.5, 1 s (plus up to -0.3, -0.08, -0.02 dB when no bin lands on the peak).

Default: ``segment_s = 0.5`` (2 Hz, peak bias ~0.1-0.2 dB), ``overlap = 0.5``,
``discard_s = 0.5`` (the default pink-noise fade-in), ``fs_analysis = 2000`` Hz
(0-700 Hz alias-free with a 700-1300 Hz FIR transition band). The paper reports a
measurement uncertainty of 1.5 dB in 100-250 Hz and a 4 dB effect; a per-bin scatter
near 1 dB on a 5 s record is why the record length is to be fixed after measuring the
seed-to-seed scatter on the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from numpy.typing import ArrayLike, NDArray

from engine.errors import InputError

__all__ = [
    "BandComparison",
    "Spectrum",
    "acceleration_psd",
    "band_peak_db",
    "band_rms",
    "compare_spectra",
    "resample_to",
    "soft_peak_db",
    "welch_density",
]

DB_PER_NEPER_POWER = 10.0 / np.log(10.0)  # 4.343 dB: std of 10 log10(P) per unit rel. std


# ---------------------------------------------------------------------------- helpers


def _number(name: str, value: object, *, low: float, high: float = np.inf, rule: str) -> float:
    try:
        val = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number {rule}, got {value!r}") from None
    ok = np.isfinite(val) and low <= val <= high
    if not ok:
        raise InputError(f"{name} must be {rule}, got {value!r}")
    return val


def _signal_1d(name: str, x: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1 or arr.size < 2:
        raise InputError(f"{name} must be a 1-D array with >= 2 samples, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contains NaN or inf")
    return arr


def _band(band_hz: object, f_lo: float, f_hi: float, name: str = "band_hz") -> tuple[float, float]:
    try:
        lo, hi = (float(b) for b in band_hz)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise InputError(f"{name} must be two numbers (low, high) in Hz, got {band_hz!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise InputError(f"{name} must have low < high (Hz), got ({lo:g}, {hi:g})")
    if lo < f_lo or hi > f_hi:
        raise InputError(
            f"{name}=({lo:g}, {hi:g}) must lie inside the spectrum's range [{f_lo:g}, {f_hi:g}] Hz"
        )
    return lo, hi


def _bins(f: NDArray[np.float64], lo: float, hi: float, name: str = "band_hz") -> NDArray:
    m = (f >= lo) & (f <= hi)
    if not m.any():
        df = f[1] - f[0] if f.size > 1 else float("nan")
        raise InputError(
            f"{name}=({lo:g}, {hi:g}) contains no frequency bin (resolution {df:g} Hz); "
            "widen the band or use longer segments"
        )
    return m


def _equivalent_averages(win: NDArray[np.float64], step: int, k: int) -> float:
    """Welch (1967): K_eff = K / [1 + 2 sum_j (1 - j/K) rho_j], rho_j from window overlap."""
    n = win.size
    norm = np.sum(win**2) ** 2
    acc = 0.0
    for j in range(1, k):
        lag = j * step
        if lag >= n:
            break
        rho = np.sum(win[: n - lag] * win[lag:]) ** 2 / norm
        acc += (1 - j / k) * rho
    return k / (1 + 2 * acc)


# ---------------------------------------------------------------------------- resampling


def resample_to(
    signal: ArrayLike,
    fs_in: float,
    fs_out: float,
    *,
    f_pass_hz: float | None = None,
    attenuation_db: float = 80.0,
) -> NDArray[np.float64]:
    """Anti-aliased down-sampling by a rational factor (polyphase FIR, Kaiser window).

    The FIR (``scipy.signal.firwin`` + ``kaiserord``, run by ``resample_poly``) passes
    0..``f_pass_hz`` (ripple about 1e-4 at 80 dB) and attenuates by at least
    ``attenuation_db`` everything from ``fs_out - f_pass_hz`` up, i.e. everything that
    would fold into 0..``f_pass_hz``. Output content between ``f_pass_hz`` and
    ``fs_out/2`` may hold partly attenuated aliases: do not analyse it. The ends are
    extended by the line through the first and last samples (``padtype="line"``), so a
    constant or a ramp passes without an edge transient.

    Parameters
    ----------
    signal : array_like, 1-D
        Samples at ``fs_in``.
    fs_in, fs_out : float
        Input and output sample rates [Hz]; ``fs_out <= fs_in`` and ``fs_out/fs_in`` a
        ratio ``up/down`` with denominators <= 1000. Equal rates return a copy.
    f_pass_hz : float, optional
        Alias-free pass band edge [Hz], in (0, fs_out/2); default ``0.4 * fs_out``.
    attenuation_db : float
        Stop-band attenuation [dB], in [20, 200].

    Returns
    -------
    ndarray
        ``round(len(signal) * fs_out / fs_in)`` samples at ``fs_out`` (no delay).

    Raises
    ------
    InputError
        ``fs_out > fs_in`` (refused: up-sampling cannot undo aliasing that happened
        when the solution was sampled; sample the solver's dense output faster instead),
        a non-rational ratio, or settings out of range.
    """
    x = _signal_1d("signal", signal)
    fs_in = _number("fs_in", fs_in, low=np.finfo(float).tiny, rule="> 0 Hz")
    fs_out = _number("fs_out", fs_out, low=np.finfo(float).tiny, rule="> 0 Hz")
    if fs_out > fs_in:
        raise InputError(
            f"fs_out={fs_out:g} Hz must be <= fs_in={fs_in:g} Hz: up-sampling is refused "
            "(it cannot undo aliasing); sample the solver output at >= fs_out"
        )
    if fs_out == fs_in:
        return x.copy()
    ratio = Fraction(fs_out / fs_in).limit_denominator(1000)
    up, down = ratio.numerator, ratio.denominator
    if abs(fs_in * up / down - fs_out) > 1e-9 * fs_out:
        raise InputError(
            f"fs_out/fs_in = {fs_out:g}/{fs_in:g} must be a ratio up/down with down <= 1000"
        )
    if f_pass_hz is None:
        f_pass_hz = 0.4 * fs_out
    f_pass = _number(
        "f_pass_hz", f_pass_hz, low=0.0, high=fs_out / 2, rule=f"in (0, {fs_out / 2:g}) Hz"
    )
    if not 0 < f_pass < fs_out / 2:
        raise InputError(f"f_pass_hz must be in (0, {fs_out / 2:g}) Hz, got {f_pass_hz!r}")
    att = _number("attenuation_db", attenuation_db, low=20.0, high=200.0, rule="in [20, 200] dB")
    fs_up = fs_in * up
    f_stop = fs_out - f_pass
    numtaps, beta = _kaiser_order(att, (f_stop - f_pass) / (fs_up / 2))
    numtaps |= 1  # odd length: symmetric, integer delay that resample_poly removes
    h = _kaiser_lowpass(numtaps, (f_pass + f_stop) / 2, beta, fs_up)
    if up == 1:
        return _decimate_line(x, h, down)
    from scipy import signal as sps  # here, not at import: scipy.signal costs ~0.5 s

    return sps.resample_poly(x, up, down, window=h, padtype="line")


def _kaiser_order(att_db: float, width: float) -> tuple[int, float]:
    """Taps and Kaiser ``beta`` of a low-pass FIR: ``scipy.signal.kaiserord`` (Kaiser's
    formulas; ``width`` relative to Nyquist)."""
    a = abs(att_db)
    if a > 50:
        beta = 0.1102 * (a - 8.7)
    elif a > 21:
        beta = 0.5842 * (a - 21) ** 0.4 + 0.07886 * (a - 21)
    else:
        beta = 0.0
    return int(math.ceil((a - 7.95) / 2.285 / (math.pi * width) + 1)), beta


def _kaiser_lowpass(numtaps: int, cutoff_hz: float, beta: float, fs: float) -> NDArray:
    """Windowed-sinc low-pass with unit gain at 0 Hz: ``scipy.signal.firwin(numtaps,
    cutoff_hz, window=("kaiser", beta), fs=fs)`` (to rounding)."""
    cutoff = cutoff_hz / (0.5 * fs)
    m = np.arange(numtaps) - 0.5 * (numtaps - 1)
    h = cutoff * np.sinc(cutoff * m) * np.kaiser(numtaps, beta)
    return h / np.sum(h)


def _decimate_line(x: NDArray, h: NDArray, down: int) -> NDArray:
    """``scipy.signal.resample_poly(x, 1, down, window=h, padtype="line")`` (to
    rounding): the ends extended along the line through the first and last samples, the
    FIR centred, only the kept outputs computed (one matrix-vector product), without
    importing scipy.signal (0.3-0.8 s of a fresh process)."""
    n_in = x.size
    n_out = n_in // down + bool(n_in % down)
    half_len = (h.size - 1) // 2
    n_pre_pad = down - half_len % down
    n_pre_remove = (half_len + n_pre_pad) // down
    n_post_pad = 0
    while ((n_in - 1) + h.size + n_pre_pad + n_post_pad - 1) // down + 1 < n_out + n_pre_remove:
        n_post_pad += 1
    hp = np.concatenate([np.zeros(n_pre_pad), h, np.zeros(n_post_pad)])
    slope = (x[-1] - x[0]) / (n_in - 1) if n_in > 1 else 0.0
    k = np.arange(1, hp.size)
    xe = np.concatenate([x[0] - slope * k[::-1], x, x[-1] + slope * k])
    rows = np.lib.stride_tricks.sliding_window_view(xe, hp.size)
    return rows[down * np.arange(n_pre_remove, n_pre_remove + n_out)] @ hp[::-1]


# ---------------------------------------------------------------------------- PSD


def _window(name: str, n: int) -> NDArray[np.float64]:
    """The periodic window ``scipy.signal.get_window(name, n)``; the default Hann
    computed here (no scipy.signal import), any other name from scipy."""
    if name == "hann":
        return 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)
    from scipy import signal as sps

    try:
        return sps.get_window(name, n)
    except (ValueError, TypeError) as exc:
        raise InputError(f"window {name!r} is not a scipy.signal window name: {exc}") from None


def welch_density(
    y: NDArray[np.float64], win: NDArray[np.float64], fs: float, noverlap: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One-sided Welch PSD ``(f, psd)`` of ``y`` with window ``win`` (segment length),
    ``noverlap`` samples of overlap, each segment's mean removed: what
    ``scipy.signal.welch(y, fs, window=win, noverlap=noverlap, scaling="density")`` gives
    (to rounding), with every segment transformed in one call (scipy's loop over the
    segments in Python cost 5 ms of a 50 ms simulation)."""
    nperseg = win.size
    step = nperseg - noverlap
    k = 1 + (y.size - nperseg) // step
    segs = np.lib.stride_tricks.sliding_window_view(y, nperseg)[::step][:k]
    spec = np.fft.rfft((segs - segs.mean(axis=1, keepdims=True)) * win, axis=1)
    p = (spec.real**2 + spec.imag**2).mean(axis=0) / (fs * np.sum(win * win))
    last = None if nperseg % 2 else -1  # no twin of the Nyquist bin
    p[1:last] *= 2.0
    return np.fft.rfftfreq(nperseg, 1.0 / fs), p


@dataclass(frozen=True, eq=False)
class Spectrum:
    """One-sided Welch PSD of the acceleration and the settings that made it.

    Attributes
    ----------
    f : ndarray
        Frequencies [Hz], 0..f_max.
    psd : ndarray
        Power spectral density [(m/s^2)^2/Hz].
    fs_analysis : float
        Sample rate of the analysed record [Hz].
    f_max : float
        Upper end of the returned range [Hz].
    window : str
        Welch window.
    segment_s, overlap : float
        Segment length [s] and overlap fraction.
    nperseg, noverlap : int
        The same in samples.
    n_averages : int
        Number of Welch segments K.
    equivalent_averages : float
        Welch's equivalent number of independent averages (accounts for overlap).
    discard_s : float
        Discarded start [s].
    record_s : float
        Length of the analysed record after the discard [s].
    """

    f: NDArray[np.float64]
    psd: NDArray[np.float64]
    fs_analysis: float
    f_max: float
    window: str
    segment_s: float
    overlap: float
    nperseg: int
    noverlap: int
    n_averages: int
    equivalent_averages: float
    discard_s: float
    record_s: float

    @property
    def resolution_hz(self) -> float:
        """Bin spacing ``fs_analysis / nperseg`` [Hz]."""
        return self.fs_analysis / self.nperseg

    @property
    def psd_db(self) -> NDArray[np.float64]:
        """PSD in dB re 1 (m/s^2)^2/Hz (``-inf`` where the PSD is zero)."""
        with np.errstate(divide="ignore"):
            return 10 * np.log10(self.psd)

    @property
    def scatter_db_per_bin(self) -> float:
        """Expected standard deviation of one bin in dB, ``4.34 / sqrt(K_eff)``."""
        return DB_PER_NEPER_POWER / np.sqrt(self.equivalent_averages)


def acceleration_psd(
    acc: ArrayLike,
    fs_in: float,
    *,
    fs_analysis: float = 2000.0,
    segment_s: float = 0.5,
    window: str = "hann",
    overlap: float = 0.5,
    discard_s: float = 0.5,
    f_max: float = 700.0,
) -> Spectrum:
    """Welch PSD of the piston-rod acceleration, alias-free in 0..f_max.

    Parameters
    ----------
    acc : array_like, 1-D
        Acceleration [m/s^2] sampled at ``fs_in`` from t = 0.
    fs_in : float
        Its sample rate [Hz], >= ``fs_analysis``.
    fs_analysis : float
        Analysis sample rate [Hz], > 2 ``f_max`` (decimation by :func:`resample_to`
        with pass band edge ``f_max``).
    segment_s : float
        Welch segment length [s]; resolution ``1/segment_s``; at most the record left
        after the discard.
    window : str
        Any ``scipy.signal.get_window`` name.
    overlap : float
        Segment overlap fraction in [0, 1).
    discard_s : float
        Start of the record dropped before the analysis [s], >= 0.
    f_max : float
        Upper end of the returned spectrum [Hz], > 0.

    Returns
    -------
    Spectrum
    """
    x = _signal_1d("acc", acc)
    fs_in = _number("fs_in", fs_in, low=np.finfo(float).tiny, rule="> 0 Hz")
    f_max = _number("f_max", f_max, low=np.finfo(float).tiny, rule="> 0 Hz")
    fs_analysis = _number("fs_analysis", fs_analysis, low=np.finfo(float).tiny, rule="> 0 Hz")
    if not fs_analysis > 2 * f_max:
        raise InputError(
            f"fs_analysis must be > 2*f_max = {2 * f_max:g} Hz (alias-free 0..f_max), "
            f"got {fs_analysis:g}"
        )
    if fs_analysis > fs_in:
        raise InputError(
            f"fs_analysis={fs_analysis:g} Hz must be <= fs_in={fs_in:g} Hz (sample the "
            "solver output at least at the analysis rate)"
        )
    overlap = _number("overlap", overlap, low=0.0, high=1.0, rule="in [0, 1)")
    if overlap >= 1.0:
        raise InputError(f"overlap must be in [0, 1), got {overlap!r}")
    total_s = x.size / fs_in
    discard_s = _number(
        "discard_s", discard_s, low=0.0, high=total_s, rule=f"in [0, {total_s:g}) s"
    )
    y = resample_to(x, fs_in, fs_analysis, f_pass_hz=f_max)
    y = y[round(discard_s * fs_analysis) :]
    record_s = y.size / fs_analysis
    segment_s = _number(
        "segment_s",
        segment_s,
        low=0.0,
        high=record_s,
        rule=f"in (0, {record_s:g}] s (the record after discard_s)",
    )
    nperseg = round(segment_s * fs_analysis)
    if nperseg < 8:
        raise InputError(
            f"segment_s must be >= {8 / fs_analysis:g} s (8 samples) and <= {record_s:g} s, "
            f"got {segment_s:g}"
        )
    noverlap = min(round(overlap * nperseg), nperseg - 1)
    win = _window(window, nperseg)
    f, p = welch_density(y, win, fs_analysis, noverlap)
    step = nperseg - noverlap
    k = 1 + (y.size - nperseg) // step
    keep = f <= f_max
    return Spectrum(
        f=f[keep],
        psd=p[keep],
        fs_analysis=fs_analysis,
        f_max=f_max,
        window=str(window),
        segment_s=nperseg / fs_analysis,
        overlap=overlap,
        nperseg=nperseg,
        noverlap=noverlap,
        n_averages=int(k),
        equivalent_averages=float(_equivalent_averages(win, step, k)),
        discard_s=discard_s,
        record_s=record_s,
    )


# ---------------------------------------------------------------------------- band metrics


def band_peak_db(
    spectrum: Spectrum, band_hz: tuple[float, float] = (100.0, 250.0)
) -> tuple[float, float]:
    """Vibration level: the highest PSD bin inside the band.

    Parameters
    ----------
    spectrum : Spectrum
    band_hz : (float, float)
        Band [Hz], inclusive, inside 0..``spectrum.f_max``, with at least one bin.

    Returns
    -------
    (level_db, peak_hz) : (float, float)
        ``10 log10(max PSD)`` in dB re 1 (m/s^2)^2/Hz (``-inf`` for an all-zero band)
        and the frequency of that bin [Hz].
    """
    lo, hi = _band(band_hz, 0.0, spectrum.f_max)
    m = _bins(spectrum.f, lo, hi)
    f, p = spectrum.f[m], spectrum.psd[m]
    i = int(np.argmax(p))
    with np.errstate(divide="ignore"):
        return float(10 * np.log10(p[i])), float(f[i])


def band_rms(spectrum: Spectrum, band_hz: tuple[float, float] = (100.0, 250.0)) -> float:
    """RMS acceleration in a band [m/s^2]: ``sqrt(integral of the PSD over the band)``.

    The PSD is taken as piecewise linear between bins: its values at the band edges are
    interpolated linearly and the trapezoid rule runs over ``[lo, bins inside, hi]``, so
    the result is continuous in the band edges and splitting a band conserves power.

    Parameters
    ----------
    spectrum : Spectrum
    band_hz : (float, float)
        Band [Hz], inside 0..``spectrum.f_max``, with at least one bin.

    Returns
    -------
    float
        RMS [m/s^2].
    """
    lo, hi = _band(band_hz, 0.0, spectrum.f_max)
    m = _bins(spectrum.f, lo, hi)
    fe = np.array([lo, hi])
    pe = np.interp(fe, spectrum.f, spectrum.psd)
    f = np.concatenate([[lo], spectrum.f[m], [hi]])
    p = np.concatenate([[pe[0]], spectrum.psd[m], [pe[1]]])
    return float(np.sqrt(np.trapezoid(p, f)))


def soft_peak_db(
    spectrum: Spectrum,
    band_hz: tuple[float, float] = (100.0, 250.0),
    sharpness_db: float = 1.0,
) -> float:
    """Smooth upper bound of :func:`band_peak_db` for gradient-based optimizers.

    ``s * ln(sum_i exp(L_i / s))`` over the band's bins, with ``L_i`` the PSD in dB and
    ``s = sharpness_db``. It is smooth in every ``L_i`` and bounded by
    ``max L <= soft <= max L + s ln(n_bins)``, so it converges to the hard peak as
    ``s -> 0``; for one dominant peak the excess is about ``s ln(n_near)`` where
    ``n_near`` counts bins within ~``s`` dB of the maximum.

    Parameters
    ----------
    spectrum : Spectrum
    band_hz : (float, float)
        Band [Hz], as for :func:`band_peak_db`.
    sharpness_db : float
        Softness s [dB], > 0.

    Returns
    -------
    float
        Soft peak level [dB re 1 (m/s^2)^2/Hz].
    """
    from scipy.special import logsumexp

    s = _number("sharpness_db", sharpness_db, low=np.finfo(float).tiny, rule="> 0 dB")
    lo, hi = _band(band_hz, 0.0, spectrum.f_max)
    m = _bins(spectrum.f, lo, hi)
    with np.errstate(divide="ignore"):
        level = 10 * np.log10(spectrum.psd[m])
    return float(s * logsumexp(level / s))


# ---------------------------------------------------------------------------- comparison


@dataclass(frozen=True)
class BandComparison:
    """Agreement of two spectra in one band (dB spectra, ``a - b``).

    Attributes
    ----------
    band_hz : (float, float)
        The band [Hz].
    n_bins : int
        Bins compared.
    correlation : float
        Pearson correlation coefficient of the two dB spectra (NaN if one is constant).
    mean_dev_db : float
        Mean of ``L_a - L_b`` [dB] (signed: positive when a is above b).
    max_abs_dev_db : float
        Largest ``|L_a - L_b|`` [dB].
    rms_dev_db : float
        RMS of ``L_a - L_b`` [dB].
    """

    band_hz: tuple[float, float]
    n_bins: int
    correlation: float
    mean_dev_db: float
    max_abs_dev_db: float
    rms_dev_db: float


def compare_spectra(
    f: ArrayLike,
    psd_a: ArrayLike,
    psd_b: ArrayLike,
    bands: list[tuple[float, float]] | tuple[tuple[float, float], ...],
) -> list[BandComparison]:
    """Compare two PSDs on the same grid band by band (e.g. simulation vs measurement).

    Parameters
    ----------
    f : array_like
        Common frequency grid [Hz], strictly increasing.
    psd_a, psd_b : array_like
        PSDs on ``f`` [(m/s^2)^2/Hz], > 0 inside the bands.
    bands : sequence of (float, float)
        Bands [Hz] inside ``[f[0], f[-1]]``, each with at least 2 bins (inclusive).

    Returns
    -------
    list of BandComparison
        One per band, in order.
    """
    f = _signal_1d("f", f)
    a = _signal_1d("psd_a", psd_a)
    b = _signal_1d("psd_b", psd_b)
    if not (a.shape == b.shape == f.shape):
        raise InputError(
            f"f, psd_a and psd_b must have the same length, got {f.size}, {a.size}, {b.size}"
        )
    if np.any(np.diff(f) <= 0):
        raise InputError("f must be strictly increasing")
    if len(bands) == 0:
        raise InputError("bands must hold at least one (low, high) band in Hz")
    out = []
    for j, band in enumerate(bands):
        name = f"bands[{j}]"
        lo, hi = _band(band, float(f[0]), float(f[-1]), name)
        m = _bins(f, lo, hi, name)
        if m.sum() < 2:
            raise InputError(f"{name}=({lo:g}, {hi:g}) must contain at least 2 frequency bins")
        for label, p in (("psd_a", a), ("psd_b", b)):
            if np.any(p[m] <= 0):
                raise InputError(f"{label} must be > 0 inside {name}=({lo:g}, {hi:g}) Hz")
        la, lb = 10 * np.log10(a[m]), 10 * np.log10(b[m])
        d = la - lb
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.corrcoef(la, lb)[0, 1] if la.std() > 0 and lb.std() > 0 else np.nan
        out.append(
            BandComparison(
                band_hz=(lo, hi),
                n_bins=int(m.sum()),
                correlation=float(r),
                mean_dev_db=float(d.mean()),
                max_abs_dev_db=float(np.abs(d).max()),
                rms_dev_db=float(np.sqrt(np.mean(d**2))),
            )
        )
    return out
