"""Follow-up stages: new designs where the optimum is, until it is confirmed (sequential RSM).

:func:`follow_up` runs the study (stage 1, resumed from the store), then stage after
stage: a CCD (or D-optimal runs) in a box of half-width ``radius`` (coded units of the
original study) centred on the current constrained optimum and kept inside the study's
factor ranges (``beyond``: the parameters' allowed ranges), its runs simulated through
the same run store (stored runs reused), a fit, an optimum and its confirmation run.

**Fit of a stage: the stage's region alone.** Each stage is fitted on the runs that lie
in its region (of any stage: the earlier runs inside it count), coded on the region (its
faces at ±1), without a block term. Why not every stage stacked with the stages as
blocks: a deterministic simulation with a common seed has no block effect to remove, and
what separates the stages is the global quadratic's lack of fit, which a block (a
constant per stage) cannot absorb; a local quadratic on a small region is right to
second order there, which is what moves the optimum onto the truth.

**Stopping.** A stage is *converged* when its optimum is ``interior`` (off every face of
its region, the study's bounds included), its confirmation ``holds_limits`` (every held
force within the tolerance of the baseline's) and it ``moved`` at most ``tol`` (default
0.05 coded, max norm) from the previous stage's optimum: two designs, the second local,
agree. (Stage 1 is never converged on its own: with a deterministic simulation there is
no pure error, so the quadratic's lack of fit is only seen by fitting again closer in;
its prediction intervals carry the lack of fit and are too wide to judge it, so
``agrees``, the minimized response's confirmation inside its prediction interval, is
reported, not used.) Otherwise the next stage is centred on the new optimum: with the
same radius when the optimum was on a face of its region (it moves; a region that would
repeat an earlier one is halved instead: an optimum on the study's bound), with half the
radius otherwise (a local model is closer), never below ``min_radius``.

It stops (:func:`stop_reason`, checked after every stage from stage 2 on, in this order)
when the stage is converged; when it has no optimum (its fit or optimizer failed); when
its fit of the minimized response is not significant
(the ANOVA's Model P-value above ``1 - confidence/100``: at this scale the response is
noise to a quadratic, its optimum means nothing); when its confirmation holds every limit
and its confirmed minimized response is not lower than the best confirmed one of the
earlier stages that held every limit by more than the measured seed-to-seed scatter (the
standard deviation over the centre's seeds, or the pure error's with replicates; a study
without one skips this test): no further improvement distinguishable from noise; after a
stage at ``min_radius`` (default 0.1 coded); or after ``max_stages``. :attr:`FollowUpResult.best`
is the stage whose confirmation holds every limit with the lowest confirmed value (the
answer when the last stage is no better). No constant-offset correction is applied to any
surface.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from engine.errors import DamperlabError, StudyError
from engine.study.analysis import (
    ResponseFit,
    _compare,
    _fit_one,
    _run_summary,
    constrained_optimum,
    response_values,
    spectrum_of,
)
from engine.study.execution import ExecStats, Progress, execute, lazy_executor
from engine.study.lock import one_writer
from engine.study.planning import PlannedRun, baseline_run, confirm_run, stage_runs
from engine.study.results import Check, Optimum, RunSummary
from engine.study.store import RunStore

#: default half-width of a follow-up region (coded units of the original study)
DEFAULT_RADIUS = 0.5
#: default smallest radius
MIN_RADIUS = 0.1
#: most stages, the original study included
MAX_STAGES = 8
#: converged: the optimum moved at most this far (coded, max norm) from the last stage's
TOL = 0.05
#: follow-up designs
DESIGNS = ("ccd", "d-optimal")


@dataclass
class StageResult:
    """One stage: its region, runs, fit, optimum and confirmation.

    ``region``: :meth:`engine.doe.region.Region.to_dict` (original coded units);
    ``coded``: the optimum in the original study's coded units; ``interior``,
    ``holds_limits``, ``agrees``: see the module docstring (None without a confirmation).
    """

    stage: int
    design: str
    region: dict[str, Any]
    n_runs: int
    n_simulated: int
    n_fitted: int
    fit: dict[str, Any]
    optimum: Optimum | None
    coded: dict[str, float] | None
    confirmation: RunSummary | None
    check: Check | None
    interior: bool | None
    holds_limits: bool | None
    agrees: bool | None
    notes: list[str] = field(default_factory=list)
    moved: float | None = None
    tol: float = 0.05

    @property
    def converged(self) -> bool:
        """Interior, every force limit held, moved at most ``tol`` from the last stage."""
        return bool(
            self.interior
            and self.holds_limits
            and self.moved is not None
            and self.moved <= self.tol
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON: stage, design, region, n_runs, n_simulated, n_fitted, fit, optimum
        (settings, coded, predicted, feasible, active), confirmed (the confirmation's
        responses), confirmation_dyno (its dyno points), compensation,
        force_deviation_pct, holds_limits, interior, agrees, moved (coded, max norm, from
        the previous stage's optimum), converged, notes."""
        opt = None
        if self.optimum is not None:
            opt = {
                "settings": self.optimum.settings,
                "coded": self.coded,
                "predicted": {k: v.fit for k, v in self.optimum.predicted.items()},
                "prediction_intervals": {k: list(v.pi) for k, v in self.optimum.predicted.items()},
                "feasible": self.optimum.feasible,
                "active": list(self.optimum.active),
                "margin": self.optimum.margin,
            }
        conf = self.confirmation
        return {
            "stage": self.stage,
            "design": self.design,
            "region": self.region,
            "n_runs": self.n_runs,
            "n_simulated": self.n_simulated,
            "n_fitted": self.n_fitted,
            "fit": self.fit,
            "optimum": opt,
            "confirmed": None if conf is None else conf.values,
            "confirmation_dyno": None if conf is None else [dict(p) for p in conf.dyno],
            "compensation": None if conf is None else conf.compensation,
            "force_deviation_pct": None if self.check is None else self.check.force_deviation_pct,
            "holds_limits": self.holds_limits,
            "interior": self.interior,
            "agrees": self.agrees,
            "moved": self.moved,
            "converged": self.converged,
            "notes": list(self.notes),
        }


