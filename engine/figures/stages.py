"""Follow-up stages on the contour plots: each stage's region and its optimum.

A follow-up (``damperlab follow-up``, ``followup.json``) is a list of stages, each with a
box in the original study's coded units (``region``: ``low``/``high`` per factor, in the
study's factor order) and an optimum (``optimum.settings``, uncoded). On a plot of one
factor pair the box is drawn as its projection on the pair: the rectangle between the
uncoded faces of the two plotted factors (a log factor's faces uncoded on its log scale,
so the rectangle sits where the axis puts those values), labelled ``stage k``, with the
stage's optimum marked. The projection does not depend on the values the other factors
are held at.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from itertools import combinations
from typing import Any

import numpy as np
import plotly.graph_objects as go

from engine.errors import InputError
from engine.factors import Coding
from engine.figures._common import PALETTE, as_factor, fmt

#: one colour per stage (stage k takes the palette's entry k - 1, cycling)
STAGE_COLORS = PALETTE
#: the one legend entry of the stages (and the legend group of all their traces)
LEGEND_NAME = "follow-up stages"
LEGEND_GROUP = "follow-up stages"


def _index(coding: Coding, factor: Mapping[str, Any] | Any, field: str) -> int:
    name = factor if isinstance(factor, str) else as_factor(factor, field).name
    if name not in coding.names:
        raise InputError(
            f"{field}: {name!r} is not a factor of the study ({', '.join(coding.names)})"
        )
    return coding.names.index(name)


def stage_boxes(
    stages: Sequence[Mapping[str, Any]], x_factor: Any, y_factor: Any, coding: Coding
) -> list[dict[str, Any]]:
    """Each stage's region projected on (x, y), uncoded: ``stage``, ``x`` (low, high),
    ``y`` (low, high), ``optimum`` ((x, y) or None), ``radius``. Stages without a region
    are skipped."""
    i, j = _index(coding, x_factor, "x_factor"), _index(coding, y_factor, "y_factor")
    out = []
    for s in stages or ():
        region = s.get("region") or {}
        if "low" not in region or "high" not in region:
            continue
        lo = coding.uncode(np.asarray(region["low"], dtype=float))
        hi = coding.uncode(np.asarray(region["high"], dtype=float))
        settings = (s.get("optimum") or {}).get("settings") or {}
        xn, yn = coding.names[i], coding.names[j]
        opt = (
            (float(settings[xn]), float(settings[yn]))
            if xn in settings and yn in settings
            else None
        )
        out.append(
            {
                "stage": int(s["stage"]),
                "x": (float(lo[i]), float(hi[i])),
                "y": (float(lo[j]), float(hi[j])),
                "optimum": opt,
                "radius": region.get("radius"),
            }
        )
    return out


def _clip(fig: go.Figure, axis: str, value: float) -> float:
    """``value`` kept inside the axis's range when the figure sets one (a label of a
    stage-1 box larger than the plot stays in sight; a log axis's range is in log10)."""
    layout = getattr(fig.layout, axis)
    rng = layout.range
    if rng is None:
        return value
    log = layout.type == "log"
    a, b = (10.0 ** float(v) for v in rng) if log else (float(v) for v in rng)
    return float(min(max(value, min(a, b)), max(a, b)))


def _position(fig: go.Figure, axis: str, value: float) -> float:
    """An annotation's coordinate of a data value: log10 of it on a log axis (plotly
    places annotations in the axis's own units there, traces in data units)."""
    return math.log10(value) if getattr(fig.layout, axis).type == "log" else value


