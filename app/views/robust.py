"""The Optimize page's robust part: the robust optimum beside the nominal one.

Shown for a study with noise factors (``[[noise]]``) whose stored runs were loaded: the
engine's :class:`engine.study.robust_results.RobustAnalysis` (``analysis.robust``, from
:func:`engine.study.robust_analysis.analyse_robust`, as in the report) gives every number:
each optimum's settings, its gain over the baseline predicted by propagation of error
(mean, sd, P(gain > threshold)) and measured by the Monte Carlo on the simulation (mean,
sd, P with n), their agreement, the force limits' probability; the figures are the
report's (:func:`engine.report_robust.robust_figures`). This module holds layout only.
"""

from __future__ import annotations

from typing import Any

import pandas as pd
import streamlit as st

from app import charts, tables
from engine import formats as F

PAGE = "optimize"
#: the figures of the last robust analysis shown (session key): (id of it, figures)
FIGURES = "optimize.robust_figures"


def _pm(mean: float | None, se: float | None) -> str:
    """``0.22 ± 0.05``: a mean and its standard error (blank when missing)."""
    if mean is None:
        return ""
    return F.sig(mean, 3) + ("" if se is None else f" ± {F.sig(se, 2)}")


def _gain_table(p: Any) -> pd.DataFrame:
    """Predicted (propagation of error) against measured (Monte Carlo), one row a number."""
    pr, mc, thr = p.predicted, p.mc, p.threshold_db
    sd_int = p.agreement.sd_interval if p.agreement is not None else None
    rows = [
        ("Gain mean [dB] (± its SE)", _pm(pr.mean_db, pr.se_mean_db),
         "" if mc is None else _pm(mc.mean_db, mc.se_mean_db)),
        ("Gain sd [dB]", F.sig(pr.sd_db, 3),
         "" if mc is None else F.sig(mc.sd_db, 3)
         + ("" if sd_int is None else f" (95 % {F.interval(*sd_int)})")),
        (f"P(gain > {thr:g} dB)", F.fixed(pr.p_above, 3),
         "" if mc is None else f"{_pm(mc.p_above, mc.p_above_se)} (n = {mc.n_ok})"),
        ("Level mean [dB]", F.sig(pr.level_mean_db, 4), ""),
        ("Level sd [dB]", F.sig(pr.level_sd_db, 3), ""),
    ]  # fmt: skip
    return pd.DataFrame(rows, columns=["Gain over the baseline", "Predicted", "Monte Carlo"])


def _force_table(p: Any) -> pd.DataFrame:
    """Per held force: P(within tolerance of the baseline's force under the same noise)."""
    pr, mc = p.predicted, p.mc
    names = list(dict.fromkeys([*pr.force_probability, *(mc.force_within if mc else {})]))
    rows = [
        {
            "Response": n,
            "Predicted P(within)": F.fixed(pr.force_probability.get(n), 3),
            "Monte Carlo within": "" if mc is None else F.fixed(mc.force_within.get(n), 3),
        }
        for n in names
    ]
    if mc is not None and names:
        rows.append(
            {
                "Response": "every held force",
                "Predicted P(within)": "",
                "Monte Carlo within": F.fixed(mc.force_within_all, 3),
            }
        )
    return pd.DataFrame(rows, columns=["Response", "Predicted P(within)", "Monte Carlo within"])


