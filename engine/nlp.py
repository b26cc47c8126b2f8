"""Direct optimization on the simulation: nonlinear programming over a factor box.

The paper's second method searches the valve parameters directly on the simulation
with second-order methods, from two sets of initial conditions, and checks that both
reach the response surface's optimum. :func:`minimize_on_simulation` does one search;
:func:`run_starts` / :func:`benchmark` run every method from every start (the paper's
Tables 4 and 5); :func:`repeatability` gives the verdict on the starts, and
:func:`agreement` compares the NLP optimum with the response-surface one.

How a search sees the simulation
--------------------------------
* ``evaluate(settings) -> responses`` is supplied by the caller: the study runner passes
  one that goes through its cached run store; :func:`simulation_evaluator` is a default
  on :func:`engine.simulate.simulate` (and :func:`engine.characteristic.dyno_point` for
  force responses) with an in-memory cache. The search adds its own cache on top, so a
  point the method asks for twice (objective, then constraint, then finite differences
  of both) is simulated once; ``evaluations`` counts distinct points.
* Coded units: each factor is searched in [-1, 1], coded as everywhere in the engine
  (:mod:`engine.factors`: linear, ``z = 2 (x - low) / (high - low) - 1``, or over log10
  of the range for a log-scale factor given as ``{name: Factor}``), so every method sees
  a box of the same width in every direction and the finite-difference steps mean the
  same thing for every factor.
* Common random numbers: one seed (the study's) for every evaluation, so two settings
  differ only by their parameters, never by the excitation.
* Constraints are functions ``g(settings, responses) -> value(s)`` that must be >= 0
  (e.g. :func:`force_constraint`: the dyno force within +-5 % of the baseline).
  ``trust-constr``, ``SLSQP`` and ``COBYQA`` take them as constraints; ``L-BFGS-B`` and
  ``Nelder-Mead`` have none, so they minimize a penalized objective: the augmented
  Lagrangian ``f + sum(max(0, lam - mu g)^2 - lam^2) / (2 mu)``, in rounds that update
  the multipliers ``lam`` (method of multipliers). A plain quadratic penalty leaves a
  violation of about ``lam / (2 mu)`` and needs a huge ``mu`` (a badly conditioned
  problem) to remove it; the multipliers remove it at a moderate ``mu``.

Finite-difference steps (measured: ``tests/benchmarks/nlp_methods.py``, 5 s, seed 1)
-------------------------------------------------------------------------------------
The simulation is deterministic (the same settings give bit-identical responses), but
not smooth on a fine scale: the fast solver's step-size controller (relative tolerance
1e-5) picks a different step sequence for every parameter change, which shows as noise
of about 9e-4 dB on the hard peak, 2e-4 dB on the soft peak and 5e-4 m/s^2 on the band
RMS (residual std of 12 points 1e-4 l/min apart in Q1). A central difference in coded
Q1 is garbage at h = 1e-6 (-248 dB per coded unit) and 1e-4, and settles from h = 0.01
for the soft peak (-0.361, -0.363, -0.368, -0.369 at h = 0.01, 0.02, 0.05, 0.1). The
hard peak (``vibration_db``) is a maximum over PSD bins with a kink wherever the highest
bin switches (at Q1 ~ 2.05 l/min the peak jumps from 212 Hz to 192 Hz), so its
difference keeps drifting with h (-0.38, -0.44, -0.50, -0.53): a gradient from a small
step describes the facet it lands on, not the trend. Hence the defaults, in coded units
(1 coded unit = half the factor's range): ``0.02`` for the smooth objectives (noise/h
~1e-2 of the slope), ``0.05`` for the hard peak (straddles bin switches), central
differences (error O(h^2)), one-sided at the bounds.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from engine.errors import InputError, SolverError
from engine.factors import Coding, Factor

__all__ = [
    "METHODS",
    "OBJECTIVES",
    "NLPResult",
    "agreement",
    "baseline_forces",
    "benchmark",
    "benchmark_table",
    "force_constraint",
    "minimize_on_simulation",
    "repeatability",
    "run_starts",
    "simulation_evaluator",
]

METHODS = ("trust-constr", "SLSQP", "L-BFGS-B", "COBYQA", "Nelder-Mead")
#: methods that take constraints; the others get the penalty
CONSTRAINED_METHODS = ("trust-constr", "SLSQP", "COBYQA")
GRADIENT_METHODS = ("trust-constr", "SLSQP", "L-BFGS-B")
#: objective name -> response key (any other response key is accepted as is)
OBJECTIVES = {"vibration_db": "vibration_db", "soft_peak": "soft_peak_db", "band_rms": "band_rms"}
#: default finite-difference step [coded units] per objective (module docstring)
FD_STEPS = {"vibration_db": 0.05, "soft_peak_db": 0.02, "band_rms": 0.02}

Settings = dict[str, float]
Evaluate = Callable[[Mapping[str, float]], Mapping[str, Any]]
Constraint = Callable[[Mapping[str, float], Mapping[str, Any]], Any]


class _Budget(Exception):
    """Raised inside the objective when ``max_evals`` distinct points are used up."""


# ---------------------------------------------------------------------------- coding


def _check_bounds(bounds: Mapping[str, Sequence[float] | Factor] | Coding) -> Coding:
    """The coding of the search box: ``{name: (low, high)}`` (linear) or ``{name: Factor}``
    (its scale kept), or a :class:`engine.factors.Coding`."""
    if isinstance(bounds, Coding):
        return bounds
    if not bounds:
        raise InputError("bounds: give at least one factor as {name: (low, high)}")
    out = []
    for name, b in bounds.items():
        if isinstance(b, Factor):
            out.append(Factor(str(name), b.low, b.high, b.unit, b.scale, b.path))
            continue
        try:
            lo, hi = (float(v) for v in b)
        except (TypeError, ValueError):
            raise InputError(f"bounds[{name!r}] must be (low, high), got {b!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InputError(f"bounds[{name!r}] must have finite low < high, got ({lo}, {hi})")
        out.append(Factor(str(name), lo, hi))
    return Coding(tuple(out))


def _check_start(x0: Mapping[str, float], coding: Coding) -> Settings:
    missing = [n for n in coding.names if n not in x0]
    extra = [n for n in x0 if n not in coding.names]
    if missing or extra:
        raise InputError(
            f"x0 must give exactly the factors {list(coding.names)}; "
            f"missing {missing}, unknown {extra}"
        )
    out = {}
    for f in coding.factors:
        v = float(x0[f.name])
        if not f.low <= v <= f.high:
            raise InputError(
                f"x0[{f.name!r}] = {v:g} lies outside its bounds [{f.low:g}, {f.high:g}]"
            )
        out[f.name] = v
    return out


def to_coded(
    settings: Mapping[str, float], bounds: Mapping[str, Sequence[float] | Factor] | Coding
) -> np.ndarray:
    """Coded vector of ``settings`` in the order of ``bounds`` (:mod:`engine.factors`)."""
    return _check_bounds(bounds).code_settings(settings)


def from_coded(
    z: Sequence[float], bounds: Mapping[str, Sequence[float] | Factor] | Coding
) -> Settings:
    """Settings in natural units from a coded vector (clipped to [-1, 1])."""
    return _check_bounds(bounds).uncode_settings(np.clip(np.asarray(z, dtype=float), -1.0, 1.0))


# ---------------------------------------------------------------------------- result


@dataclass
class NLPResult:
    """One search: its optimum, cost and trajectory.

    Attributes
    ----------
    method, objective_name : str
        The scipy method and the response minimized.
    start_label : str
        Name of the start (e.g. "A").
    start, optimum : dict
        Settings in natural units (factor -> value).
    optimum_coded : ndarray
        The optimum in coded units.
    objective : float
        Objective at the optimum (without penalty), in the response's unit.
    iterations : int
        Iterations (callback calls of the method; COBYQA calls back per evaluation).
    evaluations : int
        Distinct settings evaluated (= simulations when nothing was cached before).
    calls : int
        Requests for a point, cached or not.
    wall_s : float
        Wall time [s].
    success : bool
        The method's own verdict (False also when ``max_evals`` ran out).
    message : str
    max_violation : float
        Largest constraint violation ``max(0, -g)`` at the optimum (0 without constraints).
    trajectory : DataFrame
        One row per iteration (row 0 is the start): ``iteration``, each factor (natural
        units), ``objective``.
    history : DataFrame
        Every distinct evaluation in order: ``evaluation``, each factor, ``objective``,
        ``max_violation``.
    bounds : dict
        The factor box.
    fd_step : float or None
        Finite-difference step [coded units] for gradient methods.
    """

    method: str
    objective_name: str
    start_label: str
    start: Settings
    optimum: Settings
    optimum_coded: np.ndarray
    objective: float
    iterations: int
    evaluations: int
    calls: int
    wall_s: float
    success: bool
    message: str
    max_violation: float
    trajectory: pd.DataFrame
    history: pd.DataFrame
    bounds: dict[str, tuple[float, float]]
    fd_step: float | None = None
    penalty: float | None = None
    responses: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (trajectory as a list of rows)."""
        from engine.io import to_jsonable

        return {
            "method": self.method,
            "objective_name": self.objective_name,
            "start_label": self.start_label,
            "start": dict(self.start),
            "optimum": dict(self.optimum),
            "optimum_coded": [float(v) for v in self.optimum_coded],
            "objective": float(self.objective),
            "iterations": int(self.iterations),
            "evaluations": int(self.evaluations),
            "calls": int(self.calls),
            "wall_s": float(self.wall_s),
            "success": bool(self.success),
            "message": str(self.message),
            "max_violation": float(self.max_violation),
            "fd_step": self.fd_step,
            "penalty": self.penalty,
            "bounds": {k: list(v) for k, v in self.bounds.items()},
            "trajectory": self.trajectory.to_dict(orient="records"),
            "responses": to_jsonable(dict(self.responses)),
        }


