"""Surfaces page: contour sub-surfaces, 3D surface, the whole response, feasible region."""

from __future__ import annotations

import pandas as pd
import streamlit as st

from app import analysis, charts, followups, services, state

PAGE = "surfaces"

st.title("Surfaces")
st.caption(
    "The fitted response over the design region. Factors not plotted are held at the "
    "slider values (default: the centre)."
)
analysis.data_source_panel(PAGE)
got = analysis.ready()
if got is None:
    st.stop()
runs, meta = got
fits = analysis.all_fits()
if not fits:
    st.error("No response could be fitted: open Analyze to see why and change the model.")
    st.stop()
if analysis.screening_runs():
    st.caption(
        "A screening study's runs: each response's first model is the linear one (main "
        "effects, what the screening design estimates); change it on Analyze."
    )
responses = list(fits)
response = st.selectbox("Response", responses, key=state.seeded(PAGE, "response", responses[0]))
if response not in fits:
    response = responses[0]
fit = fits[response]
factors = analysis.plot_factors(fit)
names = [f["name"] for f in factors]
points = runs[names]

from engine.figures import (  # noqa: E402
    contour_plot,
    contour_subsurfaces,
    overlaid_contour,
    response_isosurface,
    response_slices,
    surface_3d,
)


def _sync(src: str, dst: str, lo: float, hi: float) -> None:
    """Copy one hold widget's value to its twin (slider <-> typed number), within range."""
    st.session_state[dst] = float(min(max(st.session_state[src], lo), hi))