def _point(p: Any, units: dict[str, str], force_probability: float) -> None:
    """One optimum's column: settings, gain predicted and measured, forces, agreement."""
    title = {"nominal": "Nominal optimum", "robust": "Robust optimum"}.get(p.which, p.which)
    st.markdown(f"**{title}**: {p.source}")
    tables.show(
        pd.DataFrame(
            [
                {
                    "Factor": n,
                    "Setting": F.sig(v),
                    "Coded": F.fixed(p.coded.get(n), 3),
                    "Unit": units.get(n, ""),
                }
                for n, v in p.settings.items()
            ],
            dtype=object,
        ),
        left=("Factor", "Unit"),
        key=f"{PAGE}.robust.{p.which}.settings",
    )
    pr, mc, thr = p.predicted, p.mc, p.threshold_db
    st.markdown(
        (
            f"Gain over the baseline: **{F.sig(mc.mean_db, 3)} ± {F.sig(mc.sd_db, 3)} dB**, "
            f"P(gain > {thr:g} dB) = **{F.fixed(mc.p_above, 3)}** over {mc.n_ok} noise "
            "samples (Monte Carlo); "
            if mc is not None
            else ""
        )
        + f"predicted {F.sig(pr.mean_db, 3)} ± {F.sig(pr.sd_db, 3)} dB, P = "
        f"{F.fixed(pr.p_above, 3)} (propagation of error)."
    )
    tables.show(
        _gain_table(p), left=("Gain over the baseline",), key=f"{PAGE}.robust.{p.which}.gain"
    )
    forces = _force_table(p)
    if len(forces):
        tables.show(forces, left=("Response",), key=f"{PAGE}.robust.{p.which}.forces")
    st.caption(
        ("Feasible" if p.feasible else "NOT feasible")
        + f" by the prediction: every held force within its tolerance with P ≥ "
        f"{force_probability:g}."
    )
    if p.mc is None:
        st.info("Its Monte Carlo is not in the store yet: run the study (Run page).")
    elif p.agreement is not None:
        if p.agreement.agree:
            st.caption(
                f"The Monte Carlo agrees with the prediction: mean z = "
                f"{F.fixed(p.agreement.mean_z, 2)}, the predicted sd inside the Monte Carlo's "
                f"95 % interval {F.interval(*p.agreement.sd_interval)} dB."
            )
        else:
            st.warning(p.agreement.message)


def _figures(res: Any) -> list[tuple[str, str, Any]]:
    """The report's robust figures of this analysis (built once per analysis)."""
    from engine.report_robust import robust_figures

    got = st.session_state.get(FIGURES)
    if got is None or got[0] != id(res.robust):
        got = (id(res.robust), robust_figures(res))
        st.session_state[FIGURES] = got
    return got[1]


def render_robust(res: Any) -> None:
    """The robust optimum beside the nominal one, for ``res`` (a loaded
    ``engine.study.StudyAnalysis``) of a study with noise factors; nothing otherwise."""
    r = getattr(res, "robust", None) if res is not None else None
    if r is None:
        return
    st.subheader("Robust optimum beside the nominal one")
    crit = (
        f"maximizes P(gain > {r.threshold_db:g} dB)"
        if r.objective == "probability"
        else f"minimizes mean + {r.k:g} sd of {res.study.goals.minimize}"
    )
    st.caption(
        f"Over the noise factors ({', '.join(n['name'] for n in r.noise)}): {r.array} array, "
        f"{r.n_ok} of {r.n_runs} runs, response model of {len(r.terms)} terms with control × "
        f"noise interactions. The robust optimum {crit} with every held force within its "
        f"tolerance of the baseline's force under the same noise with P ≥ "
        f"{r.force_probability:g}. The gain is the baseline's level minus the setting's "
        f"(paired: the same noise and seed). Monte Carlo: {r.n_samples} noise samples, "
        f"{r.mc_runs} runs"
        + (f" ({F.sig(r.mc_wall_s, 3)} s of simulation)" if r.mc_wall_s else "")
        + "."
    )
    units = {f.name: f.unit for f in res.study.factors}
    points = [p for p in (r.nominal, r.robust) if p is not None]
    if points:
        for col, p in zip(st.columns(len(points), border=True), points, strict=True):
            with col:
                _point(p, units, r.force_probability)
    seeds = (r.baseline or {}).get("seed_scatter") or {}
    if seeds.get("n"):
        st.caption(
            f"Seed scatter ({seeds['n']} seed pairs at the noise's mean): level sd "
            f"{F.sig(seeds['level_sd_db'], 3)} dB, paired-gain sd "
            f"{F.sig(seeds['pair_sd_db'], 3)} dB (in the predicted spread)."
        )
    shown = {p.agreement.message for p in points if p.agreement is not None}
    for note in r.notes:
        if note not in shown:
            st.warning(note)
    for i, (_, title, fig) in enumerate(_figures(res)):
        charts.show(fig, width="stretch", key=f"{PAGE}.robust.fig{i}")
        st.caption(title)
