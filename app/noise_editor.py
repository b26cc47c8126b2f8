"""The Study page's noise factors (a robust study, docs/robust.md): the ``[[noise]]``
rows, the ``[robust]`` settings and the engine's verdict on them.

Layout only: the rows are turned into the study file's tables by :mod:`app.draft`
(blank cells leave their keys out), and every check, count and coding is the engine's
(``parse_study`` through :func:`app.draft.engine_study`, ``study_status``,
``robust_design``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pandas as pd
import streamlit as st

from app import draft as drafts
from app import state, tables
from engine import formats as F

#: the fractions of a two-level factorial, and a CCD's alphas, as the study file names them
FRACTIONS = ("full", "half", "quarter", "eighth", "sixteenth")
ALPHAS = ("face", "rotatable", "orthogonal")


def _pick(table: dict, key: str, where: Any, label: str, options: tuple[str, ...],
          wkey: str, seed: Callable, put: Callable, **widget: Any) -> str:  # fmt: skip
    """A selectbox for ``table[key]`` among ``options`` (the first is the default, left out
    of the file): the current value if it is one of them, else the default. ``widget``:
    more selectbox options (``help``, ``format_func``)."""
    cur = table.get(key, options[0])
    value = where.selectbox(
        label, list(options), key=seed(wkey, cur if cur in options else options[0]), **widget
    )
    put(table, key, value, options[0])
    return value


def _number(table: dict, key: str, where: Any, label: str, default: float | int,
            wkey: str, seed: Callable, put: Callable, **widget: Any) -> float | int:  # fmt: skip
    """A number input for ``table[key]`` (``default``, left out of the file, and its type:
    int or float); ``widget``: more number-input options (``step``, ``format``, ``help``)."""
    cast = type(default)
    value = cast(where.number_input(label, key=seed(wkey, cast(table.get(key, default))), **widget))
    put(table, key, value, default)
    return value


def section(
    study: dict[str, Any],
    specs: pd.DataFrame,
    seed: Callable[[str, Any], str],
    put: Callable[[dict, str, Any, Any], None],
) -> None:
    """The noise-factor rows and, with noise factors, the ``[robust]`` settings (edits
    the draft ``study`` in place; ``seed`` and ``put`` are the Study page's widget-key
    and keep-defaults-out helpers)."""
    st.subheader("Noise factors (robust design)")
    st.caption(
        "What the engineer does not control (docs/robust.md): low and high are coded −1 and +1 "
        "(on log10 for scale = log), sd in coded units (blank: 1, the ends one sd from the "
        "centre; a uniform factor spans its range). A calibration file (from) gives the spread "
        "itself. With noise factors the study also runs its noise array and a paired Monte "
        "Carlo, and finds the robust optimum beside the nominal one."
    )
    noise_old = list(study.get("noise") or [])
    noise_shown = pd.DataFrame(drafts.noise_rows(study), columns=list(drafts.NOISE_COLUMNS)).astype(
        {
            "low": float,
            "high": float,
            "sd": float,
            "path": object,
            "scale": object,
            "distribution": object,
            "from": object,
        }
    )
    noise_shown["name"] = pd.Series(
        [
            n if isinstance(n, str) and n else drafts.short_name(str(p or ""))
            for n, p in zip(noise_shown["name"], noise_shown["path"], strict=True)
        ],
        index=noise_shown.index,
        dtype=object,
    )
    nedit = st.data_editor(
        noise_shown,
        key=state.editor_key("noise"),
        num_rows="dynamic",
        hide_index=True,
        width="stretch",
        column_config={
            "path": st.column_config.SelectboxColumn(
                "Parameter (model tree)", options=list(specs["path"]), width="large"
            ),
            "name": st.column_config.TextColumn("Name", help="default: the last part of the path"),
            "low": st.column_config.NumberColumn("Low (−1)", format="%.4g"),
            "high": st.column_config.NumberColumn("High (+1)", format="%.4g"),
            "scale": st.column_config.SelectboxColumn(
                "Scale", options=list(drafts.SCALES), help="blank: linear (log for lognormal)"
            ),
            "distribution": st.column_config.SelectboxColumn(
                "Distribution", options=list(drafts.NOISE_DISTRIBUTIONS), help="blank: normal"
            ),
            "sd": st.column_config.NumberColumn(
                "sd (coded)", format="%.4g", help="blank: 1 (normal); none for uniform or from"
            ),
            "from": st.column_config.TextColumn(
                "From (calibration)", disabled=True, help="damperlab calibrate --json's file"
            ),
        },
    )
    noise_new = drafts.noise_from_rows(
        nedit.to_dict("records"),
        noise_old,
        [i if i in noise_shown.index else None for i in nedit.index],
    )
    if noise_new != noise_old:
        if noise_new:
            study["noise"] = noise_new
        else:  # the last noise factor removed: no robust study any more
            study.pop("noise", None)
            study.pop("robust", None)
        state.bump_editors()
        st.rerun()
    if study.get("noise"):
        rb = study.setdefault("robust", {})
        c = st.columns(5)
        _pick(
            rb,
            "array",
            c[0],
            "Array",
            drafts.ARRAYS,
            "rb_array",
            seed,
            put,
            help="combined: one design over control and noise factors; crossed: the design "
            "above at every run of a two-level noise factorial",
        )
        _pick(
            rb,
            "objective",
            c[1],
            "Robust optimum",
            drafts.ROBUST_OBJECTIVES,
            "rb_objective",
            seed,
            put,
            format_func={
                "probability": "max P(gain > threshold)",
                "mean_sd": "min mean + k sd",
            }.get,
        )
        _number(
            rb,
            "threshold",
            c[2],
            "Threshold [dB]",
            1.5,
            "rb_threshold",
            seed,
            put,
            step=0.1,
            help="the gain to exceed (default 1.5 dB: the paper's measurement uncertainty)",
        )
        _number(rb, "k", c[3], "k (mean + k sd)", 2.0, "rb_k", seed, put, step=0.5)
        _number(
            rb,
            "force_probability",
            c[4],
            "Force limits hold with P ≥",
            0.9,
            "rb_fp",
            seed,
            put,
            step=0.01,
            format="%.3f",
            help="each held force within its tolerance of the baseline's force under the "
            "same noise, with this probability",
        )
        c = st.columns(5)
        _number(
            rb,
            "samples",
            c[0],
            "Monte Carlo N",
            30,
            "rb_samples",
            seed,
            put,
            step=5,
            help="noise samples, each run at the baseline, the nominal and the robust "
            "optimum (paired seeds); 0: no Monte Carlo",
        )
        _number(rb, "sample_seed", c[1], "Sample seed", 1, "rb_sseed", seed, put, step=1)
        _number(
            rb,
            "seed_pairs",
            c[2],
            "Seed pairs",
            5,
            "rb_pairs",
            seed,
            put,
            step=1,
            help="the baseline and the nominal optimum at this many more seeds (noise at "
            "its mean): the seed-to-seed scatter of a paired gain",
        )
        _pick(
            rb,
            "noise_terms",
            c[3],
            "Noise terms of the model",
            drafts.NOISE_TERMS,
            "rb_terms",
            seed,
            put,
            help="linear: noise main effects and control x noise; interactions: + noise x "
            "noise; quadratic: + noise squares (a combined ccd or bbd)",
        )
        if rb.get("array", "combined") == "crossed":
            rb.pop("design", None)
            _pick(rb, "noise_fraction", c[4], "Noise factorial", FRACTIONS, "rb_nfrac", seed, put)
        else:
            rb.pop("noise_fraction", None)
            rd = rb.setdefault("design", {})
            rtypes = ["ccd", "bbd", "factorial"]
            cur = rd.get("type", "ccd")
            rd["type"] = c[4].selectbox(
                "Combined design",
                rtypes,
                format_func=drafts.DESIGN_LABELS.get,
                key=seed("rb_dtype", cur if cur in rtypes else "ccd"),
            )
            cc = st.columns(5)
            if rd["type"] == "ccd":
                _pick(rd, "alpha", cc[0], "Its alpha", ALPHAS, "rb_alpha", seed, put)
            else:
                rd.pop("alpha", None)
            if rd["type"] in ("ccd", "factorial"):
                _pick(rd, "fraction", cc[1], "Its cube fraction", FRACTIONS, "rb_frac", seed, put)
            else:
                rd.pop("fraction", None)
            n_center = cc[2].number_input(
                "Its centre points",
                0,
                50,
                key=seed("rb_center", rd.get("center")),
                help="blank: 1 for a central composite design, the design's default otherwise",
            )
            if n_center is None:
                rd.pop("center", None)
            else:
                rd["center"] = int(n_center)
            put(
                rd,
                "seed",
                int(
                    cc[3].number_input(
                        "Its run-order seed",
                        0,
                        2**31 - 1,
                        key=seed("rb_dseed", int(rd.get("seed", 1))),
                    )
                ),
                1,
            )


def verdict(study: dict[str, Any], checked: Any, refusal: str) -> None:
    """The engine's verdict on the noise part: its refusal naming the field and the row,
    or the planned robust runs per kind, the noise as the engine reads it and the array."""
    if study.get("noise") or study.get("robust"):
        if refusal and drafts.is_robust_refusal(refusal):
            shown = drafts.noise_field_rows(refusal, study)
            what = "robust setting" if ": robust" in refusal else "noise entry"
            st.error(f"The study runner refuses this {what}: {shown}")
        elif checked is not None and checked.robust is not None:
            from engine.study.status import study_status

            kinds = study_status(checked, None).kind_counts()
            rbs = checked.robust
            n_mc = kinds.get("Monte Carlo", {}).get("planned", 0)
            n_pairs = kinds.get("seed pair", {}).get("planned", 0)
            st.markdown(
                f"**{kinds['noise array']['planned']} noise-array runs** ({rbs.array} array) + "
                f"**{n_mc} Monte-Carlo runs** ({rbs.samples} noise samples × the baseline, the "
                f"nominal and the robust optimum) + **{n_pairs} seed-pair runs**, beside the "
                f"{kinds['design']['planned']} design runs."
            )
            st.caption("The noise factors as the engine reads them (sd coded):")
            tables.show(
                pd.DataFrame(
                    [
                        {
                            "Name": n.name,
                            "Parameter": n.path,
                            "Low (−1)": F.sig(n.factor.low),
                            "Centre (0)": F.sig(float(n.factor.uncode(0.0))),
                            "High (+1)": F.sig(n.factor.high),
                            "Scale": n.factor.scale,
                            "Distribution": n.distribution,
                            "sd (coded)": F.sig(n.sd),
                            "From": n.source or "",
                        }
                        for n in checked.noise
                    ],
                    dtype=object,
                ),
                left=("Name", "Parameter", "Scale", "Distribution", "From"),
                key="study.noise_engine",
            )
            with st.expander("Noise-array table (control and noise factors, natural units)"):
                from engine.study.spec import robust_design

                st.dataframe(
                    robust_design(checked).table, hide_index=True, width="stretch", height=260
                )
    else:
        st.caption("No noise factors: a nominal study (add a row above to make it robust).")
