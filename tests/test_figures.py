"""Tests of engine.figures: each figure's structure and the numbers it draws.

Reference values are computed by hand in the tests (linear predict functions, the
Derringer–Suich formulas) or by scipy (``scipy.stats.probplot``).
"""

from __future__ import annotations

import base64
import gzip
import re
from pathlib import Path

import numpy as np
import pandas as pd
import plotly.graph_objects as go
import plotly.offline
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from engine import figures as F
from engine.errors import InputError

FAC = [
    dict(name="Q1", low=0.1, high=2.0, unit="l/min"),
    dict(name="Q2", low=3.0, high=10.0, unit="l/min"),
    dict(name="P2", low=4.0, high=12.0, unit="bar"),
]


def linear(df: pd.DataFrame) -> np.ndarray:
    return (2.0 * df["Q1"] + 3.0 * df["P2"] + df["Q2"]).to_numpy()


def quad(df: pd.DataFrame) -> np.ndarray:
    return (40 - 2 * df["Q1"] + 0.5 * df["Q2"] + 0.1 * df["P2"] ** 2 + df["Q1"] ** 2).to_numpy()


def contours(fig: go.Figure) -> list:
    return [t for t in fig.data if isinstance(t, go.Contour)]


# --------------------------------------------------------------------------- Pareto
def test_pareto_sorted_reference_line_and_highlight():
    terms = ["Q1", "Q2", "P2", "Q1*Q1", "Q1*Q2"]
    t = [5.1, 0.4, 7.7, -2.1, 3.0]  # sign must not matter
    fig = F.pareto_chart(terms, t, 2.365, response="Vib")
    bar = fig.data[0]
    # largest at the top: plotly draws the last category on top, so x ascends
    assert list(bar.x) == sorted(np.abs(t))
    assert list(bar.y) == ["B", "AA", "AB", "A", "C"]
    shape = fig.layout.shapes[0]
    assert shape.x0 == shape.x1 == pytest.approx(2.365)
    assert any(a.text == "2.365" for a in fig.layout.annotations)
    colors = list(bar.marker.color)
    assert colors.count(colors[-1]) == 3 and colors[0] != colors[-1]  # 3 beyond the line


def test_pareto_names_and_letters():
    fig = F.pareto_chart(["Time", "Temp", "Time*Temp"], [1, 3, 2], 2.0, letters=False)
    assert list(fig.data[0].y) == ["Time", "Time*Temp", "Temp"]
    names = [f"F{k}" for k in range(9)]
    labels, letter_of = F.term_letters([*names, "F0*F8", "Blocks"])
    assert letter_of["F8"] == "J"  # MiniTab skips I
    assert labels[-2:] == ["AJ", "Blocks"]
    with pytest.raises(InputError, match="abs_t"):
        F.pareto_chart(["A", "B"], [1.0], 2.0)
    with pytest.raises(InputError, match="t_crit"):
        F.pareto_chart(["A"], [1.0], -1.0)


# --------------------------------------------------------------------------- residuals
def test_four_in_one_uses_probplot():
    rng = np.random.default_rng(3)
    r, fits = rng.standard_normal(17), rng.uniform(30, 40, 17)
    order = rng.permutation(17) + 1
    fig = F.four_in_one(r, fits, order=order)
    assert len(fig.data) == 5
    assert {fig.layout[f"xaxis{k}"].anchor for k in ("", 2, 3, 4)} == {"y", "y2", "y3", "y4"}
    (osm, osr), (slope, intercept, _) = stats.probplot(r, dist="norm")
    np.testing.assert_allclose(fig.data[0].x, osr)
    np.testing.assert_allclose(fig.data[0].y, osm)
    line = fig.data[1]
    np.testing.assert_allclose(line.x, slope * np.asarray(line.y) + intercept)
    np.testing.assert_allclose(fig.data[2].x, fits)
    assert fig.data[3].type == "histogram" and len(fig.data[3].x) == 17
    srt = np.argsort(order)
    np.testing.assert_allclose(fig.data[4].x, order[srt])
    np.testing.assert_allclose(fig.data[4].y, r[srt])
    with pytest.raises(InputError, match="kind"):
        F.four_in_one(r, fits, kind="Studentized")


