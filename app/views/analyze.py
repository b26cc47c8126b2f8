"""Analyze page: MiniTab's response-surface analysis of each response."""

from __future__ import annotations

import pandas as pd
import streamlit as st

from app import analysis, charts, services, state, tables
from app.draft import MODELS

PAGE = "analyze"

st.title("Analyze")
st.caption(
    "Response-surface regression, MiniTab's way: coded coefficients, model summary, "
    "ANOVA with lack of fit, term reduction, residual plots and the Pareto chart."
)
analysis.data_source_panel(PAGE)
got = analysis.ready()
if got is None:
    st.stop()
runs, meta = got

# a screening study (its runs loaded on the Run page): effects, plots, the RSM study
from app.runner import study_result  # noqa: E402

loaded = study_result()
if (
    loaded is not None
    and loaded.screening is not None
    and meta.get("study") == loaded.study.name
    and meta.get("out_dir")
):
    from app.screening import screening_section

    screening_section(loaded, meta["out_dir"])
    if not st.checkbox(
        "Also fit a response surface to these runs",
        key=state.seeded(PAGE, "screening.rsm", False),
        help="a screening design rarely supports a quadratic model of all its factors",
    ):
        st.stop()
responses = meta["responses"]
response = (
    st.selectbox("Response", responses, key=state.seeded(PAGE, "response", responses[0]))
    if len(responses) > 1
    else responses[0]
)
if response not in responses:
    response = responses[0]
opts = analysis.options_of(response)

# ------------------------------------------------------------------ model options
from engine.rsm import model_terms  # noqa: E402

names = [f["name"] for f in meta["factors"]]
full_terms = [t.name(tuple(names)) for t in model_terms(len(names), "quadratic")]
with st.container(border=True):
    c = st.columns([1.1, 3, 1.5, 1])
    model = c[0].selectbox(
        "Model",
        MODELS,
        index=MODELS.index(opts["model"]),
        key=f"{PAGE}.model.{response}",
    )
    default_terms = [t.name(tuple(names)) for t in model_terms(len(names), model)]
    terms = c[1].multiselect(
        "Terms in the model",
        full_terms,
        default=[t for t in (opts["terms"] or default_terms) if t in full_terms],
        key=f"{PAGE}.terms.{response}.{model}",
        help="MiniTab's Terms dialog: pick the terms; hierarchy is up to you here",
    )
    reduce = c[2].checkbox(
        "Backward elimination",
        value=opts["reduce"],
        key=f"{PAGE}.reduce.{response}",
        help="stepwise removal of the term with the largest P-value, keeping hierarchy",
    )
    alpha_rm = c[2].number_input(
        "Alpha to remove",
        0.001,
        0.5,
        value=float(opts["alpha_to_remove"]),
        step=0.01,
        key=f"{PAGE}.alpha.{response}",
    )
    conf = c[3].number_input(
        "Confidence [%]", 50.0, 99.9, value=float(opts["confidence"]), key=f"{PAGE}.conf.{response}"
    )
opts.update(
    model=model,
    terms=None if sorted(terms) == sorted(default_terms) else terms,
    reduce=reduce,
    alpha_to_remove=alpha_rm,
    confidence=conf,
)

fit = None
with services.errors(f"Fitting {response}"):
    if not terms:
        raise services.InputError("choose at least one term of the model")
    fit, steps = analysis.fit_of(response)
if fit is None:
    st.stop()

# ------------------------------------------------------------------ MiniTab output
from engine import formats as F  # noqa: E402
from engine.rsm.reduce import elimination_message, elimination_table  # noqa: E402


def _tables(fit, steps) -> dict:
    """MiniTab's tables of a fit, formatted once per fit (cached with it)."""
    from engine.rsm.text import unusual_table

    return {
        "coef": F.coefficients_table(fit.coefficients),
        "anova": F.anova_table(fit.anova),
        "pure_error": bool(fit.anova["Source"].astype(str).str.contains("Pure Error").any()),
        "equation": F.equation(response, fit.equation),
        "unusual": unusual_table(fit),
        "elimination": elimination_table(steps) if steps else None,
    }


out = services.derived("analyze.tables", [fit], len(steps), lambda: _tables(fit, steps))

