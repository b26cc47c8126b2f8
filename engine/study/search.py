"""The nonlinear search of a study: :mod:`engine.nlp` on the study's own simulations.

The paper's second method searches the valve parameters directly on the simulation from
the study's two initial sets A and B and checks that it reaches the response surface's
optimum. This module is the bridge between a study and :mod:`engine.nlp`:

* :func:`study_problem` / :func:`study_evaluator`: ``evaluate(settings) -> responses``
  through the study's run store. Each evaluation is a run planned exactly like the
  design runs (:func:`engine.study.planning.point_run`: the study's seed, solver,
  duration, dyno velocities and compensation), so it has the run key a design run at
  the same settings would have. It is looked up in the store first and otherwise
  simulated (:func:`engine.study.execution.execute`) and committed the moment it ends: a
  second search costs no simulation for points already stored, and an interrupted one
  resumes. Responses are derived as the analysis derives them
  (:func:`engine.study.analysis.response_values` on the stored metrics, PSD and dyno
  points), plus the objectives of the search in the minimized response's band:
  ``vibration_db`` (hard peak), ``soft_peak_db`` (log-sum-exp, 1 dB softness) and
  ``band_rms``.
* The damping-force constraint is the study's: every held force (``goals.held``, a
  compensated one included: a point whose re-tuning cannot reach it is not compensable)
  within ``baseline x (1 +- goals.tolerance)``,
  the baseline read from the stored baseline run (:func:`engine.study.analysis.
  force_limits`). It holds the simulated force itself, so unlike the response-surface
  optimizer (``goals.margin = "confidence"``) it needs no margin for a fit's error.
* :func:`search_study`: every method from the starts (:func:`engine.nlp.run_starts`),
  the benchmark table (the paper's Tables 4/5), the repeatability verdict, the
  trajectories and the agreement with the response-surface optimum
  (:func:`engine.nlp.agreement`, scatter = the study's seed-to-seed std of the minimized
  response); optionally :func:`engine.compare.compare` of the original and the optimum
  over several seeds (the paper's headline). :func:`write_outcome` persists it in the
  study's output folder: ``search.json``, ``search_benchmark.csv``,
  ``search_trajectories.csv`` (one entry per objective, later runs of the same
  objective replace it).

Coded units of the search: the search box (the box of the design points and the factor
ranges, the region whose corners the study file checks) mapped to [-1, 1]; the
agreement's coded differences are in these units (0.1 = 5 % of a factor's range).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import json
import math
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from engine.errors import DamperlabError, InputError, SolverError, StudyError
from engine.factors import Factor
from engine.io import dumps, to_jsonable, write_text_atomic
from engine.study.analysis import force_limits, response_values, spectrum_of
from engine.study.execution import execute, open_executor
from engine.study.lock import RETRY_ADVICE, one_writer, study_lock
from engine.study.pipeline import run_pipeline
from engine.study.planning import baseline_run, point_run
from engine.study.store import RunStore

__all__ = [
    "OBJECTIVE_CHOICES",
    "SearchOutcome",
    "StudyProblem",
    "load_outcomes",
    "search_study",
    "study_evaluator",
    "study_problem",
    "write_outcome",
]

#: CLI objective name -> engine.nlp objective (response key of the evaluator)
OBJECTIVE_CHOICES = {"vibration": "vibration_db", "soft_peak": "soft_peak", "band_rms": "band_rms"}
SEARCH_JSON = "search.json"
BENCHMARK_CSV = "search_benchmark.csv"
TRAJECTORIES_CSV = "search_trajectories.csv"
#: soft-peak softness [dB] (engine.signal.soft_peak_db), as engine.nlp's default evaluator
SOFT_PEAK_DB = 1.0
#: largest constraint violation (fraction of a baseline force) counted as feasible
FEASIBLE_VIOLATION = 1e-4

Progress = Callable[[dict[str, Any]], None]


class _Inline(cf.Executor):
    """Runs each submitted task at once in this process (no pool to start)."""

    def submit(self, fn, /, *args, **kwargs):
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # the runner's task never raises; be safe anyway
            fut.set_exception(exc)
        return fut


# ----------------------------------------------------------------------------- problem


@dataclass
class StudyProblem:
    """The search problem of a study.

    Attributes
    ----------
    evaluate : callable
        ``evaluate(settings) -> responses`` through the run store (see module).
        Counters: ``evaluate.n_simulated`` (runs simulated), ``evaluate.n_stored``
        (found in the store), ``evaluate.n_calls``.
    bounds : dict
        ``{factor: Factor}``: the search box (:func:`search_factors`), natural units.
    starts : dict
        ``{"A": settings, "B": settings}`` (``study.starts``).
    constraints : list
        :func:`engine.nlp.force_constraint` of the held forces (empty with ``hold = "none"``).
    limits : dict
        ``{force response: (low, high)}`` [N] that the constraint enforces.
    baseline_values : dict
        The baseline run's responses.
    band : (float, float)
        Band of the objectives [Hz] (the minimized response's).
    minimize : str
        The study's minimized response (compared with the response surface's optimum).
    """

    study: Any
    evaluate: Callable[[Mapping[str, float]], dict[str, Any]]
    bounds: dict[str, Factor]
    starts: dict[str, dict[str, float]]
    constraints: list
    limits: dict[str, tuple[float, float]]
    baseline_values: dict[str, float]
    band: tuple[float, float]
    minimize: str


def search_factors(study) -> dict[str, Factor]:
    """The search box as factors: each factor's range widened to the design points
    (natural units), its scale kept (the search codes a log factor over log10)."""
    tab = study.build_design().table
    return {
        f.name: replace(
            f, low=min(f.low, float(tab[f.name].min())), high=max(f.high, float(tab[f.name].max()))
        )
        for f in study.factors
    }


def search_bounds(study) -> dict[str, tuple[float, float]]:
    """The search box ``{name: (low, high)}`` (natural units) of :func:`search_factors`."""
    return {n: (f.low, f.high) for n, f in search_factors(study).items()}


def objective_band(study) -> tuple[float, float]:
    """Band [Hz] of the search objectives: the minimized response's (else the first
    spectral response's, else ``analysis.band_lo/hi``)."""
    m = study.response(study.goals.minimize)
    if m.band:
        return tuple(m.band)
    for r in study.responses:
        if r.band:
            return tuple(r.band)
    an = study.base_params.analysis
    return (an.band_lo, an.band_hi)


