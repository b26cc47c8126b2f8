"""Compare page: original vs optimized setting (PSD, band levels in dB, force–velocity)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import streamlit as st

from app import charts, runner, searches, services, state
from app import draft as drafts
from app.jobs import Job
from engine.compare import compare, comparison_figures
from engine.signal import compare_spectra

PAGE = "compare"
study = state.study()

st.title("Compare")
st.caption(
    "The original valve against the optimized one with the same excitation seeds: the PSD "
    "overlay, the band-level difference in dB (mean ± std over the seeds) and the dyno "
    "force–velocity overlay that shows whether the damping force held."
)
problems = drafts.factor_problems(study)
if problems:
    st.error("Compare uses the study's factors; fix them on the Study page: " + "; ".join(problems))
    st.stop()
names = drafts.factor_names(study)
paths = [f["path"] for f in study["factors"]]
units = [f.get("unit", "") for f in study["factors"]]
base, baseline = drafts.study_base(study)  # the study's parameter set and its original valve
original = {n: float(baseline.get(p)) for n, p in zip(names, paths, strict=True)}

# candidates for the optimized column: the response optimizer's solution, the nonlinear
# search's optimum (search.json) and the study's constrained optimum (the default)
candidates = {"original (the study's baseline)": original}
sol = st.session_state.get(state.wkey("optimize", "solution"))
if sol and set(sol["settings"]) == set(names):
    candidates["response optimizer solution"] = {n: sol["settings"][n] for n in names}
found = searches.stored_outcomes(study)
if found is not None:
    nstudy, out_dir, stored = found
    for obj, entry in (stored.get("searches") or {}).items():
        if set(entry.get("optimum") or {}) == set(names) and searches.applies(
            entry, nstudy, out_dir
        ):
            candidates[f"nonlinear search optimum ({obj})"] = dict(entry["optimum"])
res = runner.study_result()
if res is not None and getattr(res, "optimum", None):  # the default: it keeps the force
    candidates["study optimum (constrained)"] = {n: res.optimum.settings[n] for n in names}

c1, c2 = st.columns(2)
table_key = state.wkey(PAGE, "settings")
if st.session_state.get(state.wkey(PAGE, "pick")) not in candidates:
    st.session_state.pop(state.wkey(PAGE, "pick"), None)
pick = c2.selectbox(
    "Fill the optimized column from",
    list(candidates),
    key=state.seeded(PAGE, "pick", list(candidates)[-1]),
)
if (
    st.session_state.get(table_key) is None
    or list(st.session_state[table_key].index) != names
    or c2.button("Fill", key=f"{PAGE}.fill")
):
    st.session_state[table_key] = pd.DataFrame(
        {
            "unit": units,
            "original": [original[n] for n in names],
            "optimized": [candidates[pick][n] for n in names],
        },
        index=names,
    )
    state.bump_editors()
with c1:
    st.markdown("**Settings** (edit either column)")
    edited = st.data_editor(
        st.session_state[table_key],
        key=state.editor_key("compare"),
        disabled=["unit"],
        width="stretch",
        column_config={
            "original": st.column_config.NumberColumn(format="%.4g"),
            "optimized": st.column_config.NumberColumn(format="%.4g"),
        },
    )
    if not edited.equals(st.session_state[table_key]):
        st.session_state[table_key] = edited
        state.bump_editors()
        st.rerun()
sim = study.get("simulation", {})
cons = study.get("goals", {})
c = st.columns(4)
n_seeds = c[0].number_input("Seeds", 1, 20, key=state.seeded(PAGE, "nseeds", 3))
duration = c[1].number_input(
    "Duration [s]",
    1.0,
    600.0,
    step=0.5,
    key=state.seeded(PAGE, "dur", float(sim.get("duration", 10.0))),
)
tol = c[2].number_input(
    "Force tolerance [±%]",
    0.1,
    50.0,
    key=state.seeded(PAGE, "tol", 100 * float(cons.get("tolerance", 0.05))),
)
goal = next((r for r in study.get("responses", []) if r.get("name") == cons.get("minimize")), {})
band0 = goal.get("band") or [100.0, 250.0]
band_txt = c[3].text_input(
    "Band [Hz]", key=state.seeded(PAGE, "band", f"{band0[0]:g}-{band0[1]:g}")
)
study_vels = sorted(
    {float(r["velocity"]) for r in study.get("responses", []) if r.get("kind") == "force"}
) or [0.05, 0.1, 0.2, 0.3, 0.5, 1.0]
vel_txt = st.text_input(
    "Dyno velocities [m/s] (default: those of the study's force responses)",
    key=state.seeded(PAGE, "vels", ", ".join(f"{v:g}" for v in study_vels)),
)
try:
    velocities = tuple(float(v) for v in vel_txt.split(",") if v.strip())
    if not velocities or min(velocities) <= 0:
        raise ValueError
except ValueError:
    st.error("Dyno velocities: positive numbers in m/s separated by commas, e.g. 0.1, 0.3, 0.6")
    st.stop()
try:
    band = tuple(float(x) for x in band_txt.replace("–", "-").split("-"))
    if len(band) != 2 or not 0 <= band[0] < band[1]:
        raise ValueError
except ValueError:
    st.error("Band: write it as LOW-HIGH in Hz, e.g. 100-250")
    st.stop()

settings = {
    label: {p: float(edited.loc[n, label]) for n, p in zip(names, paths, strict=True)}
    for label in ("original", "optimized")
}
bad_setting = False
for label, values in settings.items():
    with services.errors(f"The {label} setting"):
        bad_setting = True
        base.with_values(values)  # the engine refuses an invalid valve here, by name
        bad_setting = False
    if bad_setting:
        st.stop()

job = state.job("compare")
if st.button("Compare", type="primary", key=f"{PAGE}.run", disabled=bool(job and job.running)):

    def work(job, a, b, seeds, duration, band, tol, velocities=velocities):
        job.report(0.1, f"simulating {len(seeds)} seeds of both settings and the dyno tests")
        return compare(
            base.with_values(a),
            base.with_values(b),
            seeds=seeds,
            duration=duration,
            band=band,
            tolerance_pct=tol,
            velocities=velocities,
            solver=sim.get("solver", "fast"),
        )

    seeds = list(range(int(sim.get("seed", 1)), int(sim.get("seed", 1)) + int(n_seeds)))
    state.set_job(
        "compare",
        Job(
            "compare",
            work,
            settings["original"],
            settings["optimized"],
            seeds,
            float(duration),
            band,
            float(tol),
        ),
    )
    st.rerun()

job = state.job("compare")


@st.fragment(run_every=1.0 if job is not None and job.running else None)
def _progress() -> None:
    job = state.job("compare")
    if job is None:
        st.info("Press Compare to simulate both settings.")
        return
    if job.running:
        st.progress(job.progress, text=f"{job.text} · {job.elapsed:.0f} s")
        return
    if job.status == "failed":
        st.error(f"The comparison failed: {job.error}")
        return
    if st.session_state.get(state.wkey(PAGE, "shown")) != id(job):
        st.session_state[state.wkey(PAGE, "shown")] = id(job)
        st.rerun(scope="app")


_progress()
if job is not None and job.status == "done":
    cmp = job.result
    (st.success if cmp.force_held else st.warning)(cmp.headline)
    c = st.columns(3)
    c[0].metric(
        f"Band level change {cmp.band_hz[0]:g}–{cmp.band_hz[1]:g} Hz",
        f"{cmp.delta_db:+.2f} dB",
        help="mean over the seeds of the paired differences (optimized − original)",
    )
    c[1].metric(
        "± std over seeds",
        "n/a (one seed)" if not np.isfinite(cmp.delta_db_std) else f"{cmp.delta_db_std:.2f} dB",
    )
    c[2].metric("Largest damping-force change", f"{cmp.force_change_pct:.1f} %")
    figs = comparison_figures(cmp)
    c1, c2 = st.columns(2)
    charts.show_in(c1, figs[0][1], width="stretch", key=f"{PAGE}.psd")
    charts.show_in(c2, figs[1][1], width="stretch", key=f"{PAGE}.fv")
    c1, c2 = st.columns(2)
    with c1:
        st.markdown("**Band levels per seed**")
        st.dataframe(
            cmp.levels,
            hide_index=True,
            width="stretch",
            column_order=[
                "seed",
                "level_a_db",
                "level_b_db",
                "delta_db",
                "peak_a_hz",
                "peak_b_hz",
                "band_rms_a",
                "band_rms_b",
            ],
            column_config={
                "seed": st.column_config.NumberColumn("seed", format="%d"),
                "level_a_db": st.column_config.NumberColumn("original [dB]", format="%.2f"),
                "level_b_db": st.column_config.NumberColumn("optimized [dB]", format="%.2f"),
                "delta_db": st.column_config.NumberColumn("change [dB]", format="%+.2f"),
                "peak_a_hz": st.column_config.NumberColumn("peak, orig. [Hz]", format="%.0f"),
                "peak_b_hz": st.column_config.NumberColumn("peak, opt. [Hz]", format="%.0f"),
                "band_rms_a": st.column_config.NumberColumn("RMS, orig. [m/s²]", format="%.3f"),
                "band_rms_b": st.column_config.NumberColumn("RMS, opt. [m/s²]", format="%.3f"),
            },
        )
    with c2:
        st.markdown("**Damping force change per velocity** (gas force removed)")
        st.dataframe(
            cmp.force_change,
            hide_index=True,
            width="stretch",
            column_config={
                "velocity": st.column_config.NumberColumn("velocity [m/s]", format="%g"),
                "force_a_N": st.column_config.NumberColumn("original [N]", format="%.1f"),
                "force_b_N": st.column_config.NumberColumn("optimized [N]", format="%.1f"),
                "change_pct": st.column_config.NumberColumn("change [%]", format="%+.2f"),
            },
        )
    st.markdown("**Band-level difference by frequency band** (optimized − original, mean PSD)")
    with services.errors("Band comparison"):
        f = cmp.f
        edges = [(0.5, 100.0), (100.0, 250.0), (250.0, 500.0), (500.0, float(f[-1]))]
        rows = compare_spectra(f, cmp.psd_b_mean, cmp.psd_a_mean, [e for e in edges if e[1] > e[0]])
        st.dataframe(
            pd.DataFrame(
                [
                    {
                        "band [Hz]": f"{b.band_hz[0]:g}–{b.band_hz[1]:g}",
                        "mean difference [dB]": b.mean_dev_db,
                        "max |difference| [dB]": b.max_abs_dev_db,
                        "rms difference [dB]": b.rms_dev_db,
                        "correlation": b.correlation,
                        "bins": b.n_bins,
                    }
                    for b in rows
                ]
            ),
            hide_index=True,
            width="stretch",
            column_config={
                c: st.column_config.NumberColumn(format="%.2f")
                for c in (
                    "mean difference [dB]",
                    "max |difference| [dB]",
                    "rms difference [dB]",
                    "correlation",
                )
            },
        )
