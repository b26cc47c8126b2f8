"""Study page: open, create and save a study; factors, design, responses, settings."""

from __future__ import annotations

import math

import pandas as pd
import streamlit as st

from app import charts, heldcheck, noise_editor, services, state
from app import draft as drafts
from app.files import list_studies, parse_toml_upload, studies_dir
from app.studyfile import draft_from_data, open_study, read_text, renamed_for, save_study, to_toml

PAGE = "study"
study = state.study()


def _put(section: dict, key: str, value, default) -> None:
    """Set a field; a field the file leaves out stays out while it keeps its default (so
    opening a file and looking at it is not an unsaved change)."""
    if key in section or value != default:
        section[key] = value


def _set_study(data: dict, file_name: str = "", text: str = "") -> None:
    """Open a draft; the Save-as field then shows its file name (not the last study's)."""
    st.session_state.pop("study.save_as", None)
    state.set_study(data, file_name, text)


def _seed(name: str, value):
    key = state.wkey(PAGE, name)
    if key not in st.session_state:
        st.session_state[key] = value
    return key


st.title("Study")
st.caption(
    "Set the factors and their ranges, the design, the responses and the damping-force "
    "constraint. Ranges are checked as you type; the valve curves show what they mean."
)

# ------------------------------------------------------------------ file
with st.container(border=True):
    st.subheader("Study file")
    c1, c2, c3 = st.columns([2, 2, 1.3])
    with c1:
        names = list_studies()
        choice = st.selectbox(
            "Open a study from the studies folder",
            names,
            index=None,
            placeholder="choose a file" if names else "no study files yet",
            key="study.open_choice",
        )
        if st.button("Open", disabled=not choice, key="study.open"):
            with services.errors(f"Opening {choice}"):
                data, file_name = open_study(choice)
                _set_study(data, file_name, read_text(file_name))
                state.flash("success", f"Opened {file_name}.")
                st.rerun()
    with c2:
        default_name = state.study_file() or f"{study.get('name') or 'study'}.toml"
        save_name = st.text_input(
            "Save as (a file name in the studies folder)", value=default_name, key="study.save_as"
        )
        if st.button("Save", type="primary", key="study.save"):
            with services.errors("Saving the study"):
                renamed = renamed_for(study, save_name, state.study_file(), state.saved_name())
                if renamed:  # a new file is a new study: its runs go to ./out/<new name>
                    study["name"] = renamed
                    st.session_state[state.wkey(PAGE, "name")] = renamed
                path = save_study(study, save_name, template=state.study_text())
                state.mark_saved(path.name, path.read_text(encoding="utf-8"))
                state.flash(
                    "success",
                    f"Saved {path.name} in {path.parent}"
                    + (
                        f" as the study {renamed!r} (its runs go to out/{renamed})."
                        if renamed
                        else "."
                    ),
                )
                st.rerun()
    with c3:
        if st.button("New: paper's study", key="study.new_paper"):
            _set_study(drafts.new_draft(), "", drafts.paper_study_text())
            st.rerun()
        if st.button("New: empty", key="study.new_empty"):
            empty = drafts.new_draft()
            empty.update(name="new_study", description="", factors=[])
            _set_study(empty, "")
            st.rerun()
    up = st.file_uploader(
        "…or upload a study file (TOML, read as data)", type=["toml"], key="study.upload"
    )
    if up is not None and st.button("Load the uploaded file", key="study.load_upload"):
        with services.errors(f"Reading {up.name}"):
            data = draft_from_data(parse_toml_upload(up.getvalue(), up.name), up.name)
            _set_study(data, "", up.getvalue().decode("utf-8"))
            state.flash("success", f"Loaded {up.name}; save it to keep it in {studies_dir()}.")
            st.rerun()
    if state.unsaved():
        st.caption(":orange[The study has unsaved changes.]")

c1, c2 = st.columns([1, 2])
study["name"] = c1.text_input("Name", key=_seed("name", study.get("name", "")))
study["description"] = c2.text_input("Description", key=_seed("desc", study.get("description", "")))