@dataclass
class FollowUpResult:
    """The stages of :func:`follow_up` (stage 1 = the study), why it stopped, the stats."""

    stages: list[StageResult]
    stopped: str
    stats: ExecStats
    out_dir: Path
    baseline: RunSummary | None = None
    #: the minimized response and its measured seed-to-seed scatter (None: not measured)
    minimize: str = ""
    scatter: float | None = None

    @property
    def final(self) -> StageResult:
        """The last stage."""
        return self.stages[-1]

    @property
    def best(self) -> StageResult | None:
        """The stage whose confirmation holds every limit with the lowest confirmed
        minimized response (None when no confirmation holds them)."""
        held = [(v, s) for s in self.stages if (v := _confirmed(s, self.minimize)) is not None]
        return min(held, key=lambda t: (t[0], t[1].stage))[1] if held else None

    def to_dict(self) -> dict[str, Any]:
        """JSON: stages, converged, stopped, best_stage (:attr:`best`'s number or None),
        seed_scatter, simulated, cached, out_dir, baseline."""
        from engine.io import to_jsonable

        best = self.best
        return to_jsonable(
            {
                "stages": [s.to_dict() for s in self.stages],
                "converged": self.final.converged,
                "stopped": self.stopped,
                "best_stage": None if best is None else best.stage,
                "seed_scatter": self.scatter,
                "simulated": self.stats.simulated,
                "cached": self.stats.cached,
                "out_dir": str(self.out_dir),
                "baseline": None if self.baseline is None else self.baseline.values,
            }
        )


# ----------------------------------------------------------------------------- pieces


def region_study(study, low: np.ndarray, high: np.ndarray):
    """The study re-coded on a region (faces ``low``/``high``, original coded units, at
    ±1 of the new coding) with the optimizer's region the fitted runs' box: a stage's fits
    and optimum are the study's functions on it."""
    cod = study.coding()
    lo, hi = cod.uncode(np.asarray(low, float)), cod.uncode(np.asarray(high, float))
    factors = tuple(
        dataclasses.replace(f, low=float(a), high=float(b))
        for f, a, b in zip(cod.factors, lo, hi, strict=True)
    )
    from engine.factors import Coding

    coding = Coding(factors)
    analysis = dataclasses.replace(study.analysis, region="box")
    return _Recoded(study, coding, analysis)