# ---------------------------------------------------------------------------- the problem


class _Problem:
    """Coded-unit objective/constraints over a cached evaluate, with counters."""

    def __init__(self, evaluate, bounds, key, constraints, penalty, max_evals, fd_step, scheme):
        self.scheme = scheme
        self.evaluate = evaluate
        self.bounds = bounds
        self.key = key
        self.constraints = list(constraints or [])
        self.penalty = penalty
        self.lam = np.zeros(0)
        self.max_evals = max_evals
        self.h = fd_step
        self.cache: dict[tuple, tuple[float, np.ndarray, Mapping[str, Any]]] = {}
        self.calls = 0
        self.rows: list[dict[str, float]] = []

    def point(self, z: np.ndarray) -> tuple[float, np.ndarray, Mapping[str, Any]]:
        z = np.clip(np.asarray(z, dtype=float), -1.0, 1.0)
        key = tuple(float(v) for v in z)
        self.calls += 1
        hit = self.cache.get(key)
        if hit is not None:
            return hit
        if self.max_evals is not None and len(self.cache) >= self.max_evals:
            raise _Budget
        settings = from_coded(z, self.bounds)
        resp = self.evaluate(settings)
        if self.key not in resp:
            raise InputError(
                f"objective {self.key!r} is not among the responses: {', '.join(map(str, resp))}"
            )
        f = float(resp[self.key])
        if not math.isfinite(f):
            raise SolverError(f"objective {self.key} = {f} at {settings}: the evaluation failed")
        g = self._constraints(settings, resp)
        self.cache[key] = (f, g, resp)
        viol = float(np.max(np.maximum(-g, 0.0))) if g.size else 0.0
        self.rows.append({"evaluation": len(self.cache), **settings, "objective": f,
                          "max_violation": viol})  # fmt: skip
        return f, g, resp

    def _constraints(self, settings, resp) -> np.ndarray:
        vals = [np.atleast_1d(np.asarray(c(settings, resp), dtype=float)).ravel()
                for c in self.constraints]  # fmt: skip
        g = np.concatenate(vals) if vals else np.zeros(0)
        if not np.all(np.isfinite(g)):
            raise SolverError(f"a constraint is not finite at {settings}: {g}")
        return g

    def f(self, z) -> float:
        return self.point(z)[0]

    def g(self, z) -> np.ndarray:
        return self.point(z)[1]

    def f_pen(self, z) -> float:
        """Augmented Lagrangian ``f + sum(max(0, lam - mu g)^2 - lam^2) / (2 mu)``."""
        f, g, _ = self.point(z)
        if g.size:
            mu, lam = self.penalty, self.lam
            f += float(np.sum(np.maximum(lam - mu * g, 0.0) ** 2 - lam**2)) / (2 * mu)
        return f

    def _fd(self, fun, z) -> np.ndarray:
        """Central differences with step h; one-sided where z +- h would leave the box."""
        z = np.clip(np.asarray(z, dtype=float), -1.0, 1.0)
        h = self.h
        f0 = None
        cols = []
        for i in range(z.size):
            up, dn = z.copy(), z.copy()
            up[i] += h
            dn[i] -= h
            if up[i] <= 1.0 and dn[i] >= -1.0 and self.scheme == "central":
                cols.append((np.asarray(fun(up), float) - np.asarray(fun(dn), float)) / (2 * h))
                continue
            if f0 is None:
                f0 = np.asarray(fun(z), dtype=float)
            if up[i] <= 1.0:
                cols.append((np.asarray(fun(up), dtype=float) - f0) / h)
            else:
                cols.append((f0 - np.asarray(fun(dn), dtype=float)) / h)
        return np.stack(cols, axis=-1)

    def grad_f(self, z) -> np.ndarray:
        return self._fd(self.f, z)

    def grad_f_pen(self, z) -> np.ndarray:
        """Gradient of :meth:`f_pen` by the chain rule on the differences of f and g.

        Differencing the penalized function itself would straddle the constraint
        boundary with a step of ~0.05 coded units and let the penalty's curvature swamp
        the objective's slope; the constraint values are smooth. Same points (cached).
        """
        grad = self.grad_f(z)
        if not self.constraints:
            return grad
        w = np.maximum(self.lam - self.penalty * self.g(z), 0.0)
        if not np.any(w):
            return grad
        return grad - w @ self.jac_g(z)

    def jac_g(self, z) -> np.ndarray:
        return self._fd(self.g, z)