# ------------------------------------------------------------------ factors
st.subheader("Factors")
specs = services.parameter_specs()
spec_by_path = specs.set_index("path")


def _allowed(path: str) -> str:
    if path not in spec_by_path.index:
        return ""
    s = spec_by_path.loc[path]
    unit = f" {s.unit}" if s.unit and s.unit != "-" else ""
    return f"{s.lo:g} … {s.hi:g}{unit}"


def _factor_frame() -> pd.DataFrame:
    rows = []
    for f in study.get("factors", []):
        path = f.get("path", "")
        rows.append(
            {
                "parameter": path,
                "name": f.get("name", ""),
                "low": f.get("low"),
                "high": f.get("high"),
                "unit": spec_by_path.loc[path].unit if path in spec_by_path.index else "",
                "default": spec_by_path.loc[path].default if path in spec_by_path.index else None,
                "allowed": _allowed(path),
            }
        )
    return pd.DataFrame(
        rows, columns=["parameter", "name", "low", "high", "unit", "default", "allowed"]
    ).astype({"low": float, "high": float, "default": float})


def _num(x):
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(v) else v


edited = st.data_editor(
    _factor_frame(),
    key=state.editor_key("factors"),
    num_rows="dynamic",
    width="stretch",
    hide_index=True,
    column_config={
        "parameter": st.column_config.SelectboxColumn(
            "Parameter (model tree)",
            options=list(specs["path"]),
            required=True,
            width="large",
            help="a numeric leaf of the parameter tree, e.g. valves.piston_intake.Q1",
        ),
        "name": st.column_config.TextColumn(
            "Name", help="short column name in the design and the fit (default: Q1 ...)"
        ),
        "low": st.column_config.NumberColumn("Low", format="%.4g", required=True),
        "high": st.column_config.NumberColumn("High", format="%.4g", required=True),
        "unit": st.column_config.TextColumn("Unit", disabled=True),
        "default": st.column_config.NumberColumn("Default", disabled=True, format="%.4g"),
        "allowed": st.column_config.TextColumn("Allowed range", disabled=True),
    },
)
new_factors = []
taken: set[str] = set()
for _, row in edited.iterrows():
    path = row["parameter"] if isinstance(row["parameter"], str) else ""
    if not path and _num(row["low"]) is None and _num(row["high"]) is None:
        continue
    unit = spec_by_path.loc[path].unit if path in spec_by_path.index else ""
    name = row["name"] if isinstance(row["name"], str) and row["name"].strip() else ""
    name = name.strip() or drafts.short_name(path, taken)
    taken.add(name)
    new_factors.append(
        {
            "path": path,
            "name": name,
            "low": _num(row["low"]),
            "high": _num(row["high"]),
            "unit": unit,
        }
    )
if new_factors != study.get("factors", []):
    study["factors"] = new_factors
    state.bump_editors()
    st.rerun()

problems = drafts.factor_problems(study)
for p in problems:
    st.error(p)
if not problems:
    names = drafts.factor_names(study)
    st.caption("Column names in the design and the analysis: " + ", ".join(names))

# ------------------------------------------------------------------ design
st.subheader("Design")
d = study.setdefault("design", {})
c = st.columns(4)
d["type"] = c[0].selectbox(
    "Type",
    list(drafts.DESIGN_TYPES),
    format_func=drafts.DESIGN_LABELS.get,
    key=_seed("dtype", d.get("type", "ccd")),
)
if d["type"] == "ccd":
    cur_alpha = d.get("alpha") or "rotatable"
    is_num = isinstance(cur_alpha, int | float) and not isinstance(cur_alpha, bool)
    choice = c[1].selectbox(
        "Alpha", drafts.ALPHAS, key=_seed("alpha", "custom" if is_num else cur_alpha)
    )
    if choice == "custom":
        d["alpha"] = float(
            c[1].number_input(
                "Alpha value (coded)",
                min_value=0.1,
                max_value=5.0,
                key=_seed("alpha_value", float(cur_alpha) if is_num else 1.0),
            )
        )
    else:
        d["alpha"] = choice
    d["levels"] = c[2].radio(
        "Low/high are the",
        ["axial", "cube"],
        format_func=lambda v: {"axial": "axial (extreme) levels", "cube": "cube levels (±1)"}[v],
        key=_seed("levels", d.get("levels", "cube")),
        help="axial: the extremes of the plan are your low/high (every point inside the range)",
    )
