"""Statistics figures drawn as MiniTab draws them: Pareto chart, four-in-one residuals,
main-effects and interaction plots, steepest-descent path, convergence trajectories."""

from __future__ import annotations

import string
from collections.abc import Callable, Mapping, Sequence
from itertools import combinations
from typing import Any

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from numpy.typing import ArrayLike
from plotly.subplots import make_subplots

from engine.errors import InputError
from engine.figures._common import (
    BLUE,
    GREY,
    PALETTE,
    RED,
    REF_COLOR,
    as_factors,
    evaluate,
    fmt,
    frame_for,
    hold_values,
    label,
    require_columns,
    styled,
)
from engine.figures._spec import figure, styled_layout, subplot_grid
from engine.rsm import dist

#: MiniTab's factor letters: A, B, ... without I
LETTERS = [c for c in string.ascii_uppercase if c != "I"]


def factor_name_box(letter_of: Mapping[str, str]) -> dict[str, Any]:
    """MiniTab's "Factor / Name" legend of a chart's letters, as a plotly annotation
    (right of the plot area): ``letter_of`` maps a factor's name to its letter."""
    rows = "<br>".join(f"{ltr}   {name}" for name, ltr in letter_of.items())
    return dict(
        x=1.02,
        y=1.0,
        xref="paper",
        yref="paper",
        xanchor="left",
        yanchor="top",
        align="left",
        showarrow=False,
        bordercolor="#999",
        borderwidth=1,
        text=f"<b>Factor  Name</b><br>{rows}",
    )


def term_letters(
    terms: Sequence[str], factor_names: Sequence[str] | None = None
) -> tuple[list[str], dict[str, str]]:
    """MiniTab's short term labels: ``Q1 -> A``, ``Q1*Q1 -> AA``, ``Q1*Q2 -> AB``.

    Parameters
    ----------
    terms
        Term names as MiniTab prints them (factors joined by ``*``).
    factor_names
        Factor order that fixes the letters (A is the first); default: the order in
        which the factors first appear in ``terms``. ``Blocks`` and names that are not
        factors are kept as they are.

    Returns
    -------
    labels, letter_of
        The label of every term, and the letter of every factor.
    """
    if factor_names is None:
        seen: list[str] = []
        for term in terms:
            if term == "Blocks" or term.startswith("Block"):
                continue
            for part in term.split("*"):
                if part not in seen:
                    seen.append(part)
        factor_names = seen
    if len(factor_names) > len(LETTERS):
        raise InputError(f"factor_names: at most {len(LETTERS)} factors can be lettered")
    letter_of = {name: LETTERS[i] for i, name in enumerate(factor_names)}
    labels = []
    for term in terms:
        parts = term.split("*")
        labels.append(
            "".join(letter_of[p] for p in parts) if all(p in letter_of for p in parts) else term
        )
    return labels, letter_of


