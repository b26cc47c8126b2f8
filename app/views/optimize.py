"""Optimize page: the response optimizer, the optimization plot, the nonlinear search."""

from __future__ import annotations

import numpy as np
import pandas as pd
import streamlit as st

from app import analysis, charts, followups, runner, searches, services, state, tables
from app import draft as drafts
from app.jobs import Job
from engine import formats as F
from engine import nlp
from engine.figures import convergence_trajectories, optimization_plot
from engine.rsm import Goal, optimize_responses
from engine.study.search import OBJECTIVE_CHOICES, search_bounds

PAGE = "optimize"
OPT_KEY = state.wkey(PAGE, "solution")

st.title("Optimize")
st.caption(
    "MiniTab's response optimizer on the fitted surfaces (goals, bounds, weights, "
    "importance), the optimization plot, and the nonlinear search on the simulation itself."
)
analysis.data_source_panel(PAGE)
got = analysis.ready()
fits = analysis.all_fits() if got is not None else {}


def _goal_text(g: dict) -> str:
    """One goal as MiniTab's optimizer takes it: ``target 388.3 in [368.9, 407.7]``."""
    lo, tg, hi = g.get("lower"), g.get("target"), g.get("upper")
    if g["goal"] == "minimize":
        return f"minimize: target {F.sig(tg)}, upper {F.sig(hi)}"
    if g["goal"] == "maximize":
        return f"maximize: lower {F.sig(lo)}, target {F.sig(tg)}"
    return f"target {F.sig(tg)} within {F.interval(lo, hi)}"


def _two_optima(solution, res, goal_dicts, names, units) -> None:
    """The response optimizer's solution and the study's constrained optimum side by side,
    each with the goals and limits it uses (they answer different questions)."""
    st.subheader("The two optima")
    left, right = st.columns(2, border=True)
    with left:
        st.markdown("**Response optimizer** (MiniTab's: maximizes the composite desirability)")
        st.caption(
            "Goals: "
            + ("; ".join(f"{r}: {_goal_text(g)}" for r, g in goal_dicts.items()) or "none")
            + ". A response outside its bounds has d = 0: a force's bounds act as a hard limit "
            "on its fitted value; the weights shape d between the bounds and the importance "
            "weighs the responses in D."
        )
        if not solution:
            st.info("Press Optimize above to solve it.")
        else:
            st.metric("Composite desirability D", F.fixed(solution["composite"], 4))
            tables.show(
                pd.DataFrame(
                    [
                        {"Factor": n, "Setting": F.sig(solution["settings"][n]), "Unit": units[n]}
                        for n in names
                    ],
                    dtype=object,
                ),
                left=("Factor", "Unit"),
                key=f"{PAGE}.sol_settings",
            )
            conf = solution.get("confidence", 95.0)
            tables.show(
                pd.DataFrame(
                    [
                        {
                            "Response": r,
                            "Fit": F.sig(p["fit"]),
                            "SE Fit": F.sig(p["se_fit"]),
                            f"{conf:g}% CI": F.interval(*p["ci"]),
                            f"{conf:g}% PI": F.interval(*p["pi"]),
                            "d": F.fixed(solution["individual"].get(r), 4),
                        }
                        for r, p in solution["predicted"].items()
                    ],
                    dtype=object,
                ),
                key=f"{PAGE}.sol_pred",
            )
    with right:
        st.markdown("**The study's constrained optimum** (minimizes one response under limits)")
        if res is None:
            st.info(
                "No study loaded for these runs: run the study (Run page) or load its stored "
                "results to see the optimum the study itself reports."
            )
            return
        if res.optimum is None:
            st.warning("The study has no optimum: " + "; ".join(res.notes or ["see Analyze"]))
            return
        o = res.optimum
        g = res.study.goals
        what = (
            f"the {res.study.analysis.confidence:g} % confidence interval of each held force"
            if o.margin == "confidence"
            else "each held force's fitted value"
        )
        st.caption(
            f"Goal: minimize **{g.minimize}** (its fitted value); limits: {what} within "
            f"±{100 * g.tolerance:g} % of the baseline run's force "
            f"({', '.join(g.held) or 'no held force'}). No desirability: the limits are hard "
            f"constraints, the other responses are free. "
            f"{'Feasible' if o.feasible else 'NOT feasible (least violation)'}; binding: "
            f"{', '.join(o.active) or 'none'}."
        )
        for note in o.notes:
            st.caption(f"Note: {note}")
        tables.show(
            pd.DataFrame(
                [
                    {
                        "Factor": n,
                        "Setting": F.sig(v),
                        "Coded": F.fixed(o.coded[n], 3),
                        "Unit": units.get(n, ""),
                    }
                    for n, v in o.settings.items()
                ],
                dtype=object,
            ),
            left=("Factor", "Unit"),
            key=f"{PAGE}.study_settings",
        )
        conf_v = (res.confirmation.values if res.confirmation is not None else None) or {}
        base_v = res.baseline.values or {}
        tables.show(
            pd.DataFrame(
                [
                    {
                        "Response": r,
                        "Baseline": F.sig(base_v.get(r)),
                        "Limits": "" if r not in o.limits else F.interval(*o.limits[r]),
                        "Fit": F.sig(p.fit),
                        "CI": F.interval(*p.ci),
                        "PI": F.interval(*p.pi),
                        "Confirmation run": F.sig(conf_v.get(r)),
                    }
                    for r, p in o.predicted.items()
                ],
                dtype=object,
            ),
            key=f"{PAGE}.study_pred",
        )
        if st.button("Show it in the optimization plot", key=f"{PAGE}.use_study"):
            for n, v in o.settings.items():
                st.session_state[state.wkey(PAGE, f"set.{n}")] = float(v)
            st.rerun()