def _method_options(method: str, max_iter: int, n: int) -> dict[str, Any]:
    """Stopping rules at the evaluation's accuracy, not at rounding.

    The responses carry ~1e-3 dB of solver noise and a central difference with
    h = 0.02-0.05 coded units has an error of ~1e-2 dB per coded unit (module
    docstring), so asking for gradients below 1e-2 or decreases below 1e-4 relative
    only burns simulations (measured: L-BFGS-B and trust-constr then run into the
    evaluation limit at the same optimum). Steps of 1e-3 coded units are 0.05 % of a
    factor's range. trust-constr starts its barrier at 1e-3 (default 0.1): with a looser
    gtol it would otherwise stop inside the feasible region, short of an active bound.
    """
    if method == "trust-constr":
        return {
            "maxiter": max_iter,
            "xtol": 1e-4,
            "gtol": 1e-3,
            "initial_tr_radius": 0.5,
            "initial_barrier_parameter": 1e-3,
        }
    if method == "SLSQP":
        return {"maxiter": max_iter, "ftol": 1e-4}
    if method == "L-BFGS-B":
        return {"maxiter": max_iter, "ftol": 1e-4, "gtol": 1e-2}
    if method == "COBYQA":
        return {
            "maxiter": max_iter,
            "maxfev": max_iter * (n + 1),
            "initial_tr_radius": 0.5,
            "final_tr_radius": 1e-3,
        }
    return {"maxiter": max_iter, "xatol": 2e-3, "fatol": 1e-3}