class _Recoded:
    """A study seen through another coding (attribute access falls through to it)."""

    def __init__(self, study, coding, analysis):
        self._study, self._coding, self.analysis = study, coding, analysis

    def coding(self):
        return self._coding

    def __getattr__(self, name: str):
        return getattr(self._study, name)


def interior(coded: np.ndarray, low: np.ndarray, high: np.ndarray, tol: float = 1e-3) -> bool:
    """True when ``coded`` lies off every face of the box [low, high] (by ``tol`` of each
    side): the region does not cut the optimum off, and it is not on a bound."""
    z = np.asarray(coded, float)
    span = np.maximum(np.asarray(high) - np.asarray(low), 1e-12)
    return bool(np.all(z > low + tol * span) and np.all(z < high - tol * span))


def _rows(study, store: RunStore, plans: Sequence[PlannedRun]) -> pd.DataFrame:
    """Factor settings and responses of the stored ok runs (distinct keys; ``Compensable``
    when the study compensates)."""
    rows = []
    seen: set[str] = set()
    stored = store.get_many(p.key for p in plans)
    for p in plans:
        rec = stored.get(p.key)
        if p.key in seen or rec is None or not rec.ok:
            continue
        seen.add(p.key)
        spec = spectrum_of(rec, store.arrays(p.key))
        row = {"Key": p.key, **p.settings, **response_values(study, rec, spec)}
        if rec.compensable is not None:
            row["Compensable"] = rec.compensable
        rows.append(row)
    return pd.DataFrame(rows)


def _fit_summary(rf: ResponseFit) -> dict[str, Any]:
    """R-sq's, S, n and ``P`` (the ANOVA's Model P-value) of a fit, or why there is none."""
    s = rf.summary()
    keep = ("fitted", "n", "R-sq", "R-sq(adj)", "R-sq(pred)", "S", "reason")
    out = {k: s[k] for k in keep if k in s}
    if rf.fit is not None:
        an = rf.fit.anova
        model = an[an["Source"].str.strip() == "Model"]
        if len(model):
            p = float(model["P-Value"].iloc[0])
            out["P"] = p if math.isfinite(p) else None
    return out


def _holds(study, check: Check) -> bool:
    """Every held force within the tolerance (True when the study holds none)."""
    return True if study.goals.hold == "none" else bool(check.within_tolerance)


def _agrees(study, check: Check) -> bool | None:
    rc = check.responses.get(study.goals.minimize)
    return None if rc is None else rc.in_pi


# ----------------------------------------------------------------------------- follow-up


