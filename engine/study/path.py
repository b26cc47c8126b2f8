"""Path runs: simulate points along the fitted surface's path of steepest descent
(Box–Wilson) or its minimum ridge (Draper's ridge analysis), through the run store.

What an engineer does when the optimum sits on the boundary of the region: follow the
fitted surface out of it, run the points, and see where the *simulated* response stops
improving (the fit's prediction beyond the design is an extrapolation). The path starts
at the design centre; its points are planned like design runs (same seed, dyno
velocities and compensation), so a point already simulated is reused. Each point
carries its settings, the predicted and the simulated responses and the force limits
(baseline x (1 +- tolerance)) with the verdict per held force.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from engine.errors import DamperlabError, StudyError
from engine.study.analysis import force_limits, response_values, spectrum_of
from engine.study.execution import ExecStats, Progress, execute, lazy_executor
from engine.study.lock import one_writer
from engine.study.planning import baseline_run, path_runs
from engine.study.store import RunStore

#: the paths :func:`run_path` follows
KINDS = ("steepest", "ridge")


@dataclass
class PathResult:
    """The points of a path (dicts, see :func:`run_path`), where the simulated response
    stops improving, the stats."""

    kind: str
    step: float
    points: list[dict[str, Any]]
    best: int | None
    stops_improving_at: int | None
    best_within_limits: int | None
    stats: ExecStats
    notes: list[str]

    def to_dict(self) -> dict[str, Any]:
        """JSON: kind, step, points, best, stops_improving_at, best_within_limits,
        simulated, cached, notes."""
        from engine.io import to_jsonable

        return to_jsonable(
            {
                "kind": self.kind,
                "step": self.step,
                "points": self.points,
                "best": self.best,
                "stops_improving_at": self.stops_improving_at,
                "best_within_limits": self.best_within_limits,
                "simulated": self.stats.simulated,
                "cached": self.stats.cached,
                "notes": self.notes,
            }
        )


def path_points(fit, kind: str, steps: int, step: float | None = None) -> tuple[np.ndarray, float]:
    """Coded points (steps + 1, k) of the path from the centre, and the step length.

    ``step``: coded length of a step (default: the path ends at twice the design's
    largest distance from the centre). Steepest: along the negative gradient of the fitted
    surface; ridge: the minimum on spheres of radius 0, step, 2 step, ...
    """
    from engine.rsm.optimize import ridge_path, steepest_path

    if kind not in KINDS:
        raise StudyError(f"--kind {kind!r}: expected one of {', '.join(KINDS)}")
    if not (isinstance(steps, int) and 1 <= steps <= 50):
        raise StudyError(f"--steps {steps!r}: expected an integer from 1 to 50")
    rmax = float(np.max(np.linalg.norm(fit.x_coded, axis=1)))
    h = 2.0 * rmax / steps if step is None else float(step)
    if not (math.isfinite(h) and h > 0):
        raise StudyError(f"--step {step!r}: expected a number > 0 (coded units)")
    names = [f"{n} (coded)" for n in fit.factor_names]
    if kind == "steepest":
        frame = steepest_path(fit, "descent", step=h, n_steps=steps)
    else:
        frame = ridge_path(fit, "minimize", radii=h * np.arange(steps + 1))
    return frame[names].to_numpy(float), h


@one_writer  # one writer per study folder (engine.study.lock)
def run_path(
    study,
    out_dir: str | Path,
    *,
    kind: str = "steepest",
    steps: int = 6,
    step: float | None = None,
    executor: str | cf.Executor = "local",
    workers: int | None = None,
    progress: Progress | None = None,
) -> PathResult:
    """Simulate the path's points (the study first, resumed from the store); see module.

    Points: ``step``, ``radius`` (coded distance from the centre), ``coded``,
    ``settings``, ``predicted`` and ``simulated`` (each response), ``limits`` ({held
    force: [low, high]}), ``within`` ({held force: bool}), ``holds_limits``, ``status``.
    ``best``: the point with the lowest simulated objective; ``stops_improving_at``: the
    first point whose simulated objective is not below the one before (None: it improves
    to the end); ``best_within_limits``: the best point holding every force limit. A path
    leaving the parameters' valid values ends there (a note says so).
    """
    from engine.study.pipeline import run_pipeline

    out = Path(out_dir)
    notes: list[str] = []
    stats = ExecStats()
    with lazy_executor(executor, workers) as ex:
        first = run_pipeline(study, out, executor=ex, progress=progress)
        stats.add(first.stats)
        a = first.analysis
        rf = a.fits.get(study.goals.minimize)
        if rf is None or rf.fit is None:
            raise StudyError(
                f"the study's {study.goals.minimize!r} has no fit to follow: "
                + (rf.error if rf is not None else "no fit")
            )
        fit = rf.fit
        pts, h = path_points(fit, kind, steps, step)
        settings = []
        for i, z in enumerate(pts):
            s = {n: float(v) for n, v in zip(fit.factor_names, fit.coding.uncode(z), strict=True)}
            try:
                study.params_at(s)
            except DamperlabError as exc:
                notes.append(
                    f"the path ends at step {i - 1}: step {i} is not a valid valve ({exc})"
                )
                break
            settings.append(s)
        base_values = a.baseline.values or {}
        limits = force_limits(study, base_values, held_by_runs=a.held_by_runs)
        with RunStore(out) as store:
            base = store.get(baseline_run(study).key)
            plans = path_runs(study, settings, base, kind)
            stats.add(execute(plans, store, ex, progress=progress))
            stored = store.get_many(p.key for p in plans)
            points = []
            for i, (p, z) in enumerate(zip(plans, pts, strict=False)):
                rec = stored.get(p.key)
                spec = spectrum_of(rec, store.arrays(p.key)) if rec is not None and rec.ok else None
                sim = response_values(study, rec, spec)
                pred = {
                    name: float(f.fit.predict(p.settings)[0])
                    for name, f in a.fits.items()
                    if f.fit is not None
                }
                within = {
                    n: bool(lo <= sim.get(n, math.nan) <= hi) for n, (lo, hi) in limits.items()
                }
                points.append(
                    {
                        "step": i,
                        "radius": float(np.linalg.norm(z)),
                        "coded": [float(v) for v in z],
                        "settings": p.settings,
                        "predicted": pred,
                        "simulated": sim,
                        "limits": {n: list(v) for n, v in limits.items()},
                        "within": within,
                        "holds_limits": all(within.values()),
                        "status": "missing" if rec is None else rec.status,
                        "compensation": None if rec is None else rec.compensation,
                    }
                )
    m = study.goals.minimize
    y = [pt["simulated"].get(m, math.nan) for pt in points]
    finite = [i for i, v in enumerate(y) if math.isfinite(v)]
    best = min(finite, key=lambda i: y[i]) if finite else None
    stops = next((i for i in range(1, len(y)) if not y[i] < y[i - 1]), None)
    ok = [i for i in finite if points[i]["holds_limits"]]
    best_ok = min(ok, key=lambda i: y[i]) if ok else None
    return PathResult(kind, h, points, best, stops, best_ok, stats, notes)