else:  # alpha and axial levels belong to a central composite design only
    d.pop("alpha", None)
    d.pop("levels", None)
if d["type"] == "factorial":
    res = c[1].selectbox(
        "Resolution",
        list(drafts.RESOLUTIONS),
        format_func=lambda v: "by fraction (full)" if v is None else f"at least {v}",
        key=_seed("resolution", d.get("resolution")),
        help="a screening factorial: the fewest runs of MiniTab's minimum-aberration table "
        "that reach this resolution (the study then ranks the factors, no goal needed)",
    )
    _put(d, "resolution", res, None)
else:
    d.pop("resolution", None)
if d["type"] == "plackett-burman":
    n_pb = int(
        c[1].number_input(
            "Runs (0: the smallest that holds the factors)",
            0,
            96,
            step=4,
            key=_seed("pb_runs", int(d.get("runs") or 0)),
        )
    )
    _put(d, "runs", n_pb or None, None)
elif d["type"] != "factorial":
    d.pop("runs", None)
if d["type"] == "dsd":
    n_fake = int(
        c[1].number_input(
            "Extra fake factors",
            0,
            10,
            key=_seed("fake", int(d.get("fake_factors") or 0)),
            help="JMP's extra runs: more error degrees of freedom for the main effects",
        )
    )
    _put(d, "fake_factors", n_fake, 0)
else:
    d.pop("fake_factors", None)
if d["type"] in drafts.SCREENING_TYPES or d.get("resolution") is not None:
    c[2].caption(
        "A screening design: the study fits the factorial model (a DSD: main effects first), "
        "ranks the factors and writes the response-surface study of the active ones; it "
        "needs no goal."
    )
default_center = c[3].checkbox(
    "MiniTab's default centre points", key=_seed("center_default", d.get("center") is None)
)
if default_center:
    d["center"] = None
else:
    d["center"] = int(
        c[3].number_input("Centre points", 0, 50, key=_seed("center", int(d.get("center") or 6)))
    )
c = st.columns(4)
if d["type"] in drafts.SCREENING_TYPES:
    d.pop("blocks", None)  # Plackett-Burman and DSD are not blocked here
else:
    _put(
        d,
        "blocks",
        int(c[0].number_input("Blocks", 1, 16, key=_seed("blocks", int(d.get("blocks", 1))))),
        1,
    )
_put(
    d,
    "replicates",
    int(
        c[1].number_input("Replicates", 1, 10, key=_seed("replicates", int(d.get("replicates", 1))))
    ),
    1,
)
d["seed"] = int(
    c[2].number_input("Run-order seed", 0, 2**31 - 1, key=_seed("dseed", int(d.get("seed") or 1)))
)
d["randomize"] = c[3].checkbox(
    "Randomize run order", key=_seed("randomize", bool(d.get("randomize", True)))
)

design = None
if not problems:
    with services.errors("Design"):
        design = drafts.build_design(study)
if design is not None:
    cube = design.cube_levels()
    alpha = f", alpha = {design.alpha:.4g}" if design.alpha else ""
    st.markdown(
        f"**{design.n_runs} runs**{alpha}, {design.n_blocks} block(s). Cube levels (coded ±1): "
        + "; ".join(f"{n} {lo:.4g} … {hi:.4g}" for n, (lo, hi) in cube.items())
    )
    bad_points = drafts.design_point_problems(study, design)
    for p in bad_points[:5]:
        st.error(f"Design point refused by the model: {p}. Narrow the range of that factor.")
    if len(bad_points) > 5:
        st.error(f"… and {len(bad_points) - 5} more design points are invalid.")
    with st.expander("Design table", expanded=True):
        st.dataframe(design.table, hide_index=True, width="stretch", height=260)