# --------------------------------------------------------------------------- surfaces
def test_contour_plot_z_is_predict_on_grid():
    fig = F.contour_plot(linear, FAC[0], FAC[2], {"Q2": 5.0}, n_grid=11, response="y")
    c = fig.data[0]
    xs, ys, z = np.asarray(c.x), np.asarray(c.y), np.asarray(c.z)
    np.testing.assert_allclose(xs, np.linspace(0.1, 2.0, 11))
    np.testing.assert_allclose(ys, np.linspace(4.0, 12.0, 11))
    np.testing.assert_allclose(z, 2 * xs[None, :] + 3 * ys[:, None] + 5.0)
    assert fig.layout.xaxis.title.text == "Q1 [l/min]"
    assert "Q2 = 5" in fig.layout.title.text


def test_contour_subsurfaces_pairs_hold_and_marks():
    pts = pd.DataFrame({"Q1": [0.5, 1.0], "Q2": [4.0, 6.0], "P2": [5.0, 9.0]})
    opt = {"Q1": 1.5, "Q2": 4.0, "P2": 6.0}
    fig = F.contour_subsurfaces(
        linear, FAC, hold={"Q2": 4.0}, n_grid=9, mark_points=pts, optimum=opt
    )
    cs = contours(fig)
    assert len(cs) == 3 and all(c.coloraxis == "coloraxis" for c in cs)
    # pair (Q1, Q2): P2 held at its centre 8; pair (Q1, P2): Q2 held at 4
    x, y, z = np.asarray(cs[0].x), np.asarray(cs[0].y), np.asarray(cs[0].z)
    np.testing.assert_allclose(z, 2 * x[None, :] + y[:, None] + 24.0)
    x, y, z = np.asarray(cs[1].x), np.asarray(cs[1].y), np.asarray(cs[1].z)
    np.testing.assert_allclose(z, 2 * x[None, :] + 3 * y[:, None] + 4.0)
    allz = np.concatenate([np.ravel(c.z) for c in cs])
    assert fig.layout.coloraxis.cmin == pytest.approx(allz.min())
    assert fig.layout.coloraxis.cmax == pytest.approx(allz.max())
    stars = [t for t in fig.data if t.name == "optimum"]
    assert len(stars) == 3 and stars[2].x == (4.0,) and stars[2].y == (6.0,)
    assert sum(t.name == "design points" for t in fig.data) == 3
    with pytest.raises(InputError, match="hold"):
        F.contour_subsurfaces(linear, FAC, hold={"X": 1.0})
    with pytest.raises(InputError, match="low < high"):
        F.contour_subsurfaces(linear, [FAC[0], dict(name="B", low=2, high=1)])


def test_surface_3d_and_slices_and_isosurface():
    fig = F.surface_3d(linear, FAC[0], FAC[1], factors=FAC, n_grid=7)
    s = fig.data[0]
    assert isinstance(s, go.Surface)
    x, y = np.asarray(s.x), np.asarray(s.y)
    np.testing.assert_allclose(s.z, 2 * x[None, :] + y[:, None] + 24.0)  # P2 at centre 8
    fig = F.response_slices(linear, FAC, n_slices=3, n_grid=7)
    cs = contours(fig)
    assert len(cs) == 3
    for c, p2 in zip(cs, (4.0, 8.0, 12.0), strict=True):
        x, y = np.asarray(c.x), np.asarray(c.y)
        np.testing.assert_allclose(c.z, 2 * x[None, :] + y[:, None] + 3 * p2)
    fig = F.response_isosurface(linear, FAC, n_grid=5)
    iso = fig.data[0]
    assert isinstance(iso, go.Isosurface) and len(iso.value) == 125
    np.testing.assert_allclose(
        iso.value, 2 * np.asarray(iso.x) + np.asarray(iso.y) + 3 * np.asarray(iso.z)
    )
    with pytest.raises(InputError, match="at least 3"):
        F.response_slices(linear, FAC[:2])