def pareto_chart(
    terms: Sequence[str],
    abs_t: ArrayLike,
    t_crit: float,
    alpha: float = 0.05,
    response: str = "",
    *,
    letters: bool = True,
    factor_names: Sequence[str] | None = None,
) -> go.Figure:
    """Pareto chart of the standardized effects, as MiniTab draws it.

    Horizontal bars of ``|t|`` sorted with the largest at the top, a red vertical line at
    ``t_crit`` labelled with its value, bars beyond the line in blue, the others grey.

    Parameters
    ----------
    terms
        Term names (``Q1``, ``Q1*Q1``, ``Q1*Q2``, ``Blocks``); the constant must be left out.
    abs_t
        Absolute t-values of the terms (the standardized effects), same length as ``terms``.
    t_crit
        Reference value ``t(1 - alpha/2, error DF)``.
    alpha
        Significance level shown in the title.
    response
        Response name for the title.
    letters
        True (default, MiniTab's style): bars labelled A, B, AB, AA ... and a box on the
        right maps each letter to its factor; False: the term names themselves.
    factor_names
        Factor order for the letters (see :func:`term_letters`).

    Returns
    -------
    plotly.graph_objects.Figure
        One bar trace; the reference line is ``layout.shapes[0]`` (``x0 == x1 == t_crit``).
    """
    if not 0 < alpha < 1:
        raise InputError(f"alpha: must be in (0, 1), got {alpha}")
    terms = [str(t) for t in terms]
    t = np.abs(np.asarray(abs_t, dtype=float).reshape(-1))
    if t.size != len(terms) or t.size == 0:
        raise InputError(f"abs_t: need one value per term ({len(terms)}), got {t.size}")
    if not np.all(np.isfinite(t)):
        raise InputError("abs_t: values must be finite")
    if not (np.isfinite(t_crit) and t_crit > 0):
        raise InputError(f"t_crit: must be a positive number, got {t_crit}")
    shown, letter_of = term_letters(terms, factor_names) if letters else (terms, {})
    order = np.argsort(-t, kind="stable")  # largest first
    # plotly draws the first category at the bottom: reverse so the largest is on top
    ys = [shown[i] for i in order][::-1]
    xs = t[order][::-1]
    colors = [BLUE if v > t_crit else GREY for v in xs]
    bar = dict(
        type="bar",
        x=xs,
        y=ys,
        orientation="h",
        marker=dict(color=colors, line=dict(color="#30475e", width=0.5)),
        customdata=[terms[i] for i in order][::-1],
        hovertemplate="%{customdata}: |t| = %{x:.3f}<extra></extra>",
        showlegend=False,
    )
    vline = dict(
        type="line",
        x0=float(t_crit),
        x1=float(t_crit),
        xref="x",
        y0=0,
        y1=1,
        yref="y domain",
        line=dict(color=REF_COLOR, width=2, dash="dash"),
    )
    notes = [
        dict(
            x=float(t_crit),
            y=1.0,
            yref="paper",
            yanchor="bottom",
            text=f"{t_crit:.3f}",
            showarrow=False,
            font=dict(color=REF_COLOR),
        )
    ]
    if letter_of:
        notes.append(factor_name_box(letter_of))
    sub = f"(response is {response}, α = {alpha:g})" if response else f"(α = {alpha:g})"
    layout = styled_layout(
        {},
        f"Pareto Chart of the Standardized Effects<br><sup>{sub}</sup>",
        height=max(320, 80 + 28 * len(terms)),
        axes={
            "xaxis": dict(title=dict(text="Standardized Effect"), rangemode="tozero"),
            "yaxis": dict(title=dict(text="Term"), type="category"),
        },
        shapes=[vline],
        annotations=notes,
        margin=dict(r=150 if letter_of else 30),
    )
    return figure([bar], layout)


def pareto_of_fit(
    fit: Any,
    response: str | None = None,
    *,
    confidence: float | None = None,
    letters: bool = True,
) -> go.Figure:
    """The Pareto chart of a fitted model with alpha = 1 - confidence.

    ``fit`` is an :class:`engine.rsm.RSMFit`; ``confidence`` (percent) defaults to
    the fit's own, so the reference line t(1 - alpha/2, error DF) and the alpha in
    the title follow the confidence level the analysis uses (MiniTab: 95 % ->
    alpha 0.05). ``response`` defaults to the fit's response.
    """
    from engine.rsm.fit import check_confidence

    conf = fit.confidence if confidence is None else check_confidence(confidence)
    alpha = round(1 - conf / 100, 12)
    terms, abs_t, t_crit = fit.pareto(alpha)
    return pareto_chart(
        terms,
        abs_t,
        t_crit,
        alpha,
        fit.response if response is None else response,
        letters=letters,
        factor_names=list(fit.factor_names),
    )


