"""Calibration of model parameters to a measurement (least squares on the simulation).

Two fits, one core (:func:`scipy.optimize.least_squares`):

* :func:`calibrate`: the piston-rod acceleration PSD. Residuals are the simulated minus
  the measured PSD in dB (``10 log10``) at every Welch bin inside the band. When the
  measured file holds the tester's displacement it is **replayed** as the command
  (:meth:`engine.measured.Measured.command`), so the model sees the motion the damper
  saw, not fresh pink noise; without it the excitation is the parameters' pink noise of
  the record's length (then only the spectral shape is comparable, and the fit carries
  the excitation's seed-to-seed scatter). A measured PSD file is compared bin by bin
  after setting ``analysis.segment = 1 / df`` so the simulated grid matches its grid.
* :func:`calibrate_force_loop`: the force–displacement loop. Residuals are the simulated
  load-cell force minus the measured force [N] at the measured times after the discard,
  the displacement replayed (the paper refines the gas content chi from measured
  force–displacement curves: the gas lag shows as the loop's shape at the reversals).

Parameters are searched in scaled variables: ``ln(value / start)`` for positive
parameters (chi spans decades; a relative finite-difference step means the same for every
parameter), ``(value - start) / half-range`` otherwise. The method is TRF within the
bounds (``param_bounds`` gives (low, high)); LM when every parameter is unbounded (None).

Confidence intervals (approximate)
----------------------------------
From the Jacobian at the solution: ``cov = s^2 (J^T J)^-1``, ``s^2 = SSR / (m - n)``,
the interval ``estimate +- t(1 - alpha/2, dof) * se`` (mapped back through ``exp`` for
log-scaled parameters, so they are asymmetric). That formula assumes ``m`` independent
residuals. Welch bins are not independent: the window's spectral leakage correlates
neighbouring bins (for the periodic Hann window the PSD estimates of adjacent bins have
correlation |-2/3|^2 = 4/9, two bins apart 1/36), and overlapping segments correlate
the averages (which sets the per-bin scatter, not the bin-to-bin correlation). With
bin correlations ``rho_k`` and a Jacobian that varies slowly over a few bins, the
estimator's covariance is inflated by ``c = 1 + 2 sum_k rho_k`` (1.94 for Hann) and the
number of independent residuals is ``m_eff = m / c``. The uncorrected intervals are
therefore too narrow by ``sqrt(c)``; the reported ``ci_low``/``ci_high`` use the corrected
``se * sqrt(c)`` and ``dof = m_eff - n`` (the uncorrected ``std_error_naive`` is kept).
``rho_k = |W2_k|^2 / W2_0^2`` with ``W2 = DFT(window^2)``.

The estimates' covariance (corrected by ``c`` like the standard errors) is exported on
the scale the intervals are built on (``ln(value)`` for log-scaled parameters, the value
otherwise: ``covariance_scaled``) and in natural units by the delta method
(``covariance``, whose diagonal's square roots are ``std_error``); a calibration so
becomes a noise distribution (normal on its scale, lognormal in natural units for a
log-scaled parameter). For the force loop the
residuals are correlated in time; ``c`` is estimated from their autocorrelation
(``1 + 2 sum rho_k`` up to the first negative lag). The intervals remain approximate:
they hold for the model as given (a model error shows as a large ``s`` and correlated
residuals, not as a wider interval in the right place).

Correlation measures (the paper's Table 7): per band the correlation coefficient of the
measured and simulated dB spectra, the mean and max deviation in dB
(:func:`engine.signal.compare_spectra`), before and after the fit.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from engine.errors import InputError
from engine.measured import Measured, read_measured

__all__ = [
    "DEFAULT_BANDS",
    "CalibrationResult",
    "bin_correlation_factor",
    "calibrate",
    "calibrate_force_loop",
    "calibration_noise",
]

#: bands [Hz] of the correlation table (the calibration band is added when missing)
DEFAULT_BANDS = ((10.0, 100.0), (100.0, 250.0), (250.0, 500.0), (10.0, 700.0))


@dataclass
class CalibrationResult:
    """A calibration: estimates with intervals, fit quality, spectra for the overlay.

    Attributes
    ----------
    kind : str
        ``"psd"`` or ``"force_loop"``.
    estimates, initial : dict
        Parameter path -> value (natural units).
    std_error, std_error_naive : dict
        Standard errors with and without the correlation correction.
    ci : dict
        Path -> (low, high) at ``confidence`` %.
    bounds : dict
        Path -> (low, high) or None.
    method : str
        "trf" or "lm".
    success, message, nfev :
        From least_squares.
    n_residuals, n_effective : int, float
        Residuals used and the equivalent number of independent ones (``m / c``).
    correlation_factor : float
        ``c`` (see the module docstring).
    rms_residual : float
        RMS residual at the solution (dB for the PSD, N for the force loop).
    covariance, covariance_scaled : ndarray
        Covariance of the estimates in :attr:`estimates` order, corrected by ``c``:
        natural units (delta method) and on the interval scale (``ln(value)`` where
        :attr:`log_scaled`, else the value).
    log_scaled : dict
        Path -> whether the parameter was searched (and its interval built) in log.
    correlation, correlation_initial : list of dict
        Per band (PSD fit): band_hz, n_bins, correlation, mean_dev_db, max_abs_dev_db,
        rms_dev_db (simulated minus measured).
    fit_quality : dict
        Force loop: rms_N, correlation, max_abs_N, before and after.
    f, measured, initial_sim, calibrated_sim : ndarray
        The overlay: frequency [Hz] and PSDs [(m/s^2)^2/Hz] (PSD fit) or time [s] and
        forces [N] (force loop).
    params : Params
        The parameter set at the estimates.
    replayed : bool
        Whether the measured displacement drove the simulation.
    note : str
        What the intervals mean.
    """

    kind: str
    estimates: dict[str, float]
    initial: dict[str, float]
    std_error: dict[str, float]
    std_error_naive: dict[str, float]
    ci: dict[str, tuple[float, float]]
    bounds: dict[str, tuple[float, float] | None]
    confidence: float
    method: str
    success: bool
    message: str
    nfev: int
    n_residuals: int
    n_effective: float
    correlation_factor: float
    rms_residual: float
    params: Any
    replayed: bool
    note: str
    f: np.ndarray
    measured: np.ndarray
    initial_sim: np.ndarray
    calibrated_sim: np.ndarray
    correlation: list[dict[str, Any]] = field(default_factory=list)
    correlation_initial: list[dict[str, Any]] = field(default_factory=list)
    fit_quality: dict[str, Any] = field(default_factory=dict)
    covariance: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    covariance_scaled: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    log_scaled: dict[str, bool] = field(default_factory=dict)

    @property
    def correlation_matrix(self) -> np.ndarray:
        """Correlation of the estimates (from :attr:`covariance`)."""
        sd = np.sqrt(np.diag(self.covariance))
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.covariance / np.outer(sd, sd)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no arrays): estimates per path, correlation per band."""
        est = {}
        for p, v in self.estimates.items():
            lo, hi = self.ci[p]
            est[p] = {
                "value": v,
                "ci_low": lo,
                "ci_high": hi,
                "std_error": self.std_error[p],
                "std_error_naive": self.std_error_naive[p],
                "initial": self.initial[p],
                "bounds": list(self.bounds[p]) if self.bounds[p] is not None else None,
            }
        return {
            "kind": self.kind,
            "estimates": est,
            "confidence": self.confidence,
            "method": self.method,
            "success": self.success,
            "message": self.message,
            "nfev": self.nfev,
            "n_residuals": self.n_residuals,
            "n_effective": self.n_effective,
            "correlation_factor": self.correlation_factor,
            "rms_residual": self.rms_residual,
            "replayed": self.replayed,
            "correlation": self.correlation,
            "correlation_initial": self.correlation_initial,
            "fit_quality": self.fit_quality,
            "covariance": {
                "parameters": list(self.estimates),
                "matrix": self.covariance.tolist(),
                "correlation": [[_finite(v) for v in row] for row in self.correlation_matrix],
                "scale": {p: "log" if self.log_scaled[p] else "linear" for p in self.estimates},
                "matrix_scaled": self.covariance_scaled.tolist(),
            },
            "note": self.note,
        }


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