def study_evaluator(
    study,
    out_dir: str | Path,
    executor: cf.Executor | None = None,
    *,
    progress: Progress | None = None,
) -> Callable[[Mapping[str, float]], dict[str, Any]]:
    """``evaluate(settings) -> responses`` through the study's run store in ``out_dir``.

    Parameters
    ----------
    study : Study
    out_dir : path
        The study's output folder (its ``runs.sqlite``). The baseline run must be stored
        when the study compensates (``damperlab run`` first).
    executor : concurrent.futures.Executor, optional
        Where a missing run is simulated; default in this process. Thread-safe: searches
        may call it from several threads (one store connection per thread; a point asked
        for by two threads at once is simulated once). It holds the folder's lock
        (:func:`engine.study.lock.study_lock`) from here to ``evaluate.close()``: a
        folder another process writes is refused (:class:`engine.errors.StudyBusy`).
    progress : callable, optional
        ``progress({"key", "settings", "status": "stored"|"simulated", "wall_s"})`` after
        each evaluation that reached the store.

    Returns
    -------
    callable
        Responses: every study response by name (as the analysis derives them), and
        ``vibration_db`` [dB], ``peak_hz`` [Hz], ``soft_peak_db`` [dB], ``band_rms``
        [m/s^2] in :func:`objective_band`, ``compensation`` (re-tuned value or nan),
        ``key`` (the run key). Raises SolverError when the run failed.
    """
    from engine.signal import band_peak_db, band_rms, soft_peak_db

    out = Path(out_dir)
    ex = executor if executor is not None else _Inline()
    band = objective_band(study)
    held = contextlib.ExitStack()  # one writer until close()
    held.enter_context(study_lock(out, advice=RETRY_ADVICE, create=True))
    local = threading.local()
    lock = threading.Lock()
    inflight: dict[str, threading.Lock] = {}
    memo: dict[str, dict[str, Any]] = {}

    def close() -> None:
        for st in stores:
            with contextlib.suppress(Exception):
                st.close()
        stores.clear()
        held.close()  # the folder's lock

    def store() -> RunStore:
        st = getattr(local, "store", None)
        if st is None:
            st = local.store = RunStore(out)
            stores.append(st)
        return st

    stores: list[RunStore] = []
    try:
        base_rec = store().get(baseline_run(study).key)
    except BaseException:
        close()
        raise
    names = set(study.factor_names)

    def evaluate(settings: Mapping[str, float]) -> dict[str, Any]:
        unknown = [k for k in settings if k not in names]
        missing = [k for k in names if k not in settings]
        if unknown or missing:
            raise InputError(
                f"settings: give exactly the factors {study.factor_names}; "
                f"unknown {unknown}, missing {missing}"
            )
        plan = point_run(study, settings, base_rec)
        with lock:
            evaluate.n_calls += 1
            if plan.key in memo:
                return memo[plan.key]
            key_lock = inflight.setdefault(plan.key, threading.Lock())
        with key_lock:
            with lock:
                if plan.key in memo:
                    return memo[plan.key]
            st = store()
            t0 = time.perf_counter()
            stats = execute([plan], st, ex)
            rec = st.get(plan.key, arrays=True)
            if rec is None:
                raise SolverError(f"{plan.label}: not run ({'; '.join(stats.messages)})")
            status = "simulated" if stats.simulated else "stored"
            with lock:
                evaluate.n_simulated += stats.simulated
                evaluate.n_stored += stats.cached
        if not rec.ok:
            raise SolverError(f"{plan.label}: the run failed: {rec.message}")
        spec = spectrum_of(rec)
        if spec is None:
            raise SolverError(f"{plan.label}: the stored run has no spectrum")
        resp: dict[str, Any] = dict(response_values(study, rec, spec))
        level, peak = band_peak_db(spec, band)
        resp.update(
            {
                "vibration_db": level,
                "peak_hz": peak,
                "soft_peak_db": soft_peak_db(spec, band, SOFT_PEAK_DB),
                "band_rms": band_rms(spec, band),
                "compensation": float((rec.compensation or {}).get("value", math.nan)),
                "key": plan.key,
            }
        )
        with lock:
            memo[plan.key] = resp
        if progress is not None:
            progress(
                {
                    "key": plan.key,
                    "settings": dict(plan.settings),
                    "status": status,
                    "wall_s": time.perf_counter() - t0,
                }
            )
        return resp

    evaluate.n_calls = 0  # type: ignore[attr-defined]
    evaluate.n_simulated = 0  # type: ignore[attr-defined]
    evaluate.n_stored = 0  # type: ignore[attr-defined]
    evaluate.close = close  # type: ignore[attr-defined]
    evaluate.band = band  # type: ignore[attr-defined]
    return evaluate


