"""AppTest of robust studies (issue 16) as a user meets them: the noise factors and the
robust settings on the Study page (the shipped robust study opened and saved, a bad noise
entry typed in), the robust runs counted by kind on the Run page, and the robust optimum
beside the nominal one on the Optimize page; a study without noise shows nothing robust.

The run uses a known function of control and noise factors instead of the simulation
(``simulation.evaluator = "_robust_surface:evaluate"``), so the whole robust study (77
runs) takes seconds.
"""

from __future__ import annotations

import dataclasses
import re
import shutil

import pandas as pd
import pytest
from test_app_support import ROOT, charts, errors, new_app

from engine import formats as F
from engine.study.spec import load_study, parse_study

SHIPPED = ROOT / "studies" / "piston_intake_valve_robust.toml"

TINY = """
name = "robust_app"
[[factors]]
path = "valves.piston_intake.Q1"
name = "Q1"
low = 0.5
high = 2.0
[[factors]]
path = "valves.piston_intake.P2"
name = "P2"
low = 1.5
high = 3.5
[design]
type = "ccd"
alpha = "face"
center = 1
[simulation]
duration = 1.0
scatter_seeds = 0
evaluator = "_robust_surface:evaluate"
[[responses]]
name = "vib"
kind = "metric"
metric = "vibration_db"
[[responses]]
name = "Fc_0.3"
kind = "force"
velocity = 0.3
[goals]
minimize = "vib"
tolerance = 0.10
NOISE
"""

NOISE = """
# the noise factors (a comment the app keeps)
[[noise]]
path = "fluid.chi"
low = 1e-6
high = 1e-4
scale = "log"
[[noise]]
path = "damper.friction_max"
low = 20.0
high = 60.0
distribution = "uniform"
[robust]
array = "crossed"
objective = "mean_sd"
samples = 8
seed_pairs = 3
"""