# ------------------------------------------------------------------ responses
st.subheader("Responses")
st.caption(
    "vibration: peak PSD level of the rod acceleration in the band [dB]; band_rms [m/s²]; "
    "peak_hz; force: dyno damping force at a velocity, compression or rebound, gas force "
    "removed [N]; metric: any scalar of a simulation (e.g. min_pressure_bar.rebound)."
)


def _response_frame() -> pd.DataFrame:
    rows = []
    for r in study.get("responses", []):
        band = r.get("band") or [None, None]
        rows.append(
            {
                "name": r.get("name", ""),
                "kind": r.get("kind", "vibration"),
                "band_lo": band[0],
                "band_hi": band[1],
                "velocity": r.get("velocity"),
                "direction": r.get("direction"),
                "metric": r.get("metric"),
            }
        )
    cols = ["name", "kind", "band_lo", "band_hi", "velocity", "direction", "metric"]
    return pd.DataFrame(rows, columns=cols).astype(
        {"band_lo": float, "band_hi": float, "velocity": float}
    )


redit = st.data_editor(
    _response_frame(),
    key=state.editor_key("responses"),
    num_rows="dynamic",
    hide_index=True,
    width="stretch",
    column_config={
        "name": st.column_config.TextColumn("Name", required=True),
        "kind": st.column_config.SelectboxColumn(
            "Kind", options=list(drafts.RESPONSE_KINDS), required=True
        ),
        "band_lo": st.column_config.NumberColumn("Band from [Hz]", format="%g"),
        "band_hi": st.column_config.NumberColumn("Band to [Hz]", format="%g"),
        "velocity": st.column_config.NumberColumn("Velocity [m/s]", format="%g"),
        "direction": st.column_config.SelectboxColumn(
            "Direction", options=["compression", "rebound"]
        ),
        "metric": st.column_config.SelectboxColumn("Metric", options=list(drafts.METRICS)),
    },
)
new_resp = []
for _, r in redit.iterrows():
    name = r["name"] if isinstance(r["name"], str) else ""
    kind = r["kind"] if isinstance(r["kind"], str) else ""
    if not name and not kind:
        continue
    item = {"name": name, "kind": kind}
    if kind in ("vibration", "band_rms", "peak_hz") and _num(r["band_lo"]) is not None:
        item["band"] = [_num(r["band_lo"]), _num(r["band_hi"])]
    if kind == "force":
        item["velocity"] = _num(r["velocity"])
        item["direction"] = r["direction"] if isinstance(r["direction"], str) else "compression"
    if kind == "metric":
        item["metric"] = r["metric"] if isinstance(r["metric"], str) else None
    new_resp.append(item)
if new_resp != study.get("responses", []):
    study["responses"] = new_resp
    state.bump_editors()
    st.rerun()

# ------------------------------------------------------------------ goals
st.subheader("Goal and the damping-force constraint")
_screening = d["type"] in drafts.SCREENING_TYPES or d.get("resolution") is not None
_with_goal = True
if _screening:  # a screening study needs no goal: it ranks the factors
    _with_goal = st.checkbox(
        "Also find an optimum (a goal)",
        key=_seed("screen_goal", "goals" in study),
        help="without a goal the screening study fits no response surface, searches no "
        "region and writes the response-surface study of its active factors",
    )
    if not _with_goal:
        study.pop("goals", None)
        st.caption("No goal: the study ranks the factors (docs/screening.md).")