def four_in_one(
    residuals: ArrayLike,
    fits: ArrayLike,
    order: ArrayLike | None = None,
    kind: str = "Standardized",
    response: str = "",
) -> go.Figure:
    """MiniTab's four-in-one residual plots.

    Normal probability plot (``scipy.stats.probplot``'s points and fitted line, by
    :func:`engine.rsm.dist.normal_probability`; y on a probability scale in percent),
    residuals versus fits (zero line), histogram, residuals versus observation order
    (connected points).

    Parameters
    ----------
    residuals, fits
        Residuals (of the ``kind`` named) and fitted values, one per run.
    order
        Observation (run) order; default 1..n in the given order.
    kind
        ``"Standardized"``, ``"Deleted"`` or ``"Regular"``: the axis label.
    response
        Response name for the title.

    Returns
    -------
    plotly.graph_objects.Figure
        2x2 subplots; traces: normal points, normal line, versus fits, histogram, versus order.
    """
    r = np.asarray(residuals, dtype=float).reshape(-1)
    yhat = np.asarray(fits, dtype=float).reshape(-1)
    if r.size < 3 or yhat.size != r.size:
        raise InputError(
            f"residuals/fits: need >= 3 runs of equal length, got {r.size}, {yhat.size}"
        )
    if kind not in ("Standardized", "Deleted", "Regular"):
        raise InputError(f"kind: one of Standardized, Deleted, Regular, got {kind!r}")
    obs = np.arange(1, r.size + 1) if order is None else np.asarray(order, dtype=float).reshape(-1)
    if obs.size != r.size:
        raise InputError(f"order: need {r.size} values, got {obs.size}")
    rlabel = "Residual" if kind == "Regular" else f"{kind} Residual"
    osm, osr, slope, intercept = dist.normal_probability(r)
    layout, refs = subplot_grid(
        2,
        2,
        titles=("Normal Probability Plot", "Versus Fits", "Histogram", "Versus Order"),
        horizontal_spacing=0.11,
        vertical_spacing=0.22,  # room for row 1's axis titles below the row-2 titles
    )
    marker = dict(color=BLUE, size=7, line=dict(color="white", width=0.5))
    q = np.array([osm.min() - 0.3, osm.max() + 0.3])
    pct = np.array([1, 5, 10, 20, 30, 50, 70, 80, 90, 95, 99])
    srt = np.argsort(obs, kind="stable")
    traces = [
        dict(type="scatter", x=osr, y=osm, mode="markers", marker=marker, name="residuals"),
        dict(
            type="scatter",
            x=slope * q + intercept,
            y=q,
            mode="lines",
            line=dict(color=RED),
            name="fit",
        ),
        dict(type="scatter", x=yhat, y=r, mode="markers", marker=marker),
        dict(type="histogram", x=r, marker=dict(color=BLUE, line=dict(color="white", width=1))),
        dict(
            type="scatter",
            x=obs[srt],
            y=r[srt],
            mode="lines+markers",
            marker=marker,
            line=dict(color=BLUE),
        ),
    ]
    for trace, cell in zip(traces, (0, 0, 1, 2, 3), strict=True):
        trace["xaxis"], trace["yaxis"] = refs[cell]
    (x1, y1), (x2, y2), (x3, y3), (x4, y4) = (("xaxis" + x[1:], "yaxis" + y[1:]) for x, y in refs)

    def titled(text: str, **kw: Any) -> dict[str, Any]:
        return dict(title=dict(text=text), **kw)

    axes = {
        y1: titled("Percent", tickvals=dist.norm_ppf(pct / 100), ticktext=[str(p) for p in pct]),
        x1: titled(rlabel),
        x2: titled("Fitted Value"),
        y2: titled(rlabel),
        x3: titled(rlabel),
        y3: titled("Frequency"),
        x4: titled("Observation Order"),
        y4: titled(rlabel),
    }
    zero = dict(type="line", x0=0, x1=1, y0=0, y1=0, line=dict(color=GREY, dash="dash"))
    shapes = [
        {**zero, "xref": f"{refs[1][0]} domain", "yref": refs[1][1]},
        {**zero, "xref": f"{refs[3][0]} domain", "yref": refs[3][1]},
    ]
    title = f"Residual Plots for {response}" if response else "Residual Plots"
    small = dict(title=dict(font=dict(size=12), standoff=4))
    annotations = [{**a, "font": {"size": 13}} for a in layout.pop("annotations")]
    styled_layout(
        layout,
        title,
        height=640,
        axes=axes,
        after={"x": small, "y": small},
        shapes=shapes,
        annotations=annotations,
        showlegend=False,
    )
    return figure(traces, layout)


def _curves(predict, factors, held, n):
    """For each factor: its grid and the prediction along it, the others held."""
    out = {}
    for f in factors:
        xs = f.grid(n)
        out[f.name] = (xs, evaluate(predict, frame_for(factors, held, {f.name: xs})))
    return out


