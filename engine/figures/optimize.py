"""MiniTab's optimization plot (response optimizer) for one or several responses."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from engine.errors import InputError
from engine.figures._common import (
    BLUE,
    REF_COLOR,
    as_factors,
    axis_range,
    evaluate,
    fmt,
    frame_for,
    hold_values,
    styled,
)
from engine.rsm.desirability import Goal, composite

GOAL_WORDS = {"minimize": "Minimum", "maximize": "Maximum", "target": "Targ"}


def _goal(name: str, spec: Mapping[str, Any]) -> Goal:
    """The response optimizer's :class:`engine.rsm.Goal` from a figure's goal dict.

    ``spec``: ``goal`` and, as MiniTab asks for them, minimize: ``target``, ``upper``;
    maximize: ``lower``, ``target``; target: all three; ``weight``, ``importance``.
    """
    goal = str(spec.get("goal", "")).lower()
    if goal not in GOAL_WORDS:
        raise InputError(f"goals[{name!r}].goal: one of minimize, target, maximize, got {goal!r}")
    need = {
        "minimize": ("target", "upper"),
        "maximize": ("lower", "target"),
        "target": ("lower", "target", "upper"),
    }[goal]
    missing = [k for k in need if spec.get(k) is None]
    if missing:
        raise InputError(
            f"goals[{name!r}]: a {goal} goal needs {', '.join(need)}; missing {missing}"
        )
    v = {k: float(spec[k]) for k in need}
    return Goal(
        response=name,
        goal=goal,
        lower=v.get("lower", v["target"]),
        target=v["target"],
        upper=v.get("upper", v["target"]),
        weight=float(spec.get("weight", 1.0)),
        importance=float(spec.get("importance", 1.0)),
    )


def optimization_plot(
    predict_by_response: Mapping[str, Callable[[pd.DataFrame], Any]],
    factors: Sequence[Mapping[str, Any]],
    settings: Mapping[str, float] | None = None,
    desirability: Mapping[str, Any] | None = None,
    goals: Mapping[str, Mapping[str, Any]] | None = None,
    *,
    units: Mapping[str, str] | None = None,
    n_points: int = 61,
    title: str = "Optimization Plot",
) -> go.Figure:
    """MiniTab's optimization plot: one column per factor, one row per response (after a
    composite-desirability row when ``goals`` are given).

    Each cell is the predicted response along that factor with the other factors at the
    current ``settings``; a red vertical line down each column marks the current setting,
    a dashed blue horizontal line across each row the current prediction. Column heads
    read, as MiniTab's, the factor's High, its current value in red brackets ``[Cur]`` and
    its Low; row heads the goal (Minimum / Maximum / Targ), ``y = ...`` and ``d = ...``.
    The panels are MiniTab's: boxed, without grid, ticks or tick labels (the heads give
    the values; hovering a curve reads it).

    Parameters
    ----------
    predict_by_response
        ``predict(frame) -> array`` per response (frame columns: factor names, uncoded).
    factors
        Factor dicts ``{name, low, high, unit}`` (the optimizer's search box).
    settings
        Current setting of each factor; default the centre.
    desirability
        Values to print as the optimizer reported them: ``{"composite": D,
        "individual": {response: d}}``; default computed from ``goals``.
    goals
        ``{response: {goal, lower, target, upper, weight, importance}}`` (MiniTab's
        response optimizer), used for the desirability curves and row heads.
    units
        Unit of each response, printed after ``y = ``.

    Returns
    -------
    plotly.graph_objects.Figure
        One trace per cell, row by row (composite first when ``goals``), column by
        column: the curve (name ``"<row> vs <factor>"``). Shapes: one dashed blue line
        across each row at its current value (name ``"current value"``, ``y0 == y1``),
        then one red line down each column at the factor's setting (name ``"current
        setting"``, ``x0 == x1``).
    """
    fs = as_factors(factors)
    if not predict_by_response:
        raise InputError("predict_by_response: give at least one response")
    cur = hold_values(fs, settings)
    for f in fs:
        if not (f.low <= cur[f.name] <= f.high):
            raise InputError(f"settings[{f.name!r}] = {cur[f.name]} is outside [{f.low}, {f.high}]")
    specs = {}
    if goals:
        unknown = [r for r in goals if r not in predict_by_response]
        if unknown:
            raise InputError(f"goals: no predict function for response(s) {unknown}")
        specs = {r: _goal(r, g) for r, g in goals.items()}
    units = dict(units or {})
    responses = list(predict_by_response)
    show_d = bool(specs)
    rows = (["Composite"] if show_d else []) + responses
    fig = make_subplots(
        rows=len(rows),
        cols=len(fs),
        shared_xaxes="columns",
        shared_yaxes="rows",
        horizontal_spacing=0.02,
        vertical_spacing=0.04,
    )
    # curves along each factor, the others at the current settings
    curves: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {r: [] for r in responses}
    at_cur = {}
    one = frame_for(fs, cur, {fs[0].name: [cur[fs[0].name]]})
    for r in responses:
        at_cur[r] = float(evaluate(predict_by_response[r], one, f"predict[{r}]")[0])
        for f in fs:
            xs = np.union1d(f.grid(n_points), [cur[f.name]])
            curves[r].append(
                (xs, evaluate(predict_by_response[r], frame_for(fs, cur, {f.name: xs})))
            )
    d_cur: dict[str, float] = {}
    d_curves: dict[str, list[np.ndarray]] = {}
    if show_d:
        for r, spec in specs.items():
            d_cur[r] = float(spec.desirability(np.array(at_cur[r])))
            d_curves[r] = [spec.desirability(y) for _, y in curves[r]]
        imp = [g.importance for g in specs.values()]
        comp_cur = composite([d_cur[r] for r in specs], imp)
        comp_curves = []
        for j in range(len(fs)):
            stacked = np.array([d_curves[r][j] for r in specs])  # (responses, points)
            comp_curves.append(np.array([composite(col, imp) for col in stacked.T]))
        if desirability:
            comp_cur = float(desirability.get("composite", comp_cur))
            d_cur.update({k: float(v) for k, v in desirability.get("individual", {}).items()})
    # one trace per cell (the curve); the current setting and value are drawn as MiniTab
    # draws them, one red line down each column and one dashed blue line across each row
    # (shapes: a trace per cell and line tripled the plot's drawing time in the browser)
    shapes = []
    for i, row in enumerate(rows, 1):
        if row == "Composite":
            cells = [(curves[responses[0]][j][0], comp_curves[j]) for j in range(len(fs))]
            ycur, (lo, hi) = comp_cur, (-0.05, 1.05)
        else:
            cells, ycur = curves[row], at_cur[row]
            allv = np.concatenate([ys for _, ys in cells] + [[ycur]])
            lo, hi = float(np.nanmin(allv)), float(np.nanmax(allv))
            pad = 0.08 * (hi - lo) if hi > lo else 0.05 * abs(hi) + 1e-9
            lo, hi = lo - pad, hi + pad
        for j, (f, (xs, ys)) in enumerate(zip(fs, cells, strict=True), 1):
            hover = f"{f.name} = %{{x:.4g}}<br>{row} = %{{y:.4g}}<extra></extra>"
            fig.add_trace(
                go.Scatter(
                    x=xs,
                    y=ys,
                    mode="lines",
                    line=dict(color=BLUE, width=2),
                    name=f"{row} vs {f.name}",
                    showlegend=False,
                    hovertemplate=hover,
                ),
                row=i,
                col=j,
            )
            fig.update_xaxes(**axis_range(f), row=i, col=j)
        fig.update_yaxes(range=[lo, hi], row=i)
        first, last = fig.get_subplot(i, 1), fig.get_subplot(i, len(fs))
        shapes.append(
            dict(
                type="line",
                name="current value",
                xref="paper",
                x0=first.xaxis.domain[0],
                x1=last.xaxis.domain[1],
                yref=first.yaxis.plotly_name.replace("axis", ""),
                y0=ycur,
                y1=ycur,
                line=dict(color=BLUE, width=1, dash="dash"),
                layer="below",
            )
        )
    top, bottom = (
        fig.get_subplot(1, 1).yaxis.domain[1],
        fig.get_subplot(len(rows), 1).yaxis.domain[0],
    )
    for j, f in enumerate(fs, 1):
        shapes.append(
            dict(
                type="line",
                name="current setting",
                xref=fig.get_subplot(len(rows), j).xaxis.plotly_name.replace("axis", ""),
                x0=cur[f.name],  # data units, a log axis's too (plotly.js shapes)
                x1=cur[f.name],
                yref="paper",
                y0=bottom,
                y1=top,
                line=dict(color=REF_COLOR, width=2),
            )
        )
    # MiniTab's panels: boxed, no grid, ticks or tick labels (the heads give High, Cur,
    # Low and y, d; hovering a curve reads it); not zoomable, so the ranges stay put
    fig.update_xaxes(showgrid=False, ticks="", showticklabels=False, fixedrange=True)
    fig.update_yaxes(showgrid=False, ticks="", showticklabels=False, fixedrange=True)
    fig.update_layout(shapes=shapes)
    # column heads: name, High, [Cur], Low (MiniTab's order)
    for j, f in enumerate(fs, 1):
        dom = fig.get_subplot(1, j).xaxis.domain
        unit = f" {f.unit}" if f.unit else ""
        fig.add_annotation(
            x=(dom[0] + dom[1]) / 2,
            y=1.0,
            xref="paper",
            yref="paper",
            yanchor="bottom",
            showarrow=False,
            align="center",
            font=dict(size=12),
            text=(
                f"<b>{f.name}</b>{unit}<br>High {fmt(f.high)}<br>"
                f"<span style='color:{REF_COLOR}'>Cur [{fmt(cur[f.name])}]</span><br>"
                f"Low {fmt(f.low)}"
            ),
        )
    # row heads: goal, y = ..., d = ...
    for i, row in enumerate(rows, 1):
        dom = fig.get_subplot(i, 1).yaxis.domain
        if row == "Composite":
            text = f"<b>Composite<br>Desirability</b><br>D = {comp_cur:.4f}"
        else:
            u = f" {units[row]}" if units.get(row) else ""
            text = f"<b>{row}</b>"
            if row in specs:
                g = specs[row]
                word = GOAL_WORDS[g.goal]
                text += f"<br>{word}: {fmt(g.target)}" if g.goal == "target" else f"<br>{word}"
            text += f"<br>y = {fmt(at_cur[row])}{u}"
            if row in d_cur:
                text += f"<br>d = {d_cur[row]:.4f}"
        fig.add_annotation(
            x=0.0,
            xshift=-45,
            y=(dom[0] + dom[1]) / 2,
            xref="paper",
            yref="paper",
            xanchor="right",
            showarrow=False,
            align="right",
            font=dict(size=12),
            text=text,
        )
    head = "Optimal" if desirability else "Current"
    corner = f"<b>{head}</b>" + (f"<br>D: {comp_cur:.4f}" if show_d else "")
    fig.add_annotation(
        x=0.0,
        xshift=-45,
        y=1.0,
        xref="paper",
        yref="paper",
        xanchor="right",
        yanchor="bottom",
        showarrow=False,
        align="right",
        text=corner,
    )
    styled(fig, title, height=150 * len(rows) + 190)
    fig.update_layout(margin=dict(l=190, t=140, r=30, b=50))
    return fig