if _with_goal:
    goals = study.setdefault("goals", {})
    rnames = drafts.response_names(study)
    c1, c2 = st.columns([1, 2])
    if rnames:
        cur = goals.get("minimize")
        goals["minimize"] = c1.selectbox(
            "Minimize", rnames, key=_seed("minimize", cur if cur in rnames else rnames[0])
        )
    else:
        c1.error("Add a response to minimize.")
    with c2:
        goals["hold"] = st.radio(
            "Damping force held",
            list(drafts.HOLD_MODES),
            format_func=lambda v: {
                "constraint": "as a constraint: the optimum keeps every force within the tolerance",
                "compensate": "by compensation: re-tune a parameter per run (re-shimming)",
                "none": "not held",
            }[v],
            key=_seed("hold", goals.get("hold", "constraint")),
        )
    c = st.columns([1, 1.3, 2.4, 1.6])
    goals["tolerance"] = (
        c[0].number_input(
            "Force tolerance [±%]",
            0.1,
            50.0,
            step=0.5,
            key=_seed("tol", float(goals.get("tolerance", 0.05)) * 100),
        )
        / 100
    )
    margins = list(drafts.MARGIN_MODES)
    cur_margin = goals.get("margin", "confidence")
    margin = c[1].selectbox(
        "Force limits hold the",
        margins,
        format_func={"confidence": "confidence interval", "fit": "fitted value"}.get,
        key=_seed("margin", cur_margin if cur_margin in margins else "confidence"),
        help="confidence: the optimum keeps each held force's confidence interval (analysis "
        "confidence) inside the tolerance, a margin for the fit's error; fit: the fitted value "
        "itself (MiniTab's optimizer). When the intervals are wider than the tolerance "
        "everywhere the optimizer falls back to the fit and says so.",
    )
    _put(goals, "margin", margin, "confidence")
    forces = [r["name"] for r in study.get("responses", []) if r.get("kind") == "force"]
    held = c[2].multiselect(
        "Held forces (empty: every force response)",
        forces,
        key=_seed("held", [h for h in goals.get("held", []) if h in forces]),
    )
    if held:
        goals["held"] = held
    else:
        goals.pop("held", None)
    if goals["hold"] == "compensate":
        comp = goals.setdefault("compensate", {})
        opts = [p for p in specs["path"] if p.startswith("valves.")]
        cur = comp.get("parameter", "valves.base_compression.P2")
        comp["parameter"] = c[3].selectbox(
            "Compensating parameter",
            opts,
            key=_seed("comp", cur if cur in opts else opts[0]),
            help="re-tuned for each run so the force at the reference point equals the baseline's",
        )
        cc = st.columns(4)
        comp["low"] = cc[0].number_input(
            "its low", key=_seed("comp_lo", float(comp.get("low", 1.5)))
        )
        comp["high"] = cc[1].number_input(
            "its high", key=_seed("comp_hi", float(comp.get("high", 15.0)))
        )
        comp["velocity"] = cc[2].number_input(
            "reference velocity [m/s]",
            0.01,
            3.0,
            key=_seed("comp_v", float(comp.get("velocity", 0.3))),
        )
        comp["direction"] = cc[3].selectbox(
            "reference direction",
            ["compression", "rebound"],
            key=_seed("comp_dir", comp.get("direction", "compression")),
        )

# ------------------------------------------------------------------ simulation
st.subheader("Simulation settings")
sim = study.setdefault("simulation", {})
c = st.columns(5)
sim["duration"] = float(
    c[0].number_input(
        "Duration [s]", 1.0, 600.0, step=0.5, key=_seed("dur", float(sim.get("duration", 10.0)))
    )
)
sim["seed"] = int(
    c[1].number_input(
        "Excitation seed", 0, 2**31 - 1000, key=_seed("sseed", int(sim.get("seed", 1)))
    )
)
sim["seeds"] = c[2].selectbox(
    "Seeds",
    list(drafts.SEED_MODES),
    key=_seed("seeds", sim.get("seeds", "common")),
    help="common: one seed for all runs (paired, smooth surfaces), extra centre seeds measure "
    "the scatter; replicates: one seed per replicate of the design, replicates as blocks",
)
sim["scatter_seeds"] = int(
    c[3].number_input(
        "Extra centre seeds", 0, 100, key=_seed("scatter", int(sim.get("scatter_seeds", 5)))
    )
)
sim["solver"] = c[4].selectbox(
    "Solver",
    list(drafts.SOLVERS),
    key=_seed("solver", sim.get("solver", "fast")),
    help="fast: adaptive compiled Bogacki–Shampine 3(2), about 0.1–0.15 s per 10 s run; "
    "reference: scipy Radau, about 50 s per 10 s run (for checks)",
)
if sim["duration"] < 2:
    st.caption(
        ":orange[Short records give few Welch averages: the band peak scatters by several dB. "
        "Use 10 s for real studies.]"
    )