def test_main_effects_and_interactions():
    fig = F.main_effects(quad, FAC, n_points=5)
    lines = [t for t in fig.data if t.mode == "lines"]
    assert len(lines) == 3
    q1 = np.asarray(lines[0].x)
    np.testing.assert_allclose(lines[0].y, 40 - 2 * q1 + 0.5 * 6.5 + 0.1 * 64 + q1**2)
    fig = F.interaction_plot(quad, FAC, n_points=5)
    assert len(fig.data) == 6  # 3 pairs x (low, high)
    # pair (Q1, Q2), Q2 at its high level 10, P2 held at 8
    x = np.asarray(fig.data[1].x)
    np.testing.assert_allclose(fig.data[1].y, 40 - 2 * x + 5.0 + 6.4 + x**2)
    assert fig.data[1].name == "Q2 = 10"


# --------------------------------------------------------------------------- optimizer
GOALS = {
    "vib": dict(goal="minimize", target=35.0, upper=45.0),
    "force": dict(goal="target", lower=950.0, target=1000.0, upper=1050.0, importance=2.0),
}


def test_optimization_plot_lines_and_values():
    def vib(df):
        return (40 - 2 * df["Q1"] + 0.2 * df["P2"]).to_numpy()

    def force(df):
        return (1000 + 10 * df["Q2"] - 65).to_numpy()

    cur = {"Q1": 1.5, "Q2": 6.0, "P2": 5.0}
    fig = F.optimization_plot({"vib": vib, "force": force}, FAC, cur, goals=GOALS)
    curves = [t for t in fig.data if " vs " in (t.name or "")]
    assert len(curves) == len(fig.data) == 9  # (composite + 2 responses) x 3 factors
    # MiniTab's lines: one red line down each column at the setting, one dashed line
    # across each row at the current value (composite D, then each response's fit)
    vlines = [s for s in fig.layout.shapes if s.name == "current setting"]
    assert [(s.x0, s.x1) for s in vlines] == [(cur[f["name"]],) * 2 for f in FAC]
    assert [s.yref for s in vlines] == ["paper"] * 3 and vlines[0].y1 > vlines[0].y0
    assert [s.xref for s in vlines] == ["x7", "x8", "x9"]  # the bottom row's axes
    hlines = [s for s in fig.layout.shapes if s.name == "current value"]
    assert [s.yref for s in hlines] == ["y", "y4", "y7"]  # one per row
    assert all(s.y0 == s.y1 for s in hlines) and (hlines[0].x0, hlines[0].x1) == (0.0, 1.0)
    # every cell's range holds its row's current value; no zoom moves the lines off
    for s in hlines:
        lo, hi = getattr(fig.layout, "yaxis" + s.yref[1:]).range
        assert lo < s.y0 < hi
    assert all(fig.layout[k].fixedrange for k in fig.layout if k.startswith(("xaxis", "yaxis")))
    y_vib = 40 - 3.0 + 1.0  # 38
    y_force = 995.0
    assert [s.y0 for s in hlines][1:] == pytest.approx([y_vib, y_force])
    d_vib, d_force = (45 - y_vib) / 10, (y_force - 950) / 50  # below target: left side
    big_d = (d_vib * d_force**2) ** (1 / 3)
    text = " ".join(a.text for a in fig.layout.annotations)
    assert "y = 38" in text and "y = 995" in text
    assert f"d = {d_vib:.4f}" in text and f"d = {d_force:.4f}" in text
    assert f"D = {big_d:.4f}" in text and "Cur [1.5]" in text
    # the composite curve along Q1 at Q1 = 1.5 passes through D
    comp_q1 = curves[0]
    i = int(np.argmin(np.abs(np.asarray(comp_q1.x) - 1.5)))
    assert comp_q1.y[i] == pytest.approx(big_d)
    # the printed values follow the optimizer's when given
    fig = F.optimization_plot(
        {"vib": vib}, FAC, cur, desirability={"composite": 0.5}, goals={"vib": GOALS["vib"]}
    )
    assert "D = 0.5000" in " ".join(a.text for a in fig.layout.annotations)
    with pytest.raises(InputError, match="outside"):
        F.optimization_plot({"vib": vib}, FAC, {"Q1": 5.0})
    with pytest.raises(InputError, match="goal"):
        F.optimization_plot({"vib": vib}, FAC, cur, goals={"vib": dict(goal="min")})