def add_stage_regions(
    fig: go.Figure,
    stages: Sequence[Mapping[str, Any]] | None,
    x_factor: Mapping[str, Any] | str,
    y_factor: Mapping[str, Any] | str,
    coding: Coding,
    *,
    xaxis: str = "x",
    yaxis: str = "y",
    legend: bool = True,
) -> go.Figure:
    """Draw each follow-up stage's region (its box projected on the plotted pair, a dashed
    rectangle labelled ``stage k`` by an annotation in its upper left corner, kept inside
    the plot) and its optimum (a diamond) on a contour plot.

    ``stages``: the ``stages`` of ``followup.json`` (``region`` in the original study's
    coded units, ``optimum.settings`` uncoded); None or empty draws nothing. ``coding``:
    the original study's coding (:meth:`engine.study.Study.coding`). ``xaxis``/``yaxis``:
    the panel's axes (``"x3"``, ``"y3"`` in a subplot grid). The traces are named
    ``stage k`` (the boxes carry their labels, so the legend stays short: one entry,
    ``follow-up stages``, when ``legend``, shows or hides them all). Returns ``fig``,
    changed in place.
    """
    x, y = (
        f if isinstance(f, str) else as_factor(f, w).name
        for f, w in ((x_factor, "x_factor"), (y_factor, "y_factor"))
    )
    ax = "xaxis" + xaxis.removeprefix("x")
    ay = "yaxis" + yaxis.removeprefix("y")
    boxes = stage_boxes(stages or (), x, y, coding)
    if boxes and legend:
        fig.add_trace(
            go.Scatter(
                x=[None],
                y=[None],
                mode="lines",
                line=dict(color="#555", width=1.6, dash="dash"),
                name=LEGEND_NAME,
                legendgroup=LEGEND_GROUP,
                showlegend=True,
                xaxis=xaxis,
                yaxis=yaxis,
            )
        )
    for b in boxes:
        k = b["stage"]
        color = STAGE_COLORS[(k - 1) % len(STAGE_COLORS)]
        (x0, x1), (y0, y1) = b["x"], b["y"]
        radius = b["radius"]
        what = f"stage {k}" + (f" (radius {fmt(radius, 3)} coded)" if radius else "")
        fig.add_trace(
            go.Scatter(
                x=[x0, x1, x1, x0, x0],
                y=[y0, y0, y1, y1, y0],
                mode="lines",
                line=dict(color=color, width=1.6, dash="dash"),
                name=f"stage {k}",
                legendgroup=LEGEND_GROUP,
                showlegend=False,
                hovertemplate=what + "<extra></extra>",
                xaxis=xaxis,
                yaxis=yaxis,
            )
        )
        fig.add_annotation(
            x=_position(fig, ax, _clip(fig, ax, x0)),
            y=_position(fig, ay, _clip(fig, ay, y1)),
            xref=xaxis,
            yref=yaxis,
            text=f"stage {k}",
            showarrow=False,
            xanchor="left",
            yanchor="top",
            xshift=3,
            yshift=-3,
            font=dict(color=color, size=11),
            bgcolor="rgba(255,255,255,0.8)",
            borderpad=1,
        )
        if b["optimum"] is not None:
            ox, oy = b["optimum"]
            fig.add_trace(
                go.Scatter(
                    x=[ox],
                    y=[oy],
                    mode="markers",
                    marker=dict(
                        color=color, size=9, symbol="diamond", line=dict(color="black", width=1)
                    ),
                    name=f"stage {k}",
                    legendgroup=LEGEND_GROUP,
                    showlegend=False,
                    hovertemplate=(
                        f"stage {k} optimum: {x} = %{{x:.4g}}, {y} = %{{y:.4g}}<extra></extra>"
                    ),
                    xaxis=xaxis,
                    yaxis=yaxis,
                )
            )
    return fig


def add_stage_regions_to_pairs(
    fig: go.Figure,
    stages: Sequence[Mapping[str, Any]] | None,
    factors: Sequence[Mapping[str, Any]],
    coding: Coding,
) -> go.Figure:
    """:func:`add_stage_regions` on every panel of a
    :func:`engine.figures.contour_subsurfaces` figure: its k-th contour trace plots the
    k-th pair of ``itertools.combinations(factors, 2)``, on that trace's axes."""
    if not stages:
        return fig
    contours = [t for t in fig.data if isinstance(t, go.Contour)]
    pairs = list(combinations(factors, 2))
    if len(contours) != len(pairs):
        raise InputError(
            f"factors: {len(pairs)} pairs for a figure of {len(contours)} contour panels"
        )
    for k, ((x, y), trace) in enumerate(zip(pairs, contours, strict=True)):
        add_stage_regions(
            fig,
            stages,
            x,
            y,
            coding,
            xaxis=trace.xaxis or "x",
            yaxis=trace.yaxis or "y",
            legend=k == 0,
        )
    return fig
