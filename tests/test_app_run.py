"""AppTest of the Run page: the run viewer, and a short study run in the background."""

from __future__ import annotations

import json
import time

import pytest
from test_app_support import charts, errors, new_app


@pytest.fixture
def app_env(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DAMPERLAB_STUDIES", str(tmp_path / "studies"))
    return tmp_path


def _metrics(at) -> dict[str, str]:
    return {m.label: m.value for m in at.metric}


def test_run_viewer_simulates_the_baseline_and_shows_every_view(app_env):
    at = new_app().run()
    at.switch_page("views/run.py").run()
    at.number_input(key="w:run.dur").set_value(1.0)
    at.button(key="run.simulate").click().run()
    assert errors(at) == []
    m = _metrics(at)
    assert m["Vibration level 100–250 Hz"].endswith(" dB")
    # the number shown is the engine's own metric of the same run
    from engine.params import default_params
    from engine.simulate import simulate

    ref = simulate(default_params(), duration=1.0, seed=1)
    assert m["Vibration level 100–250 Hz"] == f"{ref.metrics['vibration_db']:.2f} dB"
    titles = [
        json.loads(c.proto.spec)["layout"].get("title", {}).get("text", "") for c in charts(at)
    ]
    assert any("Command vs achieved" in t for t in titles)
    assert any("Chamber pressures" in t for t in titles)
    assert any("PSD" in t for t in titles)
    assert any("Modes" in t for t in titles)
    press = next(
        json.loads(c.proto.spec)
        for c in charts(at)
        if "Chamber pressures" in json.loads(c.proto.spec)["layout"]["title"]["text"]
    )
    assert any("cavitation" in a.get("text", "") for a in press["layout"].get("annotations", []))


def test_run_viewer_design_run_and_custom_setting(app_env):
    at = new_app().run()
    at.switch_page("views/run.py").run()
    at.number_input(key="w:run.dur").set_value(1.0)
    at.radio(key="w:run.kind").set_value("custom setting").run()
    at.number_input(key="w:run.custom.valves.piston_intake.Q1").set_value(0.3)
    at.button(key="run.simulate").click().run()
    assert errors(at) == []
    assert any("Q1 = 0.3" in s.value for s in at.subheader)
    at.radio(key="w:run.kind").set_value("design run").run()
    at.button(key="run.simulate").click().run()
    assert errors(at) == []
    assert any(s.value.startswith("design run") for s in at.subheader)

    def stale() -> list[str]:
        return [w.value for w in at.warning if "plots below are of" in w.value]

    assert not stale()
    # another run chosen: the plots are still the last simulated run's, and the page says so
    shown = at.session_state["w:run.shown"]["label"]
    options = at.selectbox(key="w:run.design_run").options
    at.selectbox(key="w:run.design_run").select_index(len(options) - 1).run()
    assert any(f"plots below are of {shown}, not of the selection" in w for w in stale())
    at.button(key="run.simulate").click().run()
    assert not stale() and at.session_state["w:run.shown"]["label"] != shown


def test_study_runs_in_the_background_then_an_edit_tells_which_runs_apply(app_env):
    at = new_app().run()
    at.number_input(key="w:study.dur").set_value(1.0).run()
    at.number_input(key="w:study.scatter").set_value(0).run()
    at.switch_page("views/run.py").run()
    m = _metrics(at)
    assert m["Planned runs"] == "16" and m["To simulate"] == "16"  # baseline + 15 runs
    at.button(key="run.start").click().run()
    job = at.session_state["jobs"]["study"]
    assert job.running or job.status == "done"  # the page returned while the job works
    started = time.time()
    assert job.wait(240), "the study did not finish"
    assert job.status == "done", job.error
    assert time.time() - started < 240
    at.run()
    at.run()
    assert errors(at) == []
    m = _metrics(at)
    assert m["Stored, still apply"] == "16" and m["To simulate"] == "0"
    status = at.dataframe[-1].value
    assert set(status["Status"]) == {"ok"}
    runs = at.session_state["runs"]
    assert len(runs) == 15 and "vibration" in runs.columns
    assert [f["name"] for f in at.session_state["runs_meta"]["factors"]] == ["Q1", "Q2", "P2"]

    # more centre seeds: the 16 stored runs still apply, 2 new ones to simulate
    at.switch_page("views/study.py").run()
    at.number_input(key="w:study.scatter").set_value(2).run()
    at.switch_page("views/run.py").run()
    m = _metrics(at)
    assert (m["Planned runs"], m["Stored, still apply"], m["To simulate"]) == ("18", "16", "2")
    assert at.button(key="run.start").label == "Resume the study"
    # a longer record changes every run's inputs: nothing applies, the old runs are kept
    at.switch_page("views/study.py").run()
    at.number_input(key="w:study.dur").set_value(1.5).run()
    at.switch_page("views/run.py").run()
    m = _metrics(at)
    assert m["Stored, still apply"] == "0"
    # the 16 planned runs of the old version (and its confirmation runs) do not apply
    import re

    text = next(c.value for c in at.caption if c.value.startswith("Output folder"))
    stale = re.search(r"(\d+) stored run\(s\) belong to an earlier version", text)
    assert stale is not None and int(stale.group(1)) >= 16, text

    # the statistics pages work on the study's runs
    at.switch_page("views/study.py").run()
    at.number_input(key="w:study.dur").set_value(1.0).run()
    at.number_input(key="w:study.scatter").set_value(0).run()
    at.switch_page("views/analyze.py").run()
    assert errors(at) == []
    assert {m.label for m in at.metric} >= {"S", "R-sq", "R-sq(adj)", "R-sq(pred)"}
    at.switch_page("views/optimize.py").run()
    assert errors(at) == []
    assert any("The study's constrained optimum" in m.value for m in at.markdown)
    goal = next(c.value for c in at.caption if c.value.startswith("Goal: minimize"))
    assert "within ±5 % of the baseline" in goal  # the limits it uses, beside the optimizer's
    _nonlinear_search_through_the_store(at, app_env / "out" / "piston_intake_valve")
    at.switch_page("views/report.py").run()
    labels = [b.label for b in at.get("download_button")]
    if "Download the HTML report" not in labels:  # the run wrote one unless report is absent
        pytest.fail(f"no report download: {labels}, {[i.value for i in at.info]}")
    report = app_env / "out" / "piston_intake_valve" / "report.html"
    head = report.read_bytes()[:200].lstrip().lower()
    assert head.startswith((b"<!doctype html", b"<html"))


def _nonlinear_search_through_the_store(at, out) -> None:
    """The Optimize page's search on the stored study: shown, cached, stoppable."""
    from engine.study.search import load_outcomes

    label = next(e.label for e in at.expander if e.label.startswith("Nonlinear search"))
    assert label.endswith("none stored"), label
    at.session_state["optimize.nlp_panel"] = True  # closed: nothing inside is built
    at.run()
    at.multiselect(key="w:optimize.starts").set_value(["A"])
    at.number_input(key="w:optimize.maxev").set_value(6)
    at.number_input(key="w:optimize.cseeds").set_value(0).run()
    at.button(key="optimize.nlp_start").click().run()
    job = at.session_state["jobs"]["nlp"]
    assert job.wait(300) and job.status == "done", job.error
    at.run()
    at.run()
    assert errors(at) == []
    entry = load_outcomes(out)["searches"]["vibration_db"]  # search.json, as the CLI writes
    assert entry["method"] == "SLSQP" and entry["start"] == "A"
    assert any("Search finished" in s.value for s in at.success)
    bench = next(d.value for d in at.dataframe if "evaluations" in d.value.columns)
    assert list(bench["evaluations"]) == [b["evaluations"] for b in entry["benchmark"]]
    assert any("one start (A) only" in m.value for m in at.markdown)  # no verdict from one
    titles = [json.loads(c.proto.spec)["layout"]["title"]["text"] for c in charts(at)]
    assert any("Convergence of SLSQP" in t for t in titles)
    assert entry["n_simulated"] > 0

    # the same search again: every point is in the run store, nothing is simulated
    at.button(key="optimize.nlp_start").click().run()
    job = at.session_state["jobs"]["nlp"]
    assert job.wait(120) and job.status == "done", job.error
    assert job.result["n_simulated"] == 0 and job.result["n_stored"] > 0

    # Stop takes effect after the running evaluation
    at.selectbox(key="w:optimize.objective").set_value("soft_peak").run()
    at.button(key="optimize.nlp_start").click().run()
    job = at.session_state["jobs"]["nlp"]
    job.cancel()
    assert job.wait(120) and job.status == "stopped", job.status
    at.run()
    at.run()
    assert any("The search was stopped" in i.value for i in at.info)
    assert "soft_peak_db" not in load_outcomes(out)["searches"]
