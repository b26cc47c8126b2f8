"""AppTest of the screening bits: the Study page's screening designs, the Analyze page's
effects, half-normal plot and Lenth's Pareto chart, and the button that writes the
response-surface study (from fake stored runs: no simulation)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_app_support import charts, errors, new_app


@pytest.fixture
def app_env(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DAMPERLAB_STUDIES", str(tmp_path / "studies"))
    return tmp_path


def _runs(at) -> list[str]:
    return [m.value for m in at.markdown if " runs**" in m.value]


def test_the_study_page_offers_the_screening_designs(app_env):
    at = new_app().run()
    at.checkbox(key="w:study.center_default").check().run()  # no extra centre runs
    at.selectbox(key="w:study.dtype").set_value("dsd").run()
    assert errors(at) == []
    assert any("**9 runs**" in m for m in _runs(at)), _runs(at)  # 3 factors: m = 4, 2m + 1
    assert at.session_state["study"]["design"]["type"] == "dsd"
    at.selectbox(key="w:study.dtype").set_value("plackett-burman").run()
    assert any("**12 runs**" in m for m in _runs(at)), _runs(at)
    at.selectbox(key="w:study.dtype").set_value("factorial").run()
    at.selectbox(key="w:study.model").set_value("interactions").run()  # the draft has goals
    at.selectbox(key="w:study.resolution").set_value(3).run()
    assert errors(at) == []
    assert any("**4 runs**" in m for m in _runs(at)), _runs(at)  # 2^(3-1), resolution III
    assert at.session_state["study"]["design"]["resolution"] == 3


STUDY = """
name = "ff"
[[factors]]
path = "valves.piston_intake.Q1"
name = "Q1"
low = 0.1
high = 2.1
[[factors]]
path = "valves.piston_intake.Q2"
name = "Q2"
low = 4.0
high = 10.0
[[factors]]
path = "valves.piston_intake.P2"
name = "P2"
low = 1.0
high = 4.0
[[factors]]
path = "damper.friction_max"
name = "fric"
low = 20.0
high = 60.0
[design]
type = "factorial"
resolution = 4
[simulation]
duration = 1.0
scatter_seeds = 0
[[responses]]
name = "Fc"
kind = "force"
velocity = 0.3
[[responses]]
name = "Fr"
kind = "force"
velocity = 0.3
direction = "rebound"
[screening]
rsm_responses = ["Fc"]
"""


def _analysis(out):
    from engine.study.analysis import analyse
    from engine.study.planning import baseline_run, plan_runs
    from engine.study.spec import parse_study
    from engine.study.store import RunStore

    study = parse_study(STUDY, source=str(out / "ff.toml"))
    with RunStore(out) as st:
        for plan in [baseline_run(study), *plan_runs(study)]:
            z = study.coding().code(np.array([[plan.settings[n] for n in study.factor_names]]))
            z = z[0]
            noise = np.random.default_rng(int(1000 * (z @ [1, 3, 9, 27]) + 50000))
            fc = 300 + 40 * z[2] + 10 * z[3] + noise.normal(0, 0.5)
            fr = 200 - 25 * z[0]
            dyno = [{"velocity": 0.3, "compression_N": fc, "rebound_N": -fr}]
            st.put(plan.key, plan.inputs, {"ok": True, "metrics": {}, "dyno": dyno})
        return analyse(study, st)


def test_analyze_shows_the_screening_and_writes_the_rsm_study(app_env):
    out = app_env / "out" / "ff"
    out.mkdir(parents=True)
    a = _analysis(out)
    at = new_app().run()
    table = a.fit_frame().copy()
    at.session_state["runs"] = table
    at.session_state["runs_meta"] = {
        "factors": [
            {"name": n, "low": lo, "high": hi, "unit": ""}
            for n, (lo, hi) in a.study.coded_levels().items()
        ],
        "responses": ["Fc", "Fr"],
        "blocks": None,
        "study": "ff",
        "out_dir": str(out),
    }
    at.session_state["runs_source"] = "study ff"
    at.session_state["study_result"] = a
    at.switch_page("views/analyze.py").run()
    assert errors(at) == []
    text = " ".join(m.value for m in at.markdown)
    assert "Active for force" in text and "Q1, P2, fric" in text
    titles = [json.loads(c.proto.spec)["layout"]["title"]["text"] for c in charts(at)]
    assert any("Half Normal" in t or "Half-normal" in t or "half" in t.lower() for t in titles)
    assert any("Pareto" in t for t in titles), titles
    effects = next(d.value for d in at.dataframe if "Term" in d.value.columns)
    p2 = float(effects.set_index("Term").loc["P2", "Effect"])
    assert p2 == pytest.approx(80.0, abs=0.1)  # 2 x 40 N per coded unit
    assert not (out / "rsm_study.toml").exists()
    at.button(key="analyze.screening.write").click().run()
    assert errors(at) == []
    assert (out / "rsm_study.toml").is_file()
    assert any("rsm_study.toml" in s.value for s in at.success)
    from engine.study.spec import load_study

    assert load_study(out / "rsm_study.toml").factor_names == ["P2", "fric"]


def test_the_shipped_screening_study_opens_without_a_goal(app_env, monkeypatch):
    from test_app_support import ROOT

    text = (ROOT / "studies" / "valve_screening.toml").read_text(encoding="utf-8")
    (app_env / "studies").mkdir(exist_ok=True)
    path = app_env / "studies" / "valve_screening.toml"
    path.write_text(text, encoding="utf-8")
    monkeypatch.setenv("DAMPERLAB_STUDY", str(path))
    at = new_app().run()
    assert errors(at) == []
    assert "goals" not in at.session_state["study"]
    assert at.checkbox(key="w:study.screen_goal").value is False
    assert any("**37 runs**" in m for m in _runs(at)), _runs(at)
    assert any("The study is valid: 37 design runs" in s.value for s in at.success)
    at.checkbox(key="w:study.screen_goal").check().run()  # asking for an optimum adds a goal
    assert at.session_state["study"]["goals"]["minimize"] == "vibration"


def test_a_screening_studys_runs_get_a_linear_fit_on_surfaces_and_optimize(app_env):
    """A two-level screening design cannot estimate the quadratic model: the first model
    of its responses is the linear one, so Surfaces and Optimize have fits to show."""
    out = app_env / "out" / "ff"
    out.mkdir(parents=True)
    a = _analysis(out)
    at = new_app().run()
    at.session_state["runs"] = a.fit_frame().copy()
    at.session_state["runs_meta"] = {
        "factors": [
            {"name": n, "low": lo, "high": hi, "unit": ""}
            for n, (lo, hi) in a.study.coded_levels().items()
        ],
        "responses": ["Fc", "Fr"],
        "blocks": None,
        "study": "ff",
        "out_dir": str(out),
    }
    at.session_state["runs_source"] = "study ff"
    at.session_state["study_result"] = a
    at.switch_page("views/surfaces.py").run()
    assert errors(at) == []
    assert at.session_state["w:analysis.opts.Fc"]["model"] == "linear"
    assert any("screening study" in c.value for c in at.caption)
    assert len(charts(at)) == 1
    at.switch_page("views/optimize.py").run()
    assert errors(at) == []
    titles = [json.loads(c.proto.spec)["layout"]["title"]["text"] for c in charts(at)]
    assert any("Optimization Plot" in t for t in titles), titles
