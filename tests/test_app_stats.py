"""AppTest of Analyze, Surfaces, Optimize and Report on a table of runs (no simulation)."""

from __future__ import annotations

import json

import pytest
from test_app_support import charts, errors, load_runs, new_app, synthetic_runs


@pytest.fixture
def app_env(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DAMPERLAB_STUDIES", str(tmp_path / "studies"))
    return tmp_path


@pytest.fixture
def at(app_env):
    app = new_app().run()
    load_runs(app, synthetic_runs())
    return app


def _spec(chart) -> dict:
    return json.loads(chart.proto.spec)


def _values(v) -> list:
    """A plotly JSON array (a list, or {dtype, bdata} base64) as a list."""
    if isinstance(v, dict) and "bdata" in v:
        import base64

        import numpy as np

        return np.frombuffer(base64.b64decode(v["bdata"]), dtype=v["dtype"]).tolist()
    return list(v)


def _frame(at, column: str):
    """The first shown table that has ``column``."""
    return next(d.value for d in at.dataframe if column in d.value.columns)


def test_analyze_shows_minitab_tables_equal_to_the_engine_fit(at):
    at.switch_page("views/analyze.py").run()
    assert errors(at) == []
    from engine.rsm import fit_rsm

    table = synthetic_runs()
    cube = at.session_state["runs_meta"]["factors"]
    # cube levels come from the cube points (PtType 1), not from the axial extremes
    assert cube[0]["low"] == pytest.approx(0.5053964, rel=1e-6)
    ref = fit_rsm(table, "vibration", {f["name"]: (f["low"], f["high"]) for f in cube})
    from engine import formats as F

    m = {x.label: x.value for x in at.metric}
    assert m["R-sq"] == f"{ref.model_summary['R-sq']:.2f}%"
    assert m["R-sq(pred)"] == f"{ref.model_summary['R-sq(pred)']:.2f}%"
    assert m["S"] == F.sig(ref.model_summary["S"])
    coef = _frame(at, "Term")
    assert list(coef["Term"]) == list(ref.coefficients["Term"])
    # MiniTab's formats: 4 significant digits, T to 2 decimals, P to 3, VIF blank for Constant
    expected = F.coefficients_table(ref.coefficients)
    assert coef.astype(str).to_numpy().tolist() == expected.to_numpy().tolist()
    assert float(coef["Coef"][1]) == pytest.approx(ref.coefficients["Coef"][1], rel=1e-3)
    assert coef["VIF"][0] == "" and all(len(p.split(".")[1]) == 3 for p in coef["P-Value"][1:])
    anova = _frame(at, "Source")
    assert "Lack-of-Fit" in " ".join(anova["Source"]) and "Pure Error" in " ".join(anova["Source"])
    # the hierarchy as indentation (no Level column); blanks, never nan
    assert "Level" not in anova.columns
    assert next(s for s in anova["Source"] if s.strip() == "Q1").startswith("\u2003\u2003")
    cells = " ".join(" ".join(map(str, t.value.to_numpy().ravel())) for t in at.dataframe[2:])
    assert "nan" not in cells.lower() and "<NA>" not in cells and "e-0" not in cells
    eq = next(c.value for c in at.code if c.value.startswith("vibration ="))
    assert eq == F.equation("vibration", ref.equation)
    assert "+ -" not in eq and "+-" not in eq
    titles = [_spec(c)["layout"]["title"]["text"] for c in charts(at)]
    assert any("Pareto" in t for t in titles) and len(titles) == 2
    pareto = next(_spec(c) for c in charts(at) if "Pareto" in _spec(c)["layout"]["title"]["text"])
    assert pareto["layout"]["shapes"][0]["x0"] == pytest.approx(ref.pareto(0.05)[2])


def test_analyze_backward_elimination_and_term_selection(at):
    at.switch_page("views/analyze.py").run()
    at.checkbox(key="analyze.reduce.vibration").check().run()
    assert errors(at) == []
    message = next(m.value for m in at.markdown if m.value.startswith("Backward elimination"))
    # term names in code spans: the * of Q1*Q2 is no Markdown italics
    assert "removed `" in message and "*(" not in message
    assert any(m.value == "**Backward Elimination of Terms**" for m in at.markdown)
    removed = _frame(at, "Removed")
    from engine.rsm import backward_eliminate, fit_rsm

    table = synthetic_runs()
    cube = at.session_state["runs_meta"]["factors"]
    ref = fit_rsm(table, "vibration", {f["name"]: (f["low"], f["high"]) for f in cube})
    _, steps = backward_eliminate(ref, 0.10)
    assert list(removed["Removed"]) == [s.removed for s in steps] and len(steps) >= 2
    assert list(removed["P-Value"]) == [f"{s.p_value:.3f}" for s in steps]
    assert any("α to remove = 0.1" in c.value for c in at.caption)
    at.multiselect(key="analyze.terms.vibration.quadratic").set_value(["Q1", "Q2"]).run()
    assert errors(at) == []
    coef = _frame(at, "Term")
    assert set(coef["Term"]) <= {"Constant", "Q1", "Q2"}
    at.multiselect(key="analyze.terms.vibration.quadratic").set_value([]).run()
    assert any("choose at least one term" in e for e in errors(at))


def test_analyze_bad_cube_levels_show_a_message_not_a_traceback(at):
    at.session_state["runs_meta"]["factors"][0]["low"] = 5.0  # low above high
    at.switch_page("views/analyze.py").run()
    assert not at.exception
    assert any("Fitting vibration" in e for e in errors(at))


def test_surfaces_build_only_the_chosen_view_and_follow_the_hold_values(at):
    at.switch_page("views/surfaces.py").run()
    assert errors(at) == []
    kinds = [[t["type"] for t in _spec(c)["data"]] for c in charts(at)]
    assert len(kinds) == 1 and kinds[0].count("contour") == 3  # only the 3-pair view
    sub0 = _spec(charts(at)[0])
    # banded as MiniTab: no colour bar, a legend entry per band
    assert sub0["layout"]["coloraxis"]["showscale"] is False
    assert sum(t.get("legendgroup") == "bands" for t in sub0["data"]) >= 3
    at.slider(key="w:surfaces.hold.P2").set_value(1.2).run()
    sub1 = _spec(charts(at)[0])
    assert sub0["data"][0]["z"] != sub1["data"][0]["z"]  # Q1-Q2 panel moved with P2
    assert at.number_input(key="w:surfaces.holdn.P2").value == pytest.approx(1.2)
    # typed: the slider follows and so does the figure
    at.number_input(key="w:surfaces.holdn.P2").set_value(3.0).run()
    assert at.slider(key="w:surfaces.hold.P2").value == pytest.approx(3.0)
    sub2 = _spec(charts(at)[0])
    assert sub2["data"][0]["z"] != sub1["data"][0]["z"]
    at.toggle(key="w:surfaces.continuous").set_value(True).run()
    assert _spec(charts(at)[0])["layout"]["coloraxis"].get("showscale") is not False

    at.number_input(key="w:surfaces.holdn.P2").set_value(2.5).run()
    at.radio(key="w:surfaces.tab").set_value("Contour + 3D surface").run()
    kinds = [[t["type"] for t in _spec(c)["data"]] for c in charts(at)]
    assert len(kinds) == 2 and "surface" in kinds[1]
    runs3d = _spec(charts(at)[1])["data"][1]
    # the 3D view of Q1, Q2 at P2 = 2.5: only the runs within a tenth of P2's range (1..4)
    near = int((abs(synthetic_runs().P2 - 2.5) <= 0.3).sum())
    assert 0 < near < 20 and len(_values(runs3d["x"])) == near
    assert f"runs near the slice ({near} of 20" in runs3d["name"]
    at.radio(key="w:surfaces.tab").set_value("Whole response").run()
    at.radio(key="w:surfaces.view").set_value("isosurfaces").run()
    assert [_spec(c)["data"][0]["type"] for c in charts(at)] == ["isosurface"]
    assert errors(at) == []


def test_surfaces_mark_the_optimizers_solution(at):
    at.switch_page("views/optimize.py").run()
    at.button(key="optimize.run").click().run()
    sol = at.session_state["w:optimize.solution"]["settings"]
    at.switch_page("views/surfaces.py").run()
    stars = [t for t in _spec(charts(at)[0])["data"] if t.get("name") == "optimum"]
    assert len(stars) == 3 and _values(stars[0]["x"]) == [pytest.approx(sol["Q1"])]
    assert any("response optimizer's solution" in c.value for c in at.caption)


def test_surfaces_overlaid_contour_limits_are_checked(at):
    at.switch_page("views/surfaces.py").run()
    at.radio(key="w:surfaces.tab").set_value("Overlaid contour").run()
    assert any(_spec(c)["data"][0]["type"] == "heatmap" for c in charts(at))
    limits = next(d.value for d in at.dataframe if "at the hold point" in d.value.columns)
    assert list(limits["response"]) == ["vibration", "Fc_0.3"]
    row = list(limits["response"]).index("Fc_0.3")
    key = f"editor.surface_limits.{at.session_state['editor_version']}"
    at.session_state[key] = {
        "edited_rows": {row: {"low": 500.0, "high": 400.0}},
        "added_rows": [],
        "deleted_rows": [],
    }
    at.run()
    assert any("Limits of Fc_0.3: low 500 must be below high 400" in e for e in errors(at))
    assert not at.exception


def test_optimize_finds_the_minimum_and_the_plot_follows_the_sliders(at):
    at.switch_page("views/optimize.py").run()
    at.button(key="optimize.run").click().run()
    assert errors(at) == []
    d = {m.label: m.value for m in at.metric}["Composite desirability D"]
    assert 0 < float(d) <= 1
    sol = at.session_state["w:optimize.solution"]
    # vibration rises with Q1 (coefficient +0.8 plus a square): the optimum is at low Q1
    assert sol["settings"]["Q1"] < 0.6
    fig = next(
        _spec(c) for c in charts(at) if "Optimization Plot" in _spec(c)["layout"]["title"]["text"]
    )
    at.slider(key="w:optimize.set.Q1").set_value(1.5).run()
    fig2 = next(
        _spec(c) for c in charts(at) if "Optimization Plot" in _spec(c)["layout"]["title"]["text"]
    )
    assert json.dumps(fig["layout"]["annotations"]) != json.dumps(fig2["layout"]["annotations"])


def test_optimize_explains_both_optima_with_their_goals(at):
    at.switch_page("views/optimize.py").run()
    assert any(m.value.startswith("**Response optimizer**") for m in at.markdown)
    goals = next(c.value for c in at.caption if c.value.startswith("Goals: vibration"))
    assert "vibration: minimize: target" in goals and "Fc_0.3: minimize" in goals
    assert any("Press Optimize" in i.value for i in at.info)
    assert any("No study loaded" in i.value for i in at.info)  # an uploaded table
    at.button(key="optimize.run").click().run()
    pred = _frame(at, "95% CI")
    assert all(v.startswith("(") and ", " in v for v in pred["95% CI"])
    assert "nan" not in " ".join(pred.astype(str).to_numpy().ravel()).lower()


def test_optimize_goal_without_its_bound_is_a_message(at):
    at.switch_page("views/optimize.py").run()
    key = f"editor.goals.{at.session_state['editor_version']}"
    at.session_state[key] = {
        "edited_rows": {0: {"upper": None}},
        "added_rows": [],
        "deleted_rows": [],
    }
    at.run()
    assert any("give upper" in e for e in errors(at)), errors(at)


def test_optimize_search_on_an_uploaded_table_says_there_is_no_simulation(at):
    at.session_state["runs_source"] = "upload runs.csv"
    at.switch_page("views/optimize.py").run()
    at.session_state["optimize.nlp_panel"] = True
    at.run()
    assert errors(at) == []
    infos = [i.value for i in at.info]
    assert any("no simulation behind it" in i for i in infos), infos
    # the paper study has not run in this folder: the search waits for its runs
    assert any("Run the study on the Run page first" in i for i in infos), infos
    assert at.button(key="optimize.nlp_start").disabled


def test_report_builds_a_session_report(at):
    at.switch_page("views/report.py").run()
    at.button(key="report.session").click().run()
    assert errors(at) == []
    page = at.session_state["w:report.session_html"]
    assert page.startswith(b"<!DOCTYPE html>") and b"plotly" in page.lower()
    assert b"R-sq(pred)" in page
    assert "Download the session report (HTML)" in [b.label for b in at.get("download_button")]


def test_statistics_pages_without_runs_say_what_to_do(app_env):
    at = new_app().run()
    for page in ("analyze", "surfaces", "optimize"):
        at.switch_page(f"views/{page}.py").run()
        assert not at.exception
        assert any(
            "upload" in i.value.lower() or "run the study" in i.value.lower() for i in at.info
        )
