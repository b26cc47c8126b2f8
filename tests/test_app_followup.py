"""The Optimize page's follow-up designs and path runs (app/followups.py)."""

from __future__ import annotations

import json

import pytest
from test_app_support import charts, errors, new_app
from test_study_followup import STUDY


@pytest.fixture
def app_env(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DAMPERLAB_STUDIES", str(tmp_path / "studies"))
    return tmp_path


class FakeJob:
    """What a work function needs of app.jobs.Job (reports kept, never cancelled)."""

    def __init__(self):
        self.reports = []

    def report(self, progress=None, text=None):
        self.reports.append((progress, text))

    def check_cancelled(self, message):
        return None


def test_the_work_functions_run_the_engine_and_write_the_folder(tmp_path):
    from app.followups import follow_up_work, path_work, stored

    text = STUDY.replace("HOLD", 'hold = "none"')
    out = tmp_path / "out"
    d = follow_up_work(FakeJob(), text, "known.toml", str(tmp_path), str(out),
                       radius=0.5, design="ccd", beyond=False)  # fmt: skip
    assert d["stages"][0]["stage"] == 1 and d["converged"]
    p = path_work(FakeJob(), text, "known.toml", str(tmp_path), str(out), kind="ridge", steps=3)
    assert len(p["points"]) == 4
    found = stored(out)
    assert found["followup"]["stages"] == d["stages"] and set(found["paths"]) == {"ridge"}


def test_the_optimize_page_shows_stored_stages_and_paths(app_env):
    from app.followups import path_frame
    from engine.study.followup import stage_table

    folder = app_env / "out" / "piston_intake_valve"
    folder.mkdir(parents=True)
    stage = {
        "stage": 1, "design": "ccd", "region": {"radius": 1.68}, "n_runs": 15,
        "n_simulated": 15, "n_fitted": 15, "fit": {"R-sq": 97.3, "S": 0.37},
        "optimum": {"settings": {"Q1": 1.35, "Q2": 7.0, "P2": 2.9},
                    "predicted": {"vibration": 4.45}},
        "confirmed": {"vibration": 4.6}, "force_deviation_pct": {"Fc_0.05": -5.29},
        "holds_limits": False, "interior": True, "moved": None, "converged": False,
    }  # fmt: skip
    fu = {"stages": [stage, {**stage, "stage": 2, "moved": 0.06}], "stopped": "converged"}
    (folder / "followup.json").write_text(json.dumps(fu))
    point = {"step": 0, "radius": 0.0, "settings": {"Q1": 1.1, "Q2": 7.0, "P2": 2.5},
             "predicted": {"vibration": 4.98}, "simulated": {"vibration": 4.99},
             "within": {"Fc_0.3": True}}  # fmt: skip
    (folder / "path_steepest.json").write_text(json.dumps({"points": [point], "best": 0}))
    at = new_app().run()
    at.switch_page("views/optimize.py").run()
    assert errors(at) == []
    # the closed panel builds nothing and says what is stored
    assert not any("Holds limits" in d.value.columns for d in at.dataframe)
    label = next(e.label for e in at.expander if e.label.startswith("Follow-up designs"))
    assert label.endswith("stored: follow-up (2 stages, converged), path steepest"), label
    at.session_state["optimize.followup_panel"] = True
    at.run()
    assert errors(at) == []
    frames = [d.value for d in at.dataframe]
    shown = next(f for f in frames if "Stage" in f.columns and "Holds limits" in f.columns)
    assert list(shown["Stage"]) == [1, 2]
    assert shown.equals(stage_table(fu, "vibration"))
    assert any(f.equals(path_frame({"points": [point]}, "vibration")) for f in frames)
    # nothing is run yet: the stages need the study's runs first
    assert at.button(key="optimize.fu_start").disabled
    assert at.button(key="optimize.path_start").disabled


# ----------------------------------------------------------------------------- contours


def _loaded_study(at, out):
    """Hand the stored study of ``out`` to the statistics pages (as the Run page's
    "Load results" does)."""
    from engine.study import RunStore, analyse
    from engine.study.spec import parse_study

    study = parse_study(STUDY.replace("HOLD", 'hold = "none"'), source="known.toml")
    with RunStore(out, readonly=True) as store:
        a = analyse(study, store)
    cube = study.coded_levels()
    at.session_state["runs"] = a.fit_frame().copy()
    at.session_state["runs_meta"] = {
        "factors": [
            {"name": f.name, "low": cube[f.name][0], "high": cube[f.name][1], "unit": f.unit}
            for f in study.factors
        ],
        "responses": ["f", "Fc_0.3"],
        "blocks": None,
        "study": study.name,
        "out_dir": str(out),
    }
    at.session_state["runs_source"] = f"study {study.name}"
    at.session_state["study_result"] = a
    return a


def _stage_traces(at):
    out = {}
    for c in charts(at):
        spec = json.loads(c.proto.spec)
        names = [t.get("name") or "" for t in spec["data"]]
        out[spec["layout"]["title"]["text"]] = [n for n in names if n.startswith("stage ")]
    return out


def test_the_surfaces_page_draws_the_stage_regions_of_the_studys_follow_up(app_env):
    import concurrent.futures as cf

    from app.followups import follow_up_work
    from engine.study.pipeline import run_pipeline
    from engine.study.spec import parse_study

    out = app_env / "out" / "known"
    study = parse_study(STUDY.replace("HOLD", 'hold = "none"'), source="known.toml")
    with cf.ThreadPoolExecutor(2) as ex:
        run_pipeline(study, out, executor=ex)
    # the study without a follow-up: no stage is drawn, and no caption says so
    at = new_app().run()
    _loaded_study(at, out)
    at.switch_page("views/surfaces.py").run()
    assert errors(at) == []
    assert all(not v for v in _stage_traces(at).values()) and _stage_traces(at)
    assert not any("follow-up stages" in c.value for c in at.caption)
    # after the follow-up (followup.json in the folder): every stage's box on the panel
    d = follow_up_work(FakeJob(), STUDY.replace("HOLD", 'hold = "none"'), "known.toml",
                       str(app_env), str(out), radius=0.5, design="ccd", beyond=False)  # fmt: skip
    n = len(d["stages"])
    at = new_app().run()
    _loaded_study(at, out)
    at.switch_page("views/surfaces.py").run()
    assert errors(at) == []
    assert any("follow-up stages" in c.value for c in at.caption)
    (sub,) = [
        c
        for c in charts(at)
        if "sub-surfaces" in json.loads(c.proto.spec)["layout"]["title"]["text"]
    ]
    spec = json.loads(sub.proto.spec)
    boxes = {
        t["name"]: t
        for t in spec["data"]
        if t.get("name", "").startswith("stage ") and t.get("mode") == "lines"
    }
    assert set(boxes) == {f"stage {k}" for k in range(1, n + 1)}
    # stage 2's box: its region's faces uncoded (Q1 x, P2 y; linear factors)
    s2 = d["stages"][1]["region"]
    cod = study.coding()
    lo, hi = cod.uncode(s2["low"]), cod.uncode(s2["high"])
    box = boxes["stage 2"]
    assert min(box["x"]) == pytest.approx(lo[0]) and max(box["x"]) == pytest.approx(hi[0])
    assert min(box["y"]) == pytest.approx(lo[1]) and max(box["y"]) == pytest.approx(hi[1])
    # the overlaid contour too
    at.radio(key="w:surfaces.tab").set_value("Overlaid contour").run()
    assert errors(at) == []
    traced = _stage_traces(at)
    assert any(len(v) >= n for k, v in traced.items() if "Overlaid" in k or "Feasible" in k), traced


def test_the_closed_panels_labels_survive_damaged_files():
    """A label says what is stored, and never fails on a damaged file's content."""
    from app.followups import stored_summary as fu_summary
    from app.searches import stored_summary as nlp_summary

    assert fu_summary(None) == fu_summary({"paths": {}}) == "none stored"
    assert fu_summary({"followup": {"stages": 5, "stopped": "x"}, "paths": {}}) == (
        "stored: follow-up (0 stages, x)"
    )
    assert nlp_summary(None) == nlp_summary({"searches": []}) == "none stored"
    assert nlp_summary({"searches": {"vibration_db": 3}}) == "stored: vibration_db"
    assert nlp_summary({"searches": {"v": {"method": "SLSQP", "start": "A"}}}) == (
        "stored: v (SLSQP from A)"
    )