def main_effects(
    predict: Callable[[pd.DataFrame], Any],
    factors: Sequence[Mapping[str, Any]],
    hold: Mapping[str, float] | None = None,
    response: str = "",
    n_points: int = 41,
) -> go.Figure:
    """Main-effects plot for fitted means: the prediction along each factor, others held.

    One panel per factor, shared y axis; a dashed grey line at the prediction at the
    hold point (MiniTab's reference line at the mean). For a quadratic model MiniTab
    draws the fitted curve through the levels; here the curve is drawn on ``n_points``.

    Returns
    -------
    plotly.graph_objects.Figure
        One line trace per factor.
    """
    fs = as_factors(factors)
    held = hold_values(fs, hold)
    ref = float(evaluate(predict, frame_for(fs, held, {fs[0].name: [held[fs[0].name]]}))[0])
    fig = make_subplots(rows=1, cols=len(fs), shared_yaxes=True, horizontal_spacing=0.03)
    for j, (f, (xs, ys)) in enumerate(
        zip(fs, _curves(predict, fs, held, n_points).values(), strict=True), 1
    ):
        fig.add_trace(
            go.Scatter(x=xs, y=ys, mode="lines", line=dict(color=BLUE, width=2.5), name=f.name),
            row=1,
            col=j,
        )
        fig.add_trace(
            go.Scatter(
                x=[f.low, f.centre, f.high],
                y=np.interp([f.low, f.centre, f.high], xs, ys),
                mode="markers",
                marker=dict(color=BLUE, size=8),
                hoverinfo="skip",
            ),
            row=1,
            col=j,
        )
        fig.add_hline(y=ref, line=dict(color=GREY, dash="dash"), row=1, col=j)
        fig.update_xaxes(title_text=f.label, row=1, col=j)
    fig.update_yaxes(title_text=f"Mean of {response}" if response else "Fitted mean", row=1, col=1)
    title = f"Main Effects Plot for {response}" if response else "Main Effects Plot"
    styled(fig, f"{title}<br><sup>Fitted Means</sup>", height=380)
    fig.update_layout(showlegend=False)
    return fig


