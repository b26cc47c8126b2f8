"""Every plotly figure of the app is drawn one way (app/charts.py): in its own template,
the look the HTML report shows, not repainted by Streamlit's theme."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from test_app_support import charts, errors, load_runs, new_app, synthetic_runs

APP = Path(__file__).resolve().parents[1] / "app"


@pytest.fixture
def app_env(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DAMPERLAB_STUDIES", str(tmp_path / "studies"))
    return tmp_path


def test_no_page_calls_plotly_chart_but_the_one_helper():
    calls = {
        str(p.relative_to(APP))
        for p in APP.rglob("*.py")
        if re.search(r"\.plotly_chart\(", p.read_text(encoding="utf-8"))  # st. or a column's
    }
    assert calls == {"charts.py"}


def test_the_statistics_pages_draw_their_figures_without_streamlits_theme(app_env):
    at = new_app().run()
    load_runs(at, synthetic_runs())
    for page in ("views/analyze.py", "views/surfaces.py", "views/optimize.py"):
        at.switch_page(page).run()
        assert errors(at) == []
        drawn = charts(at)
        assert drawn, page
        for chart in drawn:
            assert chart.proto.theme == "", page  # theme=None: the figure's own template
            assert json.loads(chart.proto.config)["displaylogo"] is False
            layout = json.loads(chart.proto.spec)["layout"]
            assert layout["template"]["layout"]["plot_bgcolor"] == "white"  # damperlab's
    # the contour and 3D surface side by side (drawn into columns, not st itself)
    at.switch_page("views/surfaces.py").run()
    at.radio(key="w:surfaces.tab").set_value("Contour + 3D surface").run()
    assert errors(at) == []
    drawn = charts(at)
    assert len(drawn) == 2 and all(c.proto.theme == "" for c in drawn)
