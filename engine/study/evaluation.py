"""Evaluation of one run (the task a worker runs): compensation, vibration test, dyno test.

:func:`evaluate` is module level with plain dicts in and out, so it pickles for a
spawn/forkserver process pool and for Dask. Compensation (``goals.hold = "compensate"``):
before its simulation, a run re-tunes its compensating parameters on the dyno test so that
the held forces equal the baseline's (:func:`compensate`): one parameter and one point by
:func:`scipy.optimize.brentq`, the curve (1-4 parameters, every held force) by bounded
least squares on the relative force errors (:func:`scipy.optimize.least_squares`),
restarted from other starts (the box's centre, a small Latin hypercube) when the first
start misses the tolerance, within a stated budget of force evaluations. A run whose best
compensation leaves a force outside the tolerance is not a failure: it is simulated with
its best compensation and its record says ``compensable: False``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from engine.errors import DamperlabError

#: least squares: finite-difference step of the Jacobian, as a fraction of each bound range
#: (the dyno forces come from a fixed-step simulation: a step far above its round-off)
DIFF_STEP = 5e-3
#: least squares: most iterations (``max_nfev``) per compensating parameter of one start;
#: with a budget (restarts) also the most distinct force evaluations of one start
MAX_EVALUATIONS_PER_PARAMETER = 25
#: restarts: candidate starts per compensating parameter (a Latin hypercube in the
#: parameters' box, besides its centre)
RESTART_CANDIDATES_PER_PARAMETER = 2
#: the Latin hypercube's seed (fixed: the same run gives the same starts)
RESTART_SEED = 14
#: a candidate start this close (scaled to [0, 1], max norm) to an earlier start or
#: solution is skipped
RESTART_SEPARATION = 0.1


def _points(comp: Mapping[str, Any]) -> list[tuple[float, str, float]]:
    """(velocity [m/s], direction, target force magnitude [N]) the compensation holds."""
    if "points" in comp:
        return [(float(p["velocity"]), p["direction"], abs(float(p["target_N"])))
                for p in comp["points"]]  # fmt: skip
    return [(float(comp["velocity"]), comp["direction"], abs(float(comp["target_N"])))]


def _parameters(comp: Mapping[str, Any]) -> list[tuple[str, float, float]]:
    """(path, low, high) of each compensating parameter."""
    if "parameters" in comp:
        return [(p["path"], float(p["low"]), float(p["high"])) for p in comp["parameters"]]
    return [(comp["parameter"], float(comp["low"]), float(comp["high"]))]


def _force_model(params, paths, points, *, solver: str, amplitude_m: float):
    """``forces(x) -> [N]``: the held forces' magnitudes with the parameters ``paths`` at
    ``x`` (one dyno simulation per distinct velocity, cached), and the cache."""
    from engine.characteristic import dyno_point

    velocities = sorted({v for v, _, _ in points})
    seen: dict[tuple[float, ...], list[float]] = {}

    def forces(x: Sequence[float]) -> list[float]:
        key = tuple(float(v) for v in x)
        if key not in seen:
            p = params.with_values(dict(zip(paths, key, strict=True)))
            dyno = {v: dyno_point(p, v, amplitude_m=amplitude_m, solver=solver) for v in velocities}
            seen[key] = [
                abs(dyno[v].compression_N if d == "compression" else dyno[v].rebound_N)
                for v, d, _ in points
            ]
        return seen[key]

    return forces, seen


def _root(forces: Callable, low: float, high: float, target: float, xtol: float) -> float:
    """One parameter, one force: the root of force - target in [low, high] (brentq), or
    the bound whose force is nearer the target when the bracket cannot reach it."""
    from scipy.optimize import brentq

    f_lo = forces([low])[0] - target
    f_hi = forces([high])[0] - target
    if f_lo * f_hi > 0:
        return low if abs(f_lo) <= abs(f_hi) else high
    return float(brentq(lambda v: forces([v])[0] - target, low, high, xtol=xtol))


class _BudgetSpent(Exception):
    """The compensation's force-evaluation budget is spent."""