@pytest.fixture
def app_env(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DAMPERLAB_STUDIES", str(tmp_path / "studies"))
    (tmp_path / "studies").mkdir()
    return tmp_path


def _open(at, name: str):
    at.selectbox(key="study.open_choice").set_value(name).run()
    at.button(key="study.open").click().run()
    assert errors(at) == [], errors(at)
    return at


def _frame(at, column: str):
    return next(d.value for d in at.dataframe if column in d.value.columns)


def _comparable(study) -> dict:
    """A study's content without its file name and text (what the engine parsed)."""
    d = study.to_dict()
    d.pop("source")
    return {**d, "base": study.base_params.flat(), "baseline": study.baseline_params.flat()}


def test_the_shipped_robust_study_shows_its_noise_and_saves_what_the_engine_reads(app_env):
    shutil.copy(SHIPPED, app_env / "studies" / SHIPPED.name)
    at = _open(new_app().run(), SHIPPED.name)
    assert not any("unsaved" in c.value for c in at.caption)  # looking is no edit
    noise = _frame(at, "sd (coded)")  # the noise factors as the engine reads them
    assert list(noise["Parameter"]) == [
        "fluid.chi", "damper.p_gas", "rig.k_topmount", "damper.friction_max"
    ]  # fmt: skip
    assert list(noise["Distribution"]) == ["normal", "normal", "normal", "uniform"]
    assert list(noise["sd (coded)"]) == ["1.000", "1.000", "1.000", "0.5774"]
    assert noise["Centre (0)"].iloc[0] == F.sig(1e-5)  # log scale: the geometric centre
    counts = next(m.value for m in at.markdown if "noise-array runs" in m.value)
    # face-centred CCD on the 2^(7-1) half fraction: 64 + 14 + 1; N = 30 x 3; 5 pairs x 2
    assert "**79 noise-array runs**" in counts and "**90 Monte-Carlo runs**" in counts
    assert "**10 seed-pair runs**" in counts
    array = _frame(at, "friction_max")  # the noise array's table: control then noise
    assert len(array) == 79 and {"Q1", "Q2", "P2", "chi", "p_gas"} <= set(array.columns)
    assert sorted(set(array["p_gas"].round(6))) == [4.0, 5.0, 6.0]  # face-centred: 3 levels
    assert at.selectbox(key="w:study.rb_terms").value == "quadratic"
    assert at.number_input(key="w:study.rb_samples").value == 30
    # save unchanged, then with k = 3: the engine parses what it parsed before (but k)
    assert at.text_input(key="study.save_as").value == SHIPPED.name  # not the last study's
    at.button(key="study.save").click().run()
    assert any(f"Saved {SHIPPED.name} in" in s.value for s in at.success)
    saved = app_env / "studies" / SHIPPED.name
    assert _comparable(load_study(saved)) == _comparable(load_study(SHIPPED))
    at.number_input(key="w:study.rb_k").set_value(3.0).run()
    assert at.session_state["study"]["robust"]["k"] == 3.0
    at.button(key="study.save").click().run()
    text = saved.read_text()
    assert "# ---- noise factors (issue 16)" in text and "normal in log10(chi)" in text
    new, old = load_study(saved), load_study(SHIPPED)
    assert new.robust.k == 3.0 and old.robust.k == 2.0
    assert _comparable(dataclasses.replace(new, robust=old.robust)) == _comparable(old)


def _add_noise_row(at, row: dict) -> None:
    key = f"editor.noise.{at.session_state['editor_version']}"
    at.session_state[key] = {"edited_rows": {}, "added_rows": [row], "deleted_rows": []}
    at.run()


@pytest.mark.parametrize(
    "row, fragment",
    [
        ({"path": "fluid.chi", "low": 1e-6, "high": 1e-4, "scale": "log", "sd": -1.0},
         "noise[0].sd (row 1, fluid.chi): must be > 0"),
        ({"path": "valves.piston_intake.Q1", "low": 0.5, "high": 1.5},
         "is a control factor; it cannot also be noise"),
        ({"path": "damper.p_gas", "low": 6.0, "high": 4.0}, "noise[0]"),
    ],
)  # fmt: skip
def test_a_bad_noise_entry_typed_in_is_one_message_naming_the_field(app_env, row, fragment):
    at = new_app().run()
    assert any("No noise factors" in c.value for c in at.caption)
    _add_noise_row(at, row)
    assert not at.exception
    msgs = errors(at)
    noise_msgs = [m for m in msgs if "refuses this noise entry" in m]
    assert len(noise_msgs) == 1 and fragment in noise_msgs[0], msgs
    assert "Traceback" not in noise_msgs[0]
    # the same refusal as the engine's on the file the app would write
    from app.studyfile import to_toml
    from engine.errors import StudyError

    with pytest.raises(StudyError) as exc:
        parse_study(to_toml(at.session_state["study"]), source="this study")
    shown = noise_msgs[0].removeprefix("The study runner refuses this noise entry: ")
    assert re.sub(r" \(row \d+[^)]*\)", "", shown) == str(exc.value)


def test_a_noise_row_added_in_the_app_makes_the_study_robust(app_env):
    at = new_app().run()
    _add_noise_row(at, {"path": "fluid.chi", "low": 1e-6, "high": 1e-4, "scale": "log"})
    assert errors(at) == []
    assert at.session_state["study"]["noise"] == [
        {"path": "fluid.chi", "low": 1e-6, "high": 1e-4, "scale": "log"}
    ]
    counts = next(m.value for m in at.markdown if "noise-array runs" in m.value)
    # the paper's 3 factors + chi in the default combined face-centred CCD: 16 + 8 + 1
    assert "**25 noise-array runs**" in counts and "**90 Monte-Carlo runs**" in counts
    assert any("The study is valid" in s.value for s in at.success)


@pytest.fixture(scope="module")
def robust_run(tmp_path_factory):
    """The app after the tiny robust study ran in it (Study -> Run -> Optimize)."""
    folder = tmp_path_factory.mktemp("robust_app")
    mp = pytest.MonkeyPatch()
    mp.chdir(folder)
    mp.setenv("DAMPERLAB_STUDIES", str(folder / "studies"))
    (folder / "studies").mkdir()
    (folder / "studies" / "robust_app.toml").write_text(TINY.replace("NOISE", NOISE))
    at = _open(new_app().run(), "robust_app.toml")
    at.switch_page("views/run.py").run()
    before = {x.label: x.value for x in at.metric}
    kinds = next(c.value for c in at.caption if c.value.startswith("By kind"))
    at.button(key="run.start").click().run()
    job = at.session_state["jobs"]["study"]
    assert job.wait(300), "the robust study did not finish"
    assert job.status == "done", job.error
    finished = []
    for _ in range(2):  # the job's end is loaded, then its message flashed once
        at.run()
        finished += [s.value for s in at.success if s.value.startswith("The study finished")]
    assert errors(at) == []
    yield at, folder, before, kinds, finished
    mp.undo()


def test_the_run_page_counts_the_robust_runs_by_kind(robust_run):
    at, _, before, kinds, finished = robust_run
    # the robust runs are planned runs, not "confirmation runs" of the finished message
    assert len(finished) == 1 and "76 planned run(s) and 1 confirmation run(s)" in finished[0]
    # baseline + 9 design + 9 x 4 crossed array + 2 x 3 seed pairs + 3 x 8 Monte Carlo
    assert before["Planned runs"] == "76" and before["To simulate"] == "76"
    assert "noise array 36 / 0 / 36" in kinds and "Monte Carlo 24 / 0 / 24" in kinds
    assert "seed pair 6 / 0 / 6" in kinds
    m = {x.label: x.value for x in at.metric}
    assert (m["Planned runs"], m["Stored, still apply"], m["To simulate"]) == ("76", "76", "0")
    table = at.dataframe[-1].value
    counts = table["Kind"].value_counts().to_dict()
    assert counts == {
        "baseline": 1, "design": 9, "noise array": 36, "seed pair": 6, "Monte Carlo": 24,
        "confirmation": 1,
    }  # fmt: skip
    assert set(table["Status"]) == {"ok"} and (table["Key"] != "").all()
    mc = table[table["Kind"] == "Monte Carlo"]["Run"]
    assert {r.rsplit(" ", 1)[0] for r in mc} == {"baseline", "nominal", "robust"}


def test_the_optimize_page_shows_the_robust_optimum_beside_the_nominal_one(robust_run):
    from engine.study.robust_analysis import analyse_robust
    from engine.study.store import RunStore

    at, folder, *_ = robust_run
    at.switch_page("views/optimize.py").run()
    assert errors(at) == []
    assert any("Robust optimum beside the nominal one" in s.value for s in at.subheader)
    res = at.session_state["study_result"]
    with RunStore(folder / "out" / "robust_app", readonly=True) as store:
        engine = analyse_robust(res.study, store, nominal_settings=res.optimum.settings)
    assert engine.to_dict() == res.robust.to_dict()  # the page's numbers are the engine's
    nom, rob = engine.nominal, engine.robust
    assert nom.settings != rob.settings  # low Q1 nominally, high Q1 across the noise
    assert nom.settings["Q1"] < rob.settings["Q1"]
    assert rob.predicted.level_sd_db < nom.predicted.level_sd_db
    lines = [m.value for m in at.markdown if m.value.startswith("Gain over the baseline")]
    assert lines == [
        f"Gain over the baseline: **{F.sig(p.mc.mean_db, 3)} ± {F.sig(p.mc.sd_db, 3)} dB**, "
        f"P(gain > 1.5 dB) = **{F.fixed(p.mc.p_above, 3)}** over 8 noise samples (Monte "
        f"Carlo); predicted {F.sig(p.predicted.mean_db, 3)} ± {F.sig(p.predicted.sd_db, 3)} "
        f"dB, P = {F.fixed(p.predicted.p_above, 3)} (propagation of error)."
        for p in (nom, rob)
    ]
    gains = [d.value for d in at.dataframe if "Gain over the baseline" in d.value.columns]
    assert len(gains) == 2
    for p, g in zip((nom, rob), gains, strict=True):
        row = dict(zip(g["Gain over the baseline"], g["Monte Carlo"], strict=True))
        assert row["Gain mean [dB] (± its SE)"].startswith(F.sig(p.mc.mean_db, 3))
        assert row["P(gain > 1.5 dB)"].endswith(f"(n = {p.mc.n_ok})") and p.mc.n_ok == 8
        pred = dict(zip(g["Gain over the baseline"], g["Predicted"], strict=True))
        assert pred["Gain sd [dB]"] == F.sig(p.predicted.sd_db, 3)
    forces = [d.value for d in at.dataframe if "Predicted P(within)" in d.value.columns]
    assert list(forces[0]["Response"]) == ["Fc_0.3", "every held force"]
    titles = [c.proto.spec for c in charts(at)]
    assert any("Gain over the baseline under the noise" in t for t in titles)
    assert any("Predicted gain over the noise" in t for t in titles)


def test_a_study_without_noise_shows_nothing_robust(app_env):
    (app_env / "studies" / "plain.toml").write_text(TINY.replace("NOISE", ""))
    at = _open(new_app().run(), "plain.toml")
    assert any("No noise factors" in c.value for c in at.caption)
    assert not any("noise-array runs" in m.value for m in at.markdown)
    at.switch_page("views/run.py").run()
    assert not any(c.value.startswith("By kind") and "noise" in c.value for c in at.caption)
    at.button(key="run.start").click().run()
    job = at.session_state["jobs"]["study"]
    assert job.wait(120) and job.status == "done", job.error
    at.run()
    at.run()
    at.switch_page("views/optimize.py").run()
    assert errors(at) == []
    assert any("The study's constrained optimum" in m.value for m in at.markdown)
    assert not any("Robust optimum" in s.value for s in at.subheader)
    assert at.session_state["study_result"].robust is None
    assert not any("noise" in str(t).lower() for t in (c.proto.spec for c in charts(at)))


def test_noise_rows_give_back_the_entries_and_blank_cells_their_defaults():
    import tomllib

    from app import draft as drafts

    shipped = tomllib.loads(SHIPPED.read_text())
    rows = drafts.noise_rows(shipped)
    assert [r["scale"] for r in rows] == ["log", None, "log", None]  # None: not in the file
    assert drafts.noise_from_rows(rows, shipped["noise"]) == shipped["noise"]
    # the editor shows default names; they stay out of the file as before
    named = [{**r, "name": drafts.short_name(r["path"])} for r in rows]
    assert drafts.noise_from_rows(named, shipped["noise"]) == shipped["noise"]
    # a blank cell drops its key, an empty row is dropped, a typed name is kept
    old = [{"path": "damper.p_gas", "low": 4.0, "high": 6.0, "sd": 0.5, "unit": "bar"}]
    edited = [
        {"path": "damper.p_gas", "low": 4.0, "high": 6.0, "sd": float("nan"), "name": "pg"},
        dict.fromkeys(drafts.NOISE_COLUMNS),
    ]
    assert drafts.noise_from_rows(edited, old) == [
        {"path": "damper.p_gas", "low": 4.0, "high": 6.0, "unit": "bar", "name": "pg"}
    ]
    # a row keeps the other keys of the entry it was shown from, not of its position
    two = [{"path": "fluid.chi", "low": 1e-6, "high": 1e-4}, *old]
    kept = drafts.noise_from_rows([drafts.noise_rows({"noise": two})[1]], two, index=[1])
    assert kept == old


def test_a_refusal_names_the_editor_row_of_the_noise_entry():
    from app import draft as drafts

    d = {"noise": [{"path": "fluid.chi"}, {"path": "damper.p_gas"}]}
    msg = "s.toml: noise[1].sd: must be > 0, got -1"
    assert drafts.noise_field_rows(msg, d) == (
        "s.toml: noise[1].sd (row 2, damper.p_gas): must be > 0, got -1"
    )
    assert drafts.is_robust_refusal(msg) and not drafts.is_robust_refusal("s.toml: design.x")


def test_a_calibration_noise_factor_is_shown_read_only_and_kept_on_save(app_env):
    import json
    import math

    cal = {
        "estimates": {"fluid.chi": {"value": 2e-5}},
        "covariance": {"parameters": ["fluid.chi"], "matrix_scaled": [[0.04]],
                       "scale": {"fluid.chi": "log"}},
    }  # fmt: skip
    (app_env / "studies" / "cal.json").write_text(json.dumps(cal))
    noise = '[[noise]]\npath = "fluid.chi"\nlow = 1e-6\nhigh = 1e-4\nscale = "log"\n'
    noise += 'from = "cal.json"\n[[noise]]\npath = "damper.friction_max"\nlow = 20.0\n'
    noise += 'high = 60.0\ndistribution = "uniform"\n[robust]\narray = "crossed"\nsamples = 4\n'
    (app_env / "studies" / "cal.toml").write_text(TINY.replace("NOISE", noise))
    at = _open(new_app().run(), "cal.toml")
    assert at.session_state["study"]["noise"][0]["from"] == "cal.json"
    shown = _frame(at, "sd (coded)")
    h = math.log(100) / 2  # the calibration's sd 0.2 on ln(chi), coded by ln(high/centre)
    assert list(shown["sd (coded)"]) == [F.sig(0.2 / h), F.sig(1 / math.sqrt(3))]
    assert shown["From"].iloc[0].endswith("cal.json")
    # the editor's from column cannot be typed into, and a save keeps it
    editor = next(d for d in at.dataframe if "distribution" in d.value.columns)
    assert editor.value["from"].iloc[0] == "cal.json" and pd.isna(editor.value["sd"].iloc[0])
    assert json.loads(editor.proto.columns)["from"]["disabled"] is True
    at.button(key="study.save").click().run()
    assert 'from = "cal.json"' in (app_env / "studies" / "cal.toml").read_text()


def test_noise_rows_round_trip_any_entries():
    from hypothesis import given
    from hypothesis import strategies as hs

    from app import draft as drafts

    text = hs.text("abcdefgh._", min_size=1, max_size=12).filter(lambda t: t.strip() == t)
    num = hs.floats(-1e6, 1e6, allow_nan=False)
    entry = hs.fixed_dictionaries(
        {"path": text},
        optional={
            "name": text, "low": num, "high": num, "sd": num,
            "scale": hs.sampled_from(drafts.SCALES),
            "distribution": hs.sampled_from(drafts.NOISE_DISTRIBUTIONS),
            "from": text, "unit": text,
        },
    )  # fmt: skip

    @given(hs.lists(entry, max_size=5))
    def check(entries):
        rows = drafts.noise_rows({"noise": entries})
        assert drafts.noise_from_rows(rows, entries) == entries
        # with the editor's default names filled in, the file still has none
        shown = [{**r, "name": r["name"] or drafts.short_name(r["path"])} for r in rows]
        assert drafts.noise_from_rows(shown, entries) == entries

    check()


def test_a_bad_robust_setting_is_one_message_naming_the_field(app_env):
    (app_env / "studies" / "r.toml").write_text(TINY.replace("NOISE", NOISE))
    at = _open(new_app().run(), "r.toml")
    at.number_input(key="w:study.rb_fp").set_value(0.3).run()
    msgs = [m for m in errors(at) if "refuses this robust setting" in m]
    assert len(msgs) == 1 and "robust.force_probability" in msgs[0], errors(at)
    assert not at.exception
    at.number_input(key="w:study.rb_fp").set_value(0.95).run()
    assert errors(at) == [] and at.session_state["study"]["robust"]["force_probability"] == 0.95