def _initial_simplex(z0: np.ndarray, step: float = 0.25) -> np.ndarray:
    """Nelder–Mead simplex of edge ``step`` coded units, turned inward at the bounds."""
    pts = [z0]
    for i in range(z0.size):
        zi = z0.copy()
        zi[i] += step if z0[i] + step <= 1.0 else -step
        pts.append(zi)
    return np.array(pts)


def minimize_on_simulation(
    evaluate: Evaluate,
    bounds: Mapping[str, Sequence[float] | Factor],
    x0: Mapping[str, float],
    *,
    method: str = "trust-constr",
    constraints: Sequence[Constraint] | None = None,
    objective: str = "vibration_db",
    fd_step: float | None = None,
    fd_scheme: str = "central",
    max_evals: int | None = 400,
    max_iter: int = 100,
    penalty: float = 10.0,
    constraint_tol: float = 1e-4,
    options: Mapping[str, Any] | None = None,
    callback: Callable[[dict[str, float]], None] | None = None,
    start_label: str = "",
) -> NLPResult:
    """Minimize a response of the simulation over a factor box.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(settings) -> responses``: settings ``{factor: value}`` in natural
        units, responses a mapping that holds the objective's key (and whatever the
        constraints read). Called once per distinct point (cached here).
    bounds : dict
        ``{factor: (low, high)}`` in natural units (coded linearly), or ``{factor: Factor}``
        (:class:`engine.factors.Factor`, coded on its scale); the search runs in coded
        units.
    x0 : dict
        Start ``{factor: value}`` inside the bounds.
    method : str
        One of :data:`METHODS`.
    constraints : sequence of callables, optional
        ``g(settings, responses) -> float or array``, feasible where every value >= 0.
        Taken as constraints by trust-constr, SLSQP and COBYQA, through an augmented
        Lagrangian penalty by L-BFGS-B and Nelder–Mead (:func:`_penalty_search`).
    objective : str
        ``"vibration_db"`` (hard band peak), ``"soft_peak"`` (log-sum-exp soft peak,
        response key ``soft_peak_db``), ``"band_rms"``, or any other response key.
    fd_step : float, optional
        Finite-difference step in coded units for the gradient methods; default from
        :data:`FD_STEPS` (0.05 for the hard peak, 0.02 otherwise; see module docstring).
    fd_scheme : str
        ``"central"`` (default: 2n evaluations a gradient, error O(h^2), exact on a
        quadratic) or ``"forward"`` (n evaluations, error O(h)); one-sided at the bounds.
    max_evals : int or None
        Hard limit on distinct evaluations; the search stops with the best it has.
    max_iter : int
        Iteration limit passed to the method.
    penalty : float
        Initial weight ``mu`` of the augmented Lagrangian (objective units per
        constraint unit squared) for L-BFGS-B and Nelder–Mead; raised x10 per round
        while the violation does not fall.
    constraint_tol : float
        Violation (constraint units) accepted at the end of the penalty rounds.
    options : dict, optional
        Extra scipy options (override the defaults of :func:`_method_options`).
    callback : callable, optional
        Called after each iteration with the trajectory row
        ``{"iteration", factor..., "objective"}`` (e.g. a progress display).
    start_label : str
        Name of the start, kept in the result.

    Returns
    -------
    NLPResult
    """
    from scipy.optimize import Bounds, NonlinearConstraint, minimize

    if method not in METHODS:
        raise InputError(f"method = {method!r}: expected one of {', '.join(METHODS)}")
    key = OBJECTIVES.get(objective, objective)
    bnds = _check_bounds(bounds)
    start = _check_start(x0, bnds)
    h = FD_STEPS.get(key, 0.02) if fd_step is None else float(fd_step)
    if not 0 < h <= 0.5:
        raise InputError(f"fd_step = {fd_step!r}: must be in (0, 0.5] coded units")
    if fd_scheme not in ("central", "forward"):
        raise InputError(f"fd_scheme = {fd_scheme!r}: expected 'central' or 'forward'")
    if max_evals is not None and max_evals < 1:
        raise InputError(f"max_evals = {max_evals!r}: must be >= 1 or None")
    if not max_iter >= 1:
        raise InputError(f"max_iter = {max_iter!r}: must be >= 1")
    if not penalty > 0:
        raise InputError(f"penalty = {penalty!r}: must be > 0")
    if not constraint_tol > 0:
        raise InputError(f"constraint_tol = {constraint_tol!r}: must be > 0")
    prob = _Problem(evaluate, bnds, key, constraints, penalty, max_evals, h, fd_scheme)
    n = len(bnds.names)
    z0 = to_coded(start, bnds)
    names = list(bnds.names)
    traj: list[dict[str, float]] = []

    def record(z) -> None:
        f = prob.f(z)
        row = {"iteration": len(traj), **from_coded(z, bnds), "objective": f}
        traj.append(row)
        if callback is not None:
            callback(dict(row))

    def cb(intermediate_result) -> None:
        record(np.asarray(intermediate_result.x, dtype=float))

    opts = _method_options(method, max_iter, n)
    opts.update(options or {})
    box = Bounds(-np.ones(n), np.ones(n))
    has_g = bool(prob.constraints)
    t0 = time.perf_counter()
    success, message, z_best = False, "", z0
    try:
        record(z0)
        if method in CONSTRAINED_METHODS:
            cons: Any = []
            if has_g:
                if method == "SLSQP":
                    cons = [{"type": "ineq", "fun": prob.g, "jac": prob.jac_g}]
                elif method == "trust-constr":
                    cons = [NonlinearConstraint(prob.g, 0.0, np.inf, jac=prob.jac_g)]
                else:
                    cons = [NonlinearConstraint(prob.g, 0.0, np.inf)]
            jac = prob.grad_f if method in GRADIENT_METHODS else None
            if method == "trust-constr":
                import warnings

                with warnings.catch_warnings():  # delta_grad == 0 with FD gradients at kinks
                    warnings.simplefilter("ignore", UserWarning)
                    res = minimize(prob.f, z0, method=method, jac=jac, bounds=box,
                                   constraints=cons, options=opts, callback=cb)  # fmt: skip
            else:
                res = minimize(prob.f, z0, method=method, jac=jac, bounds=box,
                               constraints=cons, options=opts, callback=cb)  # fmt: skip
        else:
            res = _penalty_search(prob, method, z0, opts, box, cb, constraint_tol)
        success, message, z_best = bool(res.success), str(res.message), np.asarray(res.x)
    except _Budget:
        success = False
        message = f"stopped: max_evals = {max_evals} distinct evaluations used"
        z_best = _best_seen(prob, names, bnds, z0)
    wall = time.perf_counter() - t0
    z_best = np.clip(z_best, -1.0, 1.0)
    key_best = tuple(float(v) for v in z_best)
    if key_best in prob.cache:
        f_best, g_best, resp = prob.cache[key_best]
    else:  # one more evaluation, outside the budget
        prob.max_evals = None
        f_best, g_best, resp = prob.point(z_best)
    if traj[-1]["objective"] != f_best or any(
        traj[-1][k] != v for k, v in from_coded(z_best, bnds).items()
    ):
        record(z_best)
    viol = float(np.max(np.maximum(-g_best, 0.0))) if g_best.size else 0.0
    return NLPResult(
        method=method,
        objective_name=key,
        start_label=start_label,
        start=start,
        optimum=from_coded(z_best, bnds),
        optimum_coded=z_best,
        objective=f_best,
        iterations=len(traj) - 1,
        evaluations=len(prob.cache),
        calls=prob.calls,
        wall_s=wall,
        success=success,
        message=message,
        max_violation=viol,
        trajectory=pd.DataFrame(traj, columns=["iteration", *names, "objective"]),
        history=pd.DataFrame(prob.rows,
                             columns=["evaluation", *names, "objective", "max_violation"]),
        bounds=bnds.levels,
        fd_step=h if method in GRADIENT_METHODS else None,
        penalty=prob.penalty if (has_g and method not in CONSTRAINED_METHODS) else None,
        responses=dict(resp),
    )  # fmt: skip