def study_problem(
    study,
    out_dir: str | Path,
    executor: cf.Executor | None = None,
    *,
    baseline_values: Mapping[str, float] | None = None,
    progress: Progress | None = None,
) -> StudyProblem:
    """The evaluator, the search box, the starts and the study's force constraint.

    ``baseline_values``: the baseline run's responses (default: read from the store;
    StudyError when it is not stored yet).
    """
    from engine import nlp

    if baseline_values is None:
        with RunStore(out_dir) as st:
            rec = st.get(baseline_run(study).key, arrays=True)
        if rec is None or not rec.ok:
            why = "not in the store" if rec is None else f"failed: {rec.message}"
            raise StudyError(
                f"{out_dir}: the baseline run is {why}; run the study first (damperlab run)"
            )
        baseline_values = response_values(study, rec, spectrum_of(rec))
    try:  # the simulated forces are held, the compensated ones too (a point may not be)
        limits = force_limits(study, baseline_values, held_by_runs=False)
    except DamperlabError as exc:
        raise StudyError(f"force constraint: {exc}") from None
    constraints = []
    if limits:
        base = {name: float(abs(baseline_values[name])) for name in limits}
        constraints = [nlp.force_constraint(base, 100.0 * study.goals.tolerance)]
    evaluate = study_evaluator(study, out_dir, executor, progress=progress)
    return StudyProblem(
        study=study,
        evaluate=evaluate,
        bounds=search_factors(study),
        starts={k: dict(v) for k, v in study.starts.items()},
        constraints=constraints,
        limits=limits,
        baseline_values=dict(baseline_values),
        band=objective_band(study),
        minimize=study.goals.minimize,
    )