@st.fragment
def _optimization_plot(fits, factors, goal_dicts, solution) -> None:
    """The optimization plot and its settings: moving a setting reruns this alone."""
    st.subheader("Optimization plot")
    st.caption("Move the settings: the curves, predictions and desirabilities follow.")
    settings = {}
    cols = st.columns(len(factors))
    for c, f in zip(cols, factors, strict=True):
        lo, hi = f["low"], f["high"]
        default = (solution or {}).get("settings", {}).get(f["name"], (lo + hi) / 2)
        key = state.seeded(PAGE, f"set.{f['name']}", float(default))
        st.session_state[key] = float(min(max(st.session_state[key], lo), hi))
        settings[f["name"]] = c.slider(
            f["name"] + (f" [{f['unit']}]" if f.get("unit") else ""),
            lo,
            hi,
            step=(hi - lo) / 200,
            key=key,
            format="%.4g",
        )
    with services.errors("Optimization plot"):
        shown = list(goal_dicts or fits)
        fig = services.figure(
            "optimization",
            [fits[r] for r in shown],
            (sorted(settings.items()), sorted((goal_dicts or {}).items())),
            lambda: optimization_plot(
                {r: fits[r].predict for r in shown},
                factors,
                settings,
                goals=goal_dicts or None,
            ),
        )
        charts.show(fig, width="stretch", key=f"{PAGE}.oplot")


# ------------------------------------------------------------------ response optimizer
st.header("Response optimizer")
solution = None
if not fits:
    st.info("No fitted response yet: run the study or upload runs, then check Analyze.")
