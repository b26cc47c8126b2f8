"""The table of runs the statistics pages share, and the fitted model of each response.

Runs come from the study (its run store) or from an uploaded CSV. The model options of
each response (model type, terms, backward elimination) are set on Analyze and used by
Surfaces and Optimize, so all three pages show the same fit.
"""

from __future__ import annotations

from typing import Any

import pandas as pd
import streamlit as st

from app import services, state
from app.files import parse_csv_upload


def data_source_panel(page: str) -> None:
    """Where the runs come from: the study or an uploaded CSV (with its factors).

    The panel is built only while it is open (a closed one costs the rerun nothing: no
    uploader, factor table or table of runs to send and draw)."""
    runs = state.runs()
    panel = st.expander(
        "Data: "
        + (f"{len(runs)} runs from {state.runs_source()}" if runs is not None else "none yet"),
        expanded=runs is None,
        key=f"{page}.data_panel",
        on_change="rerun",
    )
    if panel.open is False:
        return
    with panel:
        up = st.file_uploader(
            "Upload a table of runs (CSV: one column per factor in uncoded units, one per "
            "response; a PtType column marks cube points)",
            type=["csv"],
            key=f"{page}.upload",
        )
        if up is not None and st.button("Use this table", key=f"{page}.use_upload"):
            with services.errors(f"Reading {up.name}"):
                table = parse_csv_upload(up.getvalue(), up.name)
                meta = services.guess_meta(table)
                state.set_runs(table, f"upload {up.name}", meta)
                st.rerun()
        runs = state.runs()
        if runs is None:
            st.info("Run the study on the Run page, or upload a CSV table of runs here.")
            return
        meta = state.runs_meta()
        st.caption("Factors and their cube levels (coded −1 and +1 in the fit):")
        ftab = pd.DataFrame(meta.get("factors", []), columns=["name", "low", "high", "unit"])
        numeric = [c for c in runs.columns if pd.api.types.is_numeric_dtype(runs[c])]
        edited = st.data_editor(
            ftab,
            key=state.editor_key(f"{page}.factors"),
            num_rows="dynamic",
            hide_index=True,
            width="stretch",
            column_config={
                "name": st.column_config.SelectboxColumn(
                    "Factor column", options=numeric, required=True
                ),
                "low": st.column_config.NumberColumn("Cube low (−1)", format="%.4g", required=True),
                "high": st.column_config.NumberColumn(
                    "Cube high (+1)", format="%.4g", required=True
                ),
                "unit": st.column_config.TextColumn("Unit"),
            },
        )
        new_f = [
            {
                "name": r["name"],
                "low": float(r["low"]),
                "high": float(r["high"]),
                "unit": r["unit"] or "",
            }
            for _, r in edited.iterrows()
            if isinstance(r["name"], str) and pd.notna(r["low"]) and pd.notna(r["high"])
        ]
        names = [f["name"] for f in new_f]
        options = [
            c
            for c in numeric
            if c not in names
            and c not in ("StdOrder", "RunOrder", "PtType", "Blocks", "Replicate", "Seed")
        ]
        resp = st.multiselect(
            "Responses",
            options,
            default=[r for r in meta.get("responses", []) if r in options],
            key=f"{page}.responses.{st.session_state.get(state.EDITOR_VERSION, 0)}",
        )
        if new_f != meta.get("factors") or resp != meta.get("responses"):
            meta = {**meta, "factors": new_f, "responses": resp}
            state.set_runs(runs, state.runs_source(), meta)
            state.bump_editors()
            st.rerun()
        st.dataframe(runs, hide_index=True, width="stretch", height=220)


def screening_runs() -> bool:
    """True when the table of runs is a screening study's, loaded on the Run page."""
    from app import runner

    res = runner.study_result()
    return (
        res is not None
        and getattr(res, "screening", None) is not None
        and state.runs_meta().get("study") == res.study.name
    )


def options_of(response: str) -> dict[str, Any]:
    """Model options of a response (model, terms, reduce, alpha, confidence).

    The first model is the full quadratic, or for a screening study's runs the linear
    one (main effects: what a two-level screening design estimates, as MiniTab fits
    it), so Surfaces and Optimize have a fit to show."""
    key = state.wkey("analysis", f"opts.{response}")
    if key not in st.session_state:
        st.session_state[key] = {
            "model": "linear" if screening_runs() else "quadratic",
            "terms": None,
            "reduce": False,
            "alpha_to_remove": 0.10,
            "confidence": 95.0,
        }
    return st.session_state[key]


def ready() -> tuple[pd.DataFrame, dict[str, Any]] | None:
    """The runs and their meta when there is something to fit (else a message, None)."""
    runs = state.runs()
    meta = state.runs_meta()
    if runs is None:
        return None
    if len(meta.get("factors", [])) < 1 or not meta.get("responses"):
        st.warning("Choose the factors and at least one response in the Data panel above.")
        return None
    return runs, meta


FIT_TABLE = "fit_table"  # session key: (runs digest, the runs that succeeded)


def fit_table() -> tuple[str, pd.DataFrame]:
    """The digest of the table of runs and its rows that succeeded (what every fit uses),
    filtered once per table."""
    digest = state.runs_digest()
    got = st.session_state.get(FIT_TABLE)
    if got is not None and got[0] == digest:
        return got
    runs = state.runs()
    ok = runs
    if "status" in runs.columns:
        ok = runs[runs["status"].astype(str).isin(["done", "ok", "True", "true"])]
    st.session_state[FIT_TABLE] = (digest, ok)
    return digest, ok


