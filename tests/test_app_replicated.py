"""AppTest of a REPLICATED study, set up as a user does it: Study -> Replicates 2, Seeds
"replicates" -> Run -> Analyze, Surfaces, Optimize, Report.

Each replicate has its own seed and is a block of the fit (the engine's
``engine.study.analysis.blocks_column``: ``Replicate``), so every design point is run twice
and the ANOVA splits the error into Lack-of-Fit and Pure Error (issue 17: the app used to
fit on the one-level ``Blocks`` column and failed on every response).
"""

from __future__ import annotations

import json

import pytest
from test_app_support import charts, errors, new_app

#: 15 CCD points x 2 replicates + the baseline
PLANNED = 31


@pytest.fixture(scope="module")
def replicated(tmp_path_factory):
    """The app after a 1 s replicated study ran in it (shared by the tests below)."""
    folder = tmp_path_factory.mktemp("replicated")
    mp = pytest.MonkeyPatch()
    mp.chdir(folder)
    mp.setenv("DAMPERLAB_STUDIES", str(folder / "studies"))
    at = new_app().run()
    at.number_input(key="w:study.replicates").set_value(2).run()
    at.selectbox(key="w:study.seeds").set_value("replicates").run()
    at.number_input(key="w:study.dur").set_value(1.0).run()
    at.number_input(key="w:study.scatter").set_value(0).run()
    assert errors(at) == []
    at.switch_page("views/run.py").run()
    m = {x.label: x.value for x in at.metric}
    assert m["Planned runs"] == str(PLANNED), m
    at.button(key="run.start").click().run()
    job = at.session_state["jobs"]["study"]
    assert job.wait(480), "the replicated study did not finish"
    assert job.status == "done", job.error
    at.run()
    at.run()
    assert errors(at) == []
    yield at, folder
    mp.undo()


def _frame(at, column: str):
    return next(d.value for d in at.dataframe if column in d.value.columns)


def test_replicated_study_fits_on_its_replicates_with_lack_of_fit_and_pure_error(replicated):
    at, _ = replicated
    meta = at.session_state["runs_meta"]
    assert meta["blocks"] == "Replicate"
    assert len(at.session_state["runs"]) == 30
    at.switch_page("views/analyze.py").run()
    fitted = 0
    for response in meta["responses"]:
        at.selectbox(key="w:analyze.response").set_value(response).run()
        errs = errors(at)
        if errs:  # only a response constant over the design may be left out (Fr_0.3)
            assert all("does not change over the design" in e for e in errs), errs
            continue
        fitted += 1
        anova = _frame(at, "Source")
        sources = [s.strip("\u2003 ") for s in anova["Source"]]
        assert "Lack-of-Fit" in sources and "Pure Error" in sources, sources
        assert "Blocks" in sources
        df = dict(zip(sources, anova["DF"].astype(int), strict=True))
        # 30 runs: Total 29, Blocks 1, model 9 terms; 15 distinct points: PE 30 - 15 - 1 = 14
        assert (df["Total"], df["Blocks"], df["Pure Error"]) == (29, 1, 14)
        assert df["Lack-of-Fit"] + df["Pure Error"] == df["Error"]
    assert fitted >= 6


def test_replicated_study_draws_surfaces_and_optimizes(replicated):
    at, _ = replicated
    at.switch_page("views/surfaces.py").run()
    assert errors(at) == []
    kinds = [json.loads(c.proto.spec)["data"][0]["type"] for c in charts(at)]
    assert "contour" in kinds
    at.switch_page("views/optimize.py").run()
    assert errors(at) == []
    assert any("The study's constrained optimum" in m.value for m in at.markdown)
    goal = next(c.value for c in at.caption if c.value.startswith("Goal: minimize"))
    assert "within ±5 % of the baseline" in goal  # the limits it uses, beside the optimizer's
    at.button(key="optimize.run").click().run()
    assert errors(at) == []
    d = {m.label: m.value for m in at.metric}["Composite desirability D"]
    assert 0 <= float(d) <= 1


def test_replicated_study_report_has_lack_of_fit_and_pure_error(replicated):
    at, folder = replicated
    report = folder / "out" / "piston_intake_valve" / "report.html"
    report.unlink()  # the run wrote one: the Report page writes it again
    at.switch_page("views/report.py").run()
    at.button(key="report.write").click().run()
    job = at.session_state["jobs"]["report"]
    assert job.wait(300) and job.status == "done", job.error
    at.run()  # the page sees the job done, says so (once) and shows the downloads
    assert errors(at) == []
    done = [s.value for s in at.success if s.value.startswith("The report was written in")]
    assert len(done) == 1 and f"{report} (" in done[0] and " MB; analysis " in done[0], done
    assert "Download the HTML report" in [b.label for b in at.get("download_button")]
    page = report.read_text(encoding="utf-8")
    assert page.count("Lack-of-Fit") >= 6 and page.count("Pure Error") >= 6