def _penalty_search(prob: _Problem, method, z0, opts, box, cb, tol: float):
    """L-BFGS-B / Nelder–Mead on the augmented Lagrangian (method of multipliers).

    Round k minimizes ``f_pen`` with multipliers ``lam`` and weight ``mu``; then
    ``lam <- max(0, lam - mu g)`` and, when the violation has not fallen to a quarter,
    ``mu <- 10 mu``. A plain quadratic penalty needs ``mu -> inf`` to reach the
    constrained optimum (and then conditions the problem badly); the multipliers reach
    it with a moderate ``mu``. Without constraints this is one plain round.
    """
    from scipy.optimize import minimize

    z = np.asarray(z0, dtype=float)
    m = prob.g(z).size
    prob.lam = np.zeros(m)
    viol_prev = math.inf
    res = None
    for k in range(_MAX_ROUNDS if m else 1):
        o = dict(opts)
        if method == "Nelder-Mead":
            o.setdefault("initial_simplex", _initial_simplex(z, 0.25 if k == 0 else 0.1))
            res = minimize(prob.f_pen, z, method=method, bounds=box, options=o, callback=cb)
        else:
            res = minimize(prob.f_pen, z, method=method, jac=prob.grad_f_pen, bounds=box,
                           options=o, callback=cb)  # fmt: skip
        z = np.clip(np.asarray(res.x, dtype=float), -1.0, 1.0)
        if not m:
            break
        g = prob.g(z)
        viol = float(np.max(np.maximum(-g, 0.0)))
        lam_new = np.maximum(prob.lam - prob.penalty * g, 0.0)
        if viol <= tol and np.allclose(lam_new, prob.lam, rtol=1e-2, atol=1e-6):
            break
        prob.lam = lam_new
        if viol > 0.25 * viol_prev:
            prob.penalty *= 10.0
        viol_prev = viol
    res.x = z
    return res