def test_feasible_region_matches_hand_mask():
    lim = {"a": (None, 10.0), "b": (20.0, 30.0)}

    def a(df):  # a = Q1 + P2
        return (df["Q1"] + df["P2"]).to_numpy()

    def b(df):  # b = 2 P2 + Q2 (Q2 held at 5)
        return (2 * df["P2"] + df["Q2"]).to_numpy()

    xs, ys, _, code = F.feasible_region(
        {"a": a, "b": b}, lim, FAC[0], FAC[2], {"Q2": 5.0}, n_grid=21
    )
    X, Y = np.meshgrid(xs, ys)
    bad_a = X + Y > 10
    bad_b = (2 * Y + 5 < 20) | (2 * Y + 5 > 30)
    expected = np.where(bad_a, 1, np.where(bad_b, 2, 0))
    np.testing.assert_array_equal(code, expected)
    assert (code == 0).any() and (code == 1).any() and (code == 2).any()
    fig = F.overlaid_contour({"a": a, "b": b}, lim, FAC[0], FAC[2], {"Q2": 5.0}, n_grid=21)
    np.testing.assert_array_equal(fig.data[0].z, expected)
    lines = [t for t in fig.data if isinstance(t, go.Contour)]
    assert sorted(t.contours.start for t in lines) == [10.0, 20.0, 30.0]
    names = [t.name for t in fig.data if isinstance(t, go.Scatter)]
    assert names[:3] == ["feasible", "a > 10", "b outside [20, 30]"]
    with pytest.raises(InputError, match="low must be < high"):
        F.feasible_region({"a": a}, {"a": (3.0, 1.0)}, FAC[0], FAC[2], {"Q2": 5.0})
    with pytest.raises(InputError, match="no predict"):
        F.feasible_region({"a": a}, {"c": (None, 1.0)}, FAC[0], FAC[2], {"Q2": 5.0})


@settings(max_examples=25, deadline=None)
@given(st.floats(4.5, 11.5), st.floats(0.2, 1.9))
def test_feasible_region_property(p2_limit, q1_limit):
    """Feasible points are exactly those with P2 <= limit and Q1 >= limit."""
    preds = {"p": lambda df: df["P2"].to_numpy(), "q": lambda df: df["Q1"].to_numpy()}
    lim = {"p": (None, p2_limit), "q": (q1_limit, None)}
    xs, ys, _, code = F.feasible_region(preds, lim, FAC[0], FAC[2], {"Q2": 5.0}, n_grid=9)
    X, Y = np.meshgrid(xs, ys)
    np.testing.assert_array_equal(code == 0, (Y <= p2_limit) & (X >= q1_limit))


# --------------------------------------------------------------------------- paths
def test_path_and_convergence():
    r = np.linspace(0, 2, 5)
    path = pd.DataFrame({"radius": r, "Q1": 1 + r, "P2": 8 - r, "predicted": 40 - r})
    fig = F.path_plot(path, response="vib")
    assert [t.name for t in fig.data] == ["Q1", "P2", "vib"]
    np.testing.assert_allclose(fig.data[2].y, 40 - r)
    it = np.arange(4)
    traj = pd.concat(
        [
            pd.DataFrame({"start": s, "iteration": it, "Q1": it + k, "objective": 40 - it})
            for k, s in enumerate("AB")
        ]
    )
    fig = F.convergence_trajectories(traj, group="start")
    assert len(fig.data) == 4  # 2 starts x (Q1, objective)
    np.testing.assert_allclose(fig.data[2].y, it + 1)  # start B, Q1
    with pytest.raises(InputError, match="missing column"):
        F.convergence_trajectories(traj.drop(columns="objective"))


