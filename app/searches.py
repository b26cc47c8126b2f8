"""The study's nonlinear search for the Optimize page, wired to :mod:`engine.study.search`.

The search goes through the study's run store (``./out/<study name>``, the folder of
``damperlab run`` and ``damperlab optimize``): every evaluation is a stored run, so a
second search costs nothing for points already simulated, a stopped one resumes, and
what the CLI found shows here (``search.json``) and vice versa.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from engine.errors import DamperlabError


def search_work(
    job: Any,
    text: str,
    source: str,
    base_dir: str,
    out_dir: str,
    *,
    methods: Sequence[str],
    starts: Sequence[str],
    objective: str,
    max_evals: int,
    tol_coded: float,
    compare_seeds: int,
    workers: int = 1,
) -> dict[str, Any] | None:
    """:func:`engine.study.search.search_study` in an :class:`app.jobs.Job` thread.

    Stop (``job.cancel()``) takes effect after the evaluation that is running (the job
    ends ``stopped``): every finished evaluation is already in the run store, so the next
    search resumes there.
    The outcome is written to ``search.json`` (as ``damperlab optimize`` writes it).

    Returns
    -------
    dict
        ``SearchOutcome.to_dict()``.
    """
    from engine.study import parse_study
    from engine.study.search import search_executor, search_study

    study = parse_study(text, source=source, base_dir=Path(base_dir))
    n_search = max(1, len(methods) * len(starts))
    count = {"evals": 0, "searches": 0, "simulated": 0}

    def progress(ev: dict[str, Any]) -> None:
        if ev.get("event") == "search":
            count["searches"] += 1
            job.report(
                count["searches"] / n_search,
                f"{ev['method']} from {ev['start']}: {ev['evaluations']} evaluations, "
                f"objective {ev['objective']:.4f}",
            )
        else:
            count["evals"] += 1
            count["simulated"] += ev.get("status") == "simulated"
            done = max(count["searches"] / n_search, count["evals"] / (n_search * max_evals))
            job.report(
                min(0.99, done),
                f"{count['evals']} evaluations ({count['simulated']} simulated, the others "
                "found in the run store)",
            )
        job.check_cancelled("stopped by the user; every finished evaluation is stored")

    job.report(0.0, "analysing the stored runs")
    with search_executor(workers) as ex:
        outcome = search_study(
            study,
            out_dir,
            methods=list(methods),
            starts=list(starts),
            objective=objective,
            executor=ex,
            workers=workers,
            max_evals=max_evals,
            tol_coded=tol_coded,
            compare_seeds=compare_seeds,
            progress=progress,
        )
    return outcome.to_dict()


def stored_outcomes(draft: dict[str, Any]) -> tuple[Any, Path, dict[str, Any]] | None:
    """(study, output folder, ``search.json`` content) of the draft, or None when the
    draft is not a valid study."""
    from app import draft as drafts
    from app.runner import out_dir_of
    from app.services import study_of
    from engine.study.search import load_outcomes

    if drafts.factor_problems(draft):
        return None
    try:
        study = study_of(draft, "study")  # drafts.engine_study, cached per study text
    except DamperlabError:
        return None
    out = out_dir_of(study)
    return study, out, load_outcomes(out)


def stored_summary(outcomes: dict[str, Any] | None) -> str:
    """What ``search.json`` holds, in a few words for the closed panel's label:
    ``"stored: vibration_db (SLSQP from A)"`` or ``"none stored"``."""
    found = (outcomes or {}).get("searches") if isinstance(outcomes, dict) else None
    if not isinstance(found, dict) or not found:
        return "none stored"
    parts = [
        f"{obj} ({e.get('method', '?')} from {e.get('start', '?')})"
        if isinstance(e, dict)
        else str(obj)
        for obj, e in found.items()
    ]
    return "stored: " + ", ".join(parts)


def applies(entry: dict[str, Any], study: Any, out_dir: Path) -> bool:
    """True when a stored search was made on the study as it is now: the same search box,
    and its optimum's run (planned with the study's current inputs) is in the store."""
    from engine.study.planning import baseline_run, point_run
    from engine.study.search import search_bounds
    from engine.study.store import RunStore

    try:
        now = search_bounds(study)
        stored = entry.get("bounds") or {}
        if set(stored) != set(now) or any(
            [float(x) for x in stored[k]] != [float(x) for x in now[k]] for k in now
        ):
            return False
        with RunStore(out_dir, readonly=True) as store:
            base = store.get(baseline_run(study).key)
            return store.get(point_run(study, entry["optimum"], base).key) is not None
    except (DamperlabError, KeyError, TypeError, ValueError):
        return False
