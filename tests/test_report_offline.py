"""The shipped study's report (its structure: 3 factors, 8 responses; 1 s runs to keep the
test short): under 4 MB, and every figure drawn by headless Chromium with no network.
Plus the display decimation of long traces (hypothesis) and the arrays a fragment shares
between traces (written once, drawn by each)."""

from __future__ import annotations

import itertools
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.figures.export import DISPLAY_POINTS, decimate_minmax, display_trace
from engine.report import write_study_outputs
from engine.study.pipeline import run_pipeline
from engine.study.spec import default_study_path, parse_study

CHROMIUM = shutil.which("chromium") or (
    "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None
)
LIMIT_BYTES = 4_000_000


@pytest.fixture(scope="module")
def shipped_report(tmp_path_factory):
    text = default_study_path().read_text(encoding="utf-8")
    text, n = re.subn(r"(?m)^duration = 10\.0", "duration = 1.0", text)
    assert n == 1
    out = tmp_path_factory.mktemp("shipped")
    outcome = run_pipeline(parse_study(text, source="shipped_1s.toml"), out, workers=2)
    write_study_outputs(outcome, report=True)
    return out / "report.html"


@pytest.mark.slow
def test_shipped_report_is_under_4_mb(shipped_report):
    html = shipped_report.read_text(encoding="utf-8")
    assert shipped_report.stat().st_size < LIMIT_BYTES
    assert html.count('class="plotly-graph-div"') >= 25  # the same figures as before
    assert html.count("var b64 = ") == 1  # plotly.js inlined once, compressed


@pytest.mark.slow
@pytest.mark.browser
@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium")
def test_shipped_report_draws_every_figure_offline(shipped_report):
    html = shipped_report.read_text(encoding="utf-8")
    ids = re.findall(r'<div id="([0-9a-f-]+)" class="plotly-graph-div"', html)
    assert len(ids) >= 25
    p = subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            "--proxy-server=127.0.0.1:9",  # any request would fail: offline
            "--virtual-time-budget=30000",
            "--dump-dom",
            shipped_report.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    dom = p.stdout
    # each graph div holds plotly's SVG once drawn (the DOM is dumped after the scripts ran)
    starts = [dom.find(f'id="{i}"') for i in ids]
    assert all(s >= 0 for s in starts)
    bounds = [*sorted(starts), len(dom)]
    for a, b in itertools.pairwise(bounds):
        assert 'class="main-svg"' in dom[a:b]


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(DISPLAY_POINTS + 1, 30_000),
    seed=st.integers(0, 2**31 - 1),
    spikes=st.integers(0, 5),
)
def test_decimation_keeps_every_extreme_and_the_ends(n, seed, spikes):
    rng = np.random.default_rng(seed)
    y = np.cumsum(rng.normal(size=n))
    for i in rng.integers(0, n, spikes):
        y[i] += rng.choice([-1, 1]) * 50.0
    keep = decimate_minmax(y)
    assert keep[0] == 0 and keep[-1] == n - 1
    assert np.all(np.diff(keep) > 0) and len(keep) <= DISPLAY_POINTS + 2
    assert y[keep].max() == y.max() and y[keep].min() == y.min()
    # every run of n / (DISPLAY_POINTS / 2) samples keeps its own extremes
    edges = np.linspace(0, n, DISPLAY_POINTS // 2 + 1).astype(int)
    j = rng.integers(0, len(edges) - 1)
    seg = y[edges[j] : edges[j + 1]]
    kept = y[keep[(keep >= edges[j]) & (keep < edges[j + 1])]]
    assert kept.max() == seg.max() and kept.min() == seg.min()


def test_display_trace_leaves_short_and_marker_traces_and_keeps_precision_it_needs():
    x = np.linspace(0, 10, 5000)
    y = np.sin(x)
    line = display_trace({"type": "scatter", "mode": "lines", "x": x, "y": y})
    assert len(line["y"]) <= DISPLAY_POINTS + 2 and line["y"].dtype == np.float32
    pts = display_trace({"type": "scatter", "mode": "markers", "x": x, "y": y})
    assert len(pts["y"]) == 5000
    # nearly constant values (a range far below float32's resolution) stay float64
    flat = 791.554 + 1e-10 * np.arange(10.0)
    kept = display_trace({"type": "scatter", "mode": "markers", "x": x[:10], "y": flat})
    assert kept["y"].dtype == np.float64


def _two_limit_lines(tmp_path):
    import plotly.graph_objects as go

    from engine.figures import figures_to_html

    xs = np.linspace(0.0, 1.0, 40)
    z = np.add.outer(xs, xs)
    lines = [
        go.Contour(
            x=xs,
            y=xs,
            z=z,
            autocontour=False,
            contours=dict(start=v, end=v, size=1.0, coloring="none"),
            showscale=False,
        )
        for v in (0.5, 1.5)
    ]
    page = tmp_path / "shared.html"
    html = "<html><body>" + figures_to_html([("two lines", go.Figure(lines))]) + "</body></html>"
    page.write_text(html, encoding="utf-8")
    return page, html


def test_an_array_written_twice_is_written_once(tmp_path):
    _, html = _two_limit_lines(tmp_path)
    assert html.count('{"damperlabArray":') == 2  # both traces refer to it
    assert len(re.findall(r"window\.damperlabArrays\['[0-9a-f]{12}'\] = ", html)) == 1


@pytest.mark.browser
@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium")
def test_a_shared_array_is_drawn_by_every_trace_that_refers_to_it(tmp_path):
    page, _ = _two_limit_lines(tmp_path)
    p = subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--proxy-server=127.0.0.1:9",
            "--virtual-time-budget=20000",
            "--dump-dom",
            page.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    # each limit line drawn from the one shared grid (none without it)
    drawn = re.findall(r'class="contourlevel"><path class="openline" d="M', p.stdout)
    assert len(drawn) == 2