# --------------------------------------------------------------------------- signals
def test_psd_plot_db_band_peak():
    f = np.linspace(0, 1000, 501)
    p = np.full(f.size, 1e-3)
    p[0] = 0.0
    fig = F.psd_plot(f, {"orig": p, "opt": p / 10}, peak={"opt": (180.0, -40.0)})
    assert len(fig.data) == 3
    y = np.asarray(fig.data[0].y, dtype=float)
    assert np.isnan(y[0]) and y[1:] == pytest.approx(-30.0)
    assert np.asarray(fig.data[1].y, dtype=float)[1:] == pytest.approx(-40.0)
    assert max(fig.data[0].x) <= 700
    band = fig.layout.shapes[0]
    assert (band.x0, band.x1) == (100.0, 250.0)
    assert fig.data[2].x == (180.0,) and "-40.0 dB" in fig.data[2].text[0]
    with pytest.raises(InputError, match="frequencies"):
        F.psd_plot(f, {"bad": p[:10]})


def test_time_series_loops_fv_pq_modes():
    t = np.linspace(0, 1, 101)
    fig = F.time_series(
        t,
        {"Disp": ({"cmd": t, "ach": t * 0.9}, "mm"), "p_reb": (t + 1, "bar")},
        markers={"p_reb": [(1.2, "cavitation")]},
    )
    assert len(fig.data) == 3 and fig.layout.yaxis2.title.text == "p_reb [bar]"
    assert fig.layout.shapes[0].y0 == 1.2 and fig.layout.shapes[0].yref == "y2"
    fig = F.force_loops(0.005 * np.sin(2 * np.pi * t), {"run": 100 * np.cos(2 * np.pi * t)})
    assert max(fig.data[0].x) == pytest.approx(5.0, rel=1e-3)  # mm
    vv = np.array([0.1, 0.5, 1.0])
    tab = pd.concat(
        [
            pd.DataFrame(
                {
                    "label": "base",
                    "velocity": vv,
                    "rebound_N": 1000 * vv,
                    "compression_N": -500 * vv,
                }
            ),
            pd.DataFrame(
                {"label": "new", "velocity": vv, "rebound_N": 1010 * vv, "compression_N": 520 * vv}
            ),
        ]
    )
    fig = F.fv_characteristic(tab, tolerance=0.05)
    assert len(fig.data) == 4
    np.testing.assert_allclose(fig.data[2].x, [-1.0, -0.5, -0.1, 0.1, 0.5, 1.0])
    np.testing.assert_allclose(fig.data[2].y, [-500, -250, -50, 100, 500, 1000])
    np.testing.assert_allclose(fig.data[1].y, [-475, -237.5, -47.5, 105, 525, 1050])
    np.testing.assert_allclose(fig.data[0].y, [-525, -262.5, -52.5, 95, 475, 950])
    with pytest.raises(InputError, match="baseline"):
        F.fv_characteristic(tab, baseline="nope")
    q = np.linspace(0, 20, 11)
    fig = F.valve_pq_curves({"low": (q**2 / 100, q)}, points={"low": {"Q1": (2.0, 0.04)}})
    np.testing.assert_allclose(fig.data[0].x, q)
    np.testing.assert_allclose(fig.data[0].y, q**2 / 100)
    assert fig.data[1].text == ("Q1 (low)",) and fig.layout.xaxis.title.text == "Flow [l/min]"
    # three settings with knots close together: each curve labels on its own side
    three = {lab: (q**2 / (100 + i), q) for i, lab in enumerate(("low", "centre", "high"))}
    knots = {lab: {"Q1": (1.0 + 0.1 * i, 0.5), "Q2/P2": (7.0, 2.5)} for i, lab in enumerate(three)}
    fig = F.valve_pq_curves(three, knots)
    marks = [t for t in fig.data if t.mode == "markers+text"]
    assert len({t.textposition for t in marks}) == 3
    assert [t.text[0] for t in marks] == ["Q1 (low)", "Q1 (centre)", "Q1 (high)"]
    fig = F.modes_bar([420.0, 12.0, 160.0], [0.02, 0.3, 0.04], ["top", "act", "oil"])
    assert list(fig.data[0].x) == [420.0, 160.0, 12.0]  # lowest drawn at the top
    assert "ζ = 4 %" in fig.data[0].text[1]