def _latin_hypercube(n_points: int, dim: int, seed: int) -> np.ndarray:
    """``n_points`` points in [0, 1]^dim, one in each of ``n_points`` strata per axis."""
    rng = np.random.default_rng(seed)
    u = rng.random((n_points, dim))
    strata = np.column_stack([rng.permutation(n_points) for _ in range(dim)])
    return (strata + u) / n_points


def _least_squares(
    forces: Callable,
    bounds: Sequence[tuple[float, float]],
    start: Sequence[float],
    targets: Sequence[float],
    *,
    tolerance: float | None = None,
    max_evaluations: int | None = None,
) -> tuple[list[float], int]:
    """Bounded least squares on the relative force errors, variables scaled to [0, 1]:
    (the values, the number of starts).

    The first start is ``start`` (the base set's values). With ``max_evaluations`` (the
    budget: distinct force evaluations over every start) and ``tolerance`` (fraction),
    each start may spend at most :data:`MAX_EVALUATIONS_PER_PARAMETER` evaluations per
    parameter, and a first solution whose worst relative error is above the tolerance is
    followed by restarts from the box's centre and a Latin hypercube of
    :data:`RESTART_CANDIDATES_PER_PARAMETER` points per parameter (fixed seed), the
    candidate farthest (max norm) from every earlier start and solution first (one closer
    than :data:`RESTART_SEPARATION` is skipped), until a solution holds the tolerance or
    the budget is spent. The best solution (smallest worst error) is kept. Without
    ``max_evaluations``: the first start only, limited by ``max_nfev`` alone (the
    compensation of runs stored before the restarts).
    """
    from scipy.optimize import least_squares

    lo = np.array([b[0] for b in bounds], dtype=float)
    span = np.array([b[1] - b[0] for b in bounds], dtype=float)
    t = np.asarray(targets, dtype=float)
    n = len(bounds)
    # scaled point u -> worst |relative error| (keyed by u, so a point found here is
    # looked up again exactly: lo + span * u is recomputed the same way everywhere)
    worst: dict[tuple[float, ...], float] = {}
    cap = {"left": math.inf}  # evaluations this start may still spend

    def residuals(u: np.ndarray) -> np.ndarray:
        x = lo + span * np.asarray(u, dtype=float)
        key = tuple(float(v) for v in u)
        if key not in worst:
            if cap["left"] <= 0:
                raise _BudgetSpent
            cap["left"] -= 1
        r = (np.asarray(forces(x), dtype=float) - t) / t
        worst[key] = float(np.max(np.abs(r))) if np.all(np.isfinite(r)) else math.inf
        return r

    def solve(u0: np.ndarray) -> np.ndarray:
        """One start; when its evaluations run out, its best evaluated point."""
        before = set(worst)
        if max_evaluations is not None:
            per_start = MAX_EVALUATIONS_PER_PARAMETER * n
            cap["left"] = min(per_start, max_evaluations - len(worst))
        try:
            res = least_squares(
                residuals,
                u0,
                bounds=(0.0, 1.0),
                diff_step=DIFF_STEP,
                x_scale=1.0,
                xtol=1e-4,
                ftol=1e-6,
                max_nfev=MAX_EVALUATIONS_PER_PARAMETER * n,
            )
            return np.clip(res.x, 0.0, 1.0)
        except _BudgetSpent:
            mine = [k for k in worst if k not in before] or list(worst)
            best = min(mine, key=worst.__getitem__)
            return np.array(best, dtype=float)

    def error_of(u: np.ndarray) -> float:
        return worst.get(tuple(float(v) for v in u), math.inf)

    u0 = np.clip((np.asarray(start, dtype=float) - lo) / span, 0.0, 1.0)
    best = solve(u0)
    tried = [u0, best]
    starts = 1
    tol = math.inf if tolerance is None else float(tolerance) + 1e-11
    if max_evaluations is not None and error_of(best) > tol:
        cands = list(
            np.vstack(
                [
                    np.full(n, 0.5),
                    _latin_hypercube(RESTART_CANDIDATES_PER_PARAMETER * n, n, RESTART_SEED),
                ]
            )
        )
        while cands and len(worst) < max_evaluations and error_of(best) > tol:
            gaps = [min(float(np.max(np.abs(c - v))) for v in tried) for c in cands]
            i = int(np.argmax(gaps))
            u = cands.pop(i)
            if gaps[i] < RESTART_SEPARATION:
                break  # every candidate left is near a start or a solution
            sol = solve(u)
            starts += 1
            tried += [u, sol]
            if error_of(sol) < error_of(best):
                best = sol
    return [float(v) for v in lo + span * best], starts