@one_writer  # one writer per study folder (engine.study.lock)
def follow_up(
    study,
    out_dir: str | Path,
    *,
    radius: float = DEFAULT_RADIUS,
    design: str = "ccd",
    beyond: bool = False,
    min_radius: float = MIN_RADIUS,
    max_stages: int = MAX_STAGES,
    tol: float = TOL,
    executor: str | cf.Executor = "local",
    workers: int | None = None,
    progress: Progress | None = None,
) -> FollowUpResult:
    """Run the study, then follow-up stages until the optimum is confirmed (see module).

    Resumable and repeatable: every run goes through ``out_dir``'s store, so a second
    call simulates nothing and gives the same stages. Raises StudyError for a bad
    ``radius``/``design``, or when the study has no optimum to follow.
    """
    from engine.doe.region import follow_up_region
    from engine.doe.stage import coded_limits, follow_up_design, study_coding, study_stage
    from engine.study.pipeline import run_pipeline

    key = str(design).strip().lower()
    if key not in DESIGNS:
        raise StudyError(f"--design {design!r}: expected one of {', '.join(DESIGNS)}")
    for name, v in (("--radius", radius), ("--min-radius", min_radius), ("--tol", tol)):
        if not (isinstance(v, int | float) and math.isfinite(v) and 0 < v <= 2):
            raise StudyError(f"{name} {v!r}: expected a number in (0, 2] (coded units)")
    if min_radius > radius:
        raise StudyError(f"--min-radius {min_radius:g} is above --radius {radius:g}")
    out = Path(out_dir)
    stats = ExecStats()
    with lazy_executor(executor, workers) as ex:
        first = run_pipeline(study, out, executor=ex, progress=progress)
        stats.add(first.stats)
        a = first.analysis
        doe = study.build_design()
        factors, bounds = study_coding(doe)
        allowed = None
        if beyond:
            allowed = np.array([_allowed(study, f.path) for f in study.factors])
        limits = coded_limits(factors, allowed) if allowed is not None else bounds
        s1 = study_stage(doe).region
        cod = study.coding()
        stage1 = _stage_from_analysis(study, a, s1, first.stats.simulated)
        stages = [stage1]
        if a.optimum is None:
            raise StudyError(
                "the study has no optimum to follow: " + ("; ".join(a.notes) or "no fit")
            )
        with RunStore(out) as store:
            base_run = store.get(baseline_run(study).key, arrays=True)
            all_plans: list[PlannedRun] = list(a.runs)
            r = float(radius)
            regions: list[tuple] = []
            stopped = ""
            scatter = seed_scatter(study, a)
            alpha = 1.0 - float(study.analysis.confidence) / 100.0
            while not stopped:
                if len(stages) >= max_stages:
                    stopped = f"max_stages ({max_stages}) reached"
                    break
                prev = stages[-1]
                centre = np.array([prev.coded[n] for n in study.factor_names])
                if prev.interior and len(stages) > 1:
                    r = r / 2
                r = max(r, min_radius)
                region = follow_up_region(
                    centre, r, bounds=bounds, beyond=beyond, allowed=limits if beyond else None
                )
                sig = (tuple(np.round(region.center, 9)), tuple(np.round(region.half_width, 9)))
                if sig in regions:  # the same box again: a smaller one is the only news
                    if r <= min_radius + 1e-12:
                        stopped = f"the radius reached its minimum ({min_radius:g} coded)"
                        break
                    r = max(r / 2, min_radius)
                    continue
                regions.append(sig)
                number = len(stages) + 1
                existing = None
                if key == "d-optimal":
                    done = _rows(study, store, all_plans)
                    if len(done):
                        z_all = cod.code(done[study.factor_names].to_numpy(float))
                        existing = z_all[region.inside(z_all)]
                try:
                    sd = follow_up_design(
                        doe,
                        centre,
                        radius=r,
                        design=key,
                        beyond=beyond,
                        allowed=allowed,
                        existing=existing,
                        stage=number,
                        seed=study.design.seed,
                    )
                    plans = stage_runs(study, sd.table, number, base_run)
                except DamperlabError as exc:
                    raise StudyError(f"stage {number}: {exc}") from None
                st = execute(plans, store, ex, progress=progress)
                stats.add(st)
                all_plans += plans
                stage, conf_stats = _fit_stage(
                    study, store, all_plans, sd, base_run, a.baseline, ex
                )
                stats.add(conf_stats)
                stage.tol = tol
                if stage.coded is not None and prev.coded is not None:
                    stage.moved = max(
                        abs(stage.coded[n] - prev.coded[n]) for n in study.factor_names
                    )
                stage.n_runs, stage.n_simulated = len(plans), st.simulated + conf_stats.simulated
                stages.append(stage)
                stopped = stop_reason(
                    stages,
                    study.goals.minimize,
                    min_radius=min_radius,
                    scatter=scatter,
                    alpha=alpha,
                )
    return FollowUpResult(
        stages, stopped, stats, out, a.baseline, minimize=study.goals.minimize, scatter=scatter
    )


def _radius_of(stage: StageResult) -> float:
    return float(stage.region.get("radius", math.inf))