@st.fragment
def _hold_and_view() -> None:
    """The hold values and the chosen view: moving a hold value, switching the view or its
    options reruns this alone (not the data panel or the fits)."""
    st.markdown("**Hold values** (slide or type)")
    hold = {}
    cols = st.columns(len(factors))
    for c, f in zip(cols, factors, strict=True):
        lo, hi = f["low"], f["high"]
        key = state.seeded(PAGE, f"hold.{f['name']}", (lo + hi) / 2)
        if not lo <= st.session_state[key] <= hi:
            st.session_state[key] = (lo + hi) / 2
        typed = state.wkey(PAGE, f"holdn.{f['name']}")
        if st.session_state.get(typed) != st.session_state[key]:
            st.session_state[typed] = float(st.session_state[key])
        label = f"{f['name']}" + (f" [{f['unit']}]" if f.get("unit") else "")
        hold[f["name"]] = c.slider(
            label,
            min_value=lo,
            max_value=hi,
            step=(hi - lo) / 100,
            key=key,
            format="%.4g",
            on_change=_sync,
            args=(key, typed, lo, hi),
        )
        c.number_input(
            f"{label}, typed",
            min_value=lo,
            max_value=hi,
            key=typed,
            format="%.4g",
            label_visibility="collapsed",
            on_change=_sync,
            args=(typed, key, lo, hi),
        )

    VIEWS = ["Contour sub-surfaces", "Contour + 3D surface", "Whole response", "Overlaid contour"]
    c = st.columns([3, 1])
    view_tab = c[0].radio(
        "View", VIEWS, horizontal=True, key=state.seeded(PAGE, "tab", VIEWS[0])
    )  # only the chosen view is computed and drawn
    banded = not c[1].toggle(
        "Continuous colours",
        key=state.seeded(PAGE, "continuous", False),
        help="MiniTab draws contour plots banded, with a legend of the levels",
    )
    optimum = analysis.marked_optimum(names)
    if optimum is not None:
        st.caption(f"★ marks {optimum[1]}.")
    opt = None if optimum is None else optimum[0]
    held_key = tuple(round(hold[n], 12) for n in names)
    stages = followups.stage_overlay(names)  # the loaded study's follow-up stages, or None
    if stages is not None:
        st.caption("Dashed boxes: the follow-up stages' regions (on each pair), ◆ their optima.")

    if view_tab == VIEWS[0]:
        with services.errors("Contour sub-surfaces"):
            if len(factors) < 2:
                st.info("Contours need two factors.")
            else:
                fig = services.figure(
                    "subsurfaces",
                    [fit],
                    (held_key, banded, opt),
                    lambda: contour_subsurfaces(
                        fit.predict,
                        factors,
                        hold,
                        response=response,
                        mark_points=points,
                        optimum=opt,
                        banded=banded,
                    ),
                )
                fig = followups.on_pairs(fig, stages, factors)
                charts.show(fig, width="stretch", key=f"{PAGE}.sub")
    elif view_tab == VIEWS[1]:
        with services.errors("Contour / surface"):
            if len(factors) >= 2:
                c = st.columns(2)
                xn = c[0].selectbox(
                    "X factor", names, index=0, key=state.seeded(PAGE, "x", names[0])
                )
                yn = c[1].selectbox(
                    "Y factor", [n for n in names if n != xn], key=state.seeded(PAGE, "y", names[1])
                )
                fx = next(f for f in factors if f["name"] == xn)
                fy = next(f for f in factors if f["name"] == yn)
                c1, c2 = st.columns(2)
                contour = services.figure(
                    "contour",
                    [fit],
                    (xn, yn, held_key, banded, opt),
                    lambda: contour_plot(
                        fit.predict,
                        fx,
                        fy,
                        hold,
                        factors=factors,
                        response=response,
                        mark_points=points,
                        optimum=opt,
                        banded=banded,
                    ),
                )
                charts.show_in(
                    c1,
                    followups.on_pair(contour, stages, fx, fy),
                    width="stretch",
                    key=f"{PAGE}.contour",
                )
                obs = runs[[*names, response]].rename(columns={response: "observed"})
                charts.show_in(
                    c2,
                    services.figure(
                        "surface",
                        [fit],
                        (xn, yn, held_key),
                        lambda: surface_3d(
                            fit.predict,
                            fx,
                            fy,
                            hold,
                            factors=factors,
                            response=response,
                            mark_points=obs,
                            observed="observed",
                        ),
                    ),
                    width="stretch",
                    key=f"{PAGE}.surface",
                )
    elif view_tab == VIEWS[2]:
        with services.errors("Whole response"):
            if len(factors) < 3:
                st.info(
                    "The whole-response view needs three or more factors; see the contour view."
                )
            else:
                view = st.radio(
                    "Whole response as",
                    ["slices", "isosurfaces"],
                    horizontal=True,
                    key=state.seeded(PAGE, "view", "slices"),
                )
                if view == "slices":
                    fig = services.figure(
                        "slices",
                        [fit],
                        held_key,
                        lambda: response_slices(fit.predict, factors, hold, response=response),
                    )
                else:
                    fig = services.figure(
                        "iso",
                        [fit],
                        (held_key, opt),
                        lambda: response_isosurface(
                            fit.predict, factors, hold, response=response, optimum=opt
                        ),
                    )
                charts.show(fig, width="stretch", key=f"{PAGE}.whole")
    else:
        with services.errors("Overlaid contour"):
            if len(factors) < 2:
                st.info("The overlaid contour needs two factors.")
            else:
                st.caption(
                    "Limits of each response: the white/green region satisfies all of them "
                    "(from a study: vibration below the baseline's and every held damping "
                    "force within its tolerance of the baseline)."
                )
                base = {n: hold[n] for n in names}
                known = analysis.study_limits()
                lim_key = state.wkey(PAGE, f"limits.{state.runs_source()}")  # per table of runs
                saved = st.session_state.get(lim_key) or {}
                rows = []
                for r, f in fits.items():
                    pred = float(f.predict(base)[0])
                    if r not in saved:  # first look: the study's limits, else a guess to edit
                        if r in known:
                            lo0, hi0 = known[r]
                        elif "@" in r or r.lower().startswith(("force", "rebound", "compression")):
                            lo0, hi0 = pred - 0.05 * abs(pred), pred + 0.05 * abs(pred)
                        else:
                            lo0, hi0 = None, pred
                        saved[r] = {"use": not known or r in known, "low": lo0, "high": hi0}
                    rows.append({"response": r, **saved[r], "at the hold point": pred})
                st.session_state[lim_key] = saved
                edited = st.data_editor(
                    pd.DataFrame(
                        rows, columns=["response", "use", "low", "high", "at the hold point"]
                    ),
                    key=state.editor_key("surface_limits"),
                    hide_index=True,
                    width="stretch",
                    disabled=["response", "at the hold point"],
                    column_config={
                        "response": st.column_config.TextColumn("Response"),
                        "use": st.column_config.CheckboxColumn("Limit it"),
                        "low": st.column_config.NumberColumn("Low (empty: none)", format="%.4g"),
                        "high": st.column_config.NumberColumn("High (empty: none)", format="%.4g"),
                        "at the hold point": st.column_config.NumberColumn(
                            "Fit at the hold values", format="%.4g"
                        ),
                    },
                )
                new = {
                    row["response"]: {
                        "use": bool(row["use"]),
                        "low": None if pd.isna(row["low"]) else float(row["low"]),
                        "high": None if pd.isna(row["high"]) else float(row["high"]),
                    }
                    for _, row in edited.iterrows()
                }
                if any(new[r] != saved.get(r) for r in new):
                    st.session_state[lim_key] = {**saved, **new}
                    state.bump_editors()
                    st.rerun()
                limits = {}
                for r, v in new.items():
                    lo, hi = v["low"], v["high"]
                    if not v["use"] or (lo is None and hi is None):
                        continue
                    if lo is not None and hi is not None and lo >= hi:
                        st.error(f"Limits of {r}: low {lo:g} must be below high {hi:g}.")
                        continue
                    limits[r] = (lo, hi)
                if limits:
                    c = st.columns(2)
                    xn = c[0].selectbox(
                        "X factor", names, index=0, key=state.seeded(PAGE, "ox", names[0])
                    )
                    yn = c[1].selectbox(
                        "Y factor",
                        [n for n in names if n != xn],
                        key=state.seeded(PAGE, "oy", names[1]),
                    )
                    fx = next(f for f in factors if f["name"] == xn)
                    fy = next(f for f in factors if f["name"] == yn)
                    left_out = [r for r in meta["responses"] if r not in fits]
                    fig = services.figure(
                        "overlay",
                        [fits[r] for r in limits],
                        (xn, yn, held_key, sorted(limits.items()), opt, left_out),
                        lambda: overlaid_contour(
                            {r: fits[r].predict for r in limits},
                            limits,
                            fx,
                            fy,
                            hold,
                            factors=factors,
                            mark_points=points,
                            optimum=opt,
                            left_out=left_out,
                        ),
                    )
                    fig = followups.on_pair(fig, stages, fx, fy)
                    charts.show(fig, width="stretch", key=f"{PAGE}.overlay")
                    if left_out:
                        st.caption(
                            "Left out (nothing to fit: constant over the design, or the fit "
                            "failed, see Analyze): " + ", ".join(left_out) + "."
                        )
                else:
                    st.info("Give at least one limit.")


_hold_and_view()