def compensate(
    params, comp: Mapping[str, Any], *, solver: str = "fast", amplitude_m: float = 0.025
):
    """Re-tune the compensating parameters so the dyno forces at the held points equal the
    baseline's (``target_N``, magnitudes in N).

    ``comp``: the one-point form (``parameter``, ``low``, ``high``, ``velocity``,
    ``direction``, ``target_N``, ``xtol``: brentq) or the curve form (``parameters``: list of
    ``path``/``low``/``high``; ``points``: list of ``velocity``/``direction``/``target_N``:
    bounded least squares from the parameters' current values, restarted from other starts
    within ``max_evaluations`` when the first solution misses the tolerance:
    :func:`_least_squares`); ``tolerance`` (fraction): the verdict ``compensable``.

    Returns the re-tuned parameter set and a record: ``values`` ({path: value}),
    ``points`` (velocity, direction, force_N, target_N, error_pct), ``max_force_error_pct``
    (the worst remaining |relative force error|, %), ``compensable`` (it is within
    ``100 x tolerance``), ``method``, ``evaluations`` (distinct force evaluations, each a
    dyno test of every held velocity), ``starts`` (least-squares starts: 1 + restarts);
    with one parameter also ``parameter``, ``value`` and, of the first point,
    ``force_N``, ``target_N``, ``deviation_pct``. Never raises for an unreachable target:
    the best compensation is returned, marked not compensable.
    """
    pars = _parameters(comp)
    points = _points(comp)
    paths = [p for p, _, _ in pars]
    forces, seen = _force_model(params, paths, points, solver=solver, amplitude_m=amplitude_m)
    targets = [t for _, _, t in points]
    if "points" not in comp and len(pars) == 1:
        _, lo, hi = pars[0]
        xtol = float(comp.get("xtol") or 1e-4 * (hi - lo))
        x = [_root(forces, lo, hi, targets[0], xtol)]
        method, starts = "brentq", 1
    else:
        start = [float(params.get(p)) for p in paths]
        budget = comp.get("max_evaluations")
        x, starts = _least_squares(
            forces,
            [(lo, hi) for _, lo, hi in pars],
            start,
            targets,
            tolerance=float(comp.get("tolerance", 0.05)),
            max_evaluations=None if budget is None else int(budget),
        )
        method = "least_squares"
    got = forces(x)
    tol = float(comp.get("tolerance", 0.05))
    rows = [
        {
            "velocity": v,
            "direction": d,
            "force_N": f,
            "target_N": t,
            "error_pct": 100.0 * (f - t) / t,
        }
        for (v, d, t), f in zip(points, got, strict=True)
    ]
    worst = max(abs(r["error_pct"]) for r in rows)
    record: dict[str, Any] = {
        "method": method,
        "parameters": paths,
        "values": dict(zip(paths, x, strict=True)),
        "points": rows,
        "max_force_error_pct": worst,
        "compensable": bool(math.isfinite(worst) and worst <= 100.0 * tol + 1e-9),
        "evaluations": len(seen),
        "starts": starts,
    }
    if len(pars) == 1:
        record.update(
            {
                "parameter": paths[0],
                "value": x[0],
                "force_N": rows[0]["force_N"],
                "target_N": rows[0]["target_N"],
                "deviation_pct": rows[0]["error_pct"],
            }
        )
    return params.with_values(record["values"]), record


