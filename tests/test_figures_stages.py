"""Follow-up stage regions on the contour plots (engine.figures.stages).

The expected coordinates are worked by hand from the coding: a linear factor's coded z
is ``centre + z * half range``, a log factor's is ``10 ** (log10 centre + z * half range
in decades)``.
"""

from __future__ import annotations

import plotly.graph_objects as go
import pytest

from engine import figures as F
from engine.errors import InputError
from engine.factors import Coding, Factor

# Q1 linear 0.1-2.1 (centre 1.1, half range 1), G log 1-100 (centre 10, half range 1
# decade), P2 linear 1-4 (centre 2.5, half range 1.5)
CODING = Coding(
    (
        Factor("Q1", 0.1, 2.1, "l/min"),
        Factor("G", 1.0, 100.0, "", "log"),
        Factor("P2", 1.0, 4.0, "bar"),
    )
)
FACTORS = [f.to_dict() for f in CODING.factors]
STAGES = [
    {  # the study: the whole box
        "stage": 1,
        "region": {"low": [-1, -1, -1], "high": [1, 1, 1], "radius": 1.0},
        "optimum": {"settings": {"Q1": 1.6, "G": 20.0, "P2": 3.0}},
    },
    {
        "stage": 2,
        "region": {"low": [0.0, -0.5, 0.2], "high": [1.0, 0.5, 1.0], "radius": 0.5},
        "optimum": {"settings": {"Q1": 1.7, "G": 12.0, "P2": 3.4}},
    },
    {  # a stage without an optimum (its fit failed): the box only
        "stage": 3,
        "region": {"low": [0.5, -0.25, 0.5], "high": [0.75, 0.0, 0.75], "radius": 0.125},
        "optimum": None,
    },
]


def _flat(frame):
    return frame["Q1"] + frame["P2"]


def _stage_traces(fig, k):
    return [t for t in fig.data if t.name == f"stage {k}"]


def _labels(fig, k):
    return [a for a in fig.layout.annotations if a.text == f"stage {k}"]


def _box(fig, k, xaxis="x"):
    (line,) = [t for t in _stage_traces(fig, k) if t.mode == "lines" and (t.xaxis or "x") == xaxis]
    return line


def test_boxes_sit_at_the_uncoded_faces_linear_and_log():
    boxes = {b["stage"]: b for b in F.stages.stage_boxes(STAGES, "Q1", "G", CODING)}
    # stage 2: Q1 coded 0..1 -> 1.1..2.1; G coded -0.5..0.5 -> 10^0.5..10^1.5 (geometric)
    assert boxes[2]["x"] == pytest.approx((1.1, 2.1))
    assert boxes[2]["y"] == pytest.approx((10**0.5, 10**1.5))
    assert boxes[2]["y"][0] != pytest.approx(10.0 - 0.5 * 49.5)  # not the linear map
    # stage 3: Q1 1.6..1.85, G 10^0.75..10^1
    assert boxes[3]["x"] == pytest.approx((1.6, 1.85))
    assert boxes[3]["y"] == pytest.approx((10**0.75, 10.0))
    assert boxes[2]["optimum"] == (1.7, 12.0) and boxes[3]["optimum"] is None
    # another pair: P2 coded 0.2..1 -> 2.8..4.0
    (b2,) = [b for b in F.stages.stage_boxes(STAGES, "G", "P2", CODING) if b["stage"] == 2]
    assert b2["x"] == pytest.approx((10**0.5, 10**1.5)) and b2["y"] == pytest.approx((2.8, 4.0))


