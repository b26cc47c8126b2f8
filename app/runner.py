"""The study in the background: start/resume through ``engine.study``, poll the run store.

The app never runs a study itself: a background thread calls the engine's pipeline
(:func:`engine.study.pipeline.run_pipeline` and :func:`engine.report.write_study_outputs`,
as ``damperlab run`` does, with the same output folder ``./out/<study name>`` and run
store, so the CLI and the app see and resume the same runs) and the page polls the store
with ``st.fragment(run_every=...)``; what the store holds against the plan is the engine's
answer (:func:`engine.study.status.study_status`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pandas as pd
import streamlit as st

from app import draft as drafts
from app import services, state
from app.jobs import Job
from engine.errors import DamperlabError, InputError

PAGE = "run"


def out_dir_of(study: Any) -> Path:
    """The study's output folder (the CLI's default: ``./out/<name>``)."""
    from engine.study.pipeline import default_out_dir

    return default_out_dir(study)


# ------------------------------------------------------------------ background work
def _run_work(job: Job, text: str, source: str, base_dir: str, out_dir: str, workers: int):
    from engine.report import write_study_outputs
    from engine.study import parse_study, run_pipeline
    from engine.study.lock import RETRY_ADVICE, study_lock

    study = parse_study(text, source=source, base_dir=Path(base_dir))

    def progress(ev: dict[str, Any]) -> None:
        job.check_cancelled("stopped by the user; every finished run is stored: press Resume")
        job.report(
            ev["done"] / max(1, ev["total"]),
            f"{ev['label']}: {ev['status']}" + (f" ({ev['message']})" if ev["message"] else ""),
        )

    job.report(0.0, "starting the worker processes")
    with study_lock(out_dir, advice=RETRY_ADVICE, create=True):  # the runs and the report
        outcome = run_pipeline(study, out_dir, executor="local", workers=workers, progress=progress)
        write_study_outputs(outcome, report=True)
    return outcome


# ------------------------------------------------------------------ run table
def store_status(study: Any, out_dir: Path) -> Any:
    """:func:`engine.study.status.study_status` of the study's folder (no store: every
    planned run to simulate)."""
    from engine.study.status import study_status
    from engine.study.store import RunStore

    if not (out_dir / "runs.sqlite").is_file():
        return study_status(study, None)
    with RunStore(out_dir, readonly=True) as store:
        return study_status(study, store)


#: Status of a run the job will simulate but has not started (the worker pool is busy)
QUEUED = "queued"
RUNNING = "running"


def status_table(status: Any, workers: int = 0, extra: bool = False) -> pd.DataFrame:
    """Every planned run with its state (:meth:`engine.study.status.StudyStatus.table`:
    Kind, Role, Run, the factor settings, Seed, Status, Message, Key); ``extra``: the
    stored confirmation and search runs after them.

    ``workers`` > 0 while a job simulates with that many worker processes: the pool
    takes the runs the store lacks in plan order (first in, first out), so the first
    ``workers`` of them are ``running`` and the others ``queued`` (a run the robust
    analysis has not chosen yet, without a key, stays ``to run``).
    """
    table = status.table(extra=extra)
    if workers > 0 and len(table):
        from engine.study.status import MISSING

        todo = table.index[(table["Status"] == MISSING) & (table["Key"] != "")]
        table.loc[todo[:workers], "Status"] = RUNNING
        table.loc[todo[workers:], "Status"] = QUEUED
    return table


def run_status(study: Any, out_dir: Path, workers: int = 0) -> pd.DataFrame:
    """:func:`status_table` of the study's folder."""
    return status_table(store_status(study, out_dir), workers)


def load_results(study: Any, out_dir: Path) -> Any:
    """Analyse the stored runs (``engine.study.analyse``) and hand them to the statistics pages."""
    from engine.study import RunStore, analyse
    from engine.study.analysis import blocks_column

    with RunStore(out_dir, readonly=True) as store:
        result = analyse(study, store)
        if study.robust is not None:  # the Optimize page's robust optimum (as the report's)
            from engine.study.robust_analysis import analyse_robust

            nominal = result.optimum.settings if result.optimum is not None else None
            try:
                result.robust = analyse_robust(study, store, nominal_settings=nominal)
            except DamperlabError as exc:  # the nominal results load all the same
                state.flash("warning", f"The robust analysis of the stored runs: {exc}")
    table = result.fit_frame().copy()
    cube = study.coded_levels()
    meta = {
        "factors": [
            {
                "name": f.name,
                "low": cube[f.name][0],
                "high": cube[f.name][1],
                "unit": f.unit,
                "path": f.path,
            }
            for f in study.factors
        ],
        "responses": [r.name for r in study.responses if r.name in table.columns],
        "units": {r.name: r.unit for r in study.responses},
        "blocks": blocks_column(study, table),
        "study": study.name,
        "out_dir": str(out_dir),
    }
    if "Status" in table.columns:
        table = table.rename(columns={"Status": "status"})
    state.set_runs(table, f"study {study.name}", meta)
    st.session_state[STUDY_RESULT] = result
    return result