def seed_scatter(study, analysis) -> float | None:
    """The measured seed-to-seed standard deviation of the minimized response, or None:
    over the centre's seeds (the study's scatter seeds; :func:`engine.study.analysis`'s
    ``scatter`` for the vibration-type responses, the same computation for any other), else
    the pure error's with replicates."""
    name = study.goals.minimize
    scatter = analysis.scatter or {}
    r = (scatter.get("responses") or {}).get(name)
    sd = r.get("std") if r else None
    table = analysis.table
    if sd is None and len(table) and name in table:
        centre = study.coding().uncode(np.zeros(len(study.factor_names)))
        x = table[study.factor_names].to_numpy(float)
        at = np.all(np.isclose(x, centre, rtol=1e-9, atol=1e-12), axis=1)
        sub = table[at & (table["Status"] == "ok").to_numpy()].drop_duplicates("Key")
        y = sub.drop_duplicates("Seed")[name].to_numpy(float)
        y = y[np.isfinite(y)]
        sd = float(y.std(ddof=1)) if len(y) >= 2 else None
    if sd is None:
        sd = scatter.get("pure_error_std")
    return float(sd) if sd is not None and math.isfinite(float(sd)) and sd > 0 else None


def _confirmed(stage: StageResult, response: str) -> float | None:
    conf = stage.confirmation
    if conf is None or not stage.holds_limits:
        return None
    v = (conf.values or {}).get(response)
    return float(v) if v is not None and math.isfinite(float(v)) else None


def stop_reason(
    stages: Sequence[StageResult],
    response: str,
    *,
    min_radius: float,
    scatter: float | None,
    alpha: float,
) -> str:
    """Why the follow-up stops after the last of ``stages`` ("" to go on): converged; no
    optimum to centre the next stage on (its fit or its optimizer failed); the
    minimized ``response``'s fit not significant (Model P > ``alpha``); a confirmed
    ``response`` no lower than the earlier stages' best by more than ``scatter`` (both
    holding every limit); the radius at ``min_radius``. See the module docstring."""
    s = stages[-1]
    if s.converged:
        return "converged"
    if s.coded is None:  # no fit or no optimum: nothing to centre a next stage on
        return f"stage {s.stage} has no optimum: " + ("; ".join(s.notes) or "no fit")
    p = s.fit.get("P")
    if p is not None and math.isfinite(p) and p > alpha:
        return (
            f"no further improvement distinguishable from noise: the fit of {response} on "
            f"stage {s.stage}'s region is not significant (P = {p:.3g} > {alpha:g})"
        )
    y = _confirmed(s, response)
    before = [v for v in (_confirmed(x, response) for x in stages[:-1]) if v is not None]
    if scatter is not None and y is not None and before:
        gain = min(before) - y
        if gain <= scatter:
            return (
                "no further improvement distinguishable from noise: stage "
                f"{s.stage} confirmed {response} {y:.4g}, the best before {min(before):.4g} "
                f"(gain {gain:.3g} <= the seed-to-seed scatter {scatter:.3g})"
            )
    if _radius_of(s) <= min_radius + 1e-12:
        return f"the radius reached its minimum ({min_radius:g} coded)"
    return ""


def _allowed(study, path: str) -> tuple[float, float]:
    from engine.params import parameter_spec

    spec = parameter_spec(path)
    if spec.lo is None or spec.hi is None:
        raise StudyError(f"--beyond: {path} has no allowed range")
    return float(spec.lo), float(spec.hi)


def _stage_from_analysis(study, a, region, n_simulated: int) -> StageResult:
    """Stage 1 from the study's analysis."""
    opt, conf = a.optimum, a.confirmation
    coded = None
    inside = holds = agrees = None
    if opt is not None:
        z = study.coding().code_settings(opt.settings)
        coded = {n: float(v) for n, v in zip(study.factor_names, z, strict=True)}
        inside = interior(z, region.low, region.high)
    check = None
    if conf is not None and conf.run.ok:
        check = conf.check
        holds, agrees = _holds(study, check), _agrees(study, check)
    rf = a.fits.get(study.goals.minimize)
    return StageResult(
        stage=1,
        design=str(study.design.type),
        region=region.to_dict(),
        n_runs=int((a.table["Role"] == "design").sum()) if len(a.table) else 0,
        n_simulated=n_simulated,
        n_fitted=len(a.fit_frame()) if len(a.table) else 0,
        fit=_fit_summary(rf) if rf is not None else {},
        optimum=opt,
        coded=coded,
        confirmation=None if conf is None else conf.run,
        check=check,
        interior=inside,
        holds_limits=holds,
        agrees=agrees,
    )