# --------------------------------------------------------------------------- export
def test_figures_to_html_single_offline_plotlyjs():
    figs = [
        ("Pareto <1>", F.pareto_chart(["A", "B"], [3, 1], 2.0)),
        ("PSD", F.psd_plot(np.arange(10.0), {"a": np.ones(10)})),
    ]
    out = F.figures_to_html(figs)
    bundle = plotly.offline.get_plotlyjs()
    bundle_head = bundle[:60]
    assert out.count(bundle_head) == 1  # the licence header, in clear
    # the bundle itself inlined once, gzip + base64, and it is the installed plotly's
    blobs = re.findall(r'var b64 = "([A-Za-z0-9+/=]+)"', out)
    assert len(blobs) == 1 and len(blobs[0]) < 0.45 * len(bundle)
    assert gzip.decompress(base64.b64decode(blobs[0])).decode("utf-8") == bundle
    assert "DecompressionStream" in out
    assert not re.search(r"<script[^>]*\bsrc\s*=", out)
    assert "Pareto &lt;1&gt;" in out and out.count('class="figure"') == 2
    rest = out.replace(blobs[0], "").lower()
    assert "mathjax" not in rest and "http" not in rest  # no CDN, no MathJax outside the bundle
    bare = F.figures_to_html(figs, include_plotlyjs=False)
    assert bundle_head not in bare and "var b64" not in bare and len(bare) < 200_000
    assert bare.count('damperlabDraw("') == 2  # each figure waits for the bundle


def test_write_images_reports_failure(tmp_path, monkeypatch):
    import kaleido

    def broken(*args, **kwargs):
        raise RuntimeError("no browser here")

    monkeypatch.setattr(kaleido, "write_fig_from_object_sync", broken)
    res = F.write_images({"a": go.Figure()}, tmp_path, formats=("png", "svg"))
    assert res["written"] == []
    assert set(res["failed"]) == {"a.png", "a.svg"} and "no browser" in res["failed"]["a.png"]
    with pytest.raises(InputError, match="formats"):
        F.write_images({"a": go.Figure()}, tmp_path, formats=("bmp",))
    with pytest.raises(InputError, match="name"):
        F.write_images({"../x": go.Figure()}, tmp_path)