STUDY_RESULT = "study_result"  # the last engine.study.StudyAnalysis loaded (session key)


def study_result() -> Any | None:
    """The last loaded :class:`engine.study.StudyAnalysis` or None."""
    return st.session_state.get(STUDY_RESULT)


# ------------------------------------------------------------------ the page section
def study_section(draft: dict[str, Any]) -> None:
    """Start / resume / progress of the whole study, and which stored runs apply."""
    st.header("Study runs")
    problems = drafts.factor_problems(draft)
    if problems:
        st.error("Fix the study first (Study page): " + "; ".join(problems))
        return
    study = None
    with services.errors("The study"):
        study = drafts.engine_study(draft, state.study_file() or f"{draft.get('name')}.toml")
    if study is None:
        return
    out = out_dir_of(study)
    job = state.job("study")
    running = bool(job is not None and job.running)
    _counters_fragment(study, out, running)
    from app import heldcheck

    heldcheck.show(study)
    with services.errors("Reading the run store"):
        status = store_status(study, out)
        keys = status.stored_keys
        n_ok, n_failed, todo = status.ok, status.failed, status.to_simulate
        c = st.columns([1, 1, 1, 3])
        workers = c[0].number_input(
            "Worker processes",
            1,
            max(1, os.cpu_count() or 1),
            key=state.seeded(PAGE, "workers", max(1, os.cpu_count() or 1)),
        )
        label = "Resume the study" if n_ok + n_failed and todo else "Run the study"
        if not todo:
            label = "Re-analyse"
        c[1].write("")
        if c[1].button(label, type="primary", disabled=running, key="run.start"):
            from app.files import studies_dir

            job = Job(
                "study",
                _run_work,
                study.text,
                study.source,
                str(studies_dir()),
                str(out),
                int(workers),
            )
            job.workers = int(workers)
            state.set_job("study", job)
            st.rerun()
        c[2].write("")
        if keys and not running and c[2].button("Load stored results", key="run.load"):
            with services.errors("Loading the stored runs"):
                load_results(study, out)
                state.flash(
                    "success", f"Loaded {len(state.runs())} runs of {study.name} for analysis."
                )
                st.rerun()
    _progress_fragment(study, out)


def _counters(status: Any, out: Path) -> None:
    """Planned / stored / to simulate / failed tiles and what else the store holds."""
    n_search = sum(r.plan.role == "search" for r in status.extra)
    n_confirm = sum(r.plan.role == "confirm" for r in status.extra)
    c = st.columns(4)
    c[0].metric("Planned runs", status.planned)
    c[1].metric("Stored, still apply", status.stored)
    c[2].metric("To simulate", status.to_simulate)
    c[3].metric("Failed", status.failed)
    st.caption(
        f"Output folder {out} (the same as `damperlab run`). "
        + (
            f"Also stored for this version: {n_confirm} confirmation run(s) (the analysis "
            "asks for them after the planned runs; not counted as planned). "
            if n_confirm
            else ""
        )
        + (f"{n_search} point(s) of the nonlinear search (Optimize). " if n_search else "")
        + (
            f"{status.stale} stored run(s) belong to an earlier version of the study (other "
            "settings or inputs): they are kept in the store but do not apply. "
            if status.stale
            else ""
        )
        + "A run applies when its complete inputs (parameters, seed, settings, model "
        "version) are unchanged; editing the study keeps every run that still applies."
    )
    kinds = status.kind_counts()
    if len(kinds) > 1:
        st.caption(
            "By kind (planned / stored / to simulate): "
            + "; ".join(
                f"{k} {c['planned']} / {c['stored']} / {c['to_simulate']}" for k, c in kinds.items()
            )
        )


def _counters_fragment(study: Any, out: Path, running: bool) -> None:
    @st.fragment(run_every=1.0 if running else None)
    def counters() -> None:
        with services.errors("Reading the run store"):
            _counters(store_status(study, out), out)

    counters()


def finished_text(outcome: Any, planned: int) -> str:
    """What a finished study did, counted as the Run page counts (planned runs apart from
    the confirmation runs the analysis asked for)."""
    stats = outcome.stats
    confirm = max(0, stats.planned - planned)
    return (
        f"The study finished in {outcome.wall_s:.1f} s: {planned} planned run(s) and "
        f"{confirm} confirmation run(s); {stats.simulated} simulated, {stats.cached} "
        "reused from the store. The statistics pages now show its runs."
    )


