"""Response-surface figures: contour (sub-)surfaces, 3D surface, slices and isosurfaces of
3+ factors, and the overlaid contour plot of the feasible region.

Every function takes ``predict(frame) -> array``: ``frame`` has one column per factor
(uncoded units, the names of the factor dicts) and one row per point. The grids follow
plotly's convention ``z[i, j] = predict(x = xs[j], y = ys[i])``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from itertools import combinations
from typing import Any

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from engine.errors import InputError
from engine.figures._common import (
    COLORSCALE,
    GREEN,
    PALETTE,
    Factor,
    add_band_legend,
    as_factor,
    as_factors,
    axis_range,
    band_legend,
    band_legend_traces,
    band_levels,
    contour_levels,
    evaluate,
    fmt,
    frame_for,
    grid_values,
    hold_values,
    nice_levels,
    styled,
)
from engine.figures._spec import (
    array,
    figure,
    merge,
    named_scale,
    styled_layout,
    subplot_grid,
)

Predict = Callable[[pd.DataFrame], Any]
#: a horizontal legend at the bottom of the figure, below the x-axis title
BOTTOM_LEGEND = dict(orientation="h", yref="container", y=0.01, yanchor="bottom", x=0)
#: one colour per response of an overlaid contour (the palette without the feasible green)
LIMIT_COLORS = tuple(c for c in (*PALETTE[1:], PALETTE[0]) if c != GREEN)
#: the legend of levels right of a banded contour plot (as MiniTab places it)
SIDE_LEGEND = dict(orientation="v", x=1.02, xanchor="left", y=1.0, yanchor="top")


def _bands(z: np.ndarray, levels, zrange) -> dict[str, Any]:
    """The bands of a banded contour plot over ``z`` (or ``zrange``) at ``levels``
    (default: a handful of round levels); :func:`band_legend` plus the contour settings."""
    zs = np.asarray(z, dtype=float)
    lo, hi = zrange if zrange is not None else (float(np.nanmin(zs)), float(np.nanmax(zs)))
    if levels is None or np.isscalar(levels):
        lv = band_levels(lo, hi, 6 if levels is None else int(levels))
    else:
        lv = np.sort(np.asarray(levels, dtype=float))
    bands = band_legend(lo, hi, lv)
    size = float(np.diff(lv).mean()) if lv.size > 1 else max(hi - lo, 1e-12)
    bands["contours"] = dict(
        autocontour=False, contours=dict(start=float(lv[0]), end=float(lv[-1]), size=size)
    )
    bands["levels"] = lv
    return bands


def _held_text(factors: Sequence[Factor], held: Mapping[str, float], skip: set[str]) -> str:
    parts = [
        f"{f.name} = {fmt(held[f.name])} {f.unit}".strip() for f in factors if f.name not in skip
    ]
    return ("Hold values: " + ", ".join(parts)) if parts else ""


def _points(fig, mark_points, optimum, x: Factor, y: Factor, row=None, col=None, legend=True):
    for trace in _point_traces(mark_points, optimum, x, y, legend):
        fig.add_trace(trace, row=row, col=col)


def _point_traces(mark_points, optimum, x: Factor, y: Factor, legend=True) -> list[dict]:
    """Marker traces (dicts) of the design points (open circles; a ``Compensable``
    column's False rows as red crosses: runs whose re-shim could not hold the force curve)
    and the optimum (when given)."""
    out = []
    if mark_points is not None:
        if x.name not in mark_points or y.name not in mark_points:
            raise InputError(f"mark_points: needs columns {x.name!r} and {y.name!r}")
        bad = (
            (mark_points["Compensable"] == False).to_numpy()  # noqa: E712
            if "Compensable" in mark_points
            else np.zeros(len(mark_points), dtype=bool)
        )
        good = mark_points[~bad]
        out.append(
            dict(
                type="scatter",
                x=array(good[x.name]),
                y=array(good[y.name]),
                mode="markers",
                marker=dict(color="black", size=7, symbol="circle-open", line=dict(width=1.5)),
                name="design points",
                legendgroup="points",
                showlegend=legend,
            )
        )
        if bad.any():
            out.append(
                dict(
                    type="scatter",
                    x=array(mark_points[x.name][bad]),
                    y=array(mark_points[y.name][bad]),
                    mode="markers",
                    marker=dict(color="crimson", size=8, symbol="x-thin", line=dict(width=2)),
                    name="not compensable",
                    legendgroup="not compensable",
                    showlegend=legend,
                )
            )
    if optimum is not None:
        if x.name not in optimum or y.name not in optimum:
            raise InputError(f"optimum: needs values of {x.name!r} and {y.name!r}")
        out.append(
            dict(
                type="scatter",
                x=[optimum[x.name]],
                y=[optimum[y.name]],
                mode="markers",
                marker=dict(
                    color="#ffd21f", size=16, symbol="star", line=dict(color="black", width=1.5)
                ),
                name="optimum",
                legendgroup="optimum",
                showlegend=legend,
            )
        )
    return out


def _contour_trace(xs, ys, z, levels, response, **kw) -> go.Contour:
    return go.Contour(
        x=xs,
        y=ys,
        z=z,
        contours_coloring="heatmap",
        contours_showlabels=True,
        contours_labelfont=dict(size=10, color="#222"),
        line=dict(width=0.6, color="rgba(40,40,40,0.5)"),
        hovertemplate="%{x:.4g}, %{y:.4g}: " + (response or "y") + " = %{z:.4g}<extra></extra>",
        **contour_levels(levels),
        **kw,
    )


def _contour_dict(xs, ys, z, response, **kw) -> dict[str, Any]:
    """:func:`_contour_trace` (no levels) as a trace dict."""
    return dict(
        type="contour",
        x=xs,
        y=ys,
        z=z,
        contours=dict(coloring="heatmap", showlabels=True, labelfont=dict(size=10, color="#222")),
        line=dict(width=0.6, color="rgba(40,40,40,0.5)"),
        hovertemplate="%{x:.4g}, %{y:.4g}: " + (response or "y") + " = %{z:.4g}<extra></extra>",
        **kw,
    )


def _pair_grid(predict, x_factor, y_factor, hold, factors, n_grid):
    """Factors x, y, every factor, the held values, and (xs, ys, z) of ``grid_values``."""
    x, y = as_factor(x_factor, "x_factor"), as_factor(y_factor, "y_factor")
    if x.name == y.name:
        raise InputError(f"x_factor and y_factor must differ, both are {x.name!r}")
    if factors is not None:
        fs = as_factors(factors)
        fs = [x if f.name == x.name else y if f.name == y.name else f for f in fs]
        held = hold_values(fs, hold)
    else:
        held = {k: float(v) for k, v in (hold or {}).items() if k not in (x.name, y.name)}
        fs = [x, y, *(Factor(k, v - 1.0, v + 1.0) for k, v in held.items())]
        held.update({x.name: x.centre, y.name: y.centre})
    return x, y, fs, held, grid_values(predict, fs, held, x, y, n_grid)


def contour_plot(
    predict: Predict,
    x_factor: Mapping[str, Any],
    y_factor: Mapping[str, Any],
    hold: Mapping[str, float] | None = None,
    *,
    factors: Sequence[Mapping[str, Any]] | None = None,
    n_grid: int = 41,
    response: str = "",
    unit: str = "",
    levels: int | Sequence[float] | None = None,
    mark_points: pd.DataFrame | None = None,
    optimum: Mapping[str, float] | None = None,
    zrange: tuple[float, float] | None = None,
    banded: bool = True,
) -> go.Figure:
    """Contour plot of the response over one factor pair, the other factors held.

    ``banded`` (the default, as MiniTab draws it): flat colour bands between a handful of
    round contour levels with a legend of the levels (``< 6``, ``6 – 6.5``, ...) instead
    of a colour bar; ``banded=False``: a continuous colour map with a colour bar.

    Parameters
    ----------
    predict
        ``predict(frame) -> array`` (see module docstring).
    x_factor, y_factor
        Factor dicts ``{name, low, high, unit}``: the plotted ranges.
    hold
        Values of the other factors (every factor ``predict`` needs besides x and y).
        With ``factors`` given, missing hold values default to the centre of their range.
    factors
        All factor dicts (optional; makes ``hold`` default to the centre).
    levels
        Number of contour levels, or the (evenly spaced) contour values; default automatic.
    mark_points, optimum
        Design points (a DataFrame with the factor columns) and the optimum (a dict) to mark.
    zrange
        Fixed colour range (for sliders, so the colours do not jump).

    Returns
    -------
    plotly.graph_objects.Figure
        ``data[0]`` is the contour with ``z[i, j] = predict(xs[j], ys[i])``; when banded,
        one legend entry per band follows (traces named by their band), then the markers.
    """
    x, y, fs, held, (xs, ys, z) = _pair_grid(predict, x_factor, y_factor, hold, factors, n_grid)
    ztitle = f"{response} [{unit}]" if unit else response
    if banded:
        b = _bands(z, levels, zrange)
        trace = _contour_trace(
            xs,
            ys,
            z,
            None,
            response,
            colorscale=b["colorscale"],
            zmin=b["cmin"],
            zmax=b["cmax"],
            showscale=False,
            **b["contours"],
        )
    else:
        extra = {} if zrange is None else {"zmin": zrange[0], "zmax": zrange[1]}
        trace = _contour_trace(
            xs,
            ys,
            z,
            levels,
            response,
            colorscale=COLORSCALE,
            colorbar=dict(title=dict(text=ztitle)),
            **extra,
        )
    fig = go.Figure(trace)
    if banded:
        add_band_legend(fig, b, ztitle)
    _points(fig, mark_points, optimum, x, y)
    sub = _held_text(fs, held, {x.name, y.name})
    title = f"Contour Plot of {response} vs {y.name}, {x.name}" if response else "Contour Plot"
    styled(fig, title + (f"<br><sup>{sub}</sup>" if sub else ""), height=480)
    fig.update_xaxes(title_text=x.label, **axis_range(x))
    fig.update_yaxes(title_text=y.label, **axis_range(y))
    if banded:
        fig.update_layout(legend=SIDE_LEGEND, margin=dict(r=150))
    else:
        fig.update_layout(legend=BOTTOM_LEGEND, margin=dict(b=95))
    return fig


def contour_subsurfaces(
    predict: Predict,
    factors: Sequence[Mapping[str, Any]],
    hold: Mapping[str, float] | None = None,
    n_grid: int = 41,
    response: str = "",
    levels: int | Sequence[float] | None = None,
    mark_points: pd.DataFrame | None = None,
    optimum: Mapping[str, float] | None = None,
    unit: str = "",
    ncols: int | None = None,
    banded: bool = True,
) -> go.Figure:
    """Contour sub-surfaces for every factor pair, the others held (the paper's Figure 7).

    All panels share one colour scale (``layout.coloraxis``) so equal colours mean equal
    response: banded by default (one legend of levels for every panel, as MiniTab),
    continuous with a colour bar with ``banded=False``. Design points and the optimum
    are marked when given.

    Parameters
    ----------
    factors
        Two or more factor dicts ``{name, low, high, unit}``.
    hold
        Hold values of the factors not plotted in a panel; default the centre of each range.
    levels
        Number of contour levels or the contour values (applied to every panel).

    Returns
    -------
    plotly.graph_objects.Figure
        One contour trace per pair, in ``itertools.combinations`` order, then markers.
    """
    fs = as_factors(factors, minimum=2)
    held = hold_values(fs, hold)
    pairs = list(combinations(fs, 2))
    ncols = int(ncols or min(3, len(pairs)))
    nrows = -(-len(pairs) // ncols)
    grids = [grid_values(predict, fs, held, x, y, n_grid) for x, y in pairs]
    titles = []
    for x, y in pairs:
        rest = [f for f in fs if f.name not in (x.name, y.name)]
        titles.append(
            f"{y.name} vs {x.name}"
            + ("<br>" + ", ".join(f"{f.name} = {fmt(held[f.name])}" for f in rest) if rest else "")
        )
    layout, refs = subplot_grid(
        nrows,
        ncols,
        titles=titles,
        horizontal_spacing=0.1,
        vertical_spacing=0.22 if nrows > 1 else 0.1,
    )
    zs = np.concatenate([g[2].ravel() for g in grids])
    zmin, zmax = float(np.nanmin(zs)), float(np.nanmax(zs))
    ztitle = f"{response} [{unit}]" if unit else response
    if banded:
        b = _bands(zs, levels, None)
        lv = b["contours"]
    else:
        lv = contour_levels(levels)
        if not lv:  # the same round levels on every panel
            lv = nice_levels(zmin, zmax)
    data: list[dict[str, Any]] = []
    for k, ((x, y), (xs, ys, z)) in enumerate(zip(pairs, grids, strict=True)):
        xr, yr = refs[k]
        trace = _contour_dict(xs, ys, z, response, coloraxis="coloraxis")
        merge(trace, lv)
        trace["xaxis"], trace["yaxis"] = xr, yr
        data.append(trace)
        merge(layout["xaxis" + xr[1:]], {"title": {"text": x.label}, **axis_range(x)})
        merge(layout["yaxis" + yr[1:]], {"title": {"text": y.label}, **axis_range(y)})
    if banded:
        data += band_legend_traces(b, ztitle)
    for k, (x, y) in enumerate(pairs):
        for trace in _point_traces(mark_points, optimum, x, y, legend=k == 0):
            trace["xaxis"], trace["yaxis"] = refs[k]
            data.append(trace)
    if banded:
        layout["coloraxis"] = dict(
            colorscale=b["colorscale"], cmin=b["cmin"], cmax=b["cmax"], showscale=False
        )
    else:
        layout["coloraxis"] = dict(
            colorscale=named_scale(COLORSCALE),
            cmin=zmin,
            cmax=zmax,
            colorbar=dict(title=dict(text=ztitle)),
        )
    title = f"Contour sub-surfaces of {response}" if response else "Contour sub-surfaces"
    styled_layout(layout, title, height=360 * nrows + 110, width=None)
    if banded:
        merge(layout, dict(legend=SIDE_LEGEND, margin=dict(t=110, r=150)))
    else:
        merge(layout, dict(legend=BOTTOM_LEGEND, margin=dict(t=110, b=95)))
    for note in layout.get("annotations", []):
        note["font"] = {**note["font"], "size": 12}
    return figure(data, layout)


def surface_3d(
    predict: Predict,
    x_factor: Mapping[str, Any],
    y_factor: Mapping[str, Any],
    hold: Mapping[str, float] | None = None,
    *,
    factors: Sequence[Mapping[str, Any]] | None = None,
    n_grid: int = 41,
    response: str = "",
    unit: str = "",
    mark_points: pd.DataFrame | None = None,
    observed: str | None = None,
    near: float | None = 0.1,
) -> go.Figure:
    """3D surface plot of the response over one factor pair, the other factors held.

    ``mark_points`` with an ``observed`` column (the measured response) adds the runs as
    3D points: only those whose held factors lie within ``near`` of each held factor's
    range from its hold value (the runs on the drawn slice; ``near=None``: every run),
    and the legend says so. The z axis spans the surface and those runs (nothing cut).
    ``hold`` and ``factors`` as in :func:`contour_plot`.

    Returns
    -------
    plotly.graph_objects.Figure
        ``data[0]`` is a ``go.Surface`` with ``z[i, j] = predict(xs[j], ys[i])``.
    """
    base = contour_plot(
        predict, x_factor, y_factor, hold, factors=factors, n_grid=n_grid, banded=False
    )
    x, y = as_factor(x_factor), as_factor(y_factor)
    c = base.data[0]
    zt = f"{response} [{unit}]" if unit else (response or "response")
    fig = go.Figure(
        go.Surface(
            x=c.x,
            y=c.y,
            z=c.z,
            colorscale=COLORSCALE,
            colorbar=dict(title=dict(text=zt)),
            contours=dict(z=dict(show=True, usecolormap=True, project_z=True, width=1)),
            hovertemplate="%{x:.4g}, %{y:.4g}: %{z:.4g}<extra></extra>",
        )
    )
    zs = [float(np.nanmin(c.z)), float(np.nanmax(c.z))]
    if mark_points is not None and observed is not None:
        pts, what = _near_slice(mark_points, factors, hold, {x.name, y.name}, near)
        zs += [float(v) for v in pts[observed] if np.isfinite(v)]
        fig.add_trace(
            go.Scatter3d(
                x=pts[x.name],
                y=pts[y.name],
                z=pts[observed],
                mode="markers",
                marker=dict(color="black", size=4),
                name=what,
                showlegend=True,
            )
        )
    title = f"Surface Plot of {response} vs {y.name}, {x.name}" if response else "Surface Plot"
    sub = base.layout.title.text.partition("<br>")[2]
    styled(fig, title + (f"<br>{sub}" if sub else ""), height=560)
    pad = 0.05 * (max(zs) - min(zs) or 1.0)
    fig.update_layout(
        scene=dict(
            xaxis=dict(title=dict(text=x.label), **axis_range(x)),
            yaxis=dict(title=dict(text=y.label), **axis_range(y)),
            zaxis=dict(title=dict(text=zt), range=[min(zs) - pad, max(zs) + pad]),
            camera=dict(eye=dict(x=1.6, y=-1.6, z=0.9)),
        ),
        legend=BOTTOM_LEGEND,
        margin=dict(l=10, r=10, t=70, b=40),
    )
    return fig


def _near_slice(points, factors, hold, plotted: set[str], near: float | None):
    """The rows of ``points`` on the drawn slice: each held factor within ``near`` of its
    range from the hold value; with the legend text saying which."""
    if near is None or factors is None:
        return points, "runs"
    fs = [f for f in as_factors(factors) if f.name not in plotted]
    if not fs:
        return points, "runs"
    held = hold_values(as_factors(factors), hold)
    keep = np.ones(len(points), bool)
    for f in fs:
        if f.name in points:
            keep &= np.abs(points[f.name].to_numpy(float) - held[f.name]) <= near * (
                f.high - f.low
            ) * (1 + 1e-9)
    text = ", ".join(f"{f.name} = {fmt(held[f.name])}" for f in fs)
    return points[keep], (
        f"runs near the slice ({int(keep.sum())} of {len(points)}: within "
        f"±{100 * near:g} % of the range of {text})"
    )


def response_slices(
    predict: Predict,
    factors: Sequence[Mapping[str, Any]],
    hold: Mapping[str, float] | None = None,
    *,
    slice_levels: Sequence[float] | None = None,
    n_slices: int = 3,
    n_grid: int = 31,
    response: str = "",
    unit: str = "",
    levels: int | Sequence[float] | None = None,
) -> go.Figure:
    """The whole response of 3+ factors as contour slices: the first two factors as x, y,
    one panel per level of the third (default ``n_slices`` levels low..high), the rest held.

    Returns
    -------
    plotly.graph_objects.Figure
        One contour trace per slice on a shared colour scale.
    """
    fs = as_factors(factors, minimum=3)
    held = hold_values(fs, hold)
    x, y, s = fs[0], fs[1], fs[2]
    vals = s.grid(int(n_slices)) if slice_levels is None else np.asarray(slice_levels, float)
    if vals.size < 1:
        raise InputError("slice_levels: give at least one level")
    grids = [grid_values(predict, fs, {**held, s.name: v}, x, y, n_grid) for v in vals]
    zs = np.concatenate([g[2].ravel() for g in grids])
    zmin, zmax = float(np.nanmin(zs)), float(np.nanmax(zs))
    lv = contour_levels(levels) or nice_levels(zmin, zmax)
    ncols = min(len(vals), 4)
    nrows = -(-len(vals) // ncols)
    titles = [f"{s.name} = {fmt(v)} {s.unit}".strip() for v in vals]
    fig = make_subplots(
        rows=nrows,
        cols=ncols,
        subplot_titles=titles,
        shared_yaxes=True,
        horizontal_spacing=0.04,
        vertical_spacing=0.18,
    )
    for k, (xs, ys, z) in enumerate(grids):
        r, c = divmod(k, ncols)
        trace = _contour_trace(xs, ys, z, None, response, coloraxis="coloraxis")
        trace.update(**lv)
        fig.add_trace(trace, row=r + 1, col=c + 1)
        fig.update_xaxes(title_text=x.label, row=r + 1, col=c + 1)
    for r in range(nrows):
        fig.update_yaxes(title_text=y.label, row=r + 1, col=1)
    fig.update_layout(
        coloraxis=dict(
            colorscale=COLORSCALE,
            cmin=zmin,
            cmax=zmax,
            colorbar=dict(title=dict(text=f"{response} [{unit}]" if unit else response)),
        )
    )
    sub = _held_text(fs, held, {x.name, y.name, s.name})
    title = f"Slices of {response} through {s.name}" if response else f"Slices through {s.name}"
    styled(fig, title + (f"<br><sup>{sub}</sup>" if sub else ""), height=330 * nrows + 110)
    return fig


def response_isosurface(
    predict: Predict,
    factors: Sequence[Mapping[str, Any]],
    hold: Mapping[str, float] | None = None,
    *,
    n_grid: int = 21,
    surface_count: int = 5,
    isomin: float | None = None,
    isomax: float | None = None,
    response: str = "",
    unit: str = "",
    optimum: Mapping[str, float] | None = None,
) -> go.Figure:
    """The whole response of 3+ factors as nested isosurfaces over the first three factors
    (the others held), with caps showing the response on the faces of the box.

    Returns
    -------
    plotly.graph_objects.Figure
        ``data[0]`` is a ``go.Isosurface`` whose ``value`` is ``predict`` on the flattened
        ``n_grid**3`` grid (``x``, ``y``, ``z`` hold the coordinates of each value).
    """
    fs = as_factors(factors, minimum=3)
    held = hold_values(fs, hold)
    a, b, c = fs[:3]
    g = np.meshgrid(a.grid(n_grid), b.grid(n_grid), c.grid(n_grid), indexing="ij")
    cols = {a.name: g[0].ravel(), b.name: g[1].ravel(), c.name: g[2].ravel()}
    v = evaluate(predict, frame_for(fs, held, cols))
    lo, hi = np.nanpercentile(v, [5, 95])
    zt = f"{response} [{unit}]" if unit else (response or "response")
    fig = go.Figure(
        go.Isosurface(
            x=cols[a.name],
            y=cols[b.name],
            z=cols[c.name],
            value=v,
            isomin=float(lo if isomin is None else isomin),
            isomax=float(hi if isomax is None else isomax),
            surface_count=int(surface_count),
            opacity=0.45,
            colorscale=COLORSCALE,
            caps=dict(x_show=False, y_show=False, z_show=False),
            colorbar=dict(title=dict(text=zt)),
        )
    )
    if optimum is not None:
        fig.add_trace(
            go.Scatter3d(
                x=[optimum[a.name]],
                y=[optimum[b.name]],
                z=[optimum[c.name]],
                mode="markers",
                marker=dict(symbol="diamond", size=7, color="black"),
                name="optimum",
            )
        )
    sub = _held_text(fs, held, {a.name, b.name, c.name})
    title = f"Isosurfaces of {response}" if response else "Isosurfaces"
    styled(fig, title + (f"<br><sup>{sub}</sup>" if sub else ""), height=580)
    fig.update_layout(
        scene=dict(xaxis_title=a.label, yaxis_title=b.label, zaxis_title=c.label),
        margin=dict(l=10, r=10, t=70, b=10),
    )
    return fig


def feasible_region(
    predict_by_response: Mapping[str, Predict],
    limits: Mapping[str, tuple[float | None, float | None]],
    x_factor: Mapping[str, Any],
    y_factor: Mapping[str, Any],
    hold: Mapping[str, float] | None = None,
    *,
    factors: Sequence[Mapping[str, Any]] | None = None,
    n_grid: int = 81,
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """Grid of every response and the feasibility code of each grid point.

    Returns
    -------
    xs, ys, values, code
        ``values[name][i, j]`` is the prediction at ``(xs[j], ys[i])``; ``code[i, j]`` is 0
        where every response is within its limits (``low <= y <= high``; ``None`` = no
        bound), else ``k + 1`` for the first response ``k`` (in ``limits`` order) violated.
    """
    if not limits:
        raise InputError("limits: give (low, high) for at least one response")
    missing = [r for r in limits if r not in predict_by_response]
    if missing:
        raise InputError(f"limits: no predict function for response(s) {missing}")
    values, code = {}, None
    for k, (name, (lo, hi)) in enumerate(limits.items()):
        if lo is not None and hi is not None and lo >= hi:
            raise InputError(f"limits[{name!r}]: low must be < high, got {lo}, {hi}")
        *_, (xs, ys, z) = _pair_grid(
            predict_by_response[name], x_factor, y_factor, hold, factors, n_grid
        )
        values[name] = z
        bad = np.zeros(z.shape, bool) if lo is None else z < lo
        if hi is not None:
            bad |= z > hi
        bad |= ~np.isfinite(z)
        if code is None:
            code = np.zeros(z.shape, int)
        code[(code == 0) & bad] = k + 1
    return xs, ys, values, code


def overlaid_contour(
    predict_by_response: Mapping[str, Predict],
    limits: Mapping[str, tuple[float | None, float | None]],
    x_factor: Mapping[str, Any],
    y_factor: Mapping[str, Any],
    hold: Mapping[str, float] | None = None,
    *,
    factors: Sequence[Mapping[str, Any]] | None = None,
    n_grid: int = 81,
    units: Mapping[str, str] | None = None,
    optimum: Mapping[str, float] | None = None,
    mark_points: pd.DataFrame | None = None,
    left_out: Sequence[str] = (),
) -> go.Figure:
    """MiniTab's overlaid contour plot: the feasible region (every response within its
    limits) in light green, points that violate a limit shaded by the (first) response
    that violates it, and each limit drawn as a contour line in that response's colour
    (one colour per response, :data:`LIMIT_COLORS`; labels to 4 significant digits).
    ``left_out``: responses not drawn (e.g. constant over the design), named in the
    subtitle.

    Parameters
    ----------
    predict_by_response
        ``predict(frame) -> array`` per response.
    limits
        ``{response: (low, high)}``; ``None`` for a one-sided limit (e.g. vibration
        ``(None, 40.0)``, damping force ``(0.95 F0, 1.05 F0)``).

    Returns
    -------
    plotly.graph_objects.Figure
        ``data[0]`` is a heatmap whose ``z`` is the code of :func:`feasible_region`
        (0 = feasible); then one contour line trace per finite limit, legend markers.
    """
    xs, ys, values, code = feasible_region(
        predict_by_response, limits, x_factor, y_factor, hold, factors=factors, n_grid=n_grid
    )
    x, y = as_factor(x_factor), as_factor(y_factor)
    units = dict(units or {})
    names = list(limits)
    colors = [LIMIT_COLORS[k % len(LIMIT_COLORS)] for k in range(len(names))]
    feasible_fill = "rgba(42,157,58,0.28)"
    fills = [feasible_fill] + [_fade(c) for c in colors]
    n = len(fills)
    scale = []
    for k, f in enumerate(fills):  # a stepped colour scale: code k -> fills[k]
        scale += [[k / n, f], [(k + 1) / n, f]]
    data: list[dict[str, Any]] = [
        dict(
            type="heatmap",
            x=xs,
            y=ys,
            z=code,
            zmin=-0.5,
            zmax=n - 0.5,
            colorscale=scale,
            showscale=False,
            hovertemplate="%{x:.4g}, %{y:.4g}<extra></extra>",
        )
    ]
    for k, name in enumerate(names):
        for bound, dash in zip(limits[name], ("dash", "solid"), strict=True):
            if bound is None:
                continue
            data.append(
                dict(
                    type="contour",
                    x=xs,
                    y=ys,
                    z=values[name],
                    autocontour=False,
                    contours=dict(
                        start=bound,
                        end=bound,
                        size=1.0,
                        coloring="none",
                        showlabels=True,
                        labelformat=".4g",  # the tables' 4 significant digits
                        labelfont=dict(color=colors[k], size=11),
                    ),
                    line=dict(color=colors[k], width=2.5, dash=dash),
                    showscale=False,
                    name=f"{name} = {fmt(bound)}",
                    showlegend=False,
                    hoverinfo="skip",
                )
            )
    legend = [("feasible", feasible_fill)] + [
        (_limits_text(nm, limits[nm], units.get(nm, "")), _fade(c))
        for nm, c in zip(names, colors, strict=True)
    ]
    for text, fill in legend:
        data.append(
            dict(
                type="scatter",
                x=[None],
                y=[None],
                mode="markers",
                name=text,
                marker=dict(symbol="square", size=14, color=fill, line=dict(color="#666", width=1)),
            )
        )
    data += _point_traces(mark_points, optimum, x, y)
    fs = as_factors(factors) if factors is not None else None
    sub = ""
    if fs is not None:
        held = hold_values(fs, hold)
        sub = _held_text(fs, held, {x.name, y.name})
    elif hold:
        sub = "Hold values: " + ", ".join(
            f"{k} = {fmt(v)}" for k, v in hold.items() if k not in (x.name, y.name)
        )
    if left_out:
        sub = (sub + "; " if sub else "") + "left out (nothing to fit): " + ", ".join(left_out)
    layout = styled_layout(
        {}, "Overlaid Contour Plot" + (f"<br><sup>{sub}</sup>" if sub else ""), height=520
    )
    layout["xaxis"] = {"title": {"text": x.label}, **axis_range(x)}
    layout["yaxis"] = {"title": {"text": y.label}, **axis_range(y)}
    merge(layout, dict(legend=BOTTOM_LEGEND, margin=dict(b=95)))
    return figure(data, layout)


def _fade(color: str, alpha: float = 0.3) -> str:
    r, g, b = (int(color[i : i + 2], 16) for i in (1, 3, 5))
    return f"rgba({r},{g},{b},{alpha})"


def _limits_text(name: str, lim: tuple[float | None, float | None], unit: str) -> str:
    """Legend text of the region where ``name`` violates its limits."""
    lo, hi = lim
    u = f" {unit}" if unit else ""
    if lo is None:
        return f"{name} > {fmt(hi)}{u}"
    if hi is None:
        return f"{name} < {fmt(lo)}{u}"
    return f"{name} outside [{fmt(lo)}, {fmt(hi)}]{u}"