# ---------------------------------------------------------------------------- helpers


def bin_correlation_factor(window: str, nperseg: int) -> float:
    """``c = 1 + 2 sum_k rho_k``: variance inflation from correlated Welch bins.

    ``rho_k = |W2_k|^2 / W2_0^2`` is the correlation of periodogram estimates ``k`` bins
    apart for a Gaussian signal with a PSD smooth over the window's leakage, ``W2`` the
    DFT of the squared window. 1.0 for a rectangular window, 35/18 = 1.944 for the
    periodic Hann window.
    """
    from scipy.signal import get_window

    w = get_window(window, nperseg)
    w2 = np.fft.rfft(w**2)
    rho = np.abs(w2[1:]) ** 2 / np.abs(w2[0]) ** 2
    return float(1 + 2 * np.sum(rho))


def _autocorrelation_factor(r: np.ndarray) -> float:
    """``1 + 2 sum rho_k`` of a residual series, summed up to the first lag with rho <= 0."""
    r = r - r.mean()
    var = float(np.dot(r, r))
    if var <= 0 or r.size < 4:
        return 1.0
    n = r.size
    spec = np.fft.rfft(r, 2 * n)
    acf = np.fft.irfft(np.abs(spec) ** 2)[:n] / var
    neg = np.flatnonzero(acf[1:] <= 0)
    k = int(neg[0]) + 1 if neg.size else n
    return float(max(1.0, 1 + 2 * np.sum(acf[1:k])))