def _fit_stage(study, store, plans, sd, base_run, baseline, ex) -> tuple:
    """Fit the runs inside the stage's region, solve, confirm (simulating the run):
    (:class:`StageResult`, the confirmation's :class:`ExecStats`)."""
    region = sd.region
    local = region_study(study, region.low, region.high)
    rows = _rows(study, store, plans)
    notes: list[str] = []
    if len(rows):
        z = study.coding().code(rows[study.factor_names].to_numpy(float))
        rows = rows[region.inside(z, tol=1e-7)].reset_index(drop=True)
    fits = {r.name: _fit_one(local, rows, r) for r in study.responses}
    obj = fits[study.goals.minimize]
    stage = StageResult(
        stage=sd.stage,
        design=sd.kind,
        region=region.to_dict(),
        n_runs=0,
        n_simulated=0,
        n_fitted=len(rows),
        fit=_fit_summary(obj),
        optimum=None,
        coded=None,
        confirmation=None,
        check=None,
        interior=None,
        holds_limits=None,
        agrees=None,
        notes=notes,
    )
    none = ExecStats()
    if obj.fit is None:
        notes.append(f"{study.goals.minimize}: {obj.error}")
        return stage, none
    held = True
    if "Compensable" in rows:
        held = bool((rows["Compensable"] != False).all())  # noqa: E712
    try:
        opt = constrained_optimum(local, fits, baseline.values or {}, held_by_runs=held)
    except DamperlabError as exc:
        notes.append(f"optimum: {exc}")
        return stage, none
    stage.optimum = opt
    zc = study.coding().code_settings(opt.settings)
    stage.coded = {n: float(v) for n, v in zip(study.factor_names, zc, strict=True)}
    stage.interior = interior(zc, region.low, region.high)
    plan = confirm_run(study, opt.settings, base_run)
    st = execute([plan], store, ex)
    rec = store.get(plan.key, arrays=True)
    run = _run_summary(study, rec)
    stage.confirmation = run
    if rec is None or not rec.ok:
        notes.append(f"confirmation: {'' if rec is None else rec.message}")
        return stage, st
    stage.check = _compare(study, opt, baseline, run)
    stage.holds_limits = _holds(study, stage.check)
    stage.agrees = _agrees(study, stage.check)
    return stage, st


def stage_table(result: dict[str, Any], minimize: str) -> pd.DataFrame:
    """One row per stage of :meth:`FollowUpResult.to_dict` (``followup.json``): design,
    radius, runs, simulations, fitted runs, R-sq, S, the optimum's settings, the minimized
    response predicted and confirmed, the worst force change, holds limits, interior,
    moved, converged (the report's and the app's table)."""
    rows = []
    for s in result.get("stages") or []:
        opt = s.get("optimum") or {}
        dev = s.get("force_deviation_pct") or {}
        fit = s.get("fit") or {}
        row = {
            "Stage": s["stage"],
            "Design": s["design"],
            "Radius (coded)": s["region"].get("radius"),
            "Runs": s["n_runs"],
            "Simulated": s["n_simulated"],
            "Fitted": s.get("n_fitted"),
            "R-sq": fit.get("R-sq"),
            "S": fit.get("S"),
            **(opt.get("settings") or {}),
            f"{minimize} predicted": (opt.get("predicted") or {}).get(minimize),
            f"{minimize} confirmed": (s.get("confirmed") or {}).get(minimize),
            "Max force change %": max(
                (abs(v) for v in dev.values() if v is not None), default=None
            ),
            "Holds limits": s.get("holds_limits"),
            "Interior": s.get("interior"),
            "Moved (coded)": s.get("moved"),
            "Converged": s.get("converged"),
        }
        rows.append(row)
    return pd.DataFrame(rows)
