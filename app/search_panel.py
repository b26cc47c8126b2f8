"""The Optimize page's nonlinear search on the simulation (``damperlab optimize``): its
settings, Start and Stop, the progress of the running search, and the stored outcome
(``search.json``: benchmark of methods and starts, repeatability, held forces, agreement
with the response surface's optimum, convergence, the paired-seed comparison).

:func:`panel` draws it in a panel built only while open; the work runs in an
:class:`app.jobs.Job` (:func:`app.searches.search_work`).
"""

from __future__ import annotations

from typing import Any

import pandas as pd
import streamlit as st

from app import charts, searches, services, state
from app import draft as drafts
from app.jobs import Job
from engine import nlp
from engine.figures import convergence_trajectories
from engine.study.search import OBJECTIVE_CHOICES, search_bounds


def panel(page: str) -> None:
    """The section in a panel of ``page`` built only while it is open (a closed panel
    costs the page's run and the browser nothing), labelled with what ``search.json``
    holds; open from the start while a search of this session exists."""
    job = state.job("nlp")

    @st.fragment(run_every=1.0 if job is not None and job.running else None)
    def progress() -> None:
        job = state.job("nlp")
        if job is None:
            return
        if job.running:
            st.progress(job.progress, text=f"{job.text} · {job.elapsed:.0f} s")
            if st.button("Stop (finished evaluations stay stored)", key=f"{page}.nlp_stop"):
                job.cancel()
            return
        if job.status == "failed":
            st.error(f"The search failed: {job.error}")
        elif job.status == "stopped":
            st.info(
                "The search was stopped. Its evaluations so far are stored: start it again and it "
                "reuses them."
            )
        if st.session_state.get(state.wkey(page, "nlp_shown")) != id(job):
            st.session_state[state.wkey(page, "nlp_shown")] = id(job)
            st.rerun(scope="app")

    found = searches.stored_outcomes(state.study())
    box = st.expander(
        "Nonlinear search on the simulation (`damperlab optimize`): "
        + searches.stored_summary(None if found is None else found[2]),
        expanded=job is not None,
        key=f"{page}.nlp_panel",
        on_change="rerun",
    )
    if box.open:
        with box:
            _section(page, found, progress)