st.subheader(f"Response Surface Regression: {response} versus {', '.join(names)}")
n_failed = len(runs) - fit.n
st.caption(
    f"{fit.n} runs in the fit"
    + (f"; {n_failed} run(s) left out (failed or missing {response})" if n_failed else "")
    + (f"; blocks: {meta['blocks']}" if meta.get("blocks") else "")
    + f"; source: {state.runs_source()}"
)

if reduce:
    st.markdown("**Backward Elimination of Terms**")
    st.caption(f"α to remove = {alpha_rm:g}")
    if steps:
        tables.show(out["elimination"], key=f"{PAGE}.elimination")
    st.markdown(elimination_message(steps, alpha_rm, markdown=True))

ms = fit.model_summary
c = st.columns(5)
c[0].metric("S", F.sig(ms["S"]))
c[1].metric("R-sq", F.percent(ms["R-sq"]))
c[2].metric("R-sq(adj)", F.percent(ms["R-sq(adj)"]))
c[3].metric("R-sq(pred)", F.percent(ms["R-sq(pred)"]) or "*")
c[4].metric("PRESS", F.sig(ms["PRESS"]) or "*")

c1, c2 = st.columns([1, 1.15])
with c1:
    st.markdown("**Coded Coefficients**")
    tables.show(out["coef"], key=f"{PAGE}.coef")
with c2:
    st.markdown("**Analysis of Variance**")
    tables.show(out["anova"], key=f"{PAGE}.anova")
    if not out["pure_error"]:
        st.caption(
            "No pure error: the runs have no replicated settings with distinct responses "
            "(a deterministic simulation with one seed), so lack of fit cannot be tested."
        )

st.markdown("**Regression Equation in Uncoded Units**")
st.code(out["equation"], language=None, wrap_lines=True)

# ------------------------------------------------------------------ figures
from engine.figures import four_in_one, pareto_of_fit  # noqa: E402

c1, c2 = st.columns(2)
with c1, services.errors("Pareto chart"):
    charts.show(
        services.figure("pareto", [fit], response, lambda: pareto_of_fit(fit, response)),
        width="stretch",
        key=f"{PAGE}.pareto",
    )
with c2, services.errors("Residual plots"):
    order = (
        runs["RunOrder"].to_numpy()[: fit.n] if "RunOrder" in runs and len(runs) == fit.n else None
    )

    def _four():
        res = fit.residual_table()
        return four_in_one(
            res["Std Resid"], res["Fit"], order, "Standardized", response
        ).update_layout(height=560)

    charts.show(
        services.figure("four", [fit], (response, None if order is None else tuple(order)), _four),
        width="stretch",
        key=f"{PAGE}.four",
    )

st.markdown("**Fits and Diagnostics for Unusual Observations**")
unusual = out["unusual"]
if len(unusual):
    tables.show(unusual.rename(columns={"": "Flag"}), key=f"{PAGE}.unusual")
    st.caption("R: large residual (|Std Resid| > 2); X: unusual X (high leverage).")
else:
    st.caption("No unusual observations (no |Std Resid| > 2, no high leverage).")

st_pt = fit.stationary
if st_pt is not None:
    st.markdown("**Canonical analysis**")
    frame = pd.DataFrame(
        [
            {"": kind, **{n: F.sig(v) for n, v in zip(st_pt.factor_names, x, strict=True)}}
            for kind, x in (("coded", st_pt.coded), ("uncoded", st_pt.uncoded))
        ],
        dtype=object,
    )
    c1, c2 = st.columns([2, 1])
    with c1:
        tables.show(frame, left=("",), key=f"{PAGE}.canonical")
    outside = float(abs(st_pt.coded).max()) > float(abs(fit.x_coded).max()) + 1e-9
    c2.markdown(
        f"Stationary point: **{st_pt.kind}**"
        + (" (outside the design region)" if outside else "")
        + f", predicted {response} = {F.sig(st_pt.predicted)}  \n"
        f"Eigenvalues: {', '.join(F.sig(e) for e in st_pt.eigenvalues)}"
    )

session = st.expander(
    "Session text (as MiniTab prints it)", key=f"{PAGE}.session", on_change="rerun"
)
if session.open:  # built only while open

    def _session_text() -> str:
        from engine.rsm.reduce import elimination_text
        from engine.rsm.text import fit_summary

        return fit_summary(fit, elimination_text(steps, alpha_rm) if reduce else "")

    with session:
        st.code(
            services.derived("analyze.session", [fit], (reduce, alpha_rm), _session_text),
            language=None,
        )