_MAX_ROUNDS = 8


def _best_seen(prob: _Problem, names, bnds, z0) -> np.ndarray:
    """Best feasible (else least violating) point evaluated so far."""
    if not prob.cache:
        return z0
    items = list(prob.cache.items())
    viol = [float(np.max(np.maximum(-g, 0.0))) if g.size else 0.0 for _, (_, g, _) in items]
    feasible = [i for i, v in enumerate(viol) if v <= 1e-9]
    pool = feasible or [int(np.argmin(viol))]
    best = min(pool, key=lambda i: items[i][1][0])
    return np.array(items[best][0])


# ---------------------------------------------------------------------------- evaluator


def _parse_force_key(name: str) -> tuple[str, float] | None:
    """``"rebound_N@0.3"`` -> ("rebound_N", 0.3); None for other names."""
    side, sep, v = name.partition("@")
    if not sep:
        return None
    if side not in ("rebound_N", "compression_N"):
        raise InputError(f"force response {name!r}: expected rebound_N@V or compression_N@V")
    try:
        vel = float(v)
    except ValueError:
        raise InputError(f"force response {name!r}: velocity {v!r} is not a number") from None
    if not vel > 0:
        raise InputError(f"force response {name!r}: velocity must be > 0 m/s")
    return side, vel


SPECTRUM_RESPONSES = ("vibration_db", "peak_hz", "soft_peak_db", "band_rms", "band_rms_db")


def simulation_evaluator(
    base_params,
    factor_paths: Mapping[str, str],
    *,
    seed: int = 1,
    duration: float | None = None,
    responses: Sequence[str] = ("vibration_db", "soft_peak_db", "band_rms"),
    cache: dict | None = None,
    band: tuple[float, float] | None = None,
    sharpness_db: float = 1.0,
    solver: str = "fast",
) -> Callable[[Mapping[str, float]], dict[str, Any]]:
    """A default ``evaluate`` on the simulation (no run store; an in-memory cache).

    Parameters
    ----------
    base_params : Params
        Everything that is not a factor.
    factor_paths : dict
        ``{factor name: parameter path}``, e.g. ``{"Q1": "valves.piston_intake.Q1"}``.
    seed : int
        The one excitation seed of every evaluation (common random numbers).
    duration : float, optional
        Simulated time [s]; default ``excitation.duration``.
    responses : sequence of str
        Spectrum responses are always returned (``vibration_db`` [dB], ``peak_hz``,
        ``soft_peak_db`` [dB], ``band_rms`` [m/s^2], ``band_rms_db`` = 20 log10 band_rms);
        dyno forces are computed only when asked, as ``"rebound_N@V"`` /
        ``"compression_N@V"`` (gas force removed, V in m/s).
    cache : dict, optional
        Shared cache ``{settings key: responses}``; a new one by default. Repeated
        settings are free.
    band : (float, float), optional
        Band [Hz]; default ``analysis.band_lo/hi``.
    sharpness_db : float
        Softness of ``soft_peak_db`` [dB] (:func:`engine.signal.soft_peak_db`).
    solver : str
        Simulation solver.

    Returns
    -------
    callable
        ``evaluate(settings) -> dict``; raises SolverError when a run fails.
        ``evaluate.cache`` is the cache, ``evaluate.n_runs`` counts simulations.
    """
    from engine.params import parameter_spec, refuse_inactive

    for path in factor_paths.values():
        parameter_spec(path)  # raises ParameterError for unknown paths
    refuse_inactive(base_params, factor_paths.values(), "factor")
    forces = [fk for r in responses if (fk := _parse_force_key(r)) is not None]
    unknown = [r for r in responses if "@" not in r and r not in SPECTRUM_RESPONSES]
    if unknown:
        raise InputError(
            f"responses {unknown}: expected {', '.join(SPECTRUM_RESPONSES)} or rebound_N@V, "
            "compression_N@V"
        )
    store: dict = {} if cache is None else cache
    an = base_params.analysis
    bnd = (an.band_lo, an.band_hi) if band is None else (float(band[0]), float(band[1]))

    def evaluate(settings: Mapping[str, float]) -> dict[str, Any]:
        from engine.characteristic import dyno_point
        from engine.signal import band_peak_db, band_rms, soft_peak_db
        from engine.simulate import simulate

        unknown_f = [k for k in settings if k not in factor_paths]
        if unknown_f:
            raise InputError(f"settings {unknown_f}: not among the factors {list(factor_paths)}")
        key = tuple(sorted((k, float(v)) for k, v in settings.items()))
        if key in store:
            return store[key]
        params = base_params.with_values({factor_paths[k]: float(v) for k, v in settings.items()})
        res = simulate(params, solver=solver, duration=duration, seed=seed)
        evaluate.n_runs += 1
        if not res.ok or res.spectrum is None:
            raise SolverError(f"simulation failed at {dict(settings)}: {res.message}")
        level, peak_hz = band_peak_db(res.spectrum, bnd)
        rms = band_rms(res.spectrum, bnd)
        out: dict[str, Any] = {
            "vibration_db": level,
            "peak_hz": peak_hz,
            "soft_peak_db": soft_peak_db(res.spectrum, bnd, sharpness_db),
            "band_rms": rms,
            "band_rms_db": 20 * math.log10(rms) if rms > 0 else -math.inf,
        }
        by_v: dict[float, Any] = {}
        for side, vel in forces:
            if vel not in by_v:
                by_v[vel] = dyno_point(params, vel, solver=solver)
            out[f"{side}@{vel:g}"] = getattr(by_v[vel], side)
        store[key] = out
        return out

    evaluate.cache = store  # type: ignore[attr-defined]
    evaluate.n_runs = 0  # type: ignore[attr-defined]
    return evaluate