def _section(page: str, found: Any, progress: Any) -> None:
    """The nonlinear search: its settings, Start, ``progress()`` (the polling fragment)
    and the stored outcome; ``found``: :func:`app.searches.stored_outcomes` of the Study
    page's study."""
    st.caption(
        "The study's factors searched directly on its simulations from the initial sets A and "
        "B, with every held force kept within the tolerance of the baseline (the same search "
        "as `damperlab optimize`). Every evaluation is a run in the study's store: points "
        "already simulated cost nothing, a stopped search resumes, and a search run from the "
        "command line shows here."
    )
    if state.runs_source().startswith("upload"):
        st.info(
            "The statistics above come from an uploaded table: there is no simulation behind it "
            "to search. The search below runs on the study of the Study page."
        )
    if found is None:
        problems = drafts.factor_problems(state.study())
        st.error(
            "The search runs on the study of the Study page; fix it there first"
            + (": " + "; ".join(problems) if problems else " (see its Check section).")
        )
        return
    nstudy, out_dir, stored = found
    status = None
    with services.errors("Reading the run store"):
        status = services.run_status(nstudy, out_dir)
    n_missing = 0 if status is None else int((status["Status"] == "to run").sum())
    if status is not None and n_missing:
        st.info(
            f"Run the study on the Run page first ({len(status) - n_missing} of {len(status)} "
            "planned runs stored): the search starts from its stored baseline, holds the "
            "baseline's forces and is compared with the response-surface optimum of its runs."
        )
    with st.container(border=True):
        c = st.columns([2.2, 1.2, 1.2])
        methods = c[0].multiselect(
            "Methods", list(nlp.METHODS), key=state.seeded(page, "methods", ["SLSQP"])
        )
        start_labels = list(nstudy.starts)
        starts = c[1].multiselect(
            "Starts", start_labels, key=state.seeded(page, "starts", start_labels)
        )
        objective = c[2].selectbox(
            "Objective",
            list(OBJECTIVE_CHOICES),
            key=state.seeded(page, "objective", "vibration"),
            help="vibration: the hard peak of the PSD in the band [dB] (the study's response); "
            "soft_peak: a smooth log-sum-exp of the band's PSD bins [dB], easier for gradient "
            "methods; band_rms [m/s²]",
        )
        c = st.columns(3)
        max_evals = c[0].number_input(
            "Max evaluations", 5, 1000, key=state.seeded(page, "maxev", 120), help="per search"
        )
        tol_coded = c[1].number_input(
            "Tolerance [coded]",
            0.01,
            1.0,
            step=0.01,
            key=state.seeded(page, "tolc", 0.1),
            help="two optima agree when every factor differs by at most this many coded units "
            "(0.1 = 5 % of a factor's range)",
        )
        compare_seeds = c[2].number_input(
            "Paired seeds of the comparison",
            0,
            20,
            key=state.seeded(page, "cseeds", 5),
            help="original vs the optima over this many paired seeds (0 skips; at least 2)",
        )
        with services.errors("The search box"):
            box = search_bounds(nstudy)
            frame = pd.DataFrame(
                {
                    **{label: nstudy.starts[label] for label in start_labels},
                    "box low": {n: lo for n, (lo, hi) in box.items()},
                    "box high": {n: hi for n, (lo, hi) in box.items()},
                    "unit": {f.name: f.unit for f in nstudy.factors},
                }
            )
            st.caption(
                "Starts (the study's `[search]` sets) and the search box (the factor ranges "
                "widened to the design points), natural units; force limits: "
                + (
                    f"every held force within ±{100 * nstudy.goals.tolerance:g} % of the baseline"
                    if nstudy.goals.hold != "none"
                    else "none (goals.hold = none)"
                )
                + "."
            )
            st.dataframe(frame, width="stretch")

    job = state.job("nlp")
    bad_seeds = int(compare_seeds) == 1
    if bad_seeds:
        st.error("Paired seeds: 0 to skip the comparison, or at least 2.")
    if st.button(
        "Start the search",
        type="primary",
        key=f"{page}.nlp_start",
        disabled=bool(job and job.running)
        or not methods
        or not starts
        or bad_seeds
        or n_missing > 0,
    ):
        from app.files import studies_dir

        state.set_job(
            "nlp",
            Job(
                "nlp",
                searches.search_work,
                nstudy.text,
                nstudy.source,
                str(studies_dir()),
                str(out_dir),
                methods=list(methods),
                starts=list(starts),
                objective=objective,
                max_evals=int(max_evals),
                tol_coded=float(tol_coded),
                compare_seeds=int(compare_seeds),
            ),
        )
        st.rerun()

    progress()
    job = state.job("nlp")
    if job is not None and job.status == "done" and job.result:
        r = job.result
        st.success(
            f"Search finished in {job.elapsed:.1f} s: {r['n_simulated']} run(s) simulated, "
            f"{r['n_stored']} found in the store. Written to {out_dir / 'search.json'}."
        )
    searches_done = stored.get("searches") or {}
    if not searches_done:
        st.caption(f"No search stored in {out_dir} yet.")
        return

    # ------------------------------------------------------------------ stored outcome
    objs = list(searches_done)
    latest = stored.get("latest") if stored.get("latest") in objs else objs[-1]
    obj = (
        st.selectbox(
            "Stored search (objective)", objs, index=objs.index(latest), key=f"{page}.nlp_obj"
        )
        if len(objs) > 1
        else latest
    )
    e = searches_done[obj]
    names = list(e.get("bounds") or {})
    units = {f.name: f.unit for f in nstudy.factors}
    obj_unit = "m/s²" if obj == "band_rms" else "dB"
    st.subheader(f"Search result: objective {obj}")
    when = e.get("written_at")
    st.caption(
        f"{out_dir / 'search.json'}"
        + (f", written {pd.Timestamp(when, unit='s').strftime('%Y-%m-%d %H:%M')}" if when else "")
        + f"; band {e['band_hz'][0]:g}–{e['band_hz'][1]:g} Hz; {e.get('n_evals_total', '?')} "
        f"evaluations, {e.get('n_simulated', '?')} simulated, {e.get('wall_s', 0):.0f} s."
    )
    if not searches.applies(e, nstudy, out_dir):
        st.warning(
            "This search was made on an earlier version of the study (other factors, ranges or "
            "simulation inputs): its runs do not apply to the study as it is now. Start the "
            "search again."
        )
    opt_txt = ", ".join(f"{n} = {e['optimum'][n]:.4g} {units.get(n, '')}" for n in names)
    (st.success if e.get("feasible") else st.warning)(
        f"Best: {e['method']} from {e['start']}: {opt_txt}; {obj} {e['objective']:.3f} {obj_unit}"
        + ("" if e.get("feasible") else " — NOT feasible: a held force is outside its limits")
    )
    bench = pd.DataFrame(e.get("benchmark") or [])
    if len(bench):
        cols = [
            "method",
            "start",
            "iterations",
            "evaluations",
            *[f"opt_{n}" for n in names],
            "objective",
            "max_violation",
            "max_coded_diff_to_rsm",
            "wall_s",
        ]
        st.markdown("**Benchmark** (method × start)")
        st.dataframe(
            bench[[c for c in cols if c in bench]],
            hide_index=True,
            width="stretch",
            column_config={
                **{
                    f"opt_{n}": st.column_config.NumberColumn(
                        f"{n} [{units.get(n, '')}]", format="%.4g"
                    )
                    for n in names
                },
                "objective": st.column_config.NumberColumn(f"{obj} [{obj_unit}]", format="%.3f"),
                "max_violation": st.column_config.NumberColumn(
                    "force violation", format="percent", help="fraction of the baseline force"
                ),
                "max_coded_diff_to_rsm": st.column_config.NumberColumn(
                    "max coded diff to RSM", format="%.3f"
                ),
                "wall_s": st.column_config.NumberColumn("time [s]", format="%.1f"),
            },
        )
        stops = [
            f"{b['method']} from {b['start']}: {b['message']}"
            for b in e.get("benchmark") or []
            if b.get("message") and not b.get("success")
        ]
        if stops:
            st.caption("Stopped by: " + "; ".join(stops) + ".")
    rep = e.get("repeatability") or {}
    if rep.get("statement"):
        verdict = rep.get("repeatable")
        st.markdown(
            "**Repeatability:** "
            + ("✅ " if verdict else "⚠️ " if verdict is False else "")
            + rep["statement"]
        )
    c1, c2 = st.columns(2)
    held = e.get("held_force_change_pct") or {}
    if held:
        with c1:
            st.markdown("**Held forces at the optimum** (simulated, vs the baseline)")
            st.dataframe(
                pd.DataFrame(
                    {
                        "force": list(held),
                        "at the optimum [N]": [e["responses_at_optimum"].get(k) for k in held],
                        "limits [N]": [
                            f"{e['limits'][k][0]:.1f} … {e['limits'][k][1]:.1f}" for k in held
                        ],
                        "change [%]": list(held.values()),
                    }
                ),
                hide_index=True,
                width="stretch",
                column_config={
                    "at the optimum [N]": st.column_config.NumberColumn(format="%.1f"),
                    "change [%]": st.column_config.NumberColumn(format="%+.2f"),
                },
            )
    rsm = e.get("rsm_optimum")
    agr = e.get("agreement") or {}
    with c2 if held else st.container():
        st.markdown("**Agreement with the response surface's constrained optimum**")
        if rsm:
            if agr.get("statement"):
                (st.success if agr.get("agrees") else st.warning)(agr["statement"])
            m = e.get("minimize", "")
            rows = [
                {
                    "": f"{n} [{units.get(n, '')}]",
                    "NLP": e["optimum"].get(n),
                    "response surface": rsm["settings"].get(n),
                    "difference": (agr.get("coded_difference") or {}).get(n),
                }
                for n in names
            ]
            rows.append(
                {
                    "": f"{m} simulated [{obj_unit if m == 'vibration' else ''}]",
                    "NLP": agr.get("nlp_response"),
                    "response surface": agr.get("rsm_response"),
                    "difference": agr.get("response_difference"),
                }
            )
            st.dataframe(
                pd.DataFrame(rows),
                hide_index=True,
                width="stretch",
                column_config={
                    "NLP": st.column_config.NumberColumn(format="%.4g"),
                    "response surface": st.column_config.NumberColumn(format="%.4g"),
                    "difference": st.column_config.NumberColumn(
                        "NLP − RS",
                        format="%+.3f",
                        help="factors in coded units, the response in its unit",
                    ),
                },
            )
        else:
            st.caption(agr.get("statement") or "No response-surface optimum to compare with.")
    traj = pd.DataFrame(e.get("trajectories") or [])
    if len(traj) and {"method", "start", "iteration", "objective"} <= set(traj):
        with services.errors("Convergence plot"):
            for method, sub in traj.groupby("method", sort=False):
                charts.show(
                    convergence_trajectories(
                        sub.drop(columns=["method"]),
                        params=[n for n in names if n in sub],
                        units={**units, "objective": obj_unit},
                        group="start",
                        title=f"Convergence of {method} from each start ({obj})",
                    ),
                    width="stretch",
                    key=f"{page}.traj.{method}",
                )
    comp = e.get("comparison") or {}
    if comp.get("nlp"):
        st.markdown(f"**Original vs optimum over {len(comp.get('seeds', []))} paired seeds**")
        for k, label in (("nlp", "NLP optimum"), ("rsm", "response-surface optimum")):
            if comp.get(k):
                c = comp[k]
                (st.success if c.get("force_held") else st.warning)(f"{label}: {c['headline']}")
        st.caption("Compare this or any setting on the Compare page (PSD and force overlays).")
    for note in e.get("notes") or []:
        st.caption(f"Note: {note}")
