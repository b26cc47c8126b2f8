"""Shared look and input checks of every damperlab figure.

The look: plotly's white template with boxed axes (as MiniTab draws them), Arial 13 pt,
one colour sequence for every figure (:data:`PALETTE`), red reference lines
(:data:`REF_COLOR`). The template is registered as ``"damperlab"`` in ``plotly.io.templates``
but never made the global default, so figures made elsewhere are not affected.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from itertools import pairwise
from typing import Any

import numpy as np
import pandas as pd
import plotly.graph_objects as go
import plotly.io as pio

from engine.errors import InputError
from engine.factors import Factor

#: line and marker colours, in order (MiniTab-like blue first, then red, green, ...)
PALETTE: tuple[str, ...] = (
    "#1f5fa8",
    "#d62728",
    "#2a9d3a",
    "#ff7f0e",
    "#7b4fa8",
    "#8c564b",
    "#e377c2",
    "#17becf",
)
BLUE, RED, GREEN = PALETTE[0], PALETTE[1], PALETTE[2]
#: reference lines (t critical value, current setting, limits)
REF_COLOR = "#d62728"
#: muted bar / marker colour for the not-significant or secondary items
GREY = "#9aa7b8"
#: continuous colour scale of contour and surface plots (low = blue, high = red)
COLORSCALE = "RdYlBu_r"
FONT_FAMILY = "Arial, Helvetica, sans-serif"

_axis = dict(
    showline=True,
    linecolor="#444",
    linewidth=1,
    mirror=True,
    ticks="outside",
    tickcolor="#444",
    gridcolor="#e6e6e6",
    zeroline=False,
    title_standoff=8,
)
TEMPLATE = go.layout.Template(pio.templates["plotly_white"], _validate=False)  # plotly's own, valid
TEMPLATE.layout.update(
    font=dict(family=FONT_FAMILY, size=13, color="#222"),
    title=dict(font=dict(size=16), x=0.0, xanchor="left", xref="paper"),
    colorway=list(PALETTE),
    xaxis=_axis,
    yaxis=_axis,
    legend=dict(bgcolor="rgba(255,255,255,0.85)", bordercolor="#ccc", borderwidth=1),
    margin=dict(l=70, r=30, t=70, b=60),
    hoverlabel=dict(font=dict(family=FONT_FAMILY)),
)
try:  # registered as it is: TemplatesConfig.__setitem__ would validate a copy (0.1-0.2 s)
    pio.templates._templates["damperlab"] = TEMPLATE
except AttributeError:  # a plotly without that store
    pio.templates["damperlab"] = TEMPLATE
#: every figure made after this import starts with the damperlab template: plotly sets a
#: default template without validating it (0.4 ms a figure), while ``template=`` in
#: ``update_layout`` rebuilds and validates the whole template (13 ms a figure)
pio.templates.default = "damperlab"


def styled(
    fig: go.Figure,
    title: str,
    *,
    height: int | None = None,
    width: int | None = None,
    axes: Mapping[str, Mapping[str, Any]] | None = None,
    after: Mapping[str, Mapping[str, Any]] | None = None,
    **layout: Any,
):
    """Apply the damperlab template, the title and the size to ``fig`` (in place, returned).

    The template is plotly's default from this module's import on (a figure made since
    has it); only when a caller changed ``plotly.io.templates.default`` is it set here.

    The boxed axis style comes from the template: plotly.js applies the template's
    ``xaxis`` / ``yaxis`` to every x / y axis, those of ``make_subplots`` included (checked
    pixel for pixel in Chromium). One ``update_layout`` for everything (plotly's per-call
    and per-property overhead is most of a figure's cost): ``axes`` ``{"xaxis2": {...}}``,
    ``after`` ``{"x": {...}, "y": {...}}`` on every x / y axis (e.g. a smaller title font),
    then the other ``layout`` keys.
    """
    upd: dict[str, Any] = {"title_text": title}
    if pio.templates.default != "damperlab":  # a caller changed plotly's default
        upd["template"] = TEMPLATE
    if height is not None:
        upd["height"] = height
    if width is not None:
        upd["width"] = width
    upd.update({name: dict(v) for name, v in (axes or {}).items()})
    if after:
        names = [ax.plotly_name for ax in fig.select_xaxes()]
        names += [ax.plotly_name for ax in fig.select_yaxes()]
        for name in names:
            if name[0] in after:
                upd[name] = {**upd.get(name, {}), **after[name[0]]}
    upd.update(layout)
    fig.update_layout(**upd)
    return fig


def axis_names(fig: go.Figure, row: int, col: int) -> tuple[str, str]:
    """Layout names (``"xaxis3"``, ``"yaxis3"``) of the axes of a ``make_subplots`` cell."""
    sp = fig.get_subplot(row, col)
    return sp.xaxis.plotly_name, sp.yaxis.plotly_name


def label(name: str, unit: str | None) -> str:
    """Axis label ``"name [unit]"`` (just ``name`` without a unit)."""
    return f"{name} [{unit}]" if unit else name


def fmt(value: float, digits: int = 4) -> str:
    """A number with ``digits`` significant digits, as MiniTab prints settings."""
    return f"{value:.{digits}g}"


# --------------------------------------------------------------------------- factors
def axis_range(f: Factor) -> dict[str, Any]:
    """Plotly axis options for a factor's range: linear, or a log axis for a log factor
    (plotly takes a log axis's range in log10 units)."""
    if f.is_log:
        return {"type": "log", "range": [np.log10(f.low), np.log10(f.high)]}
    return {"range": [f.low, f.high]}


def as_factor(spec: Mapping[str, Any] | Factor, field: str = "factors") -> Factor:
    """Check a factor dict ``{name, low, high, unit[, scale]}`` and return a
    :class:`engine.factors.Factor` (the plotted range low..high, gridded on its scale)."""
    if isinstance(spec, Factor):
        return spec
    if not isinstance(spec, Mapping) or "name" not in spec:
        raise InputError(f"{field}: each factor must be a dict with name, low, high[, unit]")
    name = str(spec["name"])
    try:
        low, high = float(spec["low"]), float(spec["high"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{field}: factor {name!r} needs numeric low and high") from exc
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise InputError(f"{field}: factor {name!r} needs finite low < high, got {low}, {high}")
    scale = str(spec.get("scale", "linear") or "linear")
    return Factor(name, low, high, str(spec.get("unit", "") or ""), scale)


def as_factors(specs: Sequence[Mapping[str, Any]], minimum: int = 1) -> list[Factor]:
    """Check a list of factor dicts (unique names, at least ``minimum`` of them)."""
    factors = [as_factor(s) for s in specs]
    if len(factors) < minimum:
        raise InputError(f"factors: need at least {minimum} factor(s), got {len(factors)}")
    names = [f.name for f in factors]
    if len(set(names)) != len(names):
        raise InputError(f"factors: names must be unique, got {names}")
    return factors


def hold_values(factors: Sequence[Factor], hold: Mapping[str, float] | None) -> dict[str, float]:
    """Hold value of every factor: ``hold[name]`` where given, else the centre of its range."""
    hold = dict(hold or {})
    known = {f.name for f in factors}
    unknown = sorted(set(hold) - known)
    if unknown:
        raise InputError(f"hold: unknown factor(s) {unknown}; known: {sorted(known)}")
    return {f.name: float(hold.get(f.name, f.centre)) for f in factors}


def evaluate(predict: Callable[[pd.DataFrame], Any], frame: pd.DataFrame, what: str = "predict"):
    """Call ``predict(frame)`` and check it returns one finite-or-NaN number per row."""
    try:
        values = np.asarray(predict(frame), dtype=float).reshape(-1)
    except KeyError as exc:
        raise InputError(
            f"{what}: needs factor {exc} that is not given; pass it in hold (or factors); "
            f"columns given: {list(frame.columns)}"
        ) from exc
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what}: must return one number per row ({exc})") from exc
    if values.size != len(frame):
        raise InputError(f"{what}: returned {values.size} values for {len(frame)} rows")
    return values


def frame_for(
    factors: Sequence[Factor], held: Mapping[str, float], columns: Mapping[str, np.ndarray]
) -> pd.DataFrame:
    """A DataFrame with every factor column: ``columns`` where given, else the held value."""
    n = len(next(iter(columns.values())))
    data = {
        f.name: (
            np.asarray(columns[f.name], float) if f.name in columns else np.full(n, held[f.name])
        )
        for f in factors
    }
    return pd.DataFrame(data)


def grid_values(
    predict: Callable[[pd.DataFrame], Any],
    factors: Sequence[Factor],
    held: Mapping[str, float],
    x: Factor,
    y: Factor,
    n_grid: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``xs``, ``ys`` and ``z[i, j] = predict(x = xs[j], y = ys[i], others held)``."""
    if int(n_grid) < 3:
        raise InputError(f"n_grid must be >= 3, got {n_grid}")
    xs, ys = x.grid(int(n_grid)), y.grid(int(n_grid))
    xx, yy = np.meshgrid(xs, ys)
    frame = frame_for(factors, held, {x.name: xx.ravel(), y.name: yy.ravel()})
    return xs, ys, evaluate(predict, frame).reshape(xx.shape)


def require_columns(frame: pd.DataFrame, columns: Sequence[str], field: str) -> None:
    """Raise :class:`InputError` naming the missing columns of ``frame``."""
    if not isinstance(frame, pd.DataFrame):
        raise InputError(f"{field}: expected a pandas DataFrame, got {type(frame).__name__}")
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise InputError(f"{field}: missing column(s) {missing}; has {list(frame.columns)}")


def contour_levels(levels: int | Sequence[float] | None) -> dict[str, Any]:
    """Plotly contour settings from ``levels``: a count, evenly spaced values, or None (auto)."""
    if levels is None:
        return {}
    if np.isscalar(levels):
        n = int(levels)  # type: ignore[arg-type]
        if n < 2:
            raise InputError(f"levels: need at least 2 contour levels, got {levels}")
        return {"ncontours": n, "autocontour": True}
    vals = np.sort(np.asarray(levels, dtype=float))
    if vals.size < 2:
        raise InputError("levels: give at least two contour values")
    return {
        "autocontour": False,
        "contours": dict(start=vals[0], end=vals[-1], size=float(np.diff(vals).mean())),
    }


def band_levels(zmin: float, zmax: float, n: int = 6) -> np.ndarray:
    """About ``n`` round contour levels strictly inside (zmin, zmax) (steps 1, 2, 2.5, 5 x
    10^k), MiniTab's default of a handful of bands; one level at the middle when the range
    is too narrow for round values."""
    span = float(zmax - zmin)
    if not np.isfinite(span) or span <= 0:
        return np.array([float(zmin)])
    raw = span / max(int(n), 2)
    mag = 10.0 ** np.floor(np.log10(raw))
    step = mag * min((m for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * mag >= raw), default=10.0)
    first = np.ceil(zmin / step) * step
    levels = first + step * np.arange(int(np.floor((zmax - first) / step)) + 1)
    levels = levels[(levels > zmin + 1e-12 * span) & (levels < zmax - 1e-12 * span)]
    return levels if levels.size else np.array([(zmin + zmax) / 2])


def band_legend(zmin: float, zmax: float, levels: Sequence[float], digits: int = 4) -> dict:
    """A banded colour map, as MiniTab draws contour plots: one flat colour per band
    between consecutive ``levels`` (and below the first, above the last).

    Returns ``{"colorscale", "cmin", "cmax", "labels", "colors"}``: a step colour scale on
    [zmin, zmax] whose steps sit exactly at the levels (so a heatmap-coloured contour is
    banded and the contour lines lie on the band edges), and per band, low to high, its
    legend label (``< 6``, ``6 – 6.5``, ..., ``> 8``) and colour.
    """
    from plotly.colors import sample_colorscale

    lv = [float(v) for v in levels]
    lo, hi = float(zmin), float(zmax)
    if not hi > lo:
        hi = lo + 1.0
    edges = [lo, *lv, hi]
    mids = [((a + b) / 2 - lo) / (hi - lo) for a, b in pairwise(edges)]
    colors = sample_colorscale(COLORSCALE, [min(max(m, 0.0), 1.0) for m in mids])
    scale = []
    for j, c in enumerate(colors):
        scale += [[(edges[j] - lo) / (hi - lo), c], [(edges[j + 1] - lo) / (hi - lo), c]]
    scale[0][0], scale[-1][0] = 0.0, 1.0

    def f(v: float) -> str:
        return f"{v:.{digits}g}"

    labels = [f"< {f(lv[0])}"] + [f"{f(a)} – {f(b)}" for a, b in pairwise(lv)] + [f"> {f(lv[-1])}"]
    return {"colorscale": scale, "cmin": lo, "cmax": hi, "labels": labels, "colors": colors}


def band_legend_traces(bands: Mapping[str, Any], title: str = "") -> list[dict[str, Any]]:
    """Legend entries (filled squares, trace dicts) of the bands of :func:`band_legend`,
    low to high."""
    out = []
    for label, color in zip(bands["labels"], bands["colors"], strict=True):
        trace = dict(
            type="scatter",
            x=[None],
            y=[None],
            mode="markers",
            marker=dict(symbol="square", size=13, color=color, line=dict(width=0.5)),
            name=label,
            legendgroup="bands",
            hoverinfo="skip",
        )
        if title:
            trace["legendgrouptitle"] = dict(text=title)
        out.append(trace)
    return out


def add_band_legend(fig, bands: Mapping[str, Any], title: str = "") -> None:
    """Add the legend entries of :func:`band_legend_traces` to ``fig``."""
    fig.add_traces(band_legend_traces(bands, title))


def nice_levels(zmin: float, zmax: float, n: int = 12) -> dict[str, Any]:
    """Contour settings with about ``n`` levels at round values (steps 1, 2, 2.5, 5 x 10^k)."""
    span = float(zmax - zmin)
    if not np.isfinite(span) or span <= 0:
        return {"autocontour": True}
    raw = span / max(int(n), 2)
    mag = 10.0 ** np.floor(np.log10(raw))
    step = mag * min((m for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * mag >= raw), default=10.0)
    start = np.ceil(zmin / step) * step
    return {"autocontour": False, "contours": dict(start=start, end=zmax, size=step)}