else:
    runs, meta = got
    first = next(iter(fits.values()))
    factors = analysis.plot_factors(first)
    names = [f["name"] for f in factors]
    units = {f["name"]: f.get("unit", "") for f in factors}
    rows = []
    known = analysis.study_limits()
    base_vals = analysis.baseline_values()
    for r, f in fits.items():
        y = f.y
        is_force = r in known and known[r][0] is not None
        if not known:
            is_force = "@" in r or r.lower().startswith(("force", "rebound", "compression"))
        centre = {n: (fa["low"] + fa["high"]) / 2 for n, fa in zip(names, factors, strict=True)}
        if known and r not in known:
            continue  # the study optimizes its minimized response under the held forces
        if is_force:
            base = base_vals[r] if r in base_vals else float(f.predict(centre)[0])
            lo, hi = known.get(r) or sorted((base - 0.05 * abs(base), base + 0.05 * abs(base)))
            rows.append(
                {
                    "response": r,
                    "goal": "target",
                    "lower": lo,
                    "target": base,
                    "upper": hi,
                    "weight": 1.0,
                    "importance": 1.0,
                }
            )
        else:
            rows.append(
                {
                    "response": r,
                    "goal": "minimize",
                    "lower": None,
                    "target": float(np.min(y)),
                    "upper": float(np.max(y)),
                    "weight": 1.0,
                    "importance": 1.0,
                }
            )
    goal_key = state.wkey(PAGE, "goals")
    saved = st.session_state.get(goal_key)
    if saved is None or sorted(saved["response"]) != sorted(r["response"] for r in rows):
        st.session_state[goal_key] = pd.DataFrame(rows)
    st.caption(
        "Goals: minimize (target, upper), maximize (lower, target), target (all three), "
        "none (left out). "
        + (
            "Force responses: the baseline's force ± the study's tolerance."
            if known
            else "Force responses default to the centre prediction ±5 %: edit them to the "
            "baseline's force."
        )
    )
    edited = st.data_editor(
        st.session_state[goal_key],
        key=state.editor_key("goals"),
        hide_index=True,
        width="stretch",
        disabled=["response"],
        column_config={
            "goal": st.column_config.SelectboxColumn(
                options=["minimize", "maximize", "target", "none"], required=True
            ),
            "lower": st.column_config.NumberColumn(format="%.4g"),
            "target": st.column_config.NumberColumn(format="%.4g"),
            "upper": st.column_config.NumberColumn(format="%.4g"),
            "weight": st.column_config.NumberColumn(min_value=0.1, max_value=10.0, format="%.2g"),
            "importance": st.column_config.NumberColumn(
                min_value=0.1, max_value=10.0, format="%.2g"
            ),
        },
    )
    if not edited.equals(st.session_state[goal_key]):
        st.session_state[goal_key] = edited
        state.bump_editors()
        st.rerun()
    goals, goal_dicts = [], {}
    with services.errors("Goals"):
        for _, g in edited.iterrows():
            if g["goal"] == "none":
                continue
            num = {
                k: (None if pd.isna(g[k]) else float(g[k])) for k in ("lower", "target", "upper")
            }
            if g["goal"] == "minimize":
                lower = num["target"] if num["lower"] is None else num["lower"]
                args = dict(lower=lower, target=num["target"], upper=num["upper"])
            elif g["goal"] == "maximize":
                upper = num["target"] if num["upper"] is None else num["upper"]
                args = dict(lower=num["lower"], target=num["target"], upper=upper)
            else:
                args = dict(num)
            missing = [k for k, v in args.items() if v is None and k != "target"]
            if missing:
                raise services.InputError(
                    f"goal of {g['response']}: give {' and '.join(missing)} for {g['goal']}"
                )
            goal = Goal(
                g["response"],
                g["goal"],
                args["lower"],
                args["target"],
                args["upper"],
                float(g["weight"]),
                float(g["importance"]),
            )
            goals.append(goal)
            goal_dicts[g["response"]] = {
                "goal": g["goal"],
                "lower": args["lower"],
                "target": args["target"],
                "upper": args["upper"],
                "weight": float(g["weight"]),
                "importance": float(g["importance"]),
            }
    if goals and st.button("Optimize", type="primary", key=f"{PAGE}.run"):
        with services.errors("Response optimizer"), st.spinner("Searching the design region…"):
            res = optimize_responses({g.response: fits[g.response] for g in goals}, goals)
            st.session_state[OPT_KEY] = res.to_dict()
            for n, v in res.to_dict()["settings"].items():
                st.session_state[state.wkey(PAGE, f"set.{n}")] = float(v)
    solution = st.session_state.get(OPT_KEY)
    if solution and set(solution["settings"]) != set(names):
        solution = None
    if solution:  # its CI/PI are the fits' (Analyze's confidence level)
        solution = {**solution, "confidence": float(first.confidence)}
    res = runner.study_result()
    study_opt = res if res is not None and meta.get("study") == res.study.name else None
    _two_optima(solution, study_opt, goal_dicts, names, units)
    from app.views.robust import render_robust  # a study with noise factors only

    render_robust(study_opt)
    _optimization_plot(fits, factors, goal_dicts, solution)

