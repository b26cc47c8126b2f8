"""Figures built as plotly's JSON (plain dicts), wrapped in a ``go.Figure`` once.

Building a figure property by property through ``plotly.graph_objects`` validates every
assignment: ``make_subplots``, ``add_trace(row=, col=)``, ``update_xaxes`` and
``update_layout`` cost 40–60 ms for a four-in-one or a contour grid, most of a report's
write time. The builders that are drawn often (the report, every app rerun) write the
figure's dict instead (:func:`subplot_grid` for the cells ``make_subplots`` would make,
:func:`styled_layout` for the look of :func:`engine.figures._common.styled`) and hand it to
:func:`figure`, which wraps it in a ``go.Figure`` without re-validating it (about 1 ms).
Their output is still a ``go.Figure`` with the same JSON; the tests validate each one
against plotly's schema (``go.Figure(fig.to_dict())`` with validation on).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import plotly.graph_objects as go
import plotly.io as pio


def merge(dst: dict[str, Any], src: Mapping[str, Any]) -> dict[str, Any]:
    """Merge ``src`` into ``dst`` as ``update_layout`` does (in place, returned): dicts
    merge key by key, any other value replaces. A list (shapes, annotations) replaces
    too, where ``update_layout`` would merge it element by element into a list already
    there: the builders set each list once."""
    for k, v in src.items():
        if isinstance(v, Mapping) and isinstance(dst.get(k), dict):
            merge(dst[k], v)
        elif isinstance(v, Mapping):
            dst[k] = merge({}, v)
        else:
            dst[k] = v
    return dst


def array(values: Any) -> Any:
    """A data array as plotly's validation would store it: a pandas Series or Index as a
    numpy array (lists and arrays as they are)."""
    if hasattr(values, "to_numpy"):
        return values.to_numpy()
    return values


def subplot_grid(
    rows: int,
    cols: int,
    *,
    titles: Sequence[str] = (),
    horizontal_spacing: float,
    vertical_spacing: float,
) -> tuple[dict[str, Any], list[tuple[str, str]]]:
    """The layout ``make_subplots(rows, cols, subplot_titles=titles, ...)`` makes: one
    x/y axis pair per cell (row-major from the top left, ``xaxis``, ``xaxis2`` ...) with
    its paper domain, and the titles as annotations above the cells (font size 16).

    Returns the layout dict and, per cell, the trace's axis references (``("x2", "y2")``).
    Spacings are fractions of the plotting area, as in ``make_subplots``.
    """
    # the arithmetic of make_subplots, operation for operation (same floats)
    widths = [(1.0 - horizontal_spacing * (cols - 1)) / cols] * cols
    heights = [(1.0 - vertical_spacing * (rows - 1)) / rows] * rows
    layout: dict[str, Any] = {}
    refs: list[tuple[str, str]] = []
    domains: list[tuple[list[float], list[float]]] = []
    for r in range(rows):
        rr = rows - 1 - r  # make_subplots counts rows from the bottom (start_cell top-left)
        y0 = sum(heights[:rr]) + rr * vertical_spacing
        y1 = y0 + heights[-1 - r]
        y0 = 0.0 if -0.01 < y0 < 0.0 else 1.0 if 1.0 < y0 < 1.01 else y0  # its rounding
        y1 = 0.0 if -0.01 < y1 < 0.0 else 1.0 if 1.0 < y1 < 1.01 else y1
        for c in range(cols):
            x0 = sum(widths[:c]) + c * horizontal_spacing
            xd, yd = [x0, x0 + widths[c]], [y0, y1]
            k = r * cols + c + 1
            n = "" if k == 1 else str(k)
            # the axes' domains clamped to [0, 1], the titles placed on the unclamped x
            layout[f"xaxis{n}"] = {"anchor": f"y{n}", "domain": [max(0.0, x0), min(1.0, xd[1])]}
            layout[f"yaxis{n}"] = {"anchor": f"x{n}", "domain": [max(0.0, y0), min(1.0, y1)]}
            refs.append((f"x{n}", f"y{n}"))
            domains.append((xd, yd))
    notes = [
        {
            "y": yd[1],
            "xref": "paper",
            "x": sum(xd) / 2.0,
            "yref": "paper",
            "text": text,
            "showarrow": False,
            "font": {"size": 16},
            "xanchor": "center",
            "yanchor": "bottom",
        }
        for text, (xd, yd) in zip(titles, domains, strict=False)
        if text
    ]
    if notes:
        layout["annotations"] = notes
    return layout, refs


def axis_names(layout: Mapping[str, Any]) -> list[str]:
    """The x and y axis names of a layout dict (``xaxis``, ``yaxis2`` ...)."""
    return [k for k in layout if k.startswith(("xaxis", "yaxis"))]


def styled_layout(
    layout: dict[str, Any],
    title: str,
    *,
    height: int | None = None,
    width: int | None = None,
    axes: Mapping[str, Mapping[str, Any]] | None = None,
    after: Mapping[str, Mapping[str, Any]] | None = None,
    **more: Any,
) -> dict[str, Any]:
    """The dict form of :func:`engine.figures._common.styled` (same arguments, merged in
    the same order into ``layout``, in place, returned): the title, the size, ``axes``
    per axis name, ``after`` on every x / y axis of the layout, then ``more``."""
    upd: dict[str, Any] = {"title": {"text": title}}
    if height is not None:
        upd["height"] = height
    if width is not None:
        upd["width"] = width
    for name, v in (axes or {}).items():
        upd[name] = dict(v)
    if after:
        for name in [*axis_names(layout), *(n for n in upd if n.startswith(("xaxis", "yaxis")))]:
            if name[0] in after:
                upd[name] = merge(upd.get(name, {}), after[name[0]])
    upd.update(more)
    return merge(layout, upd)


def figure(data: list[dict[str, Any]], layout: dict[str, Any]) -> go.Figure:
    """A ``go.Figure`` of trace dicts (each with its ``type``) and a layout dict, without
    validating them again (the builders' dicts are checked against plotly's schema by the
    tests); later changes by a caller (``update_layout``, ``add_trace``) are validated as
    usual. The damperlab template is plotly's default (``_common``); when a caller changed
    that default, the figure is built with validation and the damperlab template."""
    if pio.templates.default != "damperlab":
        from engine.figures._common import TEMPLATE

        return go.Figure({"data": data, "layout": {**layout, "template": TEMPLATE}})
    fig = go.Figure({"data": data, "layout": layout}, _validate=False)
    fig._validate = True
    fig.layout._validate = True
    for trace in fig.data:
        trace._validate = True
    return fig


def named_scale(name: str) -> list[list[Any]]:
    """A named colour scale as the list of ``[position, colour]`` plotly's validation
    makes of it (plotly.js knows only a few names)."""
    from _plotly_utils.basevalidators import ColorscaleValidator

    return [list(p) for p in ColorscaleValidator("colorscale", "coloraxis").validate_coerce(name)]
