"""Optimize page: the response optimizer, the optimization plot, the nonlinear search."""

from __future__ import annotations

import numpy as np
import pandas as pd
import streamlit as st

from app import analysis, charts, followups, runner, search_panel, services, state, tables
from engine import formats as F
from engine.figures import optimization_plot
from engine.rsm import Goal, optimize_responses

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
search_panel.panel(PAGE)