def baseline_forces(params, velocities: Sequence[float] = (0.1, 0.3, 1.0)) -> dict[str, float]:
    """Dyno forces of ``params`` as response keys ``rebound_N@V`` / ``compression_N@V`` [N]."""
    from engine.characteristic import characteristic

    out = {}
    for p in characteristic(params, velocities):
        out[f"rebound_N@{p.velocity:g}"] = p.rebound_N
        out[f"compression_N@{p.velocity:g}"] = p.compression_N
    return out


def force_constraint(baseline: Mapping[str, float], tolerance_pct: float = 5.0) -> Constraint:
    """Constraint: every force response within ``tolerance_pct`` of its baseline.

    Returns ``g(settings, responses) = tol - |F/F_base - 1|`` per key (fractions, so
    0.05 - 0.01 = 0.04 when a force is 1 % off at a 5 % tolerance); feasible where >= 0.
    """
    if not tolerance_pct > 0:
        raise InputError(f"tolerance_pct = {tolerance_pct!r}: must be > 0 %")
    base = {k: float(v) for k, v in baseline.items()}
    zero = [k for k, v in base.items() if v == 0]
    if zero or not base:
        raise InputError(f"baseline forces must be non-empty and non-zero, got zero for {zero}")
    tol = tolerance_pct / 100.0

    def g(settings: Mapping[str, float], responses: Mapping[str, Any]) -> np.ndarray:
        missing = [k for k in base if k not in responses]
        if missing:
            raise InputError(f"force constraint: responses lack {missing}; ask the evaluator")
        return np.array([tol - abs(float(responses[k]) / b - 1.0) for k, b in base.items()])

    g.keys = list(base)  # type: ignore[attr-defined]
    return g


# ---------------------------------------------------------------------------- tables


def run_starts(
    evaluate: Evaluate,
    bounds: Mapping[str, Sequence[float] | Factor],
    starts: Mapping[str, Mapping[str, float]],
    methods: Sequence[str] = METHODS,
    **kwargs: Any,
) -> dict[tuple[str, str], NLPResult]:
    """Every method from every start; ``{(method, start): NLPResult}``.

    ``kwargs`` go to :func:`minimize_on_simulation` (objective, constraints, ...). The
    evaluator's own cache (if any) is shared, so later searches reuse earlier points;
    ``evaluations`` in each result still counts the points that search asked for.
    """
    if not starts:
        raise InputError("starts: give at least one start, e.g. {'A': {...}, 'B': {...}}")
    out = {}
    for m in methods:
        for label, x0 in starts.items():
            out[(m, label)] = minimize_on_simulation(
                evaluate, bounds, x0, method=m, start_label=label, **kwargs
            )
    return out


def benchmark_table(
    results: Mapping[tuple[str, str], NLPResult] | Iterable[NLPResult],
) -> pd.DataFrame:
    """The paper's benchmark table: method x start with cost and optimum."""
    rows = []
    for r in _results_list(results):
        rows.append({
            "method": r.method,
            "start": r.start_label,
            "objective_name": r.objective_name,
            "iterations": r.iterations,
            "evaluations": r.evaluations,
            **{f"opt_{k}": v for k, v in r.optimum.items()},
            "objective": r.objective,
            "max_violation": r.max_violation,
            "wall_s": r.wall_s,
            "success": r.success,
            "message": r.message,
        })  # fmt: skip
    return pd.DataFrame(rows)


def benchmark(
    evaluate: Evaluate,
    bounds: Mapping[str, Sequence[float] | Factor],
    starts: Mapping[str, Mapping[str, float]],
    methods: Sequence[str] = METHODS,
    **kwargs: Any,
) -> pd.DataFrame:
    """:func:`run_starts` then :func:`benchmark_table` (one row per method and start)."""
    return benchmark_table(run_starts(evaluate, bounds, starts, methods, **kwargs))


def _results_list(results) -> list[NLPResult]:
    items = list(results.values()) if isinstance(results, Mapping) else list(results)
    if not items or not all(isinstance(r, NLPResult) for r in items):
        raise InputError("results: give NLPResult objects (a list or run_starts' dict)")
    return items