class _Scale:
    """Scaled search variables: log for positive parameters, half-range otherwise."""

    def __init__(self, params, param_bounds, x0):
        from engine.params import parameter_spec, refuse_inactive

        if not param_bounds:
            raise InputError("param_bounds: give at least one parameter path")
        self.paths = list(param_bounds)
        refuse_inactive(params, self.paths, "calibrated parameter")  # before any simulation
        self.bounds: dict[str, tuple[float, float] | None] = {}
        self.start = {}
        self.log = {}
        self.half = {}
        for p in self.paths:
            spec = parameter_spec(p)
            if spec.type not in ("float", "int", float, int) and not isinstance(
                spec.default, float | int
            ):
                raise InputError(f"{p}: only numeric parameters can be calibrated")
            b = param_bounds[p]
            if b is not None:
                try:
                    lo, hi = (float(v) for v in b)
                except (TypeError, ValueError):
                    raise InputError(f"bounds of {p} must be (low, high), got {b!r}") from None
                if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                    raise InputError(f"bounds of {p} must have low < high, got ({lo}, {hi})")
                self.bounds[p] = (lo, hi)
            else:
                self.bounds[p] = None
            v0 = float(x0[p]) if x0 and p in x0 else float(params.get(p))
            if b is not None:
                lo, hi = self.bounds[p]
                if not lo <= v0 <= hi:
                    if x0 and p in x0:
                        raise InputError(f"start {p} = {v0:g} is outside [{lo:g}, {hi:g}]")
                    v0 = min(max(v0, lo), hi)
                inset = 1e-3 * (hi - lo)
                v0 = min(max(v0, lo + inset), hi - inset)  # TRF wants a strictly inside start
            self.start[p] = v0
            lo_ok = b is None or self.bounds[p][0] > 0
            self.log[p] = bool(v0 > 0 and lo_ok)
            self.half[p] = (
                (self.bounds[p][1] - self.bounds[p][0]) / 2
                if b is not None
                else (abs(v0) if v0 != 0 else 1.0)
            )

    def values(self, theta: np.ndarray) -> dict[str, float]:
        out = {}
        for th, p in zip(theta, self.paths, strict=True):
            v0 = self.start[p]
            out[p] = float(v0 * math.exp(th)) if self.log[p] else float(v0 + th * self.half[p])
        return out

    def theta_bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        if all(b is None for b in self.bounds.values()):
            return None
        lo, hi = [], []
        for p in self.paths:
            b = self.bounds[p]
            if b is None:
                lo.append(-np.inf)
                hi.append(np.inf)
            elif self.log[p]:
                lo.append(math.log(b[0] / self.start[p]))
                hi.append(math.log(b[1] / self.start[p]))
            else:
                lo.append((b[0] - self.start[p]) / self.half[p])
                hi.append((b[1] - self.start[p]) / self.half[p])
        return np.array(lo), np.array(hi)

    def interval(self, theta: np.ndarray, se: np.ndarray, q: float):
        est, err, ci = {}, {}, {}
        for th, s, p in zip(theta, se, self.paths, strict=True):
            v0 = self.start[p]
            if self.log[p]:
                v = v0 * math.exp(th)
                est[p], err[p] = v, v * s
                ci[p] = (v * math.exp(-q * s), v * math.exp(q * s))
            else:
                v = v0 + th * self.half[p]
                est[p], err[p] = v, s * self.half[p]
                ci[p] = (v - q * s * self.half[p], v + q * s * self.half[p])
        return est, err, ci

    def covariances(self, theta: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Covariance of the scaled variables -> (natural units, interval scale).

        The interval scale is ``ln(value)`` for a log parameter (``theta`` plus a
        constant, same covariance) and the value otherwise (``half * theta``); the
        natural units take the delta method's ``d value / d theta`` (``value`` or ``half``).
        """
        jac_nat, jac_scaled = [], []
        for th, p in zip(theta, self.paths, strict=True):
            if self.log[p]:
                jac_nat.append(self.start[p] * math.exp(th))
                jac_scaled.append(1.0)
            else:
                jac_nat.append(self.half[p])
                jac_scaled.append(self.half[p])
        dn, ds = np.asarray(jac_nat), np.asarray(jac_scaled)
        return cov * np.outer(dn, dn), cov * np.outer(ds, ds)


def _least_squares(residuals: Callable, scale: _Scale, method, diff_step, max_nfev):
    from scipy.optimize import least_squares

    tb = scale.theta_bounds()
    if method is None:
        method = "trf" if tb is not None else "lm"
    if method not in ("trf", "lm"):
        raise InputError(f"method = {method!r}: expected 'trf' (bounded) or 'lm' (unbounded)")
    if method == "lm" and tb is not None:
        bounded = [p for p, b in scale.bounds.items() if b is not None]
        raise InputError(f"method 'lm' takes no bounds; {bounded} have bounds (use 'trf')")
    if not 0 < diff_step < 0.5:
        raise InputError(f"diff_step = {diff_step!r}: must be in (0, 0.5)")
    theta0 = np.zeros(len(scale.paths))
    upper = tb[1] if tb is not None else np.full(theta0.size, np.inf)
    memo: dict[tuple, np.ndarray] = {}

    def fun(theta: np.ndarray) -> np.ndarray:
        key = tuple(float(v) for v in theta)
        if key not in memo:
            memo.clear() if len(memo) > 64 else None
            memo[key] = np.asarray(residuals(np.asarray(theta, dtype=float)), dtype=float)
        return memo[key]

    def jac(theta: np.ndarray) -> np.ndarray:
        """Forward differences with an absolute step in the scaled variables.

        scipy's relative ``diff_step`` degenerates to ~1e-8 at theta = 0 (the start);
        here the step is ``diff_step`` (backward where it would cross an upper bound).
        """
        r0 = fun(theta)
        cols = []
        for i in range(theta.size):
            h = diff_step if theta[i] + diff_step <= upper[i] else -diff_step
            th = np.array(theta, dtype=float)
            th[i] += h
            cols.append((fun(th) - r0) / h)
        return np.column_stack(cols)

    kw: dict[str, Any] = {"method": method, "jac": jac, "x_scale": 1.0}
    if tb is not None:
        kw["bounds"] = tb
    if max_nfev is not None:
        kw["max_nfev"] = int(max_nfev)
    res = least_squares(fun, theta0, **kw)
    return res, method


def _intervals(res, scale: _Scale, c: float, confidence: float):
    from scipy.stats import t as student

    m, n = res.fun.size, res.x.size
    if m <= n:
        raise InputError(f"{m} residuals for {n} parameters: widen the band or the record")
    ssr = float(np.dot(res.fun, res.fun))
    s2 = ssr / (m - n)
    jtj = res.jac.T @ res.jac
    cov = s2 * np.linalg.pinv(jtj)
    se_naive = np.sqrt(np.clip(np.diag(cov), 0, None))
    se = se_naive * math.sqrt(c)
    dof = max(m / c - n, 1.0)
    q = float(student.ppf(0.5 + confidence / 200.0, dof))
    est, err, ci = scale.interval(res.x, se, q)
    _, err_naive, _ = scale.interval(res.x, se_naive, q)
    cov_c = c * (cov + cov.T) / 2  # the pseudo-inverse is symmetric up to rounding
    return est, err, err_naive, ci, m / c, scale.covariances(res.x, cov_c)


def _result(kind, res, scale, intervals, c, confidence, method, params, replayed, note, **fields):
    """The :class:`CalibrationResult` of a least-squares solution ``res`` (both fits);
    ``intervals`` is what :func:`_intervals` returned for it."""
    est, err, err_naive, ci, m_eff, (cov, cov_scaled) = intervals
    return CalibrationResult(
        kind=kind,
        estimates=est,
        initial=dict(scale.start),
        std_error=err,
        std_error_naive=err_naive,
        ci=ci,
        bounds=dict(scale.bounds),
        confidence=confidence,
        method=method,
        success=bool(res.success),
        message=str(res.message),
        nfev=int(res.nfev),
        n_residuals=int(res.fun.size),
        n_effective=float(m_eff),
        correlation_factor=c,
        rms_residual=float(np.sqrt(np.mean(res.fun**2))),
        params=params.with_values(est),
        replayed=replayed,
        note=note,
        covariance=cov,
        covariance_scaled=cov_scaled,
        log_scaled=dict(scale.log),
        **fields,
    )


def _bands_for(band, bands, f_lo, f_hi):
    out = []
    for b in [tuple(band), *[tuple(x) for x in bands]]:
        b = (float(b[0]), float(b[1]))
        if b not in out and b[0] >= f_lo and b[1] <= f_hi:
            out.append(b)
    return out


def _comparison_rows(f, psd_sim, psd_meas, bands) -> list[dict[str, Any]]:
    from engine.signal import compare_spectra

    rows = []
    for bc in compare_spectra(f, psd_sim, psd_meas, bands):
        rows.append({
            "band_hz": list(bc.band_hz),
            "n_bins": bc.n_bins,
            "correlation": bc.correlation,
            "mean_dev_db": bc.mean_dev_db,
            "max_abs_dev_db": bc.max_abs_dev_db,
            "rms_dev_db": bc.rms_dev_db,
        })  # fmt: skip
    return rows


def _load(measured: Measured | str | Path) -> Measured:
    return measured if isinstance(measured, Measured) else read_measured(measured)


# ---------------------------------------------------------------------------- PSD fit


def calibrate(
    measured: Measured | str | Path,
    params,
    param_bounds: Mapping[str, Sequence[float] | None],
    *,
    band: tuple[float, float] = (100.0, 250.0),
    method: str | None = None,
    seed: int | None = None,
    duration: float | None = None,
    x0: Mapping[str, float] | None = None,
    diff_step: float = 0.03,
    max_nfev: int | None = 60,
    bands: Sequence[tuple[float, float]] = DEFAULT_BANDS,
    confidence: float = 95.0,
    solver: str = "fast",
) -> CalibrationResult:
    """Fit parameters so that the simulated rod-acceleration PSD matches the measured one.

    Parameters
    ----------
    measured : Measured or path
        Time series with acceleration (displacement replayed when present) or a PSD file.
    params : Params
        The model; the calibrated parameters start from their values here (or ``x0``).
    param_bounds : dict
        ``{path: (low, high)}`` (TRF within the bounds) or ``{path: None}`` (unbounded).
    band : (float, float)
        Band [Hz] of the residuals (every Welch bin inside, inclusive).
    method : str, optional
        ``"trf"`` or ``"lm"``; default TRF with bounds, LM without.
    seed, duration : optional
        Pink-noise excitation when the file has no displacement (or is a PSD): seed and
        duration [s] (default: ``excitation``'s, and the record's length for a time
        series).
    x0 : dict, optional
        Start values (default: the values in ``params``).
    diff_step : float
        Forward-difference step of the scaled variables (1e-3: a 0.1 % change of a
        log-scaled parameter; the simulation is deterministic to ~1e-12, and a step this
        size stays clear of the RK4 step's discrete changes).
    max_nfev : int or None
        Simulation budget of least_squares.
    bands : sequence of (low, high)
        Bands [Hz] of the correlation table (the fit band is always included).
    confidence : float
        Confidence level of the intervals [%], in (0, 100).

    Returns
    -------
    CalibrationResult
    """
    from engine.simulate import simulate

    m = _load(measured)
    if not 0 < confidence < 100:
        raise InputError(f"confidence = {confidence!r}: must be in (0, 100) %")
    scale = _Scale(params, param_bounds, x0)
    an = params.analysis
    replayed = False
    analysis_override: dict[str, float] = {}
    if m.kind == "time":
        m.require("acceleration")
        spec = m.spectrum(an)
        f, psd_meas = spec.f, spec.psd
        if m.displacement is not None:
            cmd = m.command()
            replayed = True
            sim_kw: dict[str, Any] = {"command": cmd}
        else:
            sim_kw = {"duration": m.duration_s if duration is None else duration, "seed": seed}
        nperseg = spec.nperseg
        window = spec.window
    else:
        df = m.resolution_hz
        analysis_override = {"segment": 1.0 / df}
        f, psd_meas = m.f, m.psd
        sim_kw = {"duration": duration, "seed": seed}
        nperseg = round(an.fs / df)
        window = an.window
    lo, hi = float(band[0]), float(band[1])
    if not lo < hi:
        raise InputError(f"band = {band!r}: needs low < high (Hz)")
    inband = (f >= lo) & (f <= hi)
    if inband.sum() < len(scale.paths) + 2:
        raise InputError(
            f"band ({lo:g}, {hi:g}) Hz holds {int(inband.sum())} bins of the measurement; "
            f"need >= {len(scale.paths) + 2}"
        )
    if np.any(psd_meas[inband] <= 0):
        raise InputError(f"{m.source}: measured PSD must be > 0 inside the band {band} Hz")
    level_meas = 10 * np.log10(psd_meas[inband])

    def sim_psd(values: Mapping[str, float]) -> np.ndarray:
        p = params.with_values(dict(values))
        res = simulate(p, solver=solver, analysis=analysis_override or None, **sim_kw)
        if not res.ok or res.spectrum is None:
            raise InputError(f"simulation failed at {dict(values)}: {res.message}")
        sf, sp = res.spectrum.f, res.spectrum.psd
        if sf.size == f.size and np.allclose(sf, f, rtol=0, atol=1e-9 * max(f[-1], 1.0)):
            return sp
        return np.interp(f, sf, sp)

    def residuals(theta: np.ndarray) -> np.ndarray:
        sp = sim_psd(scale.values(theta))[inband]
        with np.errstate(divide="ignore"):
            lv = 10 * np.log10(np.maximum(sp, 1e-300))
        return lv - level_meas

    psd_initial = sim_psd(scale.values(np.zeros(len(scale.paths))))
    res, meth = _least_squares(residuals, scale, method, diff_step, max_nfev)
    c = bin_correlation_factor(window, nperseg)
    intervals = _intervals(res, scale, c, confidence)
    est, m_eff = intervals[0], intervals[4]
    psd_cal = sim_psd(est)
    tbands = _bands_for((lo, hi), bands, float(f[1] if f[0] == 0 else f[0]), float(f[-1]))
    note = (
        f"approximate {confidence:g} % intervals from the Jacobian; Welch bins are "
        f"correlated (window leakage, {window}: c = {c:.2f}), so the {res.fun.size} residuals "
        f"count as {m_eff:.1f} independent ones and the standard errors are inflated by "
        f"sqrt(c) = {math.sqrt(c):.2f} over the naive ones"
    )
    if not replayed:
        note += "; no measured displacement: the excitation is fresh pink noise"
    return _result(
        "psd",
        res,
        scale,
        intervals,
        c,
        confidence,
        meth,
        params,
        replayed,
        note,
        f=f,
        measured=psd_meas,
        initial_sim=psd_initial,
        calibrated_sim=psd_cal,
        correlation=_comparison_rows(f, psd_cal, psd_meas, tbands),
        correlation_initial=_comparison_rows(f, psd_initial, psd_meas, tbands),
    )


# ---------------------------------------------------------------------------- force loop


def calibrate_force_loop(
    measured: Measured | str | Path,
    params,
    param_bounds: Mapping[str, Sequence[float] | None],
    *,
    method: str | None = None,
    x0: Mapping[str, float] | None = None,
    discard_s: float | None = None,
    max_points: int = 4000,
    diff_step: float = 0.03,
    max_nfev: int | None = 60,
    confidence: float = 95.0,
    solver: str = "fast",
) -> CalibrationResult:
    """Fit parameters to a measured force–displacement loop (force vs time).

    The measured displacement is replayed as the command; the residual is the simulated
    load-cell force minus the measured force [N] at the measured times after
    ``discard_s`` (default ``analysis.discard``), thinned to at most ``max_points``
    evenly spaced samples. For a dyno (prescribed stroke) set ``controller.mode = "ideal"``
    in ``params``; for a loop measured on the servo-hydraulic tester keep the rig.

    Returns
    -------
    CalibrationResult
        ``kind = "force_loop"``; ``f`` holds the residual times [s], ``measured`` /
        ``initial_sim`` / ``calibrated_sim`` the forces [N]; ``fit_quality`` the RMS and
        max force error [N] and the correlation coefficient, before and after.
    """
    from engine.simulate import simulate

    m = _load(measured)
    if m.kind != "time":
        raise InputError(f"{m.source}: a force-loop calibration needs a time series, not a PSD")
    m.require("displacement", "force")
    if not 0 < confidence < 100:
        raise InputError(f"confidence = {confidence!r}: must be in (0, 100) %")
    if max_points < 8:
        raise InputError(f"max_points = {max_points}: must be >= 8")
    scale = _Scale(params, param_bounds, x0)
    disc = params.analysis.discard if discard_s is None else float(discard_s)
    if not 0 <= disc < m.duration_s:
        raise InputError(f"discard_s = {disc:g}: must be in [0, {m.duration_s:g}) s")
    idx = np.flatnonzero(m.t >= disc)
    if idx.size > max_points:
        idx = idx[np.linspace(0, idx.size - 1, max_points).round().astype(int)]
    if idx.size < len(scale.paths) + 2:
        raise InputError(f"{m.source}: too few samples after discard_s = {disc:g} s")
    t_fit = m.t[idx]
    f_meas = m.force[idx]
    cmd = m.command()

    def sim_force(values: Mapping[str, float]) -> np.ndarray:
        res = simulate(params.with_values(dict(values)), solver=solver, command=cmd, psd=False)
        if not res.ok:
            raise InputError(f"simulation failed at {dict(values)}: {res.message}")
        return np.interp(t_fit, res.t, res["force_loadcell"])

    def residuals(theta: np.ndarray) -> np.ndarray:
        return sim_force(scale.values(theta)) - f_meas

    f_init = sim_force(scale.values(np.zeros(len(scale.paths))))
    res, meth = _least_squares(residuals, scale, method, diff_step, max_nfev)
    c = _autocorrelation_factor(res.fun)
    intervals = _intervals(res, scale, c, confidence)
    est, m_eff = intervals[0], intervals[4]
    f_cal = sim_force(est)

    def quality(fs: np.ndarray) -> dict[str, float]:
        d = fs - f_meas
        r = np.corrcoef(fs, f_meas)[0, 1] if fs.std() > 0 and f_meas.std() > 0 else math.nan
        return {"rms_N": float(np.sqrt(np.mean(d**2))), "max_abs_N": float(np.abs(d).max()),
                "correlation": float(r)}  # fmt: skip

    note = (
        f"approximate {confidence:g} % intervals from the Jacobian; the force residuals are "
        f"correlated in time (c = {c:.1f} from their autocorrelation), so the {res.fun.size} "
        f"samples count as {m_eff:.1f} independent ones"
    )
    return _result(
        "force_loop",
        res,
        scale,
        intervals,
        c,
        confidence,
        meth,
        params,
        True,
        note,
        f=t_fit,
        measured=f_meas,
        initial_sim=f_init,
        calibrated_sim=f_cal,
        fit_quality={"initial": quality(f_init), "calibrated": quality(f_cal)},
    )


# ---------------------------------------------------------------------------- as noise


def _calibration_dict(calibration) -> dict[str, Any]:
    """A calibration's ``to_dict()`` from a result, a dict or a JSON file."""
    import json

    if isinstance(calibration, CalibrationResult):
        return calibration.to_dict()
    if isinstance(calibration, Mapping):
        return dict(calibration)
    p = Path(calibration)
    try:
        return json.loads(p.read_text())
    except FileNotFoundError:
        raise InputError(f"calibration file {str(p)!r} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{p.name}: not a calibration JSON file: {exc}") from None


def calibration_noise(calibration, factors: Mapping[str, Sequence[Any]]):
    """The calibrated parameters' distribution as noise factors, in coded units.

    Parameters
    ----------
    calibration : CalibrationResult, dict or path
        A calibration (its ``damperlab calibrate --json`` output, with ``covariance``).
    factors : dict
        ``{path: (low, high)}`` or ``{path: (low, high, scale)}``, ``scale`` ``"linear"``
        (default) or ``"log"``: the noise factors' coding, low -> -1 and high -> +1
        (on ``ln`` for ``"log"``; the base cancels).

    Returns
    -------
    engine.rsm.robust.NoiseDistribution
        Mean = the estimates, coded; covariance = ``D C D`` with ``C`` the calibration's
        ``matrix_scaled`` (``ln(value)`` for log-searched parameters, the value
        otherwise) and ``D`` the derivative of the coded value in that variable. Exact
        (a normal stays normal) when the factor's scale is the calibration's; the delta
        method otherwise.

    Raises
    ------
    InputError
        A factor the calibration did not estimate, a calibration without a covariance,
        a bad range or scale.
    """
    from engine.rsm.robust import NoiseDistribution

    d = _calibration_dict(calibration)
    cov = d.get("covariance")
    if not isinstance(cov, Mapping) or not {"parameters", "matrix_scaled", "scale"} <= set(cov):
        raise InputError("calibration has no covariance (re-run damperlab calibrate --json)")
    params = list(cov["parameters"])
    missing = [p for p in factors if p not in params]
    if missing:
        raise InputError(f"calibration did not estimate {', '.join(missing)} "
                         f"(it estimated {', '.join(params)})")  # fmt: skip
    try:
        C = np.asarray(cov["matrix_scaled"], dtype=float)
        est = {p: float(d["estimates"][p]["value"]) for p in factors}
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"calibration: malformed estimates or covariance ({exc})") from None
    if C.shape != (len(params), len(params)):
        raise InputError(f"calibration: covariance is {C.shape}, not {len(params)} square")
    idx = [params.index(p) for p in factors]
    mean, jac = [], []
    for p, spec in factors.items():
        try:
            spec = tuple(spec)
            lo, hi = float(spec[0]), float(spec[1])
            scale = spec[2] if len(spec) == 3 else "linear" if len(spec) == 2 else None
        except (TypeError, ValueError, IndexError):
            lo = hi = math.nan
            scale = None
        v = est[p]
        if scale not in ("linear", "log") or not lo < hi or (scale == "log" and lo <= 0):
            raise InputError(f"noise factor {p}: needs low < high (> 0 on a log scale) and "
                             f"scale linear or log, got {spec!r}")  # fmt: skip
        calib_log = cov["scale"].get(p) == "log"
        if scale == "log":
            if v <= 0:
                raise InputError(f"noise factor {p}: estimate {v:g} <= 0 on a log scale")
            m, h = (math.log(lo) + math.log(hi)) / 2, (math.log(hi) - math.log(lo)) / 2
            mean.append((math.log(v) - m) / h)
            jac.append(1 / h if calib_log else 1 / (v * h))
        else:
            m, h = (lo + hi) / 2, (hi - lo) / 2
            mean.append((v - m) / h)
            jac.append(v / h if calib_log else 1 / h)
    D = np.asarray(jac)
    sub = C[np.ix_(idx, idx)]
    return NoiseDistribution(tuple(factors), np.asarray(mean), sub * np.outer(D, D))
