"""The figures built as dicts (engine/figures/_spec.py) are what plotly's validated API
builds: the subplot grid equals make_subplots', and every dict-built figure passes
plotly's schema validation unchanged."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import plotly.graph_objects as go
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from plotly.subplots import make_subplots

from engine import figures as F
from engine.figures._spec import merge, styled_layout, subplot_grid

FACTORS = [
    {"name": "Q1", "low": 0.1, "high": 2.1, "unit": "l/min"},
    {"name": "Q2", "low": 4.0, "high": 10.0, "unit": "l/min"},
    {"name": "P2", "low": 1.0, "high": 4.0, "unit": "bar"},
    {"name": "G", "low": 1.0, "high": 100.0, "unit": "l/min/bar", "scale": "log"},
]


def _predict(frame: pd.DataFrame) -> np.ndarray:
    return 3.0 + frame["Q1"] - 0.2 * frame["Q2"] * frame["P2"] + 0.1 * frame["P2"] ** 2


def _validated(fig: go.Figure) -> dict:
    """The figure rebuilt through plotly's validating constructor (raises on any property
    plotly's schema does not know), as plotly's JSON."""
    return json.loads(go.Figure(fig.to_dict()).to_json())


@settings(max_examples=60, deadline=None)
@given(
    rows=st.integers(1, 3),
    cols=st.integers(1, 3),
    hs=st.floats(0.0, 0.15),
    vs=st.floats(0.0, 0.2),
    n_titles=st.integers(0, 9),
)
def test_subplot_grid_is_make_subplots(rows, cols, hs, vs, n_titles):
    titles = [f"cell {k}" if k % 3 else "" for k in range(min(n_titles, rows * cols))]
    ref = make_subplots(
        rows=rows,
        cols=cols,
        subplot_titles=titles or None,
        horizontal_spacing=hs,
        vertical_spacing=vs,
    ).layout.to_plotly_json()
    ref.pop("template", None)
    layout, refs = subplot_grid(
        rows, cols, titles=titles, horizontal_spacing=hs, vertical_spacing=vs
    )
    assert json.loads(json.dumps(layout)) == json.loads(json.dumps(ref))
    assert len(refs) == rows * cols
    assert refs[0] == ("x", "y") and refs[-1][0] == ("x" if rows * cols == 1 else f"x{rows * cols}")


def test_merge_and_styled_layout_follow_update_layout():
    layout = {"xaxis": {"anchor": "y", "domain": [0.0, 1.0]}}
    styled_layout(
        layout,
        "T",
        height=300,
        axes={"xaxis": {"title": {"text": "x"}}},
        after={"x": {"title": {"font": {"size": 12}}}},
        shapes=[{"type": "line", "x0": 0}],
    )
    fig = go.Figure(layout={"xaxis": {"anchor": "y", "domain": [0, 1]}})
    fig.update_layout(
        title_text="T",
        height=300,
        xaxis={"title_text": "x", "title_font_size": 12},
        shapes=[{"type": "line", "x0": 0}],
    )
    ref = fig.layout.to_plotly_json()
    ref.pop("template")
    assert json.loads(json.dumps(layout)) == json.loads(json.dumps(ref))
    assert merge({"a": {"b": 1}}, {"a": {"c": 2}, "d": [1]}) == {"a": {"b": 1, "c": 2}, "d": [1]}


def _figures() -> dict[str, go.Figure]:
    rng = np.random.default_rng(3)
    pts = pd.DataFrame(
        {
            "Q1": [0.1, 2.1, 1.1],
            "Q2": [4.0, 10.0, 7.0],
            "P2": [1.0, 4.0, 2.5],
            "G": [1.0, 100.0, 10.0],
            "Compensable": [True, False, True],
        }
    )
    opt = {"Q1": 1.0, "Q2": 6.0, "P2": 2.0, "G": 10.0}
    r, fits = rng.normal(size=15), rng.normal(size=15)
    return {
        "pareto letters": F.pareto_chart(
            ["Q1", "P2", "Q1*P2", "Q1*Q1"], [3.0, 0.5, 2.2, 1.0], 2.3, 0.05, "y"
        ),
        "pareto names": F.pareto_chart(["Q1", "P2"], [1.0, 4.0], 2.0, 0.1, letters=False),
        "four_in_one": F.four_in_one(r, fits, np.arange(15)[::-1], "Deleted", "y"),
        "subsurfaces banded": F.contour_subsurfaces(
            _predict, FACTORS, n_grid=9, response="y", unit="N", mark_points=pts, optimum=opt
        ),
        "subsurfaces continuous": F.contour_subsurfaces(
            _predict, FACTORS[:3], n_grid=9, response="y", banded=False, levels=5
        ),
        "overlaid": F.overlaid_contour(
            {"y": _predict, "z": lambda f: f["Q1"] * f["Q2"]},
            {"y": (None, 4.0), "z": (2.0, 8.0)},
            FACTORS[0],
            FACTORS[1],
            {"P2": 2.0},
            factors=FACTORS[:3],
            n_grid=11,
            units={"y": "N"},
            optimum=opt,
            mark_points=pts,
            left_out=["w"],
        ),
    }


@pytest.mark.parametrize("name", list(_figures()))
def test_dict_built_figures_pass_plotlys_validation_unchanged(name):
    fig = _figures()[name]
    assert json.loads(fig.to_json()) == _validated(fig)


def test_dict_built_figure_validates_what_a_caller_changes_later():
    fig = _figures()["four_in_one"]
    with pytest.raises(ValueError):
        fig.update_layout(not_a_property=1)
    with pytest.raises(ValueError):
        fig.data[0].update(not_a_property=1)
    fig.update_layout(xaxis2_title_text="changed")
    assert fig.layout.xaxis2.title.text == "changed"


def test_subsurfaces_grid_cells_axes_and_points():
    fig = _figures()["subsurfaces banded"]
    contours = [t for t in fig.data if t.type == "contour"]
    assert len(contours) == 6  # 4 factors: 6 pairs on a 2 x 3 grid
    assert [t.xaxis for t in contours] == ["x", "x2", "x3", "x4", "x5", "x6"]
    assert fig.layout.xaxis4.domain == (0.0, pytest.approx(0.8 / 3))
    assert fig.layout.yaxis4.domain[0] == 0.0 and fig.layout.yaxis.domain[1] == 1.0
    # a log factor's axis is a log axis over log10 of its range
    axes = [fig.layout[f"{a}axis{k}"] for a in "xy" for k in ("", 2, 3, 4, 5, 6)]
    logs = [a for a in axes if a.type == "log"]
    assert len(logs) == 3 and all(tuple(a.range) == (0.0, 2.0) for a in logs)
    assert all(a.title.text.startswith("G ") for a in logs)
    crosses = [t for t in fig.data if t.name == "not compensable"]
    assert len(crosses) == 6 and crosses[0].showlegend and not crosses[1].showlegend
    assert isinstance(crosses[0].x, tuple | np.ndarray)