def test_a_contour_plot_gets_a_labelled_box_and_the_optimum_per_stage():
    x, y = FACTORS[0], FACTORS[1]
    fig = F.contour_plot(lambda f: f["Q1"] + f["G"], x, y, factors=FACTORS, n_grid=5)
    n0 = len(fig.data)
    F.add_stage_regions(fig, STAGES, x, y, CODING)
    box = _box(fig, 2)
    assert list(box.x) == pytest.approx([1.1, 2.1, 2.1, 1.1, 1.1])
    assert list(box.y) == pytest.approx([10**0.5, 10**0.5, 10**1.5, 10**1.5, 10**0.5])
    assert box.name == "stage 2" and box.legendgroup == "follow-up stages"
    # one legend entry for all the stages (each box carries its label)
    (entry,) = [t for t in fig.data if t.showlegend and t.legendgroup == "follow-up stages"]
    assert entry.name == "follow-up stages" and entry.x == (None,)
    # the label: an annotation at the upper left corner, in the axes' own units (log10
    # on G's log axis: plotly places annotations there in decades)
    (label,) = _labels(fig, 2)
    assert (label.x, label.y) == pytest.approx((1.1, 1.5))
    assert label.xanchor == "left" and label.yanchor == "top"
    (opt,) = [t for t in _stage_traces(fig, 2) if t.mode == "markers"]
    assert (opt.x[0], opt.y[0]) == (1.7, 12.0)
    assert not [t for t in _stage_traces(fig, 3) if t.mode == "markers"]  # no optimum
    # the axis is log for G: the box's data values are uncoded, not log10
    assert fig.layout.yaxis.type == "log"
    # stage 1's box is the plot's frame; its label stays inside the axis ranges
    (l1,) = _labels(fig, 1)
    assert (l1.x, l1.y) == pytest.approx((0.1, 2.0))
    assert len(fig.data) == n0 + 1 + 3 * 2 - 1 and len(fig.layout.annotations) == 3


def test_a_label_outside_the_plotted_range_is_moved_inside():
    x = {"name": "Q1", "low": 1.2, "high": 2.0}  # a plot narrower than stage 2's box
    y = {"name": "P2", "low": 1.0, "high": 3.5}
    fig = F.contour_plot(lambda f: f["Q1"] + f["P2"], x, y, n_grid=5)
    F.add_stage_regions(fig, STAGES[1:2], x, y, CODING)
    (label,) = _labels(fig, 2)
    assert (label.x, label.y) == pytest.approx((1.2, 3.5))
    assert list(_box(fig, 2).x) == pytest.approx([1.1, 2.1, 2.1, 1.1, 1.1])  # the box as is


def test_every_subsurface_panel_gets_its_pair_of_faces():
    fig = F.contour_subsurfaces(
        lambda f: f["Q1"] + f["G"] + f["P2"], FACTORS, n_grid=5, banded=False
    )
    F.add_stage_regions_to_pairs(fig, STAGES, FACTORS, CODING)
    contours = [t for t in fig.data if isinstance(t, go.Contour)]
    # pairs in combinations order: (Q1, G), (Q1, P2), (G, P2)
    expected = [
        ((1.1, 2.1), (10**0.5, 10**1.5)),
        ((1.1, 2.1), (2.8, 4.0)),
        ((10**0.5, 10**1.5), (2.8, 4.0)),
    ]
    for trace, (ex, ey) in zip(contours, expected, strict=True):
        box = _box(fig, 2, trace.xaxis)
        assert box.yaxis == trace.yaxis
        assert (min(box.x), max(box.x)) == pytest.approx(ex)
        assert (min(box.y), max(box.y)) == pytest.approx(ey)
    # one legend entry for the stages, on the first panel only
    legend = [t for t in fig.data if t.legendgroup == "follow-up stages" and t.showlegend]
    assert len(legend) == 1 and (legend[0].xaxis or "x") == "x"
    # the log axis of G's panels
    assert fig.layout[contours[0].yaxis.replace("y", "yaxis")].type == "log"


def test_without_stages_nothing_changes():
    fig = F.contour_plot(_flat, FACTORS[0], FACTORS[2], n_grid=5)
    before = fig.to_json()
    F.add_stage_regions(fig, None, FACTORS[0], FACTORS[2], CODING)
    F.add_stage_regions(fig, [], FACTORS[0], FACTORS[2], CODING)
    sub = F.contour_subsurfaces(lambda f: f["Q1"] + f["G"] + f["P2"], FACTORS, n_grid=5)
    sub_before = sub.to_json()
    F.add_stage_regions_to_pairs(sub, None, FACTORS, CODING)
    assert fig.to_json() == before and sub.to_json() == sub_before


def test_a_factor_the_study_does_not_have_is_one_line():
    fig = go.Figure()
    with pytest.raises(InputError, match="x_factor: 'Q9'"):
        F.add_stage_regions(fig, STAGES, {"name": "Q9", "low": 0, "high": 1}, FACTORS[0], CODING)
    assert len(fig.data) == 0