def interaction_plot(
    predict: Callable[[pd.DataFrame], Any],
    factors: Sequence[Mapping[str, Any]],
    hold: Mapping[str, float] | None = None,
    response: str = "",
    n_points: int = 41,
) -> go.Figure:
    """Interaction plot for fitted means: for every factor pair (X, W), the prediction along
    X with W at its low (blue, solid) and high (red, dashed) level, the others held.

    Returns
    -------
    plotly.graph_objects.Figure
        One panel per pair (``k(k-1)/2``), two line traces per panel.
    """
    fs = as_factors(factors, minimum=2)
    held = hold_values(fs, hold)
    pairs = list(combinations(range(len(fs)), 2))
    ncols = min(3, len(pairs))
    nrows = -(-len(pairs) // ncols)
    titles = [f"{fs[i].name} × {fs[j].name}" for i, j in pairs]
    fig = make_subplots(
        rows=nrows,
        cols=ncols,
        subplot_titles=titles,
        vertical_spacing=0.2,
        shared_yaxes="all",
        horizontal_spacing=0.04,
    )
    for k, (i, j) in enumerate(pairs):
        r, c = divmod(k, ncols)
        x, w = fs[i], fs[j]
        xs = x.grid(n_points)
        for level, color, dash in ((w.low, BLUE, "solid"), (w.high, RED, "dash")):
            ys = evaluate(
                predict, frame_for(fs, held, {x.name: xs, w.name: np.full(xs.size, level)})
            )
            fig.add_trace(
                go.Scatter(
                    x=xs,
                    y=ys,
                    mode="lines",
                    line=dict(color=color, dash=dash, width=2.5),
                    name=f"{w.name} = {fmt(level)}",
                    legendgroup=f"{k}",
                    legendgrouptitle_text=titles[k] if level == w.low else None,
                ),
                row=r + 1,
                col=c + 1,
            )
        fig.update_xaxes(title_text=x.label, row=r + 1, col=c + 1)
        if c == 0:
            fig.update_yaxes(title_text=response or "Fitted mean", row=r + 1, col=1)
    title = f"Interaction Plot for {response}" if response else "Interaction Plot"
    styled(fig, f"{title}<br><sup>Fitted Means</sup>", height=340 * nrows + 80)
    fig.update_layout(legend=dict(groupclick="toggleitem"), margin=dict(t=100))
    return fig


def _stacked(
    frame: pd.DataFrame,
    x_col: str,
    columns: Sequence[str],
    units: Mapping[str, str] | None,
    x_title: str,
    title: str,
    group_col: str | None = None,
    ncols: int = 1,
) -> go.Figure:
    """One panel per column of ``frame`` against ``x_col`` (shared x), lines per group."""
    units = dict(units or {})
    nrows = -(-len(columns) // ncols)
    fig = make_subplots(
        rows=nrows,
        cols=ncols,
        shared_xaxes=True,
        vertical_spacing=min(0.08, 0.5 / nrows),
        horizontal_spacing=0.12,
    )
    groups = [(None, frame)] if group_col is None else list(frame.groupby(group_col, sort=False))
    for g, (gname, sub) in enumerate(groups):
        sub = sub.sort_values(x_col)
        for k, col in enumerate(columns):
            r, c = divmod(k, ncols)
            fig.add_trace(
                go.Scatter(
                    x=sub[x_col],
                    y=sub[col],
                    mode="lines+markers",
                    marker=dict(size=5),
                    line=dict(color=PALETTE[g % len(PALETTE)], width=2),
                    name=str(gname) if gname is not None else col,
                    legendgroup=str(gname),
                    showlegend=gname is not None and k == 0,
                ),
                row=r + 1,
                col=c + 1,
            )
            fig.update_yaxes(title_text=label(col, units.get(col)), row=r + 1, col=c + 1)
    for c in range(ncols):
        fig.update_xaxes(title_text=x_title, row=nrows, col=c + 1)
    styled(fig, title, height=max(360, 170 * nrows + 90))
    if group_col is None:
        fig.update_layout(showlegend=False)
    return fig


def path_plot(
    path: pd.DataFrame,
    factors: Sequence[str] | None = None,
    predicted: str = "predicted",
    radius: str = "radius",
    units: Mapping[str, str] | None = None,
    response: str = "",
    title: str = "Path of steepest descent",
) -> go.Figure:
    """Steepest-descent (or ridge) path: each factor setting and the predicted response
    against the radius from the design centre (coded units), one stacked panel each.

    Parameters
    ----------
    path
        Columns ``radius``, the factor settings (uncoded) and ``predicted``.
    factors
        Factor columns to draw; default every column but ``radius`` and ``predicted``.
    units
        Unit of each column for the axis labels.

    Returns
    -------
    plotly.graph_objects.Figure
        One trace per panel (``len(factors) + 1``), the predicted response last.
    """
    require_columns(path, [radius, predicted], "path")
    cols = (
        [c for c in path.columns if c not in (radius, predicted)]
        if factors is None
        else list(factors)
    )
    require_columns(path, cols, "path")
    frame = path.rename(columns={predicted: response or predicted})
    ycols = [*cols, response or predicted]
    return _stacked(frame, radius, ycols, units, "Radius (coded units)", title)


def convergence_trajectories(
    traj: pd.DataFrame,
    params: Sequence[str] | None = None,
    objective: str = "objective",
    iteration: str = "iteration",
    units: Mapping[str, str] | None = None,
    group: str | None = None,
    title: str = "Convergence of the nonlinear search",
) -> go.Figure:
    """Parameter and objective trends against the iteration (the paper's Figure 10).

    Parameters
    ----------
    traj
        Columns ``iteration``, one per parameter, ``objective`` (and ``group``, e.g. the
        starting point A/B, to overlay several searches).
    params
        Parameter columns; default every column but iteration, objective and group.
    units
        Unit of each column (e.g. ``{"Q1": "l/min", "objective": "dB"}``).

    Returns
    -------
    plotly.graph_objects.Figure
        A 2-column grid with one panel per parameter and one for the objective (last).
    """
    require_columns(traj, [iteration, objective], "traj")
    skip = {iteration, objective, group}
    cols = [c for c in traj.columns if c not in skip] if params is None else list(params)
    require_columns(traj, cols, "traj")
    if group is not None:
        require_columns(traj, [group], "traj")
    ncols = 2 if len(cols) + 1 > 2 else 1
    return _stacked(traj, iteration, [*cols, objective], units, "Iteration", title, group, ncols)
