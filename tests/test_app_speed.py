"""What keeps the app's interactions short (issue 17): fits keyed by a digest of the table
of runs, the study parsed once per text and the files it names, its run status read again
only when the store changed, and parts of a page built only while they are shown."""

from __future__ import annotations

import os

import pytest
from test_app_runner import STUDY
from test_app_support import errors, load_runs, new_app, synthetic_runs


@pytest.fixture
def app_env(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DAMPERLAB_STUDIES", str(tmp_path / "studies"))
    (tmp_path / "studies").mkdir()
    return tmp_path


def test_the_table_digest_follows_the_content():
    from app.services import table_digest

    t = synthetic_runs()
    d = table_digest(t)
    assert len(d) == 32 and table_digest(t.copy()) == d
    changed = t.copy()
    changed.loc[3, "vibration"] += 1e-9
    assert table_digest(changed) != d
    assert table_digest(t.rename(columns={"Fc_0.3": "Fc"})) != d
    assert table_digest(t.astype({"StdOrder": float})) != d  # same numbers, other dtype


def test_a_new_table_of_runs_gets_its_own_digest_and_fits(app_env):
    from app.services import table_digest

    at = new_app().run()
    first = synthetic_runs(seed=0)
    load_runs(at, first)
    at.switch_page("views/analyze.py").run()
    assert errors(at) == []
    assert at.session_state["runs_digest"][1] == table_digest(first)
    r2 = {m.label: m.value for m in at.metric}["R-sq"]
    second = synthetic_runs(seed=5)  # other noise: another fit
    load_runs(at, second)
    at.run()
    assert at.session_state["runs_digest"][1] == table_digest(second) != table_digest(first)
    assert {m.label: m.value for m in at.metric}["R-sq"] != r2


def test_the_study_is_parsed_again_only_when_its_text_or_a_file_it_names_changes(app_env):
    import tomllib

    from app.services import study_of

    params = app_env / "studies" / "base.toml"
    params.write_text("[fluid]\nchi = 2.0e-5\n", encoding="utf-8")
    draft = tomllib.loads(STUDY)
    draft["simulation"]["params"] = "base.toml"
    a = study_of(draft)
    assert study_of(draft) is a  # cached
    assert a.base_params.get("fluid.chi") == pytest.approx(2.0e-5)
    params.write_text("[fluid]\nchi = 3.0e-5\n", encoding="utf-8")
    st_ = params.stat()
    os.utime(params, ns=(st_.st_atime_ns, st_.st_mtime_ns + 10**9))  # a later write
    b = study_of(draft)
    assert b is not a and b.base_params.get("fluid.chi") == pytest.approx(3.0e-5)
    draft["simulation"]["duration"] = 2.0
    assert study_of(draft).simulation.duration == 2.0


def test_the_run_status_is_read_again_once_a_run_is_stored(app_env):
    import tomllib

    from app import runner, services
    from engine.study.evaluation import evaluate
    from engine.study.planning import baseline_run
    from engine.study.store import RunStore

    study = services.study_of(tomllib.loads(STUDY))
    out = runner.out_dir_of(study)
    before = services.store_status(study, out)
    assert services.store_status(study, out) is before  # nothing written: cached
    assert (before.planned, before.stored, before.to_simulate) == (10, 0, 10)
    base = baseline_run(study)
    with RunStore(out) as store:
        store.put(base.key, base.inputs, evaluate(base.task))
    after = services.store_status(study, out)
    assert (after.stored, after.to_simulate) == (1, 9)
    table = services.run_status(study, out)
    assert (table["Status"] == "ok").sum() == 1
    assert after == runner.store_status(study, out)  # the engine's answer, uncached


def test_fit_tokens_tell_live_objects_apart():
    from app.services import fit_token

    class Fit:
        response = "y"

    a, b = Fit(), Fit()
    assert fit_token(a) == fit_token(a) != fit_token(b)
    assert fit_token(a, b) != fit_token(b, a)


def test_closed_panels_are_not_built_and_open_ones_are(app_env):
    at = new_app().run()
    load_runs(at, synthetic_runs())
    at.switch_page("views/analyze.py").run()
    assert errors(at) == []
    assert len(at.get("file_uploader")) == 0  # the data panel is closed: nothing inside built
    assert not any(c.value.startswith("Response Surface Regression") for c in at.code)
    at.session_state["analyze.data_panel"] = True
    at.session_state["analyze.session"] = True
    at.run()
    assert len(at.get("file_uploader")) == 1
    session = next(c.value for c in at.code if c.value.startswith("Response Surface Regression"))
    assert "Analysis of Variance" in session and "Coded Coefficients" in session


def test_a_hold_value_reruns_the_surfaces_fragment_only(app_env):
    """Moving a hold value redraws the view without running the page again: the fits are
    not looked up (a page run would count one lookup per response)."""
    from app import analysis

    at = new_app().run()
    load_runs(at, synthetic_runs())
    at.switch_page("views/surfaces.py").run()
    assert errors(at) == []
    calls = []
    real = analysis.fit_of
    analysis.fit_of = lambda r: calls.append(r) or real(r)
    try:
        at.number_input(key="w:surfaces.holdn.P2").set_value(3.0).run()
        assert at.slider(key="w:surfaces.hold.P2").value == pytest.approx(3.0)
        assert calls == []
        at.run()  # a page run does look them up
        assert sorted(calls) == sorted(at.session_state["runs_meta"]["responses"])
    finally:
        analysis.fit_of = real


def test_fit_tokens_are_forgotten_with_their_fits():
    """The token table does not grow over a long session: an entry goes with its fit."""
    import gc

    from app import services

    class Fit:
        response = "y"

    before = len(services._TOKENS)
    fits = [Fit() for _ in range(50)]
    tokens = {services.fit_token(f) for f in fits}
    assert len(tokens) == 50 and len(services._TOKENS) == before + 50
    del fits
    gc.collect()
    assert len(services._TOKENS) == before
