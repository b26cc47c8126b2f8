"""Analysis of a robust study: the response model per response on the noise array, the
nominal and the robust optimum, and their Monte-Carlo confirmation.

The response model (docs/robust.md): the study's ``[analysis] model`` in the control
factors, every noise main effect and every control x noise interaction, fitted to the
combined or crossed array's runs; :mod:`engine.rsm.robust` gives its mean and variance
over the noise by propagation of error. The gain of a setting ``x`` over the baseline
``x_b`` is the paired difference ``y(x_b, z) - y(x, z)`` of the minimized response under
the same noise ``z``: mean and variance from
:meth:`engine.rsm.robust.RobustModel.difference_moments_coded`, with the residual
variance of a difference ``2 sigma^2``.

The robust optimum maximizes P(gain > ``threshold``) (normal gain), or minimizes
``mean + k sd`` of the response, inside the array's control box, subject to each held
force ``F`` staying within ``(1 +- tolerance) F(x_b, z)`` (the baseline's force under the
same noise) with probability >= ``force_probability``: ``F(x, z) - c F(x_b, z)`` is linear
in ``z`` with a computable mean and variance (``c = 1 +- tolerance``; residual variance
``(1 + c^2) sigma_F^2``), and the probability of the two-sided limit is bounded below by
``1 - P(above) - P(below)``. The nominal optimum is the study's own optimum (its design at
the noise's nominal values), else the response model's at the noise mean.

The Monte Carlo runs the baseline, the nominal and the robust optimum under the same
``robust.samples`` noise samples with paired seeds (:mod:`engine.study.robust_planning`)
through ``fetch``; the analysis itself never simulates.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from engine.errors import DamperlabError
from engine.study.analysis import CONSTANT_RTOL, force_limits, response_values, spectrum_of
from engine.study.planning import PlannedRun, baseline_run
from engine.study.records import RunRecord
from engine.study.robust_planning import (
    monte_carlo_runs,
    noise_samples,
    plan_robust_runs,
    seed_pair_runs,
)
from engine.study.robust_results import (
    Agreement,
    GainPrediction,
    MonteCarloGain,
    RobustAnalysis,
    RobustPoint,
)
from engine.study.spec import Study, robust_design

#: ``fetch(plans) -> [RunRecord | None]``: the Monte Carlo's runs (the store's, or
#: simulated first by the pipeline)
FetchMany = Callable[[Sequence[PlannedRun]], list]
#: random candidates scored before the SLSQP polish of the robust optimum
N_CANDIDATES = 4000
#: |z| of the MC mean against the prediction beyond which they disagree (95 %)
Z_AGREE = 1.959964


def response_model_terms_of(study: Study) -> list[str]:
    """The response model's terms: ``[analysis] model`` in the control factors (its name
    or its term list), each noise factor, each control x noise interaction."""
    from engine.rsm.robust import response_model_terms

    control = study.factor_names
    noise = [n.name for n in study.noise]
    m = study.analysis.model
    if isinstance(m, str):
        out = list(response_model_terms(control, noise, m))
    else:
        out = [*m, *noise, *[f"{c}*{z}" for c in control for z in noise]]
    if study.robust.noise_terms in ("interactions", "quadratic"):
        out += [f"{a}*{b}" for i, a in enumerate(noise) for b in noise[i + 1 :]]
    if study.robust.noise_terms == "quadratic":
        out += [f"{z}*{z}" for z in noise]
    return out


def robust_table(study: Study, store) -> pd.DataFrame:
    """The array's runs with their responses (Role, StdOrder, ..., factors, responses,
    Status, Key), run order."""
    rows = []
    plans = plan_robust_runs(study)
    stored = store.get_many(p.key for p in plans)
    for p in plans:
        rec = stored.get(p.key)
        spec = spectrum_of(rec, store.arrays(p.key)) if rec is not None and rec.ok else None
        status = "missing" if rec is None else rec.status
        rows.append(
            {
                "Role": p.role,
                **p.row,
                "Seed": p.seed,
                **p.settings,
                **response_values(study, rec, spec),
                "Status": status,
                "Key": p.key,
            }
        )
    return pd.DataFrame(rows)


def _fit(study: Study, rows: pd.DataFrame, name: str, terms: list[str], coding):
    """(RobustModel or None, summary dict) of one response."""
    from engine.rsm import fit_rsm
    from engine.rsm.robust import robust_model

    data = rows[rows[name].notna()] if name in rows else rows.iloc[0:0]
    if len(data) == 0:
        return None, {"fitted": False, "reason": "no run has this response", "n": 0}
    y = data[name].to_numpy(float)
    if float(np.ptp(y)) <= CONSTANT_RTOL * max(1.0, float(np.max(np.abs(y)))):
        return None, {
            "fitted": False,
            "reason": "constant over the runs",
            "n": len(data),
            "constant": float(np.mean(y)),
        }
    try:
        fit = fit_rsm(data, name, coding, model=terms, confidence=study.analysis.confidence)
        model = robust_model(fit, study.robust.distribution())
    except DamperlabError as exc:
        return None, {"fitted": False, "reason": str(exc), "n": len(data)}
    s = dict(fit.model_summary)
    return model, {
        "fitted": True,
        "n": fit.n,
        "r_sq": s.get("R-sq"),
        "r_sq_adj": s.get("R-sq(adj)"),
        "s": s.get("S"),
        **model.to_dict(),
    }


def _phi(x):
    from scipy.stats import norm

    return norm.cdf(x)


class _Criteria:
    """Vectorized gain, objective and force probabilities at coded control settings.

    The variances over the noise (the study's runs share one seed, so a fit's residual
    mean square is lack of fit, a bias, not scatter): the transmitted ``g' Sigma g``
    (+ the curvature term), plus the estimation variance of the predicted mean (of the
    difference, for the gain and the forces: 0 at the baseline itself), plus the seed
    scatter: ``v_pair`` of the paired gain, ``v_seed`` of the level (measured by the
    seed pairs); the dyno forces do not depend on the seed.
    """

    def __init__(self, study: Study, models: Mapping[str, Any], xb: np.ndarray, limits,
                 v_pair: float = 0.0, v_seed: float = 0.0):  # fmt: skip
        self.study, self.models, self.xb = study, models, xb
        self.vib = models[study.goals.minimize]
        self.tol = study.goals.tolerance
        self.thr = study.robust.threshold_db
        self.held = [n for n in limits if models.get(n) is not None]
        self.v_pair, self.v_seed = float(v_pair), float(v_seed)
        self.S = study.robust.distribution().cov

    @staticmethod
    def _se2(model, X: np.ndarray, xb: np.ndarray | None, c: float = 1.0) -> np.ndarray:
        """Estimation variance of ``mean(X) - c mean(xb)`` (``xb`` None: of ``mean(X)``)."""
        L = model.mean_rows_coded(X)
        if xb is not None:
            L = L - c * model.mean_rows_coded(xb)[:1]
        return np.maximum(np.einsum("mp,pq,mq->m", L, model.fit.cov, L), 0.0)

    def gain(self, X: np.ndarray, *, total: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Mean and sd of the gain (dB) at coded settings (m, kc); ``total``: the sd with
        the estimation variance of the mean (the criterion's), else over the noise and
        the seed only (what the Monte Carlo measures)."""
        d, var, _ = self.vib.difference_moments_coded(self.xb, X)
        se2 = self._se2(self.vib, X, self.xb) if total else 0.0
        return -d, np.sqrt(var + se2 + self.v_pair)

    def gain_se(self, X: np.ndarray) -> np.ndarray:
        """Estimation standard error of the mean gain."""
        return np.sqrt(self._se2(self.vib, X, self.xb))

    def level(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and sd of the minimized response over the noise and the seed."""
        m, var, _ = self.vib.moments_coded(X)
        return m, np.sqrt(var + self.v_seed)

    def force_probability(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """Per held force: lower bound of P(within tolerance of the baseline's force)."""
        out = {}
        S = self.S
        for name in self.held:
            mod = self.models[name]
            mx, _, gx = mod.moments_coded(X)
            mb, _, gb = mod.moments_coded(self.xb)
            H = mod.curvature
            curv = 0.5 * float(np.trace(H @ S @ H @ S))
            p_out = np.zeros(len(X))
            for c, sign in ((1 + self.tol, 1.0), (1 - self.tol, -1.0)):
                mean = sign * (mx - c * mb[0])
                g = gx - c * gb[0]
                var = np.einsum("mi,ij,mj->m", g, S, g) + (1 - c) ** 2 * curv
                sd = np.sqrt(var + self._se2(mod, X, self.xb, c))
                p_out += _phi(mean / np.maximum(sd, 1e-300))
            out[name] = 1.0 - p_out
        return out

    def score(self, X: np.ndarray) -> np.ndarray:
        """The criterion to minimize: -z of P(gain > threshold), or mean + k sd."""
        if self.study.robust.objective == "probability":
            m, s = self.gain(X)
            return -(m - self.thr) / np.maximum(s, 1e-12)
        m, s = self.level(X)
        return m + self.study.robust.k * s

    def slack(self, X: np.ndarray) -> np.ndarray:
        """(m, n_held) force probability minus the required one (>= 0: feasible)."""
        p = self.force_probability(X)
        if not p:
            return np.zeros((len(X), 0))
        return np.column_stack([p[n] for n in self.held]) - self.study.robust.force_probability


def _optimize(crit: _Criteria, lo: np.ndarray, hi: np.ndarray, seed: int, nominal_only=False):
    """Coded control setting minimizing the criterion within the box and the force
    probabilities (``nominal_only``: the response at the noise mean, forces at the mean
    within their limits). Returns (x, feasible)."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(seed)
    kc = len(lo)
    X = np.vstack(
        [
            np.zeros(kc),
            crit.xb.reshape(1, -1).clip(lo, hi),
            lo + (hi - lo) * rng.random((N_CANDIDATES, kc)),
        ]
    )

    if nominal_only:

        def score(X):
            return crit.level(X)[0]

        def slack(X):
            out = []
            for name in crit.held:
                mod = crit.models[name]
                mx = mod.moments_coded(X)[0]
                mb = mod.moments_coded(crit.xb)[0][0]
                out.append(np.minimum(mx - (1 - crit.tol) * mb, (1 + crit.tol) * mb - mx))
                out[-1] = out[-1] / abs(mb)
            return np.column_stack(out) if out else np.zeros((len(X), 0))
    else:
        score, slack = crit.score, crit.slack

    f, g = score(X), slack(X)
    viol = np.clip(-g, 0, None).sum(axis=1) if g.shape[1] else np.zeros(len(X))
    order = np.lexsort((f, viol))
    best, best_key = None, None
    for i in order[:6]:
        res = minimize(
            lambda x: float(score(x[None, :])[0]),
            X[i],
            method="SLSQP",
            bounds=list(zip(lo, hi, strict=True)),
            constraints=[{"type": "ineq", "fun": lambda x: slack(x[None, :])[0]}]
            if g.shape[1]
            else [],
            options={"maxiter": 200, "ftol": 1e-10},
        )
        x = np.clip(res.x, lo, hi)
        gx = slack(x[None, :])[0]
        v = float(np.clip(-gx, 0, None).sum()) if len(gx) else 0.0
        key = (v > 1e-6, v if v > 1e-6 else 0.0, float(score(x[None, :])[0]))
        if best_key is None or key < best_key:
            best, best_key = x, key
        k0 = (viol[i] > 1e-6, viol[i] if viol[i] > 1e-6 else 0.0, float(f[i]))
        if k0 < best_key:
            best, best_key = X[i], k0
    return best, not best_key[0]


def _predicted(crit: _Criteria, x: np.ndarray) -> GainPrediction:
    m, s = crit.gain(x[None, :], total=False)
    lm, ls = crit.level(x[None, :])
    se = float(crit.gain_se(x[None, :])[0])
    fp = {k: float(v[0]) for k, v in crit.force_probability(x[None, :]).items()}
    p = float(_phi((m[0] - crit.thr) / s[0]))
    return GainPrediction(float(m[0]), float(s[0]), se, p, float(lm[0]), float(ls[0]), fp)


def _values(study: Study, rec: RunRecord | None) -> dict[str, float]:
    spec = spectrum_of(rec) if rec is not None and rec.ok else None
    return response_values(study, rec, spec)


def _monte_carlo(study, base_vals, cand_vals, held) -> MonteCarloGain:
    """Paired gains and force ratios over the samples."""
    name, thr, tol = study.goals.minimize, study.robust.threshold_db, study.goals.tolerance
    gains, within = [], {h: [] for h in held}
    for b, c in zip(base_vals, cand_vals, strict=True):
        g = b[name] - c[name]
        if not math.isfinite(g):
            continue
        gains.append(g)
        for h in held:
            ok = math.isfinite(b[h]) and math.isfinite(c[h]) and b[h] != 0
            within[h].append(bool(ok and abs(c[h] / b[h] - 1) <= tol))
    n = len(gains)
    a = np.array(gains)
    sd = float(a.std(ddof=1)) if n > 1 else math.nan
    p = float(np.mean(a > thr)) if n else math.nan
    allw = np.all(np.array([within[h] for h in held]), axis=0) if held and n else None
    return MonteCarloGain(
        n_samples=len(base_vals),
        n_ok=n,
        mean_db=float(a.mean()) if n else math.nan,
        sd_db=sd,
        se_mean_db=sd / math.sqrt(n) if n > 1 else math.nan,
        p_above=p,
        p_above_se=math.sqrt(p * (1 - p) / n) if n else math.nan,
        force_within={h: float(np.mean(within[h])) if n else math.nan for h in held},
        force_within_all=float(np.mean(allw)) if allw is not None else math.nan,
        gains_db=tuple(map(float, gains)),
    )


def agreement(pred: GainPrediction, mc: MonteCarloGain, which: str) -> Agreement:
    """Compare the MC's mean and sd of the gain with the prediction (see :class:`Agreement`)."""
    from scipy.stats import binom, chi2

    n = mc.n_ok
    if n < 3:
        return Agreement(math.nan, (math.nan, math.nan), False, f"{which}: too few MC samples")
    z = (mc.mean_db - pred.mean_db) / math.sqrt(mc.se_mean_db**2 + pred.se_mean_db**2)
    lo = mc.sd_db * math.sqrt((n - 1) / chi2.ppf(0.975, n - 1))
    hi = mc.sd_db * math.sqrt((n - 1) / chi2.ppf(0.025, n - 1))
    parts = []
    if abs(z) > Z_AGREE:
        parts.append(
            f"mean gain {mc.mean_db:.2f} dB (Monte Carlo) vs {pred.mean_db:.2f} dB "
            f"(propagation of error), z = {z:+.2f}"
        )
    if not lo <= pred.sd_db <= hi:
        parts.append(
            f"sd {pred.sd_db:.2f} dB predicted outside the Monte Carlo's 95 % "
            f"interval {lo:.2f}-{hi:.2f} dB"
        )
    for h, frac in mc.force_within.items():
        p = pred.force_probability.get(h)
        if p is None or not math.isfinite(frac):
            continue
        k = round(frac * n)
        if binom.cdf(k, n, min(p, 1.0)) < 0.025:  # fewer samples within than predicted
            parts.append(f"{h} within tolerance in {k} of {n} samples, predicted "
                         f"P >= {p:.2f}")  # fmt: skip
    msg = ""
    if parts:
        msg = f"{which} optimum: " + "; ".join(parts) + ": the response model lacks fit there"
    return Agreement(float(z), (float(lo), float(hi)), not parts, msg)


def analyse_robust(
    study: Study,
    store,
    *,
    nominal_settings: Mapping[str, float] | None = None,
    fetch: FetchMany | None = None,
) -> RobustAnalysis:
    """The robust analysis of a study's stored runs (see the module).

    ``nominal_settings``: the study's own optimum (None: the response model's optimum at
    the noise mean). ``fetch(plans)``: the Monte Carlo's runs, default the store's (None
    for a run not stored: then that setting has no ``mc``).
    """
    rb = study.robust
    if fetch is None:

        def fetch(plans):
            got = store.get_many(p.key for p in plans)
            return [store.get(p.key, arrays=True) if p.key in got else None for p in plans]

    notes: list[str] = []
    table = robust_table(study, store)
    ok = table[table["Status"] == "ok"].drop_duplicates(subset="Key")
    doe = robust_design(study)
    coding = doe.coding()
    terms = response_model_terms_of(study)
    models, summaries = {}, {}
    for r in study.responses:
        models[r.name], summaries[r.name] = _fit(study, ok, r.name, terms, coding)
    base = baseline_run(study)
    base_rec = store.get(base.key, arrays=True)
    base_vals = _values(study, base_rec) if base_rec is not None else {}
    try:
        limits = force_limits(study, base_vals) if base_vals else {}
    except DamperlabError as exc:
        limits = {}
        notes.append(f"force limits: {exc}")
    empty = RobustAnalysis(
        rb.array,
        len(table),
        len(ok),
        rb.objective,
        rb.k,
        rb.threshold_db,
        rb.force_probability,
        tuple(terms),
        tuple(n.to_dict() for n in study.noise),
        summaries,
        {},
        None,
        None,
        rb.samples,
        0,
        None,
        tuple(notes),
    )
    vib = models.get(study.goals.minimize)
    if vib is None:
        notes.append(
            f"no response model of {study.goals.minimize}: "
            f"{summaries[study.goals.minimize].get('reason')}"
        )
        return _with_notes(empty, notes)
    for name in limits:
        if models.get(name) is None and not summaries[name].get("constant"):
            notes.append(
                f"held force {name} has no response model: {summaries[name].get('reason')}"
            )
    xb = vib.coded_control(base.settings)
    ic = list(range(len(study.factors)))
    coded = doe.coded[:, ic]
    lo, hi = coded.min(axis=0), coded.max(axis=0)
    crit = _Criteria(study, models, xb, limits)

    def settings_of(x: np.ndarray) -> dict[str, float]:
        full = vib.fit.coding.uncode(np.r_[x, np.zeros(len(study.noise))])
        return {n: float(v) for n, v in zip(study.factor_names, full, strict=False)}

    def point(which: str, source: str, x: np.ndarray, feasible: bool | None) -> RobustPoint:
        if feasible is None:
            fp = crit.force_probability(x[None, :])
            feasible = all(v[0] >= rb.force_probability for v in fp.values())
        return RobustPoint(which, source, settings_of(x),
                           dict(zip(study.factor_names, map(float, x), strict=True)),
                           feasible, rb.threshold_db, _predicted(crit, x))  # fmt: skip

    if nominal_settings is not None:
        xn = vib.coded_control({k: float(nominal_settings[k]) for k in study.factor_names})
        src_n = "the study's optimum (its design at the nominal noise)"
    else:
        xn, _ = _optimize(crit, lo, hi, seed=rb.sample_seed, nominal_only=True)
        src_n = "the response model's optimum at the noise mean"
    # the seed scatter: the baseline and the nominal optimum at the seed pairs' seeds
    seeds: dict[str, Any] = {"n": 0}
    if rb.seed_pairs >= 2:
        pairs = seed_pair_runs(study, settings_of(xn))
        recs = fetch(pairs)
        half = len(pairs) // 2
        lv = np.array([_values(study, r)[study.goals.minimize] if r is not None else math.nan
                       for r in recs])  # fmt: skip
        b, n = lv[:half], lv[half:]
        both = np.isfinite(b) & np.isfinite(n)
        if both.sum() >= 2:
            seeds = {"n": int(both.sum()), "level_sd_db": float(np.std(b[both], ddof=1)),
                     "pair_sd_db": float(np.std(n[both] - b[both], ddof=1))}  # fmt: skip
            crit = _Criteria(study, models, xb, limits, seeds["pair_sd_db"] ** 2,
                             seeds["level_sd_db"] ** 2)  # fmt: skip
        else:
            notes.append("the seed pairs are not stored (or failed): no seed scatter in the "
                         "predicted spread")  # fmt: skip
    nominal = point("nominal", src_n, xn, None)
    xr, feas = _optimize(crit, lo, hi, seed=rb.sample_seed)
    what = "max P(gain > threshold)" if rb.objective == "probability" else f"min mean + {rb.k:g} sd"
    robust = point("robust", f"the response model's {what}", xr, feas)
    if not feas:
        notes.append(
            f"the robust optimum cannot hold every force with probability "
            f">= {rb.force_probability:g}: the least infeasible setting is shown"
        )

    baseline: dict[str, Any] = {"settings": dict(base.settings), "seed_scatter": seeds}
    lm, ls = crit.level(xb[None, :])
    baseline.update(predicted_level_mean_db=float(lm[0]), predicted_level_sd_db=float(ls[0]))
    mc_runs, wall = 0, None
    if rb.samples > 0:
        z = noise_samples(study)
        plans = {
            "baseline": monte_carlo_runs(study, "baseline", None, z),
            "nominal": monte_carlo_runs(study, "nominal", nominal.settings, z),
            "robust": monte_carlo_runs(study, "robust", robust.settings, z),
        }
        recs = fetch([p for ps in plans.values() for p in ps])
        it = iter(recs)
        got = {k: [next(it) for _ in ps] for k, ps in plans.items()}
        mc_runs = sum(r is not None for r in recs)
        walls = [r.wall_s for r in recs if r is not None and r.wall_s is not None]
        wall = float(sum(walls)) if walls else None
        if all(r is not None for r in recs):
            vals = {k: [_values(study, r) for r in rs] for k, rs in got.items()}
            lv = np.array([v[study.goals.minimize] for v in vals["baseline"]], float)
            lv = lv[np.isfinite(lv)]
            baseline.update(
                mc_level_mean_db=float(lv.mean()) if len(lv) else None,
                mc_level_sd_db=float(lv.std(ddof=1)) if len(lv) > 1 else None,
            )
            held = list(limits)
            pts = []
            for p in (nominal, robust):
                mc = _monte_carlo(study, vals["baseline"], vals[p.which], held)
                ag = agreement(p.predicted, mc, p.which)
                if ag.message:
                    notes.append(ag.message)
                pts.append(
                    RobustPoint(
                        p.which,
                        p.source,
                        p.settings,
                        p.coded,
                        p.feasible,
                        p.threshold_db,
                        p.predicted,
                        mc,
                        ag,
                    )
                )
            nominal, robust = pts
            n_fail = sum(not r.ok for r in recs)
            if n_fail:
                notes.append(f"{n_fail} Monte-Carlo runs failed (left out of the pairs)")
        else:
            notes.append(f"{len(recs) - mc_runs} Monte-Carlo runs are not in the store yet")
    return dataclasses.replace(
        empty,
        baseline=baseline,
        nominal=nominal,
        robust=robust,
        mc_runs=mc_runs,
        mc_wall_s=wall,
        notes=tuple(notes),
        contours=_contours(study, crit, xr, lo, hi),
    )


def _contours(study: Study, crit: _Criteria, x0: np.ndarray, lo, hi, n: int = 31) -> dict:
    """Predicted mean and sd of the gain over the first two control factors (coded grid
    over the array's box), the others at ``x0``; axes in natural units."""
    g0, g1 = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    A, B = np.meshgrid(g0, g1)
    X = np.tile(x0, (A.size, 1))
    X[:, 0], X[:, 1] = A.ravel(), B.ravel()
    mean, sd = crit.gain(X)
    coding = crit.vib.fit.coding
    f0, f1 = coding.factors[0], coding.factors[1]
    return {"x": f0.name, "y": f1.name, "xs": f0.uncode(g0).tolist(),
            "ys": f1.uncode(g1).tolist(), "mean": mean.reshape(A.shape).tolist(),
            "sd": sd.reshape(A.shape).tolist()}  # fmt: skip


def _with_notes(a: RobustAnalysis, notes: list[str]) -> RobustAnalysis:
    return dataclasses.replace(a, notes=tuple(notes))
