"""AppTest of the Compare page and tests of ``damperlab app``'s command line."""

from __future__ import annotations

import argparse
import json

import pytest
from test_app_support import charts, errors, new_app

from engine.errors import InputError


@pytest.fixture
def app_env(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DAMPERLAB_STUDIES", str(tmp_path / "studies"))
    return tmp_path


def _settings_key(at) -> str:
    return f"editor.compare.{at.session_state['editor_version']}"


def test_compare_original_and_a_changed_valve(app_env):
    at = new_app().run()
    at.switch_page("views/compare.py").run()
    assert errors(at) == []
    at.session_state[_settings_key(at)] = {
        "edited_rows": {0: {"optimized": 0.3}},
        "added_rows": [],
        "deleted_rows": [],
    }
    at.run()
    at.number_input(key="w:compare.dur").set_value(1.0)
    at.number_input(key="w:compare.nseeds").set_value(2)
    at.button(key="compare.run").click().run()
    job = at.session_state["jobs"]["compare"]
    assert job.wait(180) and job.status == "done", job.error
    at.run()
    at.run()
    assert errors(at) == []
    cmp = job.result  # the engine.compare.Comparison shown on the page
    m = {x.label: x.value for x in at.metric}
    assert m["Band level change 100–250 Hz"] == f"{cmp.delta_db:+.2f} dB"
    assert m["Largest damping-force change"] == f"{cmp.force_change_pct:.1f} %"
    assert cmp.force_change_pct > 0  # Q1 changed: the compression force moved
    headline = [s.value for s in at.success] + [w.value for w in at.warning]
    assert any(h == cmp.headline for h in headline)
    types = [[t["type"] for t in json.loads(c.proto.spec)["data"]] for c in charts(at)]
    assert len(types) == 2
    bands = next(d.value for d in at.dataframe if "band [Hz]" in d.value.columns)
    assert list(bands["band [Hz]"])[1] == "100–250"


def test_compare_refuses_an_invalid_valve_by_name(app_env):
    at = new_app().run()
    at.switch_page("views/compare.py").run()
    at.session_state[_settings_key(at)] = {
        "edited_rows": {0: {"optimized": 9.0}},
        "added_rows": [],
        "deleted_rows": [],
    }
    at.run()  # Q1 = 9 l/min >= Q2 = 7 l/min
    assert any("optimized setting" in e and "Q1" in e for e in errors(at)), errors(at)
    assert not at.exception


def test_compare_band_format_is_checked(app_env):
    at = new_app().run()
    at.switch_page("views/compare.py").run()
    at.text_input(key="w:compare.band").set_value("250-100").run()
    assert any("Band: write it as LOW-HIGH" in e for e in errors(at))


# ------------------------------------------------------------------ damperlab app
def _args(**kw) -> argparse.Namespace:
    base = dict(study=None, port=8501, address="127.0.0.1", studies="studies", print_command=False)
    base.update(kw)
    return argparse.Namespace(**base)


def test_app_command_is_safe_by_default(tmp_path, monkeypatch):
    from engine.cli.app import build_command

    monkeypatch.chdir(tmp_path)
    cmd, env = build_command(_args())
    joined = " ".join(cmd)
    assert cmd[1:4] == ["-m", "streamlit", "run"] and cmd[4].endswith("main.py")
    assert "--server.address 127.0.0.1" in joined
    assert "--server.headless true" in joined
    assert "--browser.gatherUsageStats false" in joined
    assert "--client.showErrorDetails none" in joined
    assert "--server.maxUploadSize 5" in joined
    # no forced full garbage collection after every script run (0.15-0.2 s of CPU each)
    assert "--runner.postScriptGC false" in joined
    # no local studies folder: the packaged paper study opens
    assert cmd[-1].endswith("piston_intake_valve.toml") and cmd[-2] == "--"
    assert env["DAMPERLAB_STUDIES"] == str((tmp_path / "studies").resolve())


def test_app_command_options_and_errors(tmp_path, monkeypatch):
    from engine.cli.app import build_command

    monkeypatch.chdir(tmp_path)
    study = tmp_path / "mine.toml"
    study.write_text('name = "x"\n')
    cmd, _ = build_command(_args(study=str(study), port=9999, address="0.0.0.0"))
    assert cmd[-1] == str(study.resolve())
    assert "--server.port 9999" in " ".join(cmd) and "--server.address 0.0.0.0" in " ".join(cmd)
    with pytest.raises(InputError, match="--port"):
        build_command(_args(port=70000))
    with pytest.raises(InputError, match="--address"):
        build_command(_args(address="example.com; rm"))
    with pytest.raises(InputError, match="not found"):
        build_command(_args(study=str(tmp_path / "missing.toml")))


def test_app_cli_prints_its_command(capsys, tmp_path, monkeypatch):
    from engine.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["app", "--print-command", "--port", "8600"]) == 0
    out = capsys.readouterr().out
    assert "streamlit run" in out and "--server.port 8600" in out
    assert main(["app", "--port", "0"]) == 2


def test_the_repositorys_streamlit_config_says_what_damperlab_app_passes():
    """`streamlit run app/main.py` from the repository's root (.streamlit/config.toml)
    starts the server with the options of `damperlab app` (SERVER_OPTIONS)."""
    import tomllib
    from pathlib import Path

    from engine.cli.app import SERVER_OPTIONS

    path = Path(__file__).resolve().parents[1] / ".streamlit" / "config.toml"
    config = tomllib.loads(path.read_text(encoding="utf-8"))
    flat = {f"{section}.{k}": v for section, opts in config.items() for k, v in opts.items()}
    as_text = {k: str(v).lower() if isinstance(v, bool) else str(v) for k, v in flat.items()}
    assert as_text == SERVER_OPTIONS
