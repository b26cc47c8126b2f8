"""Follow-up designs and path runs for the Optimize page, wired to
:mod:`engine.study.followup` and :mod:`engine.study.path`.

Both go through the study's run store (``./out/<study name>``, the folder of ``damperlab
run``), so what ``damperlab follow-up`` / ``damperlab path`` found shows here
(``followup.json``, ``path_<kind>.json``) and a second start simulates nothing stored.
The work functions run in an :class:`app.jobs.Job` thread; :func:`panel` draws the
page's section (:func:`render`) in a panel built only while open. :func:`stage_overlay`
gives the contour plots of the Surfaces page the stages of the loaded study's follow-up
(each stage's region and optimum drawn by :func:`engine.figures.add_stage_regions`).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import functools
import json
import weakref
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
    from engine.study.lock import RETRY_ADVICE, study_lock

    study = parse_study(text, source=source, base_dir=Path(base_dir))
    job.report(0.0, "running the study's stages")
    with study_lock(out_dir, advice=RETRY_ADVICE, create=True), _executor(workers) as ex:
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
    from engine.study.lock import RETRY_ADVICE, study_lock
    from engine.study.path import run_path

    study = parse_study(text, source=source, base_dir=Path(base_dir))
    job.report(0.0, f"simulating the {kind} path")
    with study_lock(out_dir, advice=RETRY_ADVICE, create=True), _executor(workers) as ex:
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

    st.caption(
        "New runs where the optimum is: a CCD (or D-optimal runs) in a smaller region centred "
        "on the constrained optimum, fitted on that region and confirmed, stage after stage "
        "until the optimum is interior, holds every force limit and stops moving, or no "
        "further gain is distinguishable from the seed-to-seed scatter, or the radius is at "
        "its minimum (the same as `damperlab follow-up`); or points along the fitted "
        "surface's path of steepest descent or its minimum ridge, simulated (`damperlab "
        "path`). Every run goes through the study's run store."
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
            f"stopped: {fu.get('stopped')}; best confirmed within every limit: stage "
            f"{fu.get('best_stage') or '–'}; {fu.get('simulated')} run(s) simulated by the "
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


def panel(page: str) -> None:
    """:func:`section` in a panel of the page, built only while it is open (a closed panel
    costs the page's run and the browser nothing); open from the start while a follow-up
    or a path of this session exists."""
    import streamlit as st

    from app import searches, state

    found = searches.stored_outcomes(state.study())
    box = st.expander(
        "Follow-up designs and path runs (`damperlab follow-up`, `damperlab path`): "
        + stored_summary(None if found is None else stored(found[1])),
        expanded=any(state.job(n) is not None for n in ("followup", "path")),
        key=f"{page}.followup_panel",
        on_change="rerun",
    )
    if box.open:
        with box:
            section(page, found)


def stored_summary(found: dict[str, Any] | None) -> str:
    """What the folder holds (:func:`stored`), in a few words for the closed panel's label:
    ``"stored: follow-up (2 stages, converged), path steepest"`` or ``"none stored"``."""
    parts = []
    fu = (found or {}).get("followup")
    if fu:
        stages = fu.get("stages")
        n = len(stages) if isinstance(stages, list) else 0
        parts.append(f"follow-up ({n} stage{'s' if n != 1 else ''}, {fu.get('stopped', '?')})")
    parts += [f"path {k}" for k in sorted((found or {}).get("paths") or {})]
    return "stored: " + ", ".join(parts) if parts else "none stored"


def section(page: str, found: Any) -> None:
    """The section for the study of the Study page (nothing to follow without one);
    ``found``: :func:`app.searches.stored_outcomes` of that study."""
    import streamlit as st

    from app import services

    if found is None:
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


# ----------------------------------------------------------------------------- contours


@functools.lru_cache(maxsize=8)
def _stages_of(path: str, mtime_ns: int) -> tuple[dict[str, Any], ...]:
    """The stages (``stage``, ``region``, ``optimum``) of a ``followup.json``, read once
    per version of the file (``mtime_ns`` is the cache key's version); () when unreadable."""
    try:
        d = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return ()
    stages = d.get("stages") if isinstance(d, dict) else None
    keep = ("stage", "region", "optimum")
    return tuple({k: s.get(k) for k in keep} for s in stages or () if isinstance(s, dict))


def stage_overlay(names: list[str]) -> tuple[tuple[dict[str, Any], ...], Any, str] | None:
    """``(stages, coding, token)`` of the loaded study's follow-up for the contour plots
    of the factors ``names``, or None: when the table of runs is not the loaded study's
    (an upload), when its folder has no ``followup.json``, or the factors differ.
    ``token`` changes with the file (part of a figure's cache key)."""
    from app import runner, state

    res = runner.study_result()
    meta = state.runs_meta()
    if res is None or not meta.get("out_dir") or meta.get("study") != res.study.name:
        return None
    coding = res.study.coding()
    if not set(names) <= set(coding.names):
        return None
    path = Path(meta["out_dir"]) / "followup.json"
    try:
        mtime = path.stat().st_mtime_ns
    except OSError:
        return None
    stages = _stages_of(str(path), mtime)
    return (stages, coding, f"{path}:{mtime}") if stages else None


#: the figures with the stages drawn: id of the cached figure -> (a weak reference to it,
#: the follow-up token, the copy with the stages); the last :data:`_KEEP` figures
_DRAWN: dict[int, tuple[Any, str, Any]] = {}
_KEEP = 16


def _drawn(fig: Any, overlay: tuple | None, draw: Any) -> Any:
    """A copy of ``fig`` with ``draw(copy)`` applied, made once per figure and follow-up
    file (``fig`` itself without an overlay: no copy, no cost)."""
    if overlay is None:
        return fig
    import plotly.graph_objects as go

    hit = _DRAWN.get(id(fig))
    if hit is not None and hit[0]() is fig and hit[1] == overlay[2]:
        return hit[2]
    out = draw(go.Figure(fig))
    _DRAWN.pop(id(fig), None)
    _DRAWN[id(fig)] = (weakref.ref(fig), overlay[2], out)
    while len(_DRAWN) > _KEEP:
        _DRAWN.pop(next(iter(_DRAWN)))
    return out


def on_pairs(fig: Any, overlay: tuple | None, factors: list[dict[str, Any]]) -> Any:
    """The stages drawn on every panel of a contour sub-surfaces figure (a copy: ``fig``
    may be the app's cached figure)."""
    from engine.figures import add_stage_regions_to_pairs

    return _drawn(
        fig, overlay, lambda f: add_stage_regions_to_pairs(f, overlay[0], factors, overlay[1])
    )


def on_pair(fig: Any, overlay: tuple | None, x: dict[str, Any], y: dict[str, Any]) -> Any:
    """The stages drawn on a contour plot of ``x``, ``y`` (a copy, as :func:`on_pairs`)."""
    from engine.figures import add_stage_regions

    return _drawn(fig, overlay, lambda f: add_stage_regions(f, overlay[0], x, y, overlay[1]))
