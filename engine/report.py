"""The study report: one self-contained HTML file (opens offline), CSV and XLSX tables,
and, on request, PNG figures and a PDF where a Chromium is installed.

The HTML inlines plotly.js once (:func:`engine.figures.figures_to_html`); it has no
``src``/``href`` to the network. Sections: the study, the design and results tables,
per response the coefficients, model summary, ANOVA, Pareto chart, four-in-one residual
plots and contour sub-surfaces; the feasible region of the force limits; the optimum with
its predicted and confirmed responses; the original vs optimal valve P–Q curves, PSD and
force–velocity characteristic; the seed-to-seed scatter; what failed. When the folder
holds ``search.json`` (``damperlab optimize``), a "Nonlinear programming" section: the
benchmark of methods x starts (the paper's Tables 4/5), the repeatability verdict,
convergence trajectories, the NLP optimum beside the response surface's with the
agreement verdict, and the original-vs-optimum comparison over paired seeds
(:mod:`engine.compare`) with the paper's headline.

Entry points: :func:`write_report` (from a :class:`engine.study.analysis.StudyAnalysis`)
and :func:`report_from_dir` (``damperlab report OUT_DIR``: from the stored runs, no
simulation).
"""

from __future__ import annotations

import datetime as _dt
import html
import json
import math
import re
import shutil
import subprocess
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from engine import formats as MT
from engine.errors import StudyError
from engine.io import dumps
from engine.report_robust import robust_figures, robust_html, robust_tables

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Arial,sans-serif;margin:0;
color:#1d2733;background:#fafbfc}
main{max-width:1200px;margin:0 auto;padding:24px 32px 64px}
h1{font-size:26px;margin:8px 0 4px}h2{font-size:21px;margin-top:38px;border-bottom:2px solid
#1f5fa8;padding-bottom:4px}h3{font-size:16px;margin:22px 0 6px}
table.t{border-collapse:collapse;font-size:13px;margin:6px 0 14px;background:white}
table.t th,table.t td{border:1px solid #d5dbe3;padding:3px 8px;text-align:right}
table.t th{background:#eef2f7}table.t td:first-child,table.t th:first-child{text-align:left}
.note{color:#53606e;font-size:13px}.bad{color:#b3261e;font-weight:600}
.good{color:#1b7f3b;font-weight:600}.kpi{display:flex;gap:14px;flex-wrap:wrap;margin:10px 0}
.kpi div{background:white;border:1px solid #d5dbe3;border-radius:6px;padding:8px 14px}
.kpi b{display:block;font-size:20px}nav a{margin-right:12px;font-size:13px}
section.figure{background:white;border:1px solid #e3e7ed;border-radius:6px;padding:6px;
margin:10px 0}pre{background:white;border:1px solid #d5dbe3;padding:10px;font-size:12px;
overflow-x:auto}
"""


# ----------------------------------------------------------------------------- helpers


def _fmt(v: Any, digits: int = 4) -> str:
    """One value for people (:func:`engine.formats.cell`): blank when missing, Yes/No,
    numbers to ``digits`` significant digits in fixed notation."""
    if isinstance(v, float | np.floating) and math.isfinite(v):
        return MT.sig(v, digits)
    return MT.cell(v)


def _table(df: pd.DataFrame, digits: int = 4, left: list[str] | None = None) -> str:
    """An HTML table for people: every cell through :func:`_fmt` (text kept as it is),
    text columns (or ``left``) left-aligned, number columns right-aligned
    (:func:`engine.formats.to_html`)."""
    if left is None:
        left = [str(c) for c in df.columns if not pd.api.types.is_numeric_dtype(df[c])]
    shown = pd.DataFrame(
        {str(c): [v if isinstance(v, str) else _fmt(v, digits) for v in df[c]] for c in df},
        dtype=object,
    )
    return MT.to_html(shown, left=left, cls="t")


def _minitab(df: pd.DataFrame) -> str:
    """A table already in MiniTab's formats (strings): Term/Source/Removed left, the
    numbers right-aligned, indentation kept."""
    return MT.to_html(df, cls="t")


def _kv(pairs: list[tuple[str, Any]]) -> str:
    return _table(pd.DataFrame([(k, v) for k, v in pairs], columns=["Item", "Value"]))


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "x"


# ----------------------------------------------------------------------------- tables


def report_tables(a, search: dict[str, Any] | None = None) -> dict[str, pd.DataFrame]:
    """Every table of the report as DataFrames (also written as CSV and XLSX sheets).

    ``search``: the content of ``search.json`` (:func:`engine.study.search.load_outcomes`).
    """
    study = a.study
    t: dict[str, pd.DataFrame] = {}
    t["factors"] = pd.DataFrame([f.to_dict() for f in study.factors])
    lv = study.coded_levels()
    t["factors"]["cube low (-1)"] = [lv[f.name][0] for f in study.factors]
    t["factors"]["cube high (+1)"] = [lv[f.name][1] for f in study.factors]
    t["responses"] = pd.DataFrame(
        [
            {
                "name": r.name,
                "kind": r.kind,
                "unit": r.unit,
                "definition": r.describe(),
                "held": r.name in study.goals.held,
            }
            for r in study.responses
        ]
    )
    t["results"] = a.table.drop(columns=["Key"]).assign(Key=a.table["Key"].str[:12])
    rows = []
    for name, rf in a.fits.items():
        s = rf.summary()
        rows.append(
            {
                "response": name,
                "unit": rf.unit,
                "fitted": s["fitted"],
                "n": s.get("n"),
                "S": s.get("S"),
                "R-sq": s.get("R-sq"),
                "R-sq(adj)": s.get("R-sq(adj)"),
                "R-sq(pred)": s.get("R-sq(pred)"),
                "note": "" if s["fitted"] else s.get("reason", ""),
            }
        )
    t["model_summary"] = pd.DataFrame(rows)
    if a.screening is not None:
        t.update(_screening_tables(a.screening))
    for name, rf in a.fits.items():
        if rf.fit is not None:
            t[f"coef_{name}"] = rf.fit.coefficients
            t[f"anova_{name}"] = rf.fit.anova
    if a.optimum is not None:
        opt_rows = []
        checks = a.confirmation.check.responses if a.confirmation is not None else {}
        limits = a.optimum.limits
        for name, p in a.optimum.predicted.items():
            c = checks.get(name)
            lim = limits.get(name)
            opt_rows.append(
                {
                    "response": name,
                    "unit": study.response(name).unit,
                    "baseline": a.baseline.value(name),
                    "predicted": p.fit,
                    "PI low": p.pi[0],
                    "PI high": p.pi[1],
                    "confirmed": None if c is None else c.confirmed,
                    "limit low": lim[0] if lim else None,
                    "limit high": lim[1] if lim else None,
                    "binding": name in a.optimum.active,
                }
            )
        t["optimum"] = pd.DataFrame(opt_rows)
        t["optimum_settings"] = pd.DataFrame(
            [
                {
                    "factor": n,
                    "unit": study.factors[i].unit,
                    "baseline": a.baseline.settings.get(n),
                    "optimum": v,
                    "coded": a.optimum.coded[n],
                }
                for i, (n, v) in enumerate(a.optimum.settings.items())
            ]
        )
    sc = [{"response": k, **v} for k, v in a.scatter.get("responses", {}).items()]
    if sc:
        t["scatter"] = pd.DataFrame(sc)
    if a.failures:
        t["failed"] = pd.DataFrame(a.failures)
    t.update(_nlp_tables(a, search or {}))
    t.update(robust_tables(a))
    return t


_BENCH_COLS = ("method", "start", "iterations", "evaluations")


def _screening_tables(res) -> dict[str, pd.DataFrame]:
    """The screening's tables: main effects and ranks (factor x response), the active
    factors per response, and per response its effects (every estimated term)."""
    t = {
        "screening_effects": res.effects_table(),
        "screening_ranking": res.ranking_table(),
        "screening_active": pd.DataFrame(
            [
                {
                    "response": n,
                    "unit": rs.unit,
                    "active factors (largest effect first)": ", ".join(rs.active) or "none",
                    "significant terms": ", ".join(rs.significant_terms) or "none",
                    "seed-to-seed std": rs.scatter_std,
                    "note": rs.error or "",
                }
                for n, rs in res.responses.items()
            ]
        ),
    }
    for name, rs in res.responses.items():
        if rs.fit is None:
            continue
        if hasattr(rs.fit, "main"):
            t[f"screening_{name}"] = rs.main.drop(columns=["Rank"])
        else:
            t[f"screening_{name}"] = rs.fit.table()
    return t


def _nlp_tables(a, search: dict[str, Any]) -> dict[str, pd.DataFrame]:
    """Per objective of ``search.json``: the benchmark and the NLP vs RSM table."""
    t: dict[str, pd.DataFrame] = {}
    names = a.study.factor_names
    for obj, e in (search.get("searches") or {}).items():
        b = pd.DataFrame(e.get("benchmark") or [])
        if b.empty:
            continue
        cols = [
            *_BENCH_COLS,
            *[f"opt_{n}" for n in names if f"opt_{n}" in b],
            "objective",
            "max_violation",
            "wall_s",
            "max_coded_diff_to_rsm",
            "success",
        ]
        b = b[[c for c in cols if c in b]].copy()
        b["max_violation"] = 100.0 * b["max_violation"]
        b = b.rename(
            columns={
                **{f"opt_{n}": n for n in names},
                "objective": f"{obj}",
                "max_violation": "violation %",
                "wall_s": "time s",
                "max_coded_diff_to_rsm": "max coded diff to RSM",
            }
        )
        t[f"nlp_benchmark_{obj}"] = b
        rsm = e.get("rsm_optimum")
        ag = e.get("agreement") or {}
        if rsm:
            rows = []
            for n in names:
                rows.append(
                    {
                        "item": n,
                        "unit": next(f.unit for f in a.study.factors if f.name == n),
                        "NLP": e["optimum"].get(n),
                        "response surface": rsm["settings"].get(n),
                        "difference (coded)": (ag.get("coded_difference") or {}).get(n),
                    }
                )
            m = e.get("minimize")
            rows.append(
                {
                    "item": f"{m} (simulated)",
                    "unit": a.study.response(m).unit if m else "",
                    "NLP": ag.get("nlp_response"),
                    "response surface": ag.get("rsm_response"),
                    "difference (coded)": None,
                }
            )
            t[f"nlp_vs_rsm_{obj}"] = pd.DataFrame(rows)
    return t


def write_tables(tables: dict[str, pd.DataFrame], out: Path) -> dict[str, Any]:
    """``tables/<name>.csv`` for each table and ``tables.xlsx`` with one sheet each
    (:mod:`engine.xlsx`: the sheets ``DataFrame.to_excel`` writes, without openpyxl)."""
    from engine.io import write_bytes_atomic, write_text_atomic

    folder = out / "tables"
    folder.mkdir(parents=True, exist_ok=True)
    csvs = []
    for name, df in tables.items():
        p = folder / f"{_slug(name)}.csv"
        write_text_atomic(p, df.to_csv(index=False))  # full precision (shortest repr)
        csvs.append(p)
    from engine.xlsx import workbook_bytes

    xlsx = out / "tables.xlsx"
    write_bytes_atomic(xlsx, workbook_bytes(tables))  # the cells pandas + openpyxl write
    return {"csv": csvs, "xlsx": xlsx}


# ----------------------------------------------------------------------------- figures


def report_figures(
    a, search: dict[str, Any] | None = None, stages: list[dict[str, Any]] | None = None
) -> list[tuple[str, str, Any]]:
    """``(section id, title, plotly Figure)`` of the report, in order; ``stages`` (of
    ``followup.json``): each stage's region drawn on the contour figures."""
    from engine import figures as F

    study = a.study
    facs = [f.to_dict() for f in study.factors]
    names = study.factor_names
    figs: list[tuple[str, str, Any]] = []
    design = a.fit_frame()
    marks = names + (["Compensable"] if "Compensable" in design else [])
    points = design[marks] if len(design) else None
    opt = a.optimum.settings if a.optimum else None
    if a.screening is not None:
        figs += _screening_figures(a.screening, names)
    for name, rf in a.fits.items():
        fit = rf.fit
        if fit is None:
            continue
        figs.append(
            (
                f"r-{name}",
                f"Pareto chart: {name}",
                F.pareto_of_fit(fit, name),  # alpha = 1 - the analysis' confidence
            )
        )
        with warnings.catch_warnings():  # deleted residuals at a leverage near 1
            warnings.simplefilter("ignore")
            rt = fit.residual_table()
        std = rt["Std Resid"].to_numpy(float)
        kind = "Standardized"
        if not np.all(np.isfinite(std)):
            std, kind = rt["Resid"].to_numpy(float), "Regular"
        order = design["RunOrder"].to_numpy(float) if "RunOrder" in design else None
        figs.append(
            (
                f"r-{name}",
                f"Residual plots: {name}",
                F.four_in_one(std, rt["Fit"].to_numpy(float), order, kind, name),
            )
        )
        figs.append(
            (
                f"r-{name}",
                f"Contour sub-surfaces: {name}",
                F.add_stage_regions_to_pairs(
                    F.contour_subsurfaces(
                        fit.predict,
                        facs,
                        hold=opt,
                        response=name,
                        mark_points=points,
                        optimum=opt,
                        unit=rf.unit,
                    ),
                    stages,
                    facs,
                    study.coding(),
                ),
            )
        )
    if a.optimum and a.optimum.limits:
        preds = {n: a.fits[n].fit.predict for n in a.optimum.limits if a.fits[n].fit}
        limits = {n: tuple(v) for n, v in a.optimum.limits.items() if n in preds}
        if preds:
            from itertools import combinations

            for x, y in combinations(facs, 2):
                figs.append(
                    (
                        "feasible",
                        f"Feasible region (force limits): {y['name']} vs {x['name']}",
                        F.add_stage_regions(
                            F.overlaid_contour(
                                preds,
                                limits,
                                x,
                                y,
                                hold=opt,
                                factors=facs,
                                units={n: "N" for n in preds},
                                optimum=opt,
                                mark_points=points,
                            ),
                            stages,
                            x,
                            y,
                            study.coding(),
                        ),
                    )
                )
    figs += _comparison_figures(a)
    figs += _nlp_figures(a, search or {})
    figs += robust_figures(a)
    return figs


def _morris_tables(out: Path) -> dict[str, pd.DataFrame]:
    """From ``OUT/morris.json`` (``damperlab morris``): mu* per factor and response, and
    the rank agreement with the screening (empty without the file)."""
    path = out / "morris.json"
    if not path.is_file():
        return {}
    try:
        m = json.loads(path.read_text(encoding="utf-8"))
        rows = pd.DataFrame(m["comparison"])
        wide = rows.pivot(index="factor", columns="response", values="mu_star")
        ranks = rows.assign(
            rank=[
                f"{int(a)}/{'–' if b is None or b != b else int(b)}"
                for a, b in zip(rows["morris_rank"], rows["screening_rank"], strict=True)
            ]
        ).pivot(index="factor", columns="response", values="rank")
        agree = pd.DataFrame(
            [{"response": k, "Spearman": v} for k, v in (m.get("rank_agreement") or {}).items()]
        )
    except (ValueError, KeyError, TypeError) as exc:
        warnings.warn(f"{path}: not a damperlab morris result ({exc})", stacklevel=2)
        return {}
    order = [c for c in rows["response"].unique()]
    return {
        "morris_mu_star": wide[order].reset_index(),
        "morris_ranks": ranks[order].reset_index(),
        "morris_agreement": agree,
        "morris_meta": pd.DataFrame(
            [
                {
                    "trajectories": m.get("trajectories"),
                    "levels": m.get("levels"),
                    "runs": m.get("n_runs"),
                }
            ]
        ),
    }


def _screening_figures(res, names: list[str]) -> list[tuple[str, str, Any]]:
    """Per screened response: MiniTab's Pareto chart of the effects (Lenth's ME line) and
    the half-normal plot with the effects beyond ME labelled."""
    from engine.figures import effects_pareto, half_normal_plot

    figs = []
    for name, rs in res.responses.items():
        terms, effects, ln = rs.plot_effects()
        if ln is None or ln.pse <= 0:
            continue
        sec = f"s-{name}"
        args = (terms, effects, ln.me, ln.pse, ln.alpha, name)
        figs.append(
            (sec, f"Pareto chart of the effects: {name}", effects_pareto(*args, factor_names=names))
        )
        figs.append(
            (
                sec,
                f"Half-normal plot of the effects: {name}",
                half_normal_plot(*args, factor_names=names),
            )
        )
    return figs


def _screening_html(a, tables: dict[str, pd.DataFrame], figs_of) -> str:
    """The "Screening" section: design, alias structure, effects, plots, active factors."""
    res = a.screening
    d = a.design
    info = d.get("info") or {}
    design_kv = [("design", res.design_kind), ("runs", d.get("n_runs")), ("analysis", res.analysis)]
    for key, label in (
        ("fraction", "fraction"),
        ("resolution_name", "resolution"),
        ("generators", "generators"),
        ("m", "conference-matrix order m"),
        ("fake_factors", "fake factors"),
        ("runs", "Plackett-Burman size"),
    ):
        if key in info:
            v = info[key]
            design_kv.append((label, ", ".join(map(str, v)) if isinstance(v, list) else v))
    design_kv.append(("significance", f"alpha = {res.significance:g}"))
    parts = ['<h2 id="screening">Screening</h2>', _kv(design_kv)]
    if res.design_kind == "dsd":
        parts.append(
            '<p class="note">Definitive screening design (Jones &amp; Nachtsheim 2011): main '
            "effects orthogonal to each other and to every two-factor interaction and square; "
            "analysed main effects first (Jones &amp; Nachtsheim 2017): the main effects from "
            "the fold-over differences, then second-order terms of the active factors. No "
            "alias chain of main effects.</p>"
        )
    if res.alias_structure:
        parts.append(
            "<h3>Alias Structure</h3><pre>" + html.escape("\n".join(res.alias_structure)) + "</pre>"
        )
    parts.append(
        "<h3>Active factors</h3>"
        + _kv(
            [
                ("for vibration", ", ".join(res.active_vibration) or "none"),
                ("for damping force (significant)", ", ".join(res.active_force) or "none"),
                (
                    "move a force by more than "
                    f"{a.study.screening.force_tolerance * 100:g} % of it",
                    ", ".join(res.moves_force) or "none",
                ),
                ("move vibration without moving force", ", ".join(res.vibration_only) or "none"),
                ("response-surface study factors", ", ".join(res.rsm_factors) or "none"),
            ]
        )
        + _table(tables["screening_active"])
    )
    parts.append(
        '<h3>Main effects</h3><p class="note">Response units per coded range (low to high; '
        "log10 of the range for a log-scale factor).</p>"
        + _table(tables["screening_effects"])
        + "<h3>Rank of |main effect| (1 = largest)</h3>"
        + _table(tables["screening_ranking"])
    )
    if "morris_mu_star" in tables:
        meta = tables["morris_meta"].iloc[0]
        parts.append(
            "<h3>Morris cross-check</h3>"
            f'<p class="note">damperlab morris: {meta["trajectories"]} trajectories, '
            f"{meta['levels']} levels, {meta['runs']} runs. mu* (mean |elementary effect|) "
            "in response units over each factor's range, the unit of the effects above.</p>"
            + _table(tables["morris_mu_star"])
            + "<h3>Rank Morris / screening (1 = largest)</h3>"
            + _table(tables["morris_ranks"])
            + "<h3>Spearman rank correlation of mu* and |main effect|</h3>"
            + _table(tables["morris_agreement"])
        )
    for name, rs in res.responses.items():
        parts.append(
            f'<h3 id="s-{html.escape(name)}">Effects: {html.escape(name)} '
            f"[{html.escape(rs.unit)}]</h3>"
        )
        if rs.fit is None:
            parts.append(f'<p class="note">not fitted: {html.escape(str(rs.error))}</p>')
            continue
        _, _, ln = rs.plot_effects()
        if ln is not None:
            parts.append(
                f'<p class="note">Lenth\'s PSE = {ln.pse:.4g}, ME = {ln.me:.4g}, SME = '
                f"{ln.sme:.4g} (alpha = {ln.alpha:g})"
                + (
                    f"; seed-to-seed std at the centre {rs.scatter_std:.3g} {html.escape(rs.unit)}"
                    if rs.scatter_std
                    else ""
                )
                + "</p>"
            )
        parts.append(_table(tables[f"screening_{name}"]) + figs_of(f"s-{name}"))
    return "".join(parts)


def _nlp_figures(a, search: dict[str, Any]) -> list[tuple[str, str, Any]]:
    """Convergence trajectories (per objective and method, starts overlaid) and the
    comparison over paired seeds (PSD, force–velocity) of ``search.json``."""
    from engine import figures as F

    out: list[tuple[str, str, Any]] = []
    names = a.study.factor_names
    units = {f.name: f.unit for f in a.study.factors}
    for obj, e in (search.get("searches") or {}).items():
        traj = pd.DataFrame(e.get("trajectories") or [])
        sec = f"nlp-{obj}"
        if not traj.empty and {"method", "start", "iteration", "objective"} <= set(traj):
            for method, sub in traj.groupby("method", sort=False):
                out.append(
                    (
                        sec,
                        f"Convergence: {method}, objective {obj} (starts overlaid)",
                        F.convergence_trajectories(
                            sub.drop(columns=["method"]),
                            params=[n for n in names if n in sub],
                            units={**units, "objective": "m/s^2" if obj == "band_rms" else "dB"},
                            group="start",
                            title=f"Convergence of {method} from each start ({obj})",
                        ),
                    )
                )
        comp, psd = e.get("comparison") or {}, e.get("comparison_psd") or {}
        labels = {"nlp": "NLP optimum", "rsm": "response-surface optimum"}
        if "nlp" in psd:
            curves = {"original": np.asarray(psd["nlp"]["original"], float)}
            for k, lab in labels.items():
                if k in psd:
                    curves[lab] = np.asarray(psd[k]["optimized"], float)
            out.append(
                (
                    sec,
                    f"PSD, mean of {len(comp.get('seeds', []))} paired seeds: original vs optima",
                    F.psd_plot(
                        np.asarray(psd["nlp"]["f"], float),
                        curves,
                        tuple(e.get("band_hz") or (100.0, 250.0)),
                        title="Piston-rod acceleration PSD (mean over seeds)",
                    ),
                )
            )
        rows = []
        for k, lab in labels.items():
            for r in (comp.get(k) or {}).get("forces") or []:
                if r.get("label") == "original" and k != "nlp":
                    continue
                rows.append({**r, "label": lab if r.get("label") != "original" else "original"})
        if rows:
            out.append(
                (
                    sec,
                    "Damping force (dyno, gas force removed): original vs optima",
                    F.fv_characteristic(pd.DataFrame(rows), a.study.goals.tolerance, "original"),
                )
            )
    return out


def _comparison_figures(a) -> list[tuple[str, str, Any]]:
    from engine import figures as F
    from engine.physics.valves import disc_characteristic
    from engine.valve_curve import curve_flow

    out = []
    base, conf = a.baseline, a.confirmation
    if not base.ok:
        return out
    runs = [("original", base)]
    if conf is not None and conf.ok:
        runs.append(("optimum", conf.run))
    # valve P–Q curves of every valve a factor (or the compensation) belongs to
    paths = [f.path for f in a.study.factors]
    comp = a.study.goals.compensate
    if a.study.goals.hold == "compensate" and comp is not None:
        paths += comp.paths
    valves = sorted({".".join(p.split(".")[:2]) for p in paths if p.startswith("valves.")})
    for v in valves:
        curves, knots = {}, {}
        for label, r in runs:
            params = r.record.effective_parameter_set()
            node = getattr(params.valves, v.split(".")[1])
            if getattr(node, "kind", "") != "disc":
                continue
            ch = disc_characteristic(node)
            dp = np.linspace(0, max(node.P2 * 1.6, node.P2 + 2.0), 200)
            curves[label] = (dp, curve_flow(ch, dp))  # numpy: no numba load
            knots[label] = {"Q1": (node.Q1, node.P1), "Q2/P2": (node.Q2, node.P2)}
        if curves:
            out.append(
                (
                    "compare",
                    f"Valve P–Q curves: {v}",
                    F.valve_pq_curves(curves, knots, title=f"{v}: original vs optimum"),
                )
            )
    specs = {label: r.spectrum for label, r in runs if r.spectrum is not None}
    if specs:
        first = next(iter(specs.values()))
        study = a.study
        m = (
            study.response(study.goals.minimize)
            if study.has_goal
            else next((r for r in study.responses if r.band), None)
        )
        band = m.band if m is not None and m.band else (100.0, 250.0)
        peaks = {}
        from engine.signal import band_peak_db

        for label, s in specs.items():
            lvl, fp = band_peak_db(s, band)
            peaks[label] = (fp, lvl)
        out.append(
            (
                "compare",
                "PSD of the piston-rod acceleration: original vs optimum",
                F.psd_plot(
                    first.f,
                    {k: s.psd for k, s in specs.items()},
                    band,
                    peaks,
                    f_max=float(first.f_max),
                ),
            )
        )
    rows = []
    for label, r in runs:
        for p in r.dyno:
            rows.append(
                {
                    "label": label,
                    "velocity": p["velocity"],
                    "rebound_N": p["rebound_N"],
                    "compression_N": p["compression_N"],
                }
            )
    if rows:
        out.append(
            (
                "compare",
                "Damping force (dyno, gas force removed): original vs optimum",
                F.fv_characteristic(pd.DataFrame(rows), a.study.goals.tolerance, "original"),
            )
        )
    return out


# ----------------------------------------------------------------------------- HTML


def _section_html(
    a,
    tables: dict[str, pd.DataFrame],
    figs,
    search: dict[str, Any] | None = None,
    stages: str = "",
) -> str:
    from engine.figures import figures_to_html, plotlyjs_script

    study = a.study
    check = a.confirmation.check if a.confirmation is not None else None
    by_section: dict[str, list] = {}
    for sec, title, fig in figs:
        by_section.setdefault(sec, []).append((title, fig))

    def figs_of(sec: str) -> str:
        items = by_section.get(sec, [])
        return figures_to_html(items, include_plotlyjs=False, heading="h3") if items else ""

    parts = [plotlyjs_script()]
    now = _dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    parts.append(f"<h1>Study {html.escape(study.name)}</h1>")
    parts.append(
        f'<p class="note">damperlab report, {now}; model version '
        f"{html.escape(str(a.design.get('model_version')))}; study file "
        f"{html.escape(study.source)}</p>"
    )
    if study.description:
        parts.append(f"<p>{html.escape(study.description)}</p>")
    search = search or {}
    nav = ["study", "design", "results", "fits", "optimum", "compare", "scatter", "failed"]
    if a.screening is not None:
        nav.insert(2, "screening")
    if search.get("searches"):
        nav.insert(6, "nlp")
    if getattr(a, "robust", None) is not None:
        nav.insert(nav.index("scatter"), "robust")
    if stages:
        nav.insert(nav.index("compare") + 1, "stages")
    parts.append("<nav>" + "".join(f'<a href="#{n}">{n}</a>' for n in nav) + "</nav>")
    # KPIs
    kpi = [("runs", a.n_runs), ("failed", a.n_failed)]
    m = study.goals.minimize
    if check is not None and check.delta_minimized is not None:
        kpi.append((f"{m}: optimum − original", f"{check.delta_minimized:+.2f} {check.unit}"))
    if check is not None and check.max_abs_force_deviation_pct is not None:
        kpi.append(("max damping-force change", f"{check.max_abs_force_deviation_pct:.2f} %"))
    sc = a.scatter.get("responses", {}).get(m)
    if sc:
        kpi.append((f"seed-to-seed scatter of {m}", f"{sc['std']:.2f} {sc['unit']} (n={sc['n']})"))
    parts.append(
        '<div class="kpi">'
        + "".join(f"<div>{html.escape(k)}<b>{html.escape(str(v))}</b></div>" for k, v in kpi)
        + "</div>"
    )

    # study
    parts.append('<h2 id="study">Study</h2>')
    parts.append("<h3>Factors</h3>" + _table(tables["factors"]))
    parts.append("<h3>Responses</h3>" + _table(tables["responses"]))
    g = study.goals
    hold = {
        "constraint": (
            f"each held force's fitted surface within ±{g.tolerance * 100:g} % of the baseline"
            + (
                f", its whole {study.analysis.confidence:g} % confidence interval inside"
                if g.margin == "confidence"
                else ""
            )
            + " (a constraint of the optimizer)"
        ),
        "compensate": f"compensation: {g.compensate.describe()}; "
        + (
            f"every held force within ±{g.tolerance * 100:g} % as constraints"
            if g.compensate.curve
            else f"the other held forces within ±{g.tolerance * 100:g} % as constraints"
        )
        if g.compensate
        else "",
        "none": "not held",
    }[g.hold]
    sim = study.simulation
    an = study.analysis
    seeds = (
        f"one seed ({sim.seed}) for every run: paired comparisons, smooth surfaces; pure error "
        f"is absent (a simulation is deterministic); {sim.scatter_seeds} extra centre runs "
        f"(seeds {sim.seed + 1}–{sim.seed + sim.scatter_seeds}) measure the seed-to-seed scatter "
        "and stay out of the fit"
        if sim.seeds == "common"
        else f"one seed per replicate (seeds {sim.seed}–{sim.seed + study.design.replicates - 1})"
        ", the replicates as blocks: pure error measures the seed-to-seed scatter"
    )
    parts.append(
        "<h3>Goals and settings</h3>"
        + _kv(
            [
                ("minimize", m or "none: a screening study without a goal"),
                ("damping force", hold),
                (
                    "baseline (original setting)",
                    g.baseline + "".join(f", {k} = {v}" for k, v in g.baseline_values),
                ),
                ("held forces", ", ".join(g.held) or "none"),
                (
                    "desirability goals",
                    ", ".join(f"{d.response}: {d.goal}" for d in g.desirability) or "none",
                ),
                ("seeds", seeds),
                ("simulation", f"{sim.duration:g} s pink noise, solver {sim.solver}"),
                ("overrides", ", ".join(f"{k} = {v}" for k, v in sim.overrides) or "none"),
                (
                    "model",
                    f"{an.model}; reduce: {an.reduce} (alpha to remove "
                    f"{an.alpha_to_remove:g}); confidence {an.confidence:g} %; region {an.region}",
                ),
                (
                    "start sets (nonlinear search)",
                    "; ".join(f"{k}: {MT.cell(v)}" for k, v in study.starts.items()) or "none",
                ),
            ]
        )
    )

    # design
    d = a.design
    parts.append('<h2 id="design">Design</h2>')
    parts.append(
        _kv(
            [
                ("type", d.get("type")),
                ("runs in the design", d.get("n_runs")),
                ("alpha (coded)", d.get("alpha")),
                ("centre points", d.get("n_center")),
                ("blocks", d.get("n_blocks")),
                ("replicates", d.get("replicates")),
                ("levels given as", d.get("levels")),
                ("duplicates merged in the fit", a.merged_duplicates),
            ]
        )
    )
    for note in a.notes:
        parts.append(f'<p class="note">{html.escape(note)}</p>')
    if a.screening is not None:
        parts.append(_screening_html(a, tables, figs_of))

    parts.append('<h2 id="results">Results table</h2>')
    parts.append(
        '<p class="note">Design runs in run order, then the extra centre seeds '
        "(role scatter, out of the fit). Forces are magnitudes in N with the gas force "
        "removed.</p>" + _table(tables["results"])
    )

    summary = tables["model_summary"].copy()
    for col in ("R-sq", "R-sq(adj)", "R-sq(pred)"):  # absent when nothing is fitted
        if col in summary:
            summary[col] = [MT.percent(v) for v in summary[col]]
    parts.append(
        '<h2 id="fits">Fitted models</h2>'
        + _table(summary, left=["response", "unit", "fitted", "note"])
    )
    for name, rf in a.fits.items():
        parts.append(
            f'<h3 id="r-{html.escape(name)}">Response {html.escape(name)} '
            f"[{html.escape(rf.unit)}]</h3>"
        )
        if rf.fit is None:
            parts.append(f'<p class="note">not fitted: {html.escape(str(rf.error))}</p>')
            continue
        if an.reduce:
            from engine.rsm.reduce import elimination_table

            parts.append(
                "<h3>Backward Elimination of Terms</h3>"
                f'<p class="note">α to remove = {an.alpha_to_remove:g}</p>'
                + (
                    _minitab(elimination_table(rf.steps))
                    if rf.steps
                    else '<p class="note">no term removed: every removable term has '
                    f"P-Value ≤ {an.alpha_to_remove:g}</p>"
                )
            )
        parts.append(
            "<h3>Coded Coefficients</h3>" + _minitab(MT.coefficients_table(rf.fit.coefficients))
        )
        parts.append("<h3>Model Summary</h3>" + _minitab(MT.summary_table(rf.fit.model_summary)))
        parts.append("<h3>Analysis of Variance</h3>" + _minitab(MT.anova_table(rf.fit.anova)))
        parts.append(
            "<h3>Regression Equation in Uncoded Units</h3>"
            f"<pre>{html.escape(MT.equation(name, rf.fit.equation))}</pre>"
        )
        st = rf.fit.stationary
        if st is not None:
            parts.append(
                "<h3>Canonical analysis</h3>"
                + _kv(
                    [
                        (
                            "stationary point (uncoded)",
                            ", ".join(
                                f"{k} = {MT.sig(v)}" for k, v in st.to_dict()["uncoded"].items()
                            ),
                        ),
                        ("predicted there", MT.sig(st.predicted)),
                        ("eigenvalues", ", ".join(MT.sig(v) for v in st.eigenvalues)),
                        ("kind", st.kind),
                    ]
                )
            )
        parts.append(figs_of(f"r-{name}"))

    parts.append('<h2 id="optimum">Optimum</h2>')
    if a.optimum is None:
        parts.append('<p class="bad">no optimum: the minimized response has no fit</p>')
    else:
        o = a.optimum
        feas = (
            '<span class="good">feasible</span>'
            if o.feasible
            else '<span class="bad">no setting satisfies every force limit: least violation</span>'
        )
        parts.append(
            f"<p>Constrained optimum ({o.objective}, region {o.region}): {feas}; "
            f"binding limits: {html.escape(', '.join(o.active) or 'none')}.</p>"
        )
        for i, c in enumerate(o.corrections, start=1):
            offs = ", ".join(f"{k} {v:+.3g}" for k, v in c.offsets.items())
            parts.append(
                f"<p>Confirmation run {i} broke a force limit (max change "
                f"{c.max_force_change_pct:.2f} %): each held force's fitted surface was "
                f"shifted by its error there ({html.escape(offs)}), the optimum solved and "
                "confirmed again; the tables show the corrected predictions.</p>"
            )
        parts.append(_table(tables["optimum_settings"]) + _table(tables["optimum"]))
        if a.confirmation is None:
            parts.append('<p class="bad">the confirmation run is not in the store yet</p>')
        elif check is not None:
            ok = check.within_tolerance
            cls = "good" if ok else "bad"
            mc = check.responses[m]
            delta = check.delta_minimized if check.delta_minimized is not None else math.nan
            parts.append(
                f"<p>Confirmation run at the optimum: {m} {mc.confirmed:.2f} "
                f"{check.unit or ''} (predicted {mc.predicted:.2f}); "
                f"optimum − original = {delta:+.2f} "
                f'{check.unit or ""}. Damping force: <span class="{cls}">'
                f"{'within' if ok else 'outside'} ±{g.tolerance * 100:g} %</span> of the original "
                "("
                + ", ".join(f"{k} {v:+.2f} %" for k, v in check.force_deviation_pct.items())
                + ").</p>"
            )
        u = a.unconstrained
        if u is not None:
            parts.append(
                '<p class="note">Without the force limits the fitted optimum would be '
                + ", ".join(f"{k} = {v:.4g}" for k, v in u.settings.items())
                + f" ({m} {u.predicted[m].fit:.2f} predicted), with the forces moving "
                + ", ".join(f"{k} {v:+.1f} %" for k, v in (u.force_deviation_pct or {}).items())
                + ": the limits bind where these exceed the tolerance.</p>"
            )
    parts.append(figs_of("feasible"))

    parts.append('<h2 id="compare">Original vs optimum</h2>')
    headline = _headline(a, search)
    if headline:
        parts.append(f"<p><b>{html.escape(headline)}</b></p>")
    parts.append(figs_of("compare"))
    if search.get("searches"):
        parts.append(_nlp_html(a, tables, search, figs_of))
    parts.append(stages)

    parts.append(robust_html(a, _table, figs_of))
    parts.append('<h2 id="scatter">Seed-to-seed scatter</h2>')
    parts.append(f'<p class="note">{html.escape(seeds)}.</p>')
    if "scatter" in tables:
        parts.append(_table(tables["scatter"]))
    if a.scatter.get("pure_error_std") is not None:
        parts.append(f"<p>Pure-error S of {m}: {a.scatter['pure_error_std']:.3f}.</p>")

    parts.append(f'<h2 id="failed">Failed runs: {a.n_failed}</h2>')
    if "failed" in tables:
        parts.append(_table(tables["failed"]))
    else:
        parts.append('<p class="note">none</p>')
    if a.lost:
        parts.append(f'<p class="bad">{a.lost} runs lost by the executor (retried next time)</p>')
    body = "\n".join(p for p in parts if p)
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>damperlab study {html.escape(study.name)}</title>"
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<style>{CSS}</style></head><body><main>\n{body}\n</main></body></html>\n"
    )


def _headline(a, search: dict[str, Any]) -> str | None:
    """The paper's result line for the response-surface optimum: over paired seeds when
    ``damperlab optimize`` compared it (engine.compare), else from the confirmation run."""
    for e in (search.get("searches") or {}).values():
        c = (e.get("comparison") or {}).get("rsm")
        if c and c.get("headline"):
            n = len(c.get("seeds") or [])
            return f"{c['headline']} ({n} paired seeds, every dyno velocity and direction)"
    check = a.confirmation.check if a.confirmation is not None else None
    m = a.study.goals.minimize
    if check is None or not a.study.has_goal:
        return None
    r = a.study.response(m)
    if check is None or check.delta_minimized is None or r.kind != "vibration" or not r.band:
        return None
    sc = a.scatter.get("responses", {}).get(m)
    spread = f"{sc['std']:.1f} dB (seed-to-seed scatter)" if sc else "n/a"
    worst = check.max_abs_force_deviation_pct
    force = f"; damping force within {worst:.1f} %" if worst is not None else ""
    return (
        f"optimized: {check.delta_minimized:+.1f} dB ± {spread} in "
        f"{r.band[0]:g}–{r.band[1]:g} Hz{force} (confirmation run, seed "
        f"{a.study.simulation.seed}; held forces)"
    )


def _nlp_html(a, tables, search: dict[str, Any], figs_of) -> str:
    """The "Nonlinear programming" section (one sub-section per objective)."""
    g = a.study.goals
    parts = ['<h2 id="nlp">Nonlinear programming</h2>']
    held = (
        f"the held forces ({', '.join(g.held)}) within ±{100 * g.tolerance:g} % of the "
        "baseline on the simulation itself (no confidence margin: the constraint is the "
        "simulated force, not a fit)"
        if g.hold != "none"
        else "no force constraint"
    )
    parts.append(
        '<p class="note">The factors searched directly on the simulation (every evaluation '
        "a run of the study's store, the study's seed: common random numbers) from the "
        f"initial sets A and B, subject to {html.escape(held)}. Coded units: the search box "
        "mapped to [-1, 1] (0.1 coded = 5 % of a factor's range).</p>"
    )
    for obj, e in search["searches"].items():
        band = e.get("band_hz") or []
        unit = "m/s^2" if obj == "band_rms" else "dB"
        parts.append(
            f"<h3>Objective {html.escape(obj)}"
            + (f" in {band[0]:g}–{band[1]:g} Hz" if band else "")
            + "</h3>"
        )
        if f"nlp_benchmark_{obj}" in tables:
            parts.append(
                '<p class="note">Benchmark: methods x initial sets (iterations, distinct '
                "evaluations, optimum, objective, largest force-limit violation, time).</p>"
                + _table(tables[f"nlp_benchmark_{obj}"])
            )
        rep = e.get("repeatability") or {}
        if rep:
            ok = rep.get("repeatable")
            cls = "note" if ok is None else ("good" if ok else "bad")
            parts.append(
                f"<p>Repeatability (tolerance {rep.get('tol_coded', 0.1):g} coded units): "
                f'<span class="{cls}">{html.escape(str(rep.get("statement", "")))}</span>.</p>'
            )
        opt = ", ".join(f"{k} = {v:.4g}" for k, v in (e.get("optimum") or {}).items())
        feas = "" if e.get("feasible", True) else ' <span class="bad">(infeasible)</span>'
        parts.append(
            f"<p>NLP optimum ({html.escape(str(e.get('method')))} from "
            f"{html.escape(str(e.get('start')))}): {html.escape(opt)}; {html.escape(obj)} "
            f"{_fmt(e.get('objective'))} {unit}; {e.get('n_evals')} evaluations, "
            f"{e.get('iterations')} iterations{feas}.</p>"
        )
        ag = e.get("agreement") or {}
        if f"nlp_vs_rsm_{obj}" in tables:
            parts.append(
                "<p>Beside the response surface's constrained optimum:</p>"
                + _table(tables[f"nlp_vs_rsm_{obj}"])
            )
        if ag.get("agrees") is not None:
            cls = "good" if ag["agrees"] else "bad"
            verdict = "agree" if ag["agrees"] else "do not agree"
            extra = ""
            if ag.get("scatter"):
                extra = (
                    f"; response difference {ag['response_difference']:+.2f} against the "
                    f"seed-to-seed scatter {ag['scatter']:.2f}"
                )
            parts.append(
                f'<p>Agreement: <span class="{cls}">the optima {verdict}</span> (max coded '
                f"difference {_fmt(ag.get('max_coded_difference'))}, tolerance "
                f"{_fmt(ag.get('tol_coded'))}{extra}): {html.escape(str(ag.get('statement')))}"
                ".</p>"
            )
        comp = e.get("comparison") or {}
        for k, what in (("nlp", "NLP optimum"), ("rsm", "response-surface optimum")):
            if k in comp:
                parts.append(
                    f"<p>{what} vs original over {len(comp.get('seeds') or [])} paired seeds: "
                    f"<b>{html.escape(comp[k]['headline'])}</b></p>"
                )
        for n in e.get("notes") or []:
            parts.append(f'<p class="note">{html.escape(n)}</p>')
        parts.append(figs_of(f"nlp-{obj}"))
    return "\n".join(parts)


# ----------------------------------------------------------------------------- entry points


def chromium_path() -> str | None:
    """A Chromium/Chrome executable for the PDF, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        p = shutil.which(name)
        if p:
            return p
    return None


def write_pdf(html_path: Path, pdf_path: Path, *, timeout_s: float = 120.0) -> str | None:
    """Print the HTML to PDF with headless Chromium; returns None or the reason it failed."""
    exe = chromium_path()
    if exe is None:
        return "no Chromium found"
    cmd = [
        exe,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--run-all-compositor-stages-before-draw",
        "--virtual-time-budget=20000",
        f"--print-to-pdf={pdf_path}",
        "--no-pdf-header-footer",
        html_path.resolve().as_uri(),
    ]
    try:
        subprocess.run(cmd, capture_output=True, timeout=timeout_s, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{type(exc).__name__}: {exc}"
    if not pdf_path.is_file() or pdf_path.stat().st_size == 0:
        return "Chromium wrote no PDF"
    return None


#: ``engine.study.search.SEARCH_JSON`` (tests/test_report_search_file.py)
SEARCH_FILE = "search.json"


def _search_outcomes(out: Path) -> dict[str, Any]:
    """``search.json`` of the folder (:func:`engine.study.search.load_outcomes`); the
    search module (the executors, the pipeline) is imported only when the file exists."""
    if not (out / SEARCH_FILE).is_file():
        return {}
    from engine.study.search import load_outcomes

    return load_outcomes(out)


def write_report(a, out_dir: str | Path, *, images: bool = False) -> dict[str, Any]:
    """Write ``report.html``, ``tables/*.csv``, ``tables.xlsx`` (and with ``images``
    ``figures/*.png`` and ``report.pdf`` where Chromium exists) into ``out_dir``.

    Returns ``{"html": Path, "csv": [...], "xlsx": Path, "png": [...], "pdf": Path | None,
    "skipped": {what: reason}}``.
    """
    from engine.io import write_text_atomic

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    search = _search_outcomes(out)
    tables = report_tables(a, search)
    morris = _morris_tables(out) if a.screening is not None else {}
    tables.update(morris)
    follow = load_follow_ups(out)
    figs = report_figures(a, search, stages=(follow.get("followup") or {}).get("stages"))
    tables.update(follow_up_tables(a, follow))
    page = _section_html(a, tables, figs, search, stages=follow_up_html(a, tables, follow))
    html_path = out / "report.html"
    write_text_atomic(html_path, page)
    res: dict[str, Any] = {
        "html": html_path,
        **write_tables(tables, out),
        "png": [],
        "pdf": None,
        "skipped": {},
    }
    if images:
        from engine.figures import write_images

        named = {}
        for i, (_, title, fig) in enumerate(figs):
            named[f"{i + 1:02d}_{_slug(title)[:60]}"] = fig
        w = write_images(named, out / "figures", ("png",))
        res["png"] = w["written"]
        if w["failed"]:
            res["skipped"]["png"] = next(iter(w["failed"].values()))
        why = write_pdf(html_path, out / "report.pdf")
        if why is None:
            res["pdf"] = out / "report.pdf"
        else:
            res["skipped"]["pdf"] = why
    return res


def write_study_outputs(
    outcome, *, report: bool = True, images: bool = False, started: float | None = None
) -> dict[str, Any]:
    """After :func:`engine.study.pipeline.run_pipeline`: the report (unless ``report`` is
    False) and ``summary.json`` in the outcome's folder. Returns the summary's dict
    (``damperlab run --json``), with ``report`` (the HTML path) and ``report_bytes`` when
    written, ``wall_s`` up to now and ``timings`` (:func:`timings`; ``total_s`` from
    ``started``, a ``time.perf_counter()`` reading such as the command's start, else from
    the pipeline's start).
    """
    import time

    from engine.io import write_text_atomic

    t0 = time.perf_counter()
    summary = outcome.summary()
    report_s = 0.0
    if report:
        path = write_report(outcome.analysis, outcome.out_dir, images=images)["html"]
        report_s = time.perf_counter() - t0
        summary = summary.with_run(
            report=str(path), report_bytes=path.stat().st_size, wall_s=outcome.wall_s + report_s
        )
    now = time.perf_counter()
    total = outcome.wall_s + (now - t0) if started is None else now - started
    summary = summary.with_run(
        timings=timings(outcome.stats.wall_s, outcome.analyse_s, report_s, total)
    )
    write_text_atomic(outcome.out_dir / "summary.json", dumps(summary, indent=2))
    return summary.to_dict()


def timings(simulate_s: float, analyse_s: float, report_s: float, total_s: float) -> dict:
    """The ``timings`` of ``run --json`` and ``report --json``, wall seconds:
    ``simulate_s`` (the runs: store look-ups and simulations), ``analyse_s`` (fits, optimum,
    confirmation bookkeeping; the imports it triggers included), ``report_s`` (the HTML
    report and its tables), ``total_s`` (the whole command)."""
    return {
        "simulate_s": round(simulate_s, 4),
        "analyse_s": round(analyse_s, 4),
        "report_s": round(report_s, 4),
        "total_s": round(total_s, 4),
    }


def report_from_dir(
    out_dir: str | Path, *, images: bool = False, started: float | None = None
) -> dict[str, Any]:
    """``damperlab report OUT_DIR``: the report from the stored runs (no simulation).

    :func:`write_report`'s dict with ``report_bytes`` and ``timings`` (:func:`timings`,
    ``simulate_s`` 0; ``total_s`` from ``started``, a ``time.perf_counter()`` reading, else
    from this call).
    """
    import time

    t0 = time.perf_counter()
    from engine.study.analysis import analyse
    from engine.study.spec import load_resolved
    from engine.study.store import RunStore

    out = Path(out_dir)
    sj = out / "study.json"
    if not sj.is_file():
        raise StudyError(
            f"{out}: no study.json: not a study output folder (damperlab run writes one)"
        )
    try:
        study = load_resolved(json.loads(sj.read_text(encoding="utf-8")))
    except (json.JSONDecodeError, KeyError) as exc:
        raise StudyError(f"{sj}: unreadable ({exc})") from None
    with RunStore(out, readonly=True) as store:
        a = analyse(study, store)
        if study.robust is not None:
            from engine.study.robust_analysis import analyse_robust

            nominal = a.optimum.settings if a.optimum is not None else None
            a.robust = analyse_robust(study, store, nominal_settings=nominal)
    t1 = time.perf_counter()
    res = write_report(a, out, images=images)
    t2 = time.perf_counter()
    res["report_bytes"] = res["html"].stat().st_size
    res["timings"] = timings(0.0, t1 - t0, t2 - t1, t2 - (t0 if started is None else started))
    return res


# ----------------------------------------------------------------------------- follow-ups


def load_follow_ups(out: Path) -> dict[str, Any]:
    """``followup.json`` and ``path_<kind>.json`` of a folder (``damperlab follow-up`` /
    ``damperlab path``): ``{"followup": dict | None, "paths": {kind: dict}}``; an unreadable
    file is skipped (the report is written from the store either way)."""

    def read(p: Path):
        try:
            return json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None

    fu = read(out / "followup.json") if (out / "followup.json").is_file() else None
    paths = {}
    for p in sorted(out.glob("path_*.json")):
        d = read(p)
        if isinstance(d, dict) and d.get("points"):
            paths[p.stem.removeprefix("path_")] = d
    return {"followup": fu if isinstance(fu, dict) and fu.get("stages") else None, "paths": paths}


def follow_up_tables(a, follow: dict[str, Any]) -> dict[str, pd.DataFrame]:
    """``stages`` (one row per stage), ``held_force_curve`` (each held force at the
    baseline, the study's optimum and the last stage's, with the changes) and
    ``path_<kind>`` (one row per point)."""
    study = a.study
    m = study.goals.minimize
    out: dict[str, pd.DataFrame] = {}
    fu = follow.get("followup")
    if fu:
        from engine.study.followup import stage_table

        out["stages"] = stage_table(fu, m)
    curves = {"baseline": a.baseline.values or {}}
    if a.confirmation is not None and a.confirmation.ok:
        curves["study optimum"] = a.confirmation.run.values or {}
    if fu and fu["stages"][-1].get("confirmed"):
        curves[f"stage {fu['stages'][-1]['stage']} optimum"] = fu["stages"][-1]["confirmed"]
    rows = []
    for name in study.goals.held:
        r = study.response(name)
        f0 = curves["baseline"].get(name)
        row = {"Force": name, "Direction": r.direction, "Velocity [m/s]": r.velocity}
        for label, vals in curves.items():
            v = vals.get(name)
            row[f"{label} [N]"] = v
            if label != "baseline" and v is not None and f0:
                row[f"{label} change %"] = 100.0 * (v - f0) / f0
        rows.append(row)
    if rows and len(curves) > 1:
        out["held_force_curve"] = pd.DataFrame(rows).sort_values(["Direction", "Velocity [m/s]"])
    for kind, d in follow.get("paths", {}).items():
        rows = []
        for p in d["points"]:
            row = {"Step": p["step"], "Radius (coded)": p["radius"], **p["settings"]}
            row[f"{m} predicted"] = p["predicted"].get(m)
            row[f"{m} simulated"] = p["simulated"].get(m)
            for n in p["limits"]:
                row[f"{n} [N]"] = p["simulated"].get(n)
            bad = [n for n, ok in p["within"].items() if not ok]
            row["Force limits"] = "held" if not bad else "breaks " + ", ".join(bad)
            rows.append(row)
        out[f"path_{kind}"] = pd.DataFrame(rows)
    return out


def follow_up_html(a, tables: dict[str, pd.DataFrame], follow: dict[str, Any]) -> str:
    """The report's follow-up section: the stages (a table and a part per stage), the
    held-force curve at the baseline and the optima, the path runs."""
    from engine import figures as F
    from engine.figures import figures_to_html

    fu = follow.get("followup")
    paths = follow.get("paths") or {}
    if not fu and not paths and "held_force_curve" not in tables:
        return ""
    study = a.study
    m = study.goals.minimize
    parts = ['<h2 id="stages">Follow-up stages and path runs</h2>']
    if fu:
        final = fu["stages"][-1]
        parts.append(
            f"<p>{len(fu['stages'])} stages (stage 1: the study); stopped: "
            f"{html.escape(str(fu.get('stopped')))}. Each follow-up stage is a design "
            "centred on the previous stage's constrained optimum, fitted on the runs inside "
            "its region (coded on it, no block term) and confirmed by a run at its optimum; "
            "no constant-offset correction.</p>"
        )
        parts.append(_table(tables["stages"]))
        for s in fu["stages"]:
            reg = s["region"]
            cod = study.coding()
            lo = cod.uncode(np.asarray(reg["low"], float))
            hi = cod.uncode(np.asarray(reg["high"], float))
            box = ", ".join(
                f"{n} {a_:.4g}–{b_:.4g}"
                for n, a_, b_ in zip(study.factor_names, lo, hi, strict=True)
            )
            opt = s.get("optimum") or {}
            dev = s.get("force_deviation_pct") or {}
            parts.append(f"<h3>Stage {s['stage']} ({html.escape(s['design'])})</h3>")
            parts.append(
                _kv(
                    [
                        ("region", box),
                        ("runs (simulated now)", f"{s['n_runs']} ({s['n_simulated']})"),
                        ("fitted runs", s.get("n_fitted")),
                        ("fit", ", ".join(f"{k} {v}" for k, v in (s.get("fit") or {}).items())),
                        (
                            "optimum",
                            ", ".join(
                                f"{k} = {v:.4g}" for k, v in (opt.get("settings") or {}).items()
                            )
                            or "none",
                        ),
                        (
                            f"{m} predicted / confirmed",
                            f"{_fmt((opt.get('predicted') or {}).get(m))} / "
                            f"{_fmt((s.get('confirmed') or {}).get(m))}",
                        ),
                        (
                            "force change at the confirmation",
                            ", ".join(f"{k} {v:+.2f} %" for k, v in dev.items()) or "–",
                        ),
                        (
                            "holds limits / interior / converged",
                            f"{s.get('holds_limits')} / {s.get('interior')} / {s.get('converged')}",
                        ),
                    ]
                )
            )
            for n in s.get("notes") or []:
                parts.append(f'<p class="note">{html.escape(n)}</p>')
        rows = []
        for label, dyno in (
            ("original", a.baseline.dyno),
            (f"stage {final['stage']} optimum", final.get("confirmation_dyno") or ()),
        ):
            for p in dyno:
                rows.append({"label": label, **{k: p[k] for k in _DYNO_KEYS}})
        if a.confirmation is not None and a.confirmation.ok:
            for p in a.confirmation.run.dyno:
                rows.append({"label": "study optimum", **{k: p[k] for k in _DYNO_KEYS}})
        if rows:
            fig = F.fv_characteristic(pd.DataFrame(rows), study.goals.tolerance, "original")
            title = "Damping force: original, study optimum and the last stage's optimum"
            parts.append(figures_to_html([(title, fig)], include_plotlyjs=False, heading="h3"))
    if "held_force_curve" in tables:
        parts.append(
            "<h3>Held forces over every held velocity: baseline and optima</h3>"
            + _table(tables["held_force_curve"])
        )
    for kind, d in paths.items():
        parts.append(
            f"<h3>Path runs: {html.escape(kind)} (step {d['step']:.3g} coded)</h3>"
            f"<p>Best simulated {html.escape(m)} at step {d.get('best')}; the simulated "
            f"response stops improving at step {d.get('stops_improving_at')}; the best point "
            f"within every force limit: step {d.get('best_within_limits')}.</p>"
            + _table(tables[f"path_{kind}"])
        )
        for n in d.get("notes") or []:
            parts.append(f'<p class="note">{html.escape(n)}</p>')
    return "\n".join(parts)


_DYNO_KEYS = ("velocity", "rebound_N", "compression_N")