def repeatability(
    results: Mapping[tuple[str, str], NLPResult] | Iterable[NLPResult],
    tol_coded: float = 0.1,
) -> dict[str, Any]:
    """Do the starts reach the same optimum? Verdict per method and overall.

    Two optima agree when every factor differs by at most ``tol_coded`` coded units
    (0.1 = 5 % of a factor's range). Per method: the largest coded difference per factor
    over all pairs of starts, the objective spread, ``repeatable`` (bool).

    Returns
    -------
    dict
        ``{"tol_coded", "methods": {method: {...}}, "repeatable": bool, "statement"}``.
    """
    if not tol_coded > 0:
        raise InputError(f"tol_coded = {tol_coded!r}: must be > 0")
    by_method: dict[str, list[NLPResult]] = {}
    for r in _results_list(results):
        by_method.setdefault(r.method, []).append(r)
    out: dict[str, Any] = {}
    for m, rs in by_method.items():
        zs = np.array([r.optimum_coded for r in rs])
        names = list(rs[0].bounds)
        spread = zs.max(axis=0) - zs.min(axis=0)
        objs = [r.objective for r in rs]
        ok = bool(np.all(spread <= tol_coded))
        out[m] = {
            "starts": [r.start_label for r in rs],
            "max_coded_difference": {n: float(s) for n, s in zip(names, spread, strict=True)},
            "objective_spread": float(max(objs) - min(objs)),
            "repeatable": ok,
        }
    all_ok = all(v["repeatable"] for v in out.values())
    bad = [m for m, v in out.items() if not v["repeatable"]]
    statement = (
        f"every method reached the same optimum from every start within {tol_coded:g} coded units"
        if all_ok
        else f"starts disagree by more than {tol_coded:g} coded units for: {', '.join(bad)}"
    )
    return {"tol_coded": tol_coded, "methods": out, "repeatable": all_ok, "statement": statement}


def agreement(
    nlp_optimum: Mapping[str, float],
    rsm_optimum: Mapping[str, float],
    bounds: Mapping[str, Sequence[float] | Factor],
    scatter_db: float,
    *,
    tol_coded: float = 0.1,
    nlp_response: float | None = None,
    rsm_response: float | None = None,
    evaluate: Evaluate | None = None,
    response: str = "vibration_db",
    k_scatter: float = 1.0,
) -> dict[str, Any]:
    """Compare the NLP and response-surface optima in settings and in simulated response.

    Parameters
    ----------
    nlp_optimum, rsm_optimum : dict
        Settings in natural units.
    bounds : dict
        The factor box (for coded distances).
    scatter_db : float
        Seed-to-seed standard deviation of the response [same unit], > 0.
    tol_coded : float
        Largest coded difference per factor for the settings to agree.
    nlp_response, rsm_response : float, optional
        Simulated responses at the optima; evaluated with ``evaluate`` when missing.
    evaluate : callable, optional
        Used (with the study's seed) for missing responses.
    response : str
        Response key read from ``evaluate``'s output.
    k_scatter : float
        The responses agree when ``|difference| <= k_scatter * scatter_db``.

    Returns
    -------
    dict
        ``coded_difference`` per factor, ``max_coded_difference``, ``settings_agree``,
        ``nlp_response``, ``rsm_response``, ``response_difference``,
        ``difference_in_scatter`` (difference / scatter), ``response_agree``, ``agrees``
        (both), ``statement``.
    """
    bnds = _check_bounds(bounds)
    a = _check_start(nlp_optimum, bnds)
    b = _check_start(rsm_optimum, bnds)
    if not scatter_db > 0:
        raise InputError(f"scatter_db = {scatter_db!r}: must be > 0 (the seed-to-seed std)")
    if not tol_coded > 0:
        raise InputError(f"tol_coded = {tol_coded!r}: must be > 0")
    diff = to_coded(a, bnds) - to_coded(b, bnds)
    coded = {n: float(d) for n, d in zip(bnds.names, diff, strict=True)}
    settings_ok = bool(np.all(np.abs(diff) <= tol_coded))
    for label, val in (("nlp_response", nlp_response), ("rsm_response", rsm_response)):
        if val is None and evaluate is None:
            raise InputError(f"{label}: give the value or an evaluate to simulate it")
    r_a = float(nlp_response) if nlp_response is not None else float(evaluate(a)[response])
    r_b = float(rsm_response) if rsm_response is not None else float(evaluate(b)[response])
    d = r_a - r_b
    resp_ok = bool(abs(d) <= k_scatter * scatter_db)
    agrees = settings_ok and resp_ok
    if agrees:
        statement = (
            f"the optima agree: every factor within {tol_coded:g} coded units, response "
            f"difference {d:+.2f} within {k_scatter:g} x scatter {scatter_db:.2f}"
        )
    elif resp_ok:
        statement = (
            f"the settings differ (max {np.max(np.abs(diff)):.2f} coded units) but the "
            f"simulated responses differ by only {d:+.2f} (scatter {scatter_db:.2f}): the "
            "response is flat between them"
        )
    else:
        statement = (
            f"the optima disagree: response difference {d:+.2f} exceeds {k_scatter:g} x "
            f"scatter {scatter_db:.2f}; max coded difference {np.max(np.abs(diff)):.2f}"
        )
    return {
        "tol_coded": tol_coded,
        "coded_difference": coded,
        "max_coded_difference": float(np.max(np.abs(diff))),
        "settings_agree": settings_ok,
        "nlp_response": r_a,
        "rsm_response": r_b,
        "response_difference": d,
        "scatter": float(scatter_db),
        "difference_in_scatter": d / scatter_db,
        "response_agree": resp_ok,
        "agrees": agrees,
        "statement": statement,
    }
