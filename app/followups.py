"""Follow-up designs and path runs for the Optimize page, wired to
:mod:`engine.study.followup` and :mod:`engine.study.path`.

Both go through the study's run store (``./out/<study name>``, the folder of ``damperlab
run``), so what ``damperlab follow-up`` / ``damperlab path`` found shows here
(``followup.json``, ``path_<kind>.json``) and a second start simulates nothing stored.
The work functions run in an :class:`app.jobs.Job` thread; :func:`render` draws the
page's section.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def _executor(workers: int) -> Iterator[cf.Executor]:
    """One worker: a thread of this process; more: the local process pool."""
    if workers <= 1:
        with cf.ThreadPoolExecutor(1) as ex:
            yield ex
        return
    from engine.study.execution import open_executor

    with open_executor("local", workers=workers) as ex:
        yield ex


def _progress(job: Any, what: str):
    count = {"runs": 0}

    def progress(ev: dict[str, Any]) -> None:
        count["runs"] += 1
        job.report(None, f"{what}: {count['runs']} run(s) simulated ({ev.get('label', '')})")
        job.check_cancelled("stopped by the user; every finished run is stored")

    return progress


def follow_up_work(
    job: Any,
    text: str,
    source: str,
    base_dir: str,
    out_dir: str,
    *,
    radius: float,
    design: str,
    beyond: bool,
    workers: int = 1,
) -> dict[str, Any]:
    """:func:`engine.study.followup.follow_up` in a job; writes ``followup.json``."""
    from engine.io import dumps, write_text_atomic
    from engine.study import parse_study
    from engine.study.followup import follow_up

    study = parse_study(text, source=source, base_dir=Path(base_dir))
    job.report(0.0, "running the study's stages")
    with _executor(workers) as ex:
        res = follow_up(
            study,
            out_dir,
            radius=radius,
            design=design,
            beyond=beyond,
            executor=ex,
            progress=_progress(job, "follow-up"),
        )
    d = res.to_dict()
    write_text_atomic(Path(out_dir) / "followup.json", dumps(d, indent=1))
    return d


def path_work(
    job: Any,
    text: str,
    source: str,
    base_dir: str,
    out_dir: str,
    *,
    kind: str,
    steps: int,
    workers: int = 1,
) -> dict[str, Any]:
    """:func:`engine.study.path.run_path` in a job; writes ``path_<kind>.json``."""
    from engine.io import dumps, write_text_atomic
    from engine.study import parse_study
    from engine.study.path import run_path

    study = parse_study(text, source=source, base_dir=Path(base_dir))
    job.report(0.0, f"simulating the {kind} path")
    with _executor(workers) as ex:
        res = run_path(
            study, out_dir, kind=kind, steps=steps, executor=ex, progress=_progress(job, "path")
        )
    d = res.to_dict()
    write_text_atomic(Path(out_dir) / f"path_{kind}.json", dumps(d, indent=1))
    return d


def stored(out_dir: Path) -> dict[str, Any]:
    """``{"followup": dict | None, "paths": {kind: dict}}`` of the folder."""
    from engine.report import load_follow_ups

    return load_follow_ups(Path(out_dir)) if Path(out_dir).is_dir() else {"paths": {}}


def path_frame(d: dict[str, Any], minimize: str):
    """One row per path point: step, radius, settings, predicted and simulated objective,
    the force-limit verdict."""
    import pandas as pd

    rows = []
    for p in d.get("points") or []:
        bad = [n for n, ok in p["within"].items() if not ok]
        rows.append(
            {
                "Step": p["step"],
                "Radius (coded)": p["radius"],
                **p["settings"],
                f"{minimize} predicted": p["predicted"].get(minimize),
                f"{minimize} simulated": p["simulated"].get(minimize),
                "Force limits": "held" if not bad else "breaks " + ", ".join(bad),
            }
        )
    return pd.DataFrame(rows)


def render(page: str, study: Any, out_dir: Path, n_missing: int) -> None:
    """The Optimize page's section: follow-up designs and path runs, their stored results."""
    import streamlit as st

    from app import state
    from app.files import studies_dir
    from app.jobs import Job
    from engine.study.followup import DEFAULT_RADIUS, DESIGNS, stage_table
    from engine.study.path import KINDS

    st.header("Follow-up designs and path runs")
    st.caption(
        "New runs where the optimum is: a CCD (or D-optimal runs) in a smaller region centred "
        "on the constrained optimum, fitted on that region and confirmed, stage after stage "
        "until the optimum is interior, holds every force limit and stops moving (the same as "
        "`damperlab follow-up`); or points along the fitted surface's path of steepest descent "
        "or its minimum ridge, simulated (`damperlab path`). Every run goes through the study's "
        "run store."
    )
    busy = any((j := state.job(n)) is not None and j.running for n in ("followup", "path"))
    with st.container(border=True):
        c = st.columns([1, 1, 1, 1, 1])
        radius = c[0].number_input(
            "Radius [coded]", 0.05, 2.0, step=0.05,
            key=state.seeded(page, "fu_radius", DEFAULT_RADIUS),
        )  # fmt: skip
        design = c[1].selectbox("Design", list(DESIGNS), key=state.seeded(page, "fu_design", "ccd"))
        beyond = c[2].checkbox(
            "Beyond the ranges",
            key=state.seeded(page, "fu_beyond", False),
            help="let the regions leave the study's ranges (up to the allowed ranges)",
        )
        kind = c[3].selectbox("Path", list(KINDS), key=state.seeded(page, "path_kind", "steepest"))
        steps = c[4].number_input("Steps", 1, 50, key=state.seeded(page, "path_steps", 6))
        b = st.columns(2)
        args = (study.text, study.source, str(studies_dir()), str(out_dir))
        if b[0].button("Run the follow-up", key=f"{page}.fu_start", disabled=busy or n_missing > 0):
            kw = {"radius": float(radius), "design": design, "beyond": bool(beyond)}
            state.set_job("followup", Job("followup", follow_up_work, *args, **kw))
            st.rerun()
        if b[1].button("Run the path", key=f"{page}.path_start", disabled=busy or n_missing > 0):
            kw = {"kind": kind, "steps": int(steps)}
            state.set_job("path", Job("path", path_work, *args, **kw))
            st.rerun()
    for name in ("followup", "path"):
        job = state.job(name)
        if job is None:
            continue
        if job.running:
            st.progress(min(max(job.progress, 0.0), 1.0), text=f"{job.text} · {job.elapsed:.0f} s")
            if st.button("Stop (finished runs stay stored)", key=f"{page}.{name}_stop"):
                job.cancel()
        elif job.status == "failed":
            st.error(f"The {name} failed: {job.error}")
    found = stored(out_dir)
    m = study.goals.minimize
    fu = found.get("followup")
    if fu:
        st.subheader("Stages")
        st.caption(
            f"stopped: {fu.get('stopped')}; {fu.get('simulated')} run(s) simulated by the "
            f"last call ({out_dir / 'followup.json'})"
        )
        st.dataframe(stage_table(fu, m), width="stretch", hide_index=True)
    for k, d in (found.get("paths") or {}).items():
        st.subheader(f"Path: {k}")
        st.caption(
            f"best simulated at step {d.get('best')}; stops improving at step "
            f"{d.get('stops_improving_at')}; best within the force limits: step "
            f"{d.get('best_within_limits')}"
        )
        st.dataframe(path_frame(d, m), width="stretch", hide_index=True)
    if not fu and not found.get("paths"):
        st.caption(f"No follow-up or path stored in {out_dir} yet.")


def section(page: str) -> None:
    """The section for the study of the Study page (nothing to follow without one)."""
    import streamlit as st

    from app import searches, services, state

    found = searches.stored_outcomes(state.study())
    if found is None:
        st.header("Follow-up designs and path runs")
        st.caption("They run on the study of the Study page; fix it there first.")
        return
    study, out_dir, _ = found
    status = None
    with services.errors("Reading the run store"):
        status = services.run_status(study, out_dir)  # cached until a run is written
    n_missing = 0 if status is None else int((status["Status"] == "to run").sum())
    render(page, study, out_dir, n_missing)
    if n_missing:
        st.info("Run the study on the Run page first: the stages start from its optimum.")