# ------------------------------------------------------------------ analysis
st.subheader("Analysis")
an = study.setdefault("analysis", {})
c = st.columns(5)
models = list(drafts.MODELS)
cur_model = an.get("model", "quadratic")
an["model"] = c[0].selectbox(
    "Model",
    models,
    key=_seed("model", cur_model if cur_model in models else "quadratic"),
    help="a two-level factorial cannot estimate squares: use interactions or linear",
)
an["reduce"] = c[1].checkbox(
    "Backward elimination", key=_seed("reduce", bool(an.get("reduce", False)))
)
an["alpha_to_remove"] = float(
    c[2].number_input(
        "Alpha to remove",
        0.001,
        0.5,
        step=0.01,
        key=_seed("alpha_rm", float(an.get("alpha_to_remove", 0.1))),
    )
)
an["confidence"] = float(
    c[3].number_input(
        "Confidence [%]", 50.0, 99.9, key=_seed("conf", float(an.get("confidence", 95.0)))
    )
)
regions = ["box", "cube", "sphere"]
an["region"] = c[4].selectbox(
    "Optimizer region",
    regions,
    key=_seed("region", an.get("region", "box") if an.get("region") in regions else "box"),
    help="box: the box of the design points (MiniTab); cube: coded ±1; sphere: through the "
    "axial points",
)

# ------------------------------------------------------------------ noise factors
noise_editor.section(study, specs, _seed, _put)

# ------------------------------------------------------------------ engine check
checked, refusal = None, ""
if not problems:
    try:
        checked = drafts.engine_study(study, state.study_file() or "this study")
    except services.DamperlabError as exc:
        refusal = str(exc)
noise_editor.verdict(study, checked, refusal)

st.subheader("Check")
if not problems:
    if refusal and drafts.is_robust_refusal(refusal):
        st.error("The study runner refuses this study: see the noise factors above.")
    elif refusal:
        st.error(f"The study runner refuses this study: {refusal}")
    elif checked is not None:
        st.success(
            f"The study is valid: {checked.build_design().n_runs} design runs"
            + (
                f" + {checked.simulation.scatter_seeds} centre seeds for the scatter"
                if checked.simulation.seeds == "common"
                else ""
            )
            + f", responses {', '.join(r.name for r in checked.responses)}; "
            + (
                "forces not held"
                if checked.goals.hold == "none"
                else "held forces " + (", ".join(checked.goals.held) or "none")
            )
            + "."
        )
        heldcheck.show(checked)

# ------------------------------------------------------------------ valve curves
st.subheader("What the ranges mean: valve pressure–flow curves")
if problems:
    st.info("Fix the factors above to see the valve curves.")
else:
    groups = services.valve_groups([f["path"] for f in study["factors"]])
    if not groups:
        st.caption("No valve parameter among the factors.")
    from engine.figures import valve_pq_curves

    for valve, paths in groups.items():
        settings = {
            label: {p: v for p, v in drafts.settings_of(study, which).items() if p in paths}
            for label, which in (("low", "low"), ("centre", "centre"), ("high", "high"))
        }
        with services.errors(f"Valve curves of {valve}"):
            curves, knots = services.valve_curves(valve, settings)
            fig = valve_pq_curves(
                curves,
                knots,
                title=f"{valve}: low, centre and high settings of "
                + ", ".join(p.rsplit(".", 1)[1] for p in paths),
            )
            charts.show(fig, width="stretch", key=f"study.valve.{valve}")

with st.expander("Study file text (TOML)"):
    st.code(to_toml(study), language="toml")