# ------------------------------------------------------------------ follow-up designs, paths
followups.panel(PAGE)


# ------------------------------------------------------------------ nonlinear search
_job = state.job("nlp")


@st.fragment(run_every=1.0 if _job is not None and _job.running else None)
def _nlp_progress() -> None:
    job = state.job("nlp")
    if job is None:
        return
    if job.running:
        st.progress(job.progress, text=f"{job.text} · {job.elapsed:.0f} s")
        if st.button("Stop (finished evaluations stay stored)", key=f"{PAGE}.nlp_stop"):
            job.cancel()
        return
    if job.status == "failed":
        st.error(f"The search failed: {job.error}")
    elif job.status == "stopped":
        st.info(
            "The search was stopped. Its evaluations so far are stored: start it again and it "
            "reuses them."
        )
    if st.session_state.get(state.wkey(PAGE, "nlp_shown")) != id(job):
        st.session_state[state.wkey(PAGE, "nlp_shown")] = id(job)
        st.rerun(scope="app")


def _nlp_section(found) -> None:
    """The nonlinear search: its settings, Start, progress and the stored outcome;
    ``found``: :func:`app.searches.stored_outcomes` of the Study page's study."""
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
            "Methods", list(nlp.METHODS), key=state.seeded(PAGE, "methods", ["SLSQP"])
        )
        start_labels = list(nstudy.starts)
        starts = c[1].multiselect(
            "Starts", start_labels, key=state.seeded(PAGE, "starts", start_labels)
        )
        objective = c[2].selectbox(
            "Objective",
            list(OBJECTIVE_CHOICES),
            key=state.seeded(PAGE, "objective", "vibration"),
            help="vibration: the hard peak of the PSD in the band [dB] (the study's response); "
            "soft_peak: a smooth log-sum-exp of the band's PSD bins [dB], easier for gradient "
            "methods; band_rms [m/s²]",
        )
        c = st.columns(3)
        max_evals = c[0].number_input(
            "Max evaluations", 5, 1000, key=state.seeded(PAGE, "maxev", 120), help="per search"
        )
        tol_coded = c[1].number_input(
            "Tolerance [coded]",
            0.01,
            1.0,
            step=0.01,
            key=state.seeded(PAGE, "tolc", 0.1),
            help="two optima agree when every factor differs by at most this many coded units "
            "(0.1 = 5 % of a factor's range)",
        )
        compare_seeds = c[2].number_input(
            "Paired seeds of the comparison",
            0,
            20,
            key=state.seeded(PAGE, "cseeds", 5),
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
        key=f"{PAGE}.nlp_start",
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

    _nlp_progress()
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
            "Stored search (objective)", objs, index=objs.index(latest), key=f"{PAGE}.nlp_obj"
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
                    key=f"{PAGE}.traj.{method}",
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


_found = searches.stored_outcomes(state.study())
nlp_panel = st.expander(
    "Nonlinear search on the simulation (`damperlab optimize`): "
    + searches.stored_summary(None if _found is None else _found[2]),
    expanded=_job is not None,
    key=f"{PAGE}.nlp_panel",
    on_change="rerun",
)
if nlp_panel.open:  # built only while open: a closed panel costs the page nothing
    with nlp_panel:
        _nlp_section(_found)