FITS = "fits_memo"  # session key: {fit key: (fit, steps) or the error}, of one table


def fit_of(response: str) -> tuple[Any, list[Any]]:
    """The fit of one response with its options (cached; raises DamperlabError).

    Each fit is looked up once per table of runs and options in this session (a
    dictionary, not the cache's hashing of its arguments on every rerun); the fits
    themselves come from :func:`app.services.fit`, shared by every session.
    """
    meta = state.runs_meta()
    o = options_of(response)
    digest, ok = fit_table()
    model = list(o["terms"]) if o.get("terms") else o["model"]
    factors = services.factor_tuple(meta["factors"])
    key = (
        response,
        factors,
        tuple(model) if isinstance(model, list) else model,
        bool(o["reduce"]),
        float(o["alpha_to_remove"]),
        float(o["confidence"]),
        meta.get("blocks"),
    )
    memo = st.session_state.get(FITS)
    if memo is None or memo.get("digest") != digest:
        memo = st.session_state[FITS] = {"digest": digest}
    if key not in memo:
        try:
            memo[key] = _fit(digest, ok, response, factors, model, o, meta.get("blocks"))
        except Exception as exc:  # a failed fit fails the same way until its inputs change
            memo[key] = exc
    got = memo[key]
    if isinstance(got, Exception):
        raise got
    return got


def _fit(digest, ok, response, factors, model, o, blocks) -> tuple[Any, list[Any]]:
    if response in ok.columns:
        import numpy as np

        y = pd.to_numeric(ok[response], errors="coerce").dropna().to_numpy(float)
        if y.size and np.ptp(y) <= 1e-9 * max(1.0, float(np.max(np.abs(y)))):
            raise services.InputError(
                f"{response} does not change over the design ({y[0]:.6g} in every run): "
                "nothing to fit; it is left out of the surfaces and the optimizer"
            )
    return services.fit(
        digest,
        ok,
        response,
        factors,
        model=model,
        reduce=bool(o["reduce"]),
        alpha_to_remove=float(o["alpha_to_remove"]),
        confidence=float(o["confidence"]),
        blocks=blocks,
    )


def all_fits() -> dict[str, Any]:
    """Every response's fit that succeeds (errors are shown on Analyze)."""
    out = {}
    for r in state.runs_meta().get("responses", []):
        try:
            out[r] = fit_of(r)[0]
        except Exception:  # shown where the fit is set up
            continue
    return out


def factor_dicts() -> list[dict[str, Any]]:
    """Factor dicts {name, low, high, unit} for the figures (cube levels)."""
    return [dict(f) for f in state.runs_meta().get("factors", [])]


def plot_factors(fit: Any) -> list[dict[str, Any]]:
    """Factor dicts spanning the design points of a fit (the whole region, axial included)."""
    import numpy as np

    x = np.asarray(fit.x_uncoded, dtype=float)
    units = {f["name"]: f.get("unit", "") for f in factor_dicts()}
    return [
        {
            "name": n,
            "low": float(x[:, i].min()),
            "high": float(x[:, i].max()),
            "unit": units.get(n, ""),
        }
        for i, n in enumerate(fit.factor_names)
    ]


def study_limits() -> dict[str, tuple[float | None, float | None]]:
    """Limits from the loaded study: every held force within its tolerance of the baseline
    (``engine.study.analysis.force_limits``) and the minimized response below the baseline's.

    Empty when the runs do not come from a study run in this session.
    """
    from app import runner

    res = runner.study_result()
    meta = state.runs_meta()
    if res is None or meta.get("study") != res.study.name:
        return {}
    from engine.study.analysis import force_limits

    base = res.baseline.values or {}
    out: dict[str, tuple[float | None, float | None]] = {}
    try:
        out.update(force_limits(res.study, base))
    except Exception:  # a baseline without forces: no force limits
        pass
    goal = res.study.goals.minimize
    if base.get(goal) is not None:
        out[goal] = (None, float(base[goal]))
    return out


def baseline_values() -> dict[str, float]:
    """Responses of the study's baseline run (empty without a loaded study)."""
    from app import runner

    res = runner.study_result()
    if res is None or state.runs_meta().get("study") != res.study.name:
        return {}
    return {k: float(v) for k, v in (res.baseline.values or {}).items() if v is not None}


def marked_optimum(names: list[str]) -> tuple[dict[str, float], str] | None:
    """The optimum to mark on the contour plots, and what it is: the response optimizer's
    solution (Optimize) when there is one for these factors, else the study's constrained
    optimum of the loaded study; None when neither exists."""
    sol = st.session_state.get(state.wkey("optimize", "solution"))
    if sol and set(sol.get("settings", {})) == set(names):
        return {n: float(sol["settings"][n]) for n in names}, "the response optimizer's solution"
    from app import runner

    res = runner.study_result()
    if (
        res is not None
        and res.optimum is not None
        and state.runs_meta().get("study") == res.study.name
        and set(res.optimum.settings) == set(names)
    ):
        return {n: float(res.optimum.settings[n]) for n in names}, "the study's constrained optimum"
    return None
