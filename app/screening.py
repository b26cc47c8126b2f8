"""The Analyze page's screening section: a screening study's effects, MiniTab's half-normal
plot and Pareto chart of the effects (Lenth's ME), the active factors, and the button
that writes the response-surface study of the active factors.

Everything shown is the engine's (:mod:`engine.study.screening` through the loaded
:class:`engine.study.StudyAnalysis`); nothing is computed here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import streamlit as st

from app import charts, services, state

PAGE = "analyze"


def screening_section(result: Any, out_dir: str | Path) -> None:
    """Draw the screening of ``result`` (its ``screening`` must be set)."""
    from engine.figures import effects_pareto, half_normal_plot
    from engine.study.pipeline import RSM_STUDY_FILE, write_rsm_study

    res = result.screening
    study = result.study
    names = study.factor_names
    st.subheader(f"Screening: {res.design_kind.upper()}, {len(names)} factors")
    st.caption(
        f"Analysis: {res.analysis}, alpha = {res.significance:g}. Effects are in response "
        "units over each factor's range (log10 of it for a log-scale factor)."
    )
    c = st.columns(3)
    c[0].markdown("**Active for vibration**  \n" + (", ".join(res.active_vibration) or "none"))
    c[1].markdown(
        "**Active for force**  \n"
        + (", ".join(res.active_force) or "none")
        + "  \n(materially: "
        + (", ".join(res.moves_force) or "none")
        + ")"
    )
    c[2].markdown("**Move vibration, not force**  \n" + (", ".join(res.vibration_only) or "none"))
    if res.alias_structure:
        with st.expander("Alias Structure"):
            st.code("\n".join(res.alias_structure), language=None)
    st.markdown("**Main effects** (factor × response)")
    st.dataframe(res.effects_table(), hide_index=True, width="stretch")
    responses = list(res.responses)
    resp = st.selectbox(
        "Response", responses, key=state.seeded(PAGE, "screening.response", responses[0])
    )
    if resp not in res.responses:
        resp = responses[0]
    rs = res.responses[resp]
    if rs.fit is None:
        st.warning(f"{resp} not fitted: {rs.error}")
    else:
        st.markdown(f"**Effects of {resp}** [{rs.unit}]; active: {', '.join(rs.active) or 'none'}")
        table = rs.main.drop(columns=["Rank"]) if hasattr(rs.fit, "main") else rs.fit.table()
        st.dataframe(table, hide_index=True, width="stretch")
        terms, effects, ln = rs.plot_effects()
        if ln is not None and ln.pse > 0:
            st.caption(
                f"Lenth's PSE = {ln.pse:.4g}, ME = {ln.me:.4g}, SME = {ln.sme:.4g} "
                f"(alpha = {ln.alpha:g})"
            )
            args = (terms, effects, ln.me, ln.pse, ln.alpha, resp)
            c1, c2 = st.columns(2)
            charts.show_in(
                c1,
                half_normal_plot(*args, factor_names=names),
                width="stretch",
                key=f"{PAGE}.screening.halfnormal",
            )
            charts.show_in(
                c2,
                effects_pareto(*args, factor_names=names),
                width="stretch",
                key=f"{PAGE}.screening.pareto",
            )
    for note in res.notes:
        st.caption(note)
    st.markdown(
        "**Response-surface study** of "
        + (", ".join(res.rsm_factors) or "no factors (fewer than 2 found)")
    )
    if st.button(
        f"Write {RSM_STUDY_FILE}",
        key=f"{PAGE}.screening.write",
        disabled=len(res.rsm_factors) < 2,
        help="a CCD over the active factors' screened ranges, the other factors held at "
        "their centre, the same responses; open it on the Study page",
    ):
        with services.errors("Writing the response-surface study"):
            path = write_rsm_study(result, out_dir)
            st.success(f"Written: {path}")