# ----------------------------------------------------------------------------- the search


@dataclass
class SearchOutcome:
    """What :func:`search_study` found (``to_dict`` is ``search.json``'s entry)."""

    objective: str
    results: dict[tuple[str, str], Any]
    benchmark: pd.DataFrame
    trajectories: pd.DataFrame
    repeatability: dict[str, Any]
    best: Any
    rsm_optimum: dict[str, Any] | None
    agreement: dict[str, Any]
    agreement_by_search: dict[str, dict[str, Any]]
    limits: dict[str, tuple[float, float]]
    bounds: dict[str, Factor]
    band: tuple[float, float]
    minimize: str
    n_simulated: int
    n_stored: int
    wall_s: float
    comparison: dict[str, Any] | None = None
    comparison_spectra: dict[str, Any] | None = None
    notes: list[str] = field(default_factory=list)
    analysis: Any = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (the keys of ``damperlab optimize --json``)."""
        b = self.best
        return to_jsonable(
            {
                "objective_name": self.objective,
                "minimize": self.minimize,
                "band_hz": list(self.band),
                "optimum": dict(b.optimum),
                "optimum_coded": {
                    n: float(v) for n, v in zip(b.bounds, b.optimum_coded, strict=True)
                },
                "objective": b.objective,
                "method": b.method,
                "start": b.start_label,
                "n_evals": b.evaluations,
                "iterations": b.iterations,
                "max_violation": b.max_violation,
                "feasible": b.max_violation <= FEASIBLE_VIOLATION,
                "responses_at_optimum": {k: v for k, v in b.responses.items() if k not in ("key",)},
                "held_force_change_pct": {
                    k: 100.0 * (float(b.responses[k]) / (0.5 * (lo + hi)) - 1.0)
                    for k, (lo, hi) in self.limits.items()
                    if k in b.responses
                },
                "rsm_optimum": self.rsm_optimum,
                "agreement": self.agreement,
                "agreement_by_search": self.agreement_by_search,
                "benchmark": self.benchmark.to_dict(orient="records"),
                "repeatability": self.repeatability,
                "limits": {k: list(v) for k, v in self.limits.items()},
                "bounds": {k: [v.low, v.high] for k, v in self.bounds.items()},
                "n_evals_total": int(self.benchmark["evaluations"].sum()),
                "n_simulated": self.n_simulated,
                "n_stored": self.n_stored,
                "wall_s": self.wall_s,
                "comparison": self.comparison,
                "notes": self.notes,
            }
        )


def _pick_best(results: Mapping[tuple[str, str], Any]):
    """Lowest objective among the feasible results (else the least violating)."""
    rs = list(results.values())
    feas = [r for r in rs if r.max_violation <= FEASIBLE_VIOLATION]
    if feas:
        return min(feas, key=lambda r: r.objective)
    return min(rs, key=lambda r: (r.max_violation, r.objective))


def _run_searches(problem: StudyProblem, starts, methods, workers, progress, kwargs):
    """:func:`engine.nlp.run_starts`; with ``workers > 1`` the searches run in threads."""
    from engine import nlp

    def one(m: str, label: str):
        res = nlp.run_starts(
            problem.evaluate, problem.bounds, {label: starts[label]}, [m], **kwargs
        )[(m, label)]
        if progress is not None:
            progress(
                {
                    "event": "search",
                    "method": m,
                    "start": label,
                    "evaluations": res.evaluations,
                    "iterations": res.iterations,
                    "objective": res.objective,
                    "wall_s": res.wall_s,
                }
            )
        return res

    if workers <= 1:
        if progress is None:
            return nlp.run_starts(problem.evaluate, problem.bounds, starts, methods, **kwargs)
        return {(m, s): one(m, s) for m in methods for s in starts}
    with cf.ThreadPoolExecutor(max_workers=workers) as pool:
        futs = {(m, s): pool.submit(one, m, s) for m in methods for s in starts}
        return {k: f.result() for k, f in futs.items()}


@one_writer  # one writer per study folder (engine.study.lock)
def search_study(
    study,
    out_dir: str | Path,
    *,
    methods: Sequence[str] = ("SLSQP",),
    starts: Sequence[str] = ("A", "B"),
    objective: str = "vibration",
    executor: cf.Executor | None = None,
    workers: int = 1,
    max_evals: int | None = 120,
    tol_coded: float = 0.1,
    compare_seeds: int = 0,
    analysis: Any = None,
    progress: Progress | None = None,
    write: bool = True,
    **nlp_kwargs: Any,
) -> SearchOutcome:
    """Search the study's factors on its simulations from the start sets.

    Parameters
    ----------
    study : Study
    out_dir : path
        The study's output folder; its run store must hold the baseline and the design
        runs (the response-surface optimum comes from them): ``damperlab run`` first.
    methods : sequence of str
        :data:`engine.nlp.METHODS` names.
    starts : sequence of str
        Labels of ``study.starts`` ("A", "B").
    objective : str
        ``vibration`` (hard band peak of the minimized response's band, dB),
        ``soft_peak`` (log-sum-exp over the band's bins, dB) or ``band_rms`` (m/s^2).
    executor : Executor, optional
        Where runs are simulated (default: in this process). ``workers > 1`` runs that
        many searches at once (threads), so give an executor with as many workers.
    max_evals : int or None
        Distinct evaluations per search.
    tol_coded : float
        Tolerance [coded units of the search box] of the repeatability and agreement.
    compare_seeds : int
        With N >= 2: :func:`engine.compare.compare` of the baseline and the NLP optimum
        (and of the baseline and the response-surface optimum) over seeds
        ``seed .. seed + N - 1`` (paired); the paper's headline. 0: skipped.
    analysis : StudyAnalysis, optional
        The study's analysis (default: :func:`engine.study.pipeline.run_pipeline`'s, which
        simulates the study's runs the store lacks, on ``executor``).
    progress : callable, optional
        Called after each finished search (``event = "search"``) and each evaluation.
    write : bool
        Persist with :func:`write_outcome`.
    nlp_kwargs
        Passed to :func:`engine.nlp.minimize_on_simulation` (fd_step, max_iter, ...).

    Returns
    -------
    SearchOutcome
    """
    from engine import nlp

    started = time.perf_counter()
    if objective not in OBJECTIVE_CHOICES:
        raise InputError(
            f"objective = {objective!r}: expected one of {', '.join(OBJECTIVE_CHOICES)}"
        )
    methods = list(dict.fromkeys(methods))
    bad = [m for m in methods if m not in nlp.METHODS]
    if not methods or bad:
        raise InputError(f"method {bad or methods!r}: expected one of {', '.join(nlp.METHODS)}")
    labels = list(dict.fromkeys(starts))
    bad = [s for s in labels if s not in study.starts]
    if not labels or bad:
        raise InputError(f"start {bad or labels!r}: expected {' or '.join(study.starts)}")
    if workers < 1:
        raise InputError(f"workers = {workers!r}: must be >= 1")
    if compare_seeds < 0 or compare_seeds == 1:
        raise InputError(f"compare_seeds = {compare_seeds!r}: 0 (skip) or >= 2 seeds")
    out = Path(out_dir)
    if analysis is None:
        ex = executor if executor is not None else _Inline()
        analysis = run_pipeline(study, out, executor=ex).analysis
    if not analysis.baseline.ok:
        raise StudyError(
            f"{out}: the baseline run is {analysis.baseline.status}; run the study first "
            "(damperlab run)"
        )
    ev_progress = None
    if progress is not None:

        def ev_progress(e: dict[str, Any]) -> None:
            progress({"event": "evaluation", **e})

    problem = study_problem(
        study,
        out,
        executor,
        baseline_values=analysis.baseline.values,
        progress=ev_progress,
    )
    notes: list[str] = []
    try:
        kwargs = {
            "objective": OBJECTIVE_CHOICES[objective],
            "constraints": problem.constraints or None,
            "max_evals": max_evals,
            **nlp_kwargs,
        }
        x0 = {s: problem.starts[s] for s in labels}
        results = _run_searches(problem, x0, methods, workers, progress, kwargs)
        table = nlp.benchmark_table(results)
        rep = nlp.repeatability(results, tol_coded=tol_coded)
        if len(labels) < 2:
            rep["repeatable"] = None
            rep["statement"] = f"one start ({labels[0]}) only: no repeatability verdict"
        trajectories = pd.concat(
            [r.trajectory.assign(method=m, start=s) for (m, s), r in results.items()],
            ignore_index=True,
        )
        best = _pick_best(results)
        if best.max_violation > FEASIBLE_VIOLATION:
            notes.append(
                f"no search ended feasible: the best violates a force limit by "
                f"{100 * best.max_violation:.2f} % of the baseline force"
            )
        rsm, agree, by_search = _agreement(
            study, analysis, problem, results, best, tol_coded, notes
        )
        table["max_coded_diff_to_rsm"] = [
            by_search.get(f"{r.method}/{r.start_label}", {}).get("max_coded_difference")
            for r in results.values()
        ]
        comparison = spectra = None
        if compare_seeds >= 2:
            comparison, spectra = _compare(study, analysis, best, rsm, compare_seeds, problem, out)
    finally:
        problem.evaluate.close()
    outcome = SearchOutcome(
        objective=nlp.OBJECTIVES[OBJECTIVE_CHOICES[objective]],
        results=results,
        benchmark=table,
        trajectories=trajectories,
        repeatability=rep,
        best=best,
        rsm_optimum=rsm,
        agreement=agree,
        agreement_by_search=by_search,
        limits=problem.limits,
        bounds=problem.bounds,
        band=problem.band,
        minimize=problem.minimize,
        n_simulated=problem.evaluate.n_simulated,
        n_stored=problem.evaluate.n_stored,
        wall_s=time.perf_counter() - started,
        comparison=comparison,
        comparison_spectra=spectra,
        notes=notes,
        analysis=analysis,
    )
    if write:
        write_outcome(outcome, out)
    return outcome


def _scatter_of(analysis, name: str) -> float | None:
    sc = analysis.scatter.get("responses", {}).get(name)
    if sc and sc.get("std") and sc["std"] > 0:
        return float(sc["std"])
    pe = analysis.scatter.get("pure_error_std")
    return float(pe) if pe else None


def _agreement(study, analysis, problem, results, best, tol_coded, notes):
    """Agreement of the NLP optima with the response surface's constrained optimum."""
    from engine import nlp

    m = problem.minimize
    opt = analysis.optimum
    if opt is None:
        notes.append("the response surface has no optimum (no fit of the minimized response)")
        return None, {"agrees": None, "statement": "no response-surface optimum"}, {}
    rsm_settings = dict(opt.settings)
    conf = analysis.confirmation
    rsm_sim = conf.run.value(m) if conf is not None and conf.ok else None
    if rsm_sim is None or not math.isfinite(rsm_sim):
        rsm_sim = float(problem.evaluate(rsm_settings)[m])  # the same run, without extra dyno
    rsm = {
        "settings": rsm_settings,
        "coded": nlp.to_coded(rsm_settings, problem.bounds).tolist(),
        "predicted": opt.fit(m),
        "simulated": rsm_sim,
        "feasible": opt.feasible,
        "margin": opt.margin,
        "active": list(opt.active),
    }
    scatter = _scatter_of(analysis, m)
    by_search: dict[str, dict[str, Any]] = {}
    if scatter is None:
        notes.append(f"no seed-to-seed scatter of {m} (scatter_seeds = 0): settings only")
    for (meth, s), r in results.items():
        if scatter is None:
            diff = nlp.to_coded(r.optimum, problem.bounds) - nlp.to_coded(
                rsm_settings, problem.bounds
            )
            a = {
                "coded_difference": dict(zip(problem.bounds, diff.tolist(), strict=True)),
                "max_coded_difference": float(np.max(np.abs(diff))),
                "settings_agree": bool(np.all(np.abs(diff) <= tol_coded)),
                "nlp_response": float(r.responses[m]),
                "rsm_response": rsm_sim,
                "response_difference": float(r.responses[m]) - rsm_sim,
                "agrees": bool(np.all(np.abs(diff) <= tol_coded)),
            }
        else:
            a = nlp.agreement(
                r.optimum,
                rsm_settings,
                problem.bounds,
                scatter,
                tol_coded=tol_coded,
                nlp_response=float(r.responses[m]),
                rsm_response=rsm_sim,
            )
        a["feasible"] = r.max_violation <= FEASIBLE_VIOLATION
        by_search[f"{meth}/{s}"] = a
    agree = dict(by_search[f"{best.method}/{best.start_label}"])
    agree["response"] = m
    return rsm, agree, by_search


def _compare(study, analysis, best, rsm, n_seeds: int, problem: StudyProblem, out_dir: Path):
    """engine.compare of the baseline and the NLP (and response-surface) optimum, each
    with the parameters its stored run was simulated with (compensation applied)."""
    from engine.compare import compare

    seeds = [study.simulation.seed + i for i in range(n_seeds)]
    band = objective_band(study)
    tol = 100.0 * study.goals.tolerance
    base = study.baseline_params
    keys = [("nlp", best.responses["key"])]
    if rsm is not None:
        conf = analysis.confirmation
        ok = conf is not None and conf.ok
        keys.append(("rsm", conf.run.key if ok else problem.evaluate(rsm["settings"])["key"]))
    with RunStore(out_dir, readonly=True) as st:
        cands = [(label, st.get(key).effective_parameter_set()) for label, key in keys]
    out: dict[str, Any] = {"seeds": seeds}
    spectra: dict[str, Any] = {}
    for label, params in cands:
        c = compare(
            base,
            params,
            seeds=seeds,
            band=band,
            tolerance_pct=tol,
            labels=("original", "optimized"),
            solver=study.simulation.solver,
        )
        out[label] = c.to_dict()
        out[label]["forces"] = c.forces.to_dict(orient="records")
        spectra[label] = {"f": c.f, "original": c.psd_a_mean, "optimized": c.psd_b_mean}
    return out, spectra


# ----------------------------------------------------------------------------- files


def write_outcome(outcome: SearchOutcome, out_dir: str | Path) -> dict[str, Path]:
    """Merge the outcome into ``search.json`` (one entry per objective) and rewrite
    ``search_benchmark.csv`` and ``search_trajectories.csv`` (every objective, with an
    ``objective_name`` column), atomically."""
    out = Path(out_dir)
    data = load_outcomes(out)
    entry = outcome.to_dict()
    entry["trajectories"] = to_jsonable(outcome.trajectories.to_dict(orient="records"))
    if outcome.comparison_spectra:
        entry["comparison_psd"] = to_jsonable(outcome.comparison_spectra)
    entry["written_at"] = time.time()
    data.setdefault("searches", {})[outcome.objective] = entry
    data["latest"] = outcome.objective
    paths = {"json": out / SEARCH_JSON, "benchmark": out / BENCHMARK_CSV}
    paths["trajectories"] = out / TRAJECTORIES_CSV
    write_text_atomic(paths["json"], dumps(data, indent=1))
    bench, traj = [], []
    for name, e in data["searches"].items():
        bench.append(pd.DataFrame(e["benchmark"]).assign(objective_name=name))
        traj.append(pd.DataFrame(e.get("trajectories") or []).assign(objective_name=name))
    write_text_atomic(
        paths["benchmark"], pd.concat(bench).to_csv(index=False, float_format="%.10g")
    )
    write_text_atomic(
        paths["trajectories"], pd.concat(traj).to_csv(index=False, float_format="%.10g")
    )
    return paths


def load_outcomes(out_dir: str | Path) -> dict[str, Any]:
    """``search.json`` of a study folder (``{}`` when there is none or it is unreadable)."""
    p = Path(out_dir) / SEARCH_JSON
    if not p.is_file():
        return {}
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return {}
    return data if isinstance(data, dict) and isinstance(data.get("searches"), dict) else {}


@contextlib.contextmanager
def search_executor(workers: int = 1) -> Iterator[cf.Executor | None]:
    """None (simulate in this process) for one worker, else a local process pool."""
    if workers <= 1:
        yield None
        return
    with open_executor("local", workers=workers) as ex:
        yield ex