@pytest.mark.skipif(not Path("/usr/bin/chromium").exists(), reason="needs /usr/bin/chromium")
def test_write_images_png(tmp_path):
    fig = F.pareto_chart(["A", "B", "A*B"], [3.0, 1.0, 2.5], 2.0)
    res = F.write_images({"pareto": fig}, tmp_path, scale=1)
    assert res["failed"] == {}
    data = (tmp_path / "pareto.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_contours_are_banded_with_a_legend_of_levels_as_minitab_draws_them():
    from engine.figures._common import band_legend, band_levels

    levels = band_levels(7.0, 10.0)
    np.testing.assert_allclose(levels, [7.5, 8.0, 8.5, 9.0, 9.5])  # round, strictly inside
    b = band_legend(7.0, 10.0, levels)
    assert b["labels"] == ["< 7.5", "7.5 – 8", "8 – 8.5", "8.5 – 9", "9 – 9.5", "> 9.5"]
    assert len(b["colors"]) == 6 and len(set(b["colors"])) == 6
    # a step colour scale: flat inside each band, the steps exactly at the levels
    scale = b["colorscale"]
    assert scale[0][0] == 0.0 and scale[-1][0] == 1.0
    edges = [7.0, *levels, 10.0]
    for k in range(6):
        (p0, c0), (p1, c1) = scale[2 * k], scale[2 * k + 1]
        assert c0 == c1 == b["colors"][k]
        assert (7.0 + 3.0 * p0, 7.0 + 3.0 * p1) == pytest.approx((edges[k], edges[k + 1]))

    fig = F.contour_plot(linear, FAC[0], FAC[2], {"Q2": 5.0}, n_grid=11, response="y")
    c = fig.data[0]
    assert c.showscale is False and c.contours.coloring == "heatmap"
    z = np.asarray(c.z)
    assert (c.zmin, c.zmax) == pytest.approx((z.min(), z.max()))
    legend = [t for t in fig.data if t.legendgroup == "bands"]
    lv = band_levels(z.min(), z.max())
    assert [t.name for t in legend] == band_legend(z.min(), z.max(), lv)["labels"]
    assert c.contours.start == pytest.approx(lv[0]) and c.contours.end == pytest.approx(lv[-1])
    # the continuous map is still there on request
    cont = F.contour_plot(linear, FAC[0], FAC[2], {"Q2": 5.0}, n_grid=11, banded=False)
    assert cont.data[0].showscale is not False and len(cont.data) == 1
    sub = F.contour_subsurfaces(linear, FAC, n_grid=9)
    assert sub.layout.coloraxis.showscale is False
    assert sum(t.legendgroup == "bands" for t in sub.data) >= 3


def test_surface_3d_shows_only_the_runs_near_the_held_slice_and_cuts_no_axis():
    pts = pd.DataFrame(
        {"Q1": [0.5, 1.0, 1.5, 1.0], "Q2": [4.0, 6.0, 8.0, 5.0], "P2": [8.0, 8.7, 11.0, 4.0]}
    )
    pts["obs"] = linear(pts) + np.array([0.0, 1.0, -1.0, 30.0])
    fig = F.surface_3d(
        linear, FAC[0], FAC[1], {"P2": 8.0}, factors=FAC, mark_points=pts, observed="obs"
    )
    runs = fig.data[1]
    # P2 range 8: within 0.8 of P2 = 8 are the runs at 8.0 and 8.7 only
    assert list(runs.x) == [0.5, 1.0] and "2 of 4" in runs.name and "±10 %" in runs.name
    assert "P2 = 8" in runs.name
    z = np.asarray(fig.data[0].z)
    lo, hi = fig.layout.scene.zaxis.range
    assert lo <= min(z.min(), min(runs.z)) and hi >= max(z.max(), max(runs.z))
    every = F.surface_3d(linear, FAC[0], FAC[1], {"P2": 8.0}, factors=FAC, mark_points=pts,
                         observed="obs", near=None)  # fmt: skip
    assert len(every.data[1].x) == 4 and every.layout.scene.zaxis.range[1] >= pts["obs"].max()


def test_overlaid_contour_one_colour_per_response_and_names_what_is_left_out():
    from engine.figures.surfaces import LIMIT_COLORS

    limits = {f"F{k}": (20.0 + k, 40.0 + k) for k in range(5)}
    fig = F.overlaid_contour(
        {r: linear for r in limits}, limits, FAC[0], FAC[2], factors=FAC, left_out=["Fr_0.3"]
    )
    lines = [t for t in fig.data if isinstance(t, go.Contour)]
    by_response: dict[str, set] = {}
    for t in lines:
        by_response.setdefault(t.name.split(" = ")[0], set()).add(t.line.color)
        assert t.contours.labelformat == ".4g"
    assert all(len(c) == 1 for c in by_response.values())
    colours = [next(iter(c)) for c in by_response.values()]
    assert len(set(colours)) == 5 and set(colours) <= set(LIMIT_COLORS)
    assert "#2a9d3a" not in colours  # the feasible region's green is no response's colour
    assert "left out (nothing to fit): Fr_0.3" in fig.layout.title.text