def _progress_fragment(study: Any, out: Path) -> None:
    job = state.job("study")
    every = 1.0 if job is not None and job.running else None

    @st.fragment(run_every=every)
    def body() -> None:
        job = state.job("study")
        running = job is not None and job.running
        status = None
        with services.errors("Reading the run store"):
            status = store_status(study, out)
        if running:
            st.progress(job.progress, text=f"{job.text} · {job.elapsed:.0f} s")
            if st.button("Stop (finished runs stay stored)", key="run.stop"):
                job.cancel()
        elif job is not None and job.status == "failed":
            st.error(f"The study failed: {job.error}")
        elif job is not None and job.status == "stopped":
            st.info(f"The study was stopped: {job.error}")
        elif job is not None and job.status == "done":
            if st.session_state.get("run.loaded") != id(job):
                st.session_state["run.loaded"] = id(job)
                with services.errors("Analysing the stored runs"):
                    load_results(study, out)
                    state.flash("success", finished_text(job.result, status.planned))
                st.rerun(scope="app")
        if status is None:
            return
        table = status_table(status, getattr(job, "workers", 1) if running else 0, extra=True)
        st.dataframe(
            table,
            hide_index=True,
            width="stretch",
            height=min(420, 38 + 35 * len(table)),
            column_config={
                "Status": st.column_config.TextColumn(width="small"),
                "Key": st.column_config.TextColumn(width="small", help="the full run key"),
            },
        )

    body()


# ------------------------------------------------------------------ viewer support
def stored_runs_for_viewer(draft: dict[str, Any]) -> pd.DataFrame | None:
    """Stored ok runs of the study (index: the full run key) for the run viewer, or None."""
    if drafts.factor_problems(draft):
        return None
    try:
        study = drafts.engine_study(draft, "study")
        out = out_dir_of(study)
        if not (out / "runs.sqlite").is_file():
            return None
        status = store_status(study, out)
    except DamperlabError:
        return None
    table = status.table()
    if status.extra:  # the confirmation runs and search points of this version
        extra = pd.DataFrame(
            [
                {
                    "Role": r.plan.role,
                    "Run": r.plan.label,
                    **dict(r.plan.settings),
                    "Seed": r.plan.seed,
                    "Status": r.status,
                    "Message": r.message,
                    "Key": r.plan.key,
                }
                for r in status.extra
            ]
        )
        table = pd.concat([table, extra], ignore_index=True)
    ok = table[table["Status"] == "ok"]
    return ok.set_index("Key") if len(ok) else None


def setting_values(draft: dict[str, Any], values: dict[str, float]) -> dict[str, Any]:
    """``{path: value}`` of every parameter of the study's run at the factor ``values``
    (``{factor path: value}``): the study's base parameter set (not the baseline's) with
    its compensation, exactly as a design run there is simulated. The stored run's
    parameters when the store holds it; else compensated here (the baseline must be
    stored when the study compensates).
    """
    from engine.study.evaluation import task_params
    from engine.study.planning import baseline_run, point_run
    from engine.study.store import RunStore

    study = drafts.engine_study(draft, "study")
    settings = {f.name: float(values[f.path]) for f in study.factors}
    out = out_dir_of(study)
    base_rec = rec = None
    if (out / "runs.sqlite").is_file():
        with RunStore(out, readonly=True) as store:
            base_rec = store.get(baseline_run(study).key)
            plan = point_run(study, settings, base_rec)
            rec = store.get(plan.key)
    else:
        plan = point_run(study, settings, None)
    if rec is not None and rec.ok:
        return rec.effective_params()
    return task_params(plan.task)[0].flat()


def describe_stored(table: pd.DataFrame, index: Any) -> str:
    """One-line label of a stored run."""
    row = table.loc[index]
    return f"{row['Run']} ({row['Role']}, seed {row['Seed']})"


def stored_setting(draft: dict[str, Any], key: str) -> dict[str, Any]:
    """``{path: value}`` of every parameter of the stored run ``key`` (its full run key),
    compensation applied (:meth:`engine.study.records.RunRecord.effective_params`).

    Raises InputError when the store has no such run (e.g. the study changed meanwhile).
    """
    from engine.study.store import RunStore

    study = drafts.engine_study(draft, "study")
    out = out_dir_of(study)
    with RunStore(out, readonly=True) as store:
        rec = store.get(str(key))
    if rec is None:
        raise InputError(f"stored run {str(key)[:12]}…: not in the run store {out}")
    return rec.effective_params()