def task_params(task: Mapping[str, Any]):
    """(parameter set, compensation record or None) a task simulates: its parameters with
    the compensation applied (:func:`compensate`, when the task compensates)."""
    from engine.params import Params

    params = Params.from_dict(task["params"])
    if not task.get("compensation"):
        return params, None
    return compensate(
        params,
        task["compensation"],
        solver=task["solver"],
        amplitude_m=task["dyno_amplitude_m"],
    )


def evaluate(task: Mapping[str, Any]) -> dict[str, Any]:
    """Simulate one run (the worker's job): compensation, vibration test, dyno test.

    Never raises for a failed run: returns ``{"ok": False, "message": ...}`` (a solver
    failure, an invalid parameter set, a compensation out of reach, any exception).
    On success: ``metrics`` (JSON), ``spectrum`` meta in ``metrics["spectrum"]``,
    ``dyno`` (list of dyno points), ``compensation`` (record or None), ``arrays``
    (npz bytes: f, psd), ``wall_s``, ``worker``.
    """
    from engine.study.store import pid_label

    started = time.perf_counter()
    out: dict[str, Any] = {
        "ok": False,
        "message": "",
        "metrics": {},
        "dyno": [],
        "compensation": None,
        "arrays": None,
        "worker": pid_label(),
    }
    try:
        _evaluate(task, out)
    except DamperlabError as exc:
        out["ok"], out["message"] = False, str(exc)
    except Exception as exc:  # a worker must answer, whatever happened
        out["ok"], out["message"] = False, f"{type(exc).__name__}: {exc}"
    out["wall_s"] = time.perf_counter() - started
    return out


def _evaluate(task: Mapping[str, Any], out: dict[str, Any]) -> None:
    import dataclasses

    from engine.characteristic import dyno_point
    from engine.io import to_jsonable
    from engine.simulate import simulate
    from engine.study.store import pack_arrays

    solver = task["solver"]
    amp = task["dyno_amplitude_m"]
    if task.get("evaluator"):
        _evaluate_function(task, out)
        return
    params, out["compensation"] = task_params(task)
    result = simulate(params, solver=solver, wall_limit_s=task.get("wall_limit_s"))
    metrics = to_jsonable(result.metrics)
    if not result.ok or result.spectrum is None:
        out["metrics"] = metrics
        out["message"] = result.message or "the simulation gave no spectrum"
        return
    spec = result.spectrum
    metrics["spectrum"] = to_jsonable(
        {k: v for k, v in dataclasses.asdict(spec).items() if k not in ("f", "psd")}
    )
    out["metrics"] = metrics
    out["dyno"] = [
        dyno_point(params, v, amplitude_m=amp, solver=solver).as_dict() for v in task["dyno"]
    ]
    out["arrays"] = pack_arrays({"f": spec.f, "psd": spec.psd})
    out["ok"], out["message"] = True, ""


def _evaluate_function(task: Mapping[str, Any], out: dict[str, Any]) -> None:
    """A run by ``simulation.evaluator`` (a function of the flat parameters, no PSD)."""
    from engine.io import to_jsonable
    from engine.params import Params
    from engine.study.spec import load_evaluator

    fn = load_evaluator(task["evaluator"])
    flat = Params.from_dict(task["params"]).flat()
    res = fn(flat, [float(v) for v in task["dyno"]])
    out["metrics"] = to_jsonable(dict(res.get("metrics") or {}))
    out["dyno"] = [dict(p) for p in res.get("dyno") or []]
    out["ok"], out["message"] = True, ""
