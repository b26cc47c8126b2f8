"""Report page: the study's HTML report, its tables (CSV, XLSX), PNG figures and PDF."""

from __future__ import annotations

import html
from pathlib import Path

import streamlit as st

from app import analysis, runner, services, state
from app import draft as drafts
from app.jobs import Job
from app.reportfile import report_file_caption, written_message
from engine.report import report_from_dir

PAGE = "report"


study = state.study()

st.title("Report")
st.caption(
    "One self-contained HTML file (opens offline: plotly is inlined) with the study, the "
    "design and results, coefficients, ANOVA, Pareto, residuals, contours, the optimum and "
    "the original-vs-optimal comparison, and the nonlinear search when one is stored "
    "(Optimize or `damperlab optimize`: write the report again after a search); the tables "
    "as CSV and XLSX; PNG and PDF where Chromium is installed."
)

out: Path | None = None
res = runner.study_result()
meta = state.runs_meta()
if meta.get("out_dir"):
    out = Path(meta["out_dir"])
elif not drafts.factor_problems(study):
    try:
        checked = drafts.engine_study(study, "study")
        out = runner.out_dir_of(checked)
    except services.DamperlabError:
        out = None

st.header("Study report")
if out is None or not (out / "study.json").is_file():
    st.info("Run the study on the Run page first: the report is written from its stored runs.")
else:
    st.caption(f"Output folder: {out}")
    job = state.job("report")
    c = st.columns([1, 2])
    images = c[1].checkbox(
        "Also PNG figures and a PDF (needs Chromium; about 0.5 s a figure)",
        key=state.seeded(PAGE, "images", False),
    )
    if c[0].button(
        "Write the report", type="primary", key=f"{PAGE}.write", disabled=bool(job and job.running)
    ):

        def work(job, out_dir, images):
            from engine.study.lock import RETRY_ADVICE, study_lock

            # the function `damperlab report OUT` calls: the analysis from the store, then
            # the report (numpy only: nothing compiled is loaded into the app's process)
            job.report(0.1, "analysing the stored runs and drawing the figures")
            with study_lock(out_dir, advice=RETRY_ADVICE):  # one writer per folder
                return report_from_dir(out_dir, images=images)

        state.set_job("report", Job("report", work, str(out), bool(images)))
        st.rerun()

    @st.fragment(run_every=0.5 if job is not None and job.running else None)
    def _progress() -> None:
        job = state.job("report")
        if job is None:
            return
        if job.running:
            st.progress(job.progress, text=f"{job.text} · {job.elapsed:.0f} s")
        elif job.status == "failed":
            st.error(f"The report could not be written: {job.error}")
        elif st.session_state.get(state.wkey(PAGE, "shown")) != id(job):
            st.session_state[state.wkey(PAGE, "shown")] = id(job)
            res = job.result or {}
            skipped = res.get("skipped") or {}
            state.flash("success", written_message(job.elapsed, res))
            for what, why in skipped.items():
                state.flash("warning", f"{what.upper()} not written: {why}")
            st.rerun(scope="app")

    _progress()
    html_path = out / "report.html"
    if html_path.is_file():
        st.subheader("Downloads")
        st.caption(report_file_caption(html_path))
        c = st.columns(3)
        c[0].download_button(
            "Download the HTML report",
            html_path.read_bytes(),
            file_name=f"{out.name}_report.html",
            mime="text/html",
            type="primary",
            key=f"{PAGE}.html",
        )
        xlsx = out / "tables.xlsx"
        if xlsx.is_file():
            c[1].download_button(
                "Tables (XLSX)",
                xlsx.read_bytes(),
                file_name=f"{out.name}_tables.xlsx",
                key=f"{PAGE}.xlsx",
            )
        pdf = out / "report.pdf"
        if pdf.is_file():
            c[2].download_button(
                "Report (PDF)",
                pdf.read_bytes(),
                file_name=f"{out.name}_report.pdf",
                mime="application/pdf",
                key=f"{PAGE}.pdf",
            )
        csvs = sorted((out / "tables").glob("*.csv"))
        if csvs:
            st.markdown("**Tables (CSV)**")
            cols = st.columns(4)
            for i, p in enumerate(csvs):
                cols[i % 4].download_button(
                    p.name,
                    p.read_bytes(),
                    file_name=p.name,
                    mime="text/csv",
                    key=f"{PAGE}.csv.{p.name}",
                )
        pngs = sorted((out / "figures").glob("*.png"))
        if pngs:
            st.markdown("**Figures (PNG)**")
            cols = st.columns(4)
            for i, p in enumerate(pngs):
                cols[i % 4].download_button(
                    p.name,
                    p.read_bytes(),
                    file_name=p.name,
                    mime="image/png",
                    key=f"{PAGE}.png.{p.name}",
                )
    else:
        st.info("No report in the output folder yet: press Write the report.")

# ------------------------------------------------------------------ session report
st.header("Session report")
st.caption("The analysis shown on these pages (any table of runs, e.g. an uploaded CSV).")
fits = analysis.all_fits() if state.runs() is not None else {}
if not fits:
    st.info("No fitted response yet.")
else:
    from engine.figures import figures_to_html, four_in_one, pareto_chart

    if st.button("Build the session report", key=f"{PAGE}.session"):
        with services.errors("Session report"), st.spinner("Drawing the figures…"):
            parts, figs = [], []
            for r, fit in fits.items():
                ms = fit.model_summary
                parts.append(f"<h2>{html.escape(r)}</h2>")
                parts.append(
                    f"<p>S = {ms['S']:.4g}, R-sq = {ms['R-sq']:.2f}%, "
                    f"R-sq(adj) = {ms['R-sq(adj)']:.2f}%, R-sq(pred) = {ms['R-sq(pred)']:.2f}%</p>"
                )
                parts.append(
                    "<h3>Coded Coefficients</h3>"
                    + fit.coefficients.to_html(index=False, float_format="%.4g")
                )
                parts.append(
                    "<h3>Analysis of Variance</h3>"
                    + fit.anova.drop(columns=["Level"]).to_html(index=False, float_format="%.4g")
                )
                names, abs_t, t_crit = fit.pareto(0.05)
                res_tab = fit.residual_table()
                figs += [
                    (f"Pareto chart: {r}", pareto_chart(names, abs_t, t_crit, 0.05, r)),
                    (
                        f"Residual plots: {r}",
                        four_in_one(res_tab["Std Resid"], res_tab["Fit"], None, "Standardized", r),
                    ),
                ]
            page = (
                "<!DOCTYPE html><html><head><meta charset='utf-8'>"
                "<title>damperlab session report</title><style>"
                "body{font-family:sans-serif;max-width:1100px;margin:auto}"
                "table{border-collapse:collapse}"
                "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}</style></head><body>"
                f"<h1>damperlab session report</h1><p>Runs: {html.escape(state.runs_source())}</p>"
                + "".join(parts)
                + figures_to_html(figs)
                + "</body></html>"
            )
            st.session_state[state.wkey(PAGE, "session_html")] = page.encode("utf-8")
    data = st.session_state.get(state.wkey(PAGE, "session_html"))
    if data:
        st.download_button(
            "Download the session report (HTML)",
            data,
            file_name="damperlab_session_report.html",
            mime="text/html",
            key=f"{PAGE}.session_dl",
        )
        runs = state.runs()
        st.download_button(
            "Runs (CSV)",
            runs.to_csv(index=False).encode(),
            file_name="runs.csv",
            mime="text/csv",
            key=f"{PAGE}.runs_csv",
        )
