"""Morris elementary effects on a study's simulations, the cross-check of a screening.

:func:`morris_runs` plans the Morris trajectories (:func:`engine.sensitivity.morris_sample`)
over the study's factors and ranges as ordinary runs (:func:`engine.study.planning.point_run`:
the design runs' seed, duration, solver and dyno velocities), so they are keyed, stored
and resumed like every run; :func:`morris_study` simulates what the store lacks, computes
the Morris indices of every response from the stored runs, and sets them beside the
screening's ranking when the store holds the screening design's runs (Spearman's rank
correlation of mu* and |main effect|). Both measures are in response units over a
factor's whole range (log10 of it for a log-scale factor).
"""

from __future__ import annotations

import concurrent.futures as cf
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from engine.errors import DamperlabError
from engine.io import to_jsonable
from engine.study.analysis import analyse, response_values, spectrum_of
from engine.study.execution import ExecStats, Progress, execute, lazy_executor
from engine.study.lock import one_writer
from engine.study.planning import PlannedRun, point_run
from engine.study.store import RunStore

#: the file :func:`morris_study` writes into the output folder
MORRIS_FILE = "morris.json"


def morris_runs(
    study, trajectories: int, *, levels: int = 4, seed: int = 1
) -> tuple[np.ndarray, list[PlannedRun]]:
    """The Morris sample on the unit cube and its planned runs (labels ``morris t.i``).

    u in [0, 1] maps to coded -1..+1 (so to the factor's low..high, log10 for a log
    factor).
    """
    from engine.sensitivity import morris_sample

    names = study.factor_names
    u = morris_sample(names, trajectories, levels=levels, seed=seed)
    natural = study.coding().uncode(2.0 * u - 1.0)
    k = len(names)
    plans = []
    for i, row in enumerate(natural):
        settings = {n: float(v) for n, v in zip(names, row, strict=True)}
        p = point_run(study, settings)
        label = f"morris {i // (k + 1) + 1}.{i % (k + 1)}"
        plans.append(PlannedRun("search", label, p.settings, p.seed, p.key, p.inputs, p.task))
    return u, plans


@dataclass
class MorrisOutcome:
    """Morris indices per response, the screening's ranks beside them, the run counts."""

    study: str
    trajectories: int
    levels: int
    seed: int
    n_runs: int
    results: dict[str, Any]
    comparison: pd.DataFrame
    agreement: dict[str, float | None]
    stats: ExecStats
    errors: dict[str, str] = field(default_factory=dict)
    out_dir: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``morris.json``, ``damperlab morris --json``)."""
        return to_jsonable(
            {
                "study": self.study,
                "trajectories": self.trajectories,
                "levels": self.levels,
                "seed": self.seed,
                "n_runs": self.n_runs,
                "simulated": self.stats.simulated,
                "cached": self.stats.cached,
                "failed": self.stats.failed,
                "responses": {k: v.to_dict() for k, v in self.results.items()},
                "errors": self.errors,
                "comparison": self.comparison.to_dict(orient="records"),
                "rank_agreement": self.agreement,
                "out_dir": self.out_dir,
            }
        )


@one_writer  # one writer per study folder (engine.study.lock)
def morris_study(
    study,
    out_dir: str | Path,
    *,
    trajectories: int = 4,
    levels: int = 4,
    seed: int = 1,
    executor: str | cf.Executor = "local",
    workers: int | None = None,
    progress: Progress | None = None,
    bar: bool = False,
) -> MorrisOutcome:
    """Simulate the Morris trajectories (what the store in ``out_dir`` lacks), analyse
    every response and compare with the screening; writes ``OUT/morris.json``."""
    from engine.io import dumps, write_text_atomic
    from engine.sensitivity import morris_analyze, rank_agreement

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    u, plans = morris_runs(study, trajectories, levels=levels, seed=seed)
    names = study.factor_names
    with RunStore(out) as store, lazy_executor(executor, workers, None) as ex:
        store.set_meta("study", study.name)
        stats = execute(plans, store, ex, progress=progress, bar=bar)
        stored = store.get_many(p.key for p in plans)
        values = []
        for p in plans:
            rec = stored.get(p.key)
            spec = spectrum_of(rec, store.arrays(p.key)) if rec is not None and rec.ok else None
            values.append(response_values(study, rec, spec))
        screening = None
        if study.is_screening:
            try:
                screening = analyse(study, store).screening
            except DamperlabError:
                screening = None
    results, errors = {}, {}
    for r in study.responses:
        y = np.array([v[r.name] for v in values], dtype=float)
        try:
            results[r.name] = morris_analyze(names, u, y, levels=levels, response=r.name, seed=seed)
        except DamperlabError as exc:
            errors[r.name] = str(exc)
    rows, agreement = [], {}
    for name, res in results.items():
        rs = screening.responses.get(name) if screening is not None else None
        eff = (
            {t: e for t, e in zip(rs.main["Term"], rs.main["Effect"], strict=True)}
            if rs is not None and rs.fit is not None
            else {}
        )
        for rec in res.table.itertuples(index=False):
            e = eff.get(rec.factor, math.nan)
            rows.append(
                {
                    "response": name,
                    "factor": rec.factor,
                    "mu_star": rec.mu_star,
                    "mu": rec.mu,
                    "sigma": rec.sigma,
                    "morris_rank": rec.rank,
                    "screening_effect": e,
                    "screening_rank": int(rs.main.set_index("Term").loc[rec.factor, "Rank"])
                    if eff
                    else None,
                    "screening_active": bool(rec.factor in rs.active) if eff else None,
                }
            )
        agreement[name] = (
            rank_agreement(res.table["mu_star"], [abs(eff[n]) for n in res.table["factor"]])
            if eff and len(names) >= 3
            else None
        )
    outcome = MorrisOutcome(
        study=study.name,
        trajectories=trajectories,
        levels=levels,
        seed=seed,
        n_runs=len(plans),
        results=results,
        comparison=pd.DataFrame(rows),
        agreement=agreement,
        stats=stats,
        errors=errors,
        out_dir=str(out),
    )
    write_text_atomic(out / MORRIS_FILE, dumps(outcome.to_dict(), indent=1))
    return outcome
