"""Export of figures: an offline HTML fragment (plotly.js inlined once, compressed) and static
images through kaleido 1.x (one Chromium session for all images).

The HTML carries the installed plotly's own ``plotly.min.js`` (so it stays current with the
plotly package) gzip-compressed and base64-encoded, about 2.0 MB instead of 4.8 MB; the
browser decompresses it with ``DecompressionStream`` (Chromium 80+, Firefox 113+,
Safari 16.4+) and then draws the figures. Each figure is written for display: long line
traces min/max-decimated to about :data:`DISPLAY_POINTS` points (every peak and trough
kept), float arrays as float32 where that moves no value by more than 1e-4 of the array's
range, and the template written once per fragment instead of once per figure.
"""

from __future__ import annotations

import base64
import copy
import gzip
import hashlib
import html
import json
import os
import re
import uuid
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import plotly.graph_objects as go

from engine.errors import InputError

#: figure config for the report: no plotly logo, no MathJax, no "edit in Chart Studio" links
HTML_CONFIG = {"displaylogo": False, "responsive": True, "typesetMath": False}
IMAGE_FORMATS = ("png", "jpg", "jpeg", "webp", "svg", "pdf")
#: a line trace with more points than this is min/max-decimated for display (a screen is
#: ~2000 px wide: no more points can be told apart)
DISPLAY_POINTS = 2000
#: float arrays are written as float32 when that moves no value by more than this fraction
#: of the array's range (a tenth of a pixel on a 1000-pixel axis)
FLOAT32_RTOL = 1e-4
#: a typed array written more than once in a fragment is written once when it has at
#: least this many base64 characters (smaller ones cost less than their reference)
SHARE_MIN_CHARS = 1024

_LOADER_JS = """
window.damperlabPlotly = window.damperlabPlotly || (function () {
  var b64 = "%s";
  if (typeof DecompressionStream === "undefined") {
    document.addEventListener("DOMContentLoaded", function () {
      document.querySelectorAll(".plotly-graph-div").forEach(function (el) {
        el.textContent = "This browser cannot decompress the figures (no DecompressionStream).";
      });
    });
    return Promise.resolve(undefined);
  }
  var bytes = Uint8Array.from(atob(b64), function (c) { return c.charCodeAt(0); });
  var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
  return new Response(stream).text().then(function (code) {
    var s = document.createElement("script");
    s.text = code;
    document.head.appendChild(s);
    return window.Plotly;
  });
})();
"""
_DRAW_JS = """<script type="text/javascript">
window.damperlabTemplates = window.damperlabTemplates || {};
window.damperlabArrays = window.damperlabArrays || {};
window.damperlabShared = window.damperlabShared || function put(o) {
  if (o && typeof o === "object") {
    for (var k in o) {
      var v = o[k];
      if (v && typeof v === "object" && v.damperlabArray) {
        var s = window.damperlabArrays[v.damperlabArray], c = {};
        for (var j in s) { c[j] = s[j]; }
        o[k] = c;
      } else { put(v); }
    }
  }
  return o;
};
window.damperlabDraw = window.damperlabDraw || function (id, data, layout, tpl, config) {
  (window.damperlabPlotly || Promise.resolve(window.Plotly)).then(function (P) {
    var el = document.getElementById(id);
    window.damperlabShared(data);
    if (tpl) { layout.template = window.damperlabTemplates[tpl]; }
    if (P && el) { P.newPlot(el, data, layout, config); }
  });
};
</script>"""


def _plotlyjs_path() -> Path:
    import plotly

    return Path(plotly.__file__).parent / "package_data" / "plotly.min.js"


@lru_cache(maxsize=1)
def _plotlyjs_compressed() -> tuple[str, str]:
    """The bundle's licence header and the whole bundle gzip + base64.

    Cached in memory and in ``$XDG_CACHE_HOME/damperlab/plotlyjs`` (keyed by the bundle's
    size and sha256, so a plotly upgrade gives a fresh entry); compressing costs ~0.15 s.
    """
    raw = _plotlyjs_path().read_bytes()
    head = raw[: raw.find(b"*/") + 2].decode("utf-8") if raw.startswith(b"/**") else ""
    key = f"{len(raw)}-{hashlib.sha256(raw).hexdigest()[:16]}"
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    cached = root / "damperlab" / "plotlyjs" / f"{key}.gz.b64"
    try:
        return head, cached.read_text(encoding="ascii")
    except OSError:
        pass
    b64 = base64.b64encode(gzip.compress(raw, 9, mtime=0)).decode("ascii")
    try:
        from engine.io import write_text_atomic

        write_text_atomic(cached, b64)
    except OSError:
        pass  # a read-only home: compress again next time
    return head, b64


def plotlyjs_script() -> str:
    """The whole plotly.js bundle in one inline ``<script>``: its licence header, then the
    bundle gzip + base64 (about 2 MB, no network) and the few lines that decompress it."""
    head, b64 = _plotlyjs_compressed()
    return f'<script type="text/javascript">{head}{_LOADER_JS % b64}</script>'


# ----------------------------------------------------------------------------- display data


def decimate_minmax(y: np.ndarray, n: int = DISPLAY_POINTS) -> np.ndarray:
    """At most about ``n`` points of a line, keeping its shape: the samples are cut into
    ``n / 2`` runs and each keeps its lowest and highest point (in their order), plus the
    first and the last sample. Returns the indices kept (sorted)."""
    y = np.asarray(y, dtype=float)
    m = len(y)
    if m <= n:
        return np.arange(m)
    buckets = max(n // 2, 1)
    edges = np.linspace(0, m, buckets + 1).astype(np.int64)
    size = int(np.max(np.diff(edges)))
    idx = np.minimum(edges[:-1, None] + np.arange(size)[None, :], edges[1:, None] - 1)
    vals = y[idx]
    keep = np.concatenate([[0, m - 1], idx[np.arange(buckets), vals.argmin(axis=1)]])
    keep = np.concatenate([keep, idx[np.arange(buckets), vals.argmax(axis=1)]])
    return np.unique(keep)


def _compact_array(a: np.ndarray) -> np.ndarray:
    """float64 -> float32 when no value moves by more than FLOAT32_RTOL of the range."""
    if a.dtype != np.float64 or a.size == 0:
        return a
    finite = a[np.isfinite(a)]
    if finite.size == 0:
        return a
    span = float(finite.max() - finite.min())
    big = float(np.abs(finite).max())
    if big > 1e30 or (0 < np.abs(finite[finite != 0]).min(initial=np.inf) < 1e-30):
        return a
    a32 = a.astype(np.float32)
    err = float(np.max(np.abs(a32[np.isfinite(a)].astype(np.float64) - finite), initial=0.0))
    if err <= FLOAT32_RTOL * span or err == 0.0:
        return a32
    return a


def _is_line(trace: Mapping[str, Any]) -> bool:
    if trace.get("type", "scatter") not in ("scatter", "scattergl"):
        return False
    mode = trace.get("mode")
    return mode is None or ("lines" in mode and "markers" not in mode)


def display_trace(trace: dict[str, Any]) -> dict[str, Any]:
    """One trace as written for display: long lines decimated, arrays compacted (in place)."""
    x, y = trace.get("x"), trace.get("y")
    arrays = [k for k, v in trace.items() if isinstance(v, np.ndarray | list | tuple)]
    if (
        _is_line(trace)
        and set(arrays) <= {"x", "y"}
        and isinstance(y, np.ndarray)
        and y.ndim == 1
        and y.size > DISPLAY_POINTS
        and np.all(np.isfinite(y))
        and isinstance(x, np.ndarray)
        and x.shape == y.shape
    ):
        keep = decimate_minmax(y)
        trace["x"], trace["y"] = x[keep], y[keep]
    for k, v in trace.items():
        if isinstance(v, np.ndarray) and v.dtype.kind == "f":
            trace[k] = _compact_array(v)
    return trace


#: plotly.js's typed-array dtypes (``_plotly_utils.utils.plotlyjsShortTypes``)
_SHORT_TYPES = {
    "int8": "i1",
    "uint8": "u1",
    "int16": "i2",
    "uint16": "u2",
    "int32": "i4",
    "uint32": "u4",
    "float32": "f4",
    "float64": "f8",
}


def typed_array_spec(v: np.ndarray) -> Any:
    """A numeric array as plotly.js's typed-array spec ``{"dtype", "bdata"[, "shape"]}``:
    what ``_plotly_utils.utils.to_typed_array_spec`` writes (64-bit integers narrowed to
    the smallest type that holds them, else left as they are), without its per-array
    dataframe-library dispatch (a third of the HTML's write time)."""
    v = np.ascontiguousarray(v)
    if v.dtype.kind in "iu" and v.dtype.itemsize == 8:
        lo, hi = v.min(), v.max()
        for t in (
            ("int8", "int16", "int32") if v.dtype.kind == "i" else ("uint8", "uint16", "uint32")
        ):
            info = np.iinfo(t)
            if lo >= info.min and hi <= info.max:
                v = v.astype(t)
                break
        else:
            return v
    short = _SHORT_TYPES.get(str(v.dtype))
    if short is None:
        return v
    spec = {"dtype": short, "bdata": base64.b64encode(v).decode("ascii")}
    if v.ndim > 1:
        spec["shape"] = str(v.shape)[1:-1]
    return spec


def _typed(obj: Any) -> Any:
    """numpy arrays in a plotly dict as plotly.js typed-array specs (base64), in place."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if isinstance(v, np.ndarray):
                if k not in ("range",) and v.dtype.kind in "iuf" and v.size:
                    obj[k] = typed_array_spec(v)
            elif isinstance(v, dict | list):
                _typed(v)
    elif isinstance(obj, list):
        for v in obj:
            if isinstance(v, dict | list):
                _typed(v)
    return obj


def _json(obj: Any, *, typed: bool = True) -> str:
    """Compact JSON of a plotly dict, safe inside ``<script>`` (numpy arrays of the traces as
    base64 typed arrays; other arrays, e.g. of the layout, as lists)."""
    from _plotly_utils.utils import PlotlyJSONEncoder

    text = json.dumps(_typed(obj) if typed else obj, cls=PlotlyJSONEncoder, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _template_key(tpl: dict | None, templates: dict[str, str], seen: list) -> str:
    """The key of a figure's template in the fragment's ``templates`` (its JSON's sha256,
    added there on first sight; ``""`` for none). ``seen`` holds the templates met so far
    with their keys: an equal template (the figures' usual case) is found without writing
    its JSON again."""
    if not tpl:
        return ""
    for known, key in seen:
        if known is tpl or known == tpl:
            return key
    text = _json(copy.deepcopy(tpl), typed=False)
    key = hashlib.sha256(text.encode()).hexdigest()[:12]
    templates.setdefault(key, f"window.damperlabTemplates[{key!r}] = {text};")
    seen.append((tpl, key))
    return key


def figures_to_html(
    figs: Sequence[tuple[str, go.Figure]],
    *,
    include_plotlyjs: bool = True,
    heading: str = "h3",
) -> str:
    """An HTML fragment with every figure, plotly.js included once, inline (offline).

    Parameters
    ----------
    figs
        ``(title, figure)`` pairs, in order; each becomes ``<section class="figure">`` with
        the title as a heading (empty title: no heading).
    include_plotlyjs
        False to leave plotly.js out (the page already has it, e.g. a second fragment;
        figures then wait for the page's compressed bundle, or use ``window.Plotly``).
    heading
        Heading tag of the titles.

    Returns
    -------
    str
        The fragment: one inline ``<script>`` with plotly.js (when asked), the figures'
        templates once, then the figures as ``<div>`` + ``<script>`` with no ``src`` and no
        MathJax, drawn when plotly.js is ready.
    """
    if not re.fullmatch(r"h[1-6]", heading):
        raise InputError(f"heading: one of h1..h6, got {heading!r}")
    parts = [plotlyjs_script()] if include_plotlyjs else []
    parts.append(_DRAW_JS)
    templates: dict[str, str] = {}
    seen: list[tuple[dict, str]] = []
    config = _json(dict(HTML_CONFIG), typed=False)
    drawn = []
    for k, item in enumerate(figs):
        try:
            title, fig = item
        except (TypeError, ValueError) as exc:
            raise InputError(f"figs[{k}]: expected a (title, Figure) pair") from exc
        if not isinstance(fig, go.Figure):
            raise InputError(f"figs[{k}]: expected a plotly Figure, got {type(fig).__name__}")
        data = _typed([display_trace(t.to_plotly_json()) for t in fig.data])
        # the layout without its template (copied once per template, not per figure)
        props = fig.layout._props
        layout = {k: copy.deepcopy(v) for k, v in props.items() if k != "template"}
        key = _template_key(props.get("template"), templates, seen)
        drawn.append((title, f"{fig.layout.height or 450}px", data, layout, key))
    shared = _share_arrays([d for _, _, d, _, _ in drawn])
    for title, height, data, layout, key in drawn:
        div_id = str(uuid.uuid4())
        div = (
            f'<div style="height:{height}; width:100%;"><div id="{div_id}" '
            'class="plotly-graph-div" style="height:100%; width:100%;"></div></div>'
            f'<script type="text/javascript">damperlabDraw("{div_id}", '
            f'{_json(data, typed=False)}, {_json(layout, typed=False)}, "{key}", '
            f"{config});</script>"
        )
        head = f"<{heading}>{html.escape(str(title))}</{heading}>" if title else ""
        parts.append(f'<section class="figure">{head}{div}</section>')
    head_js = list(templates.values()) + [
        f"window.damperlabArrays[{k!r}] = {_json(spec, typed=False)};" for k, spec in shared.items()
    ]
    if head_js:
        parts.insert(
            2 if include_plotlyjs else 1,
            '<script type="text/javascript">' + "\n".join(head_js) + "</script>",
        )
    return "\n".join(parts)


def _share_arrays(figures: list[list[dict[str, Any]]]) -> dict[str, dict[str, str]]:
    """Typed arrays written more than once in a fragment (e.g. one response's grid under
    its lower and its upper limit line), of at least :data:`SHARE_MIN_CHARS` base64
    characters: each written once as ``window.damperlabArrays[key]`` and referred to as
    ``{"damperlabArray": key}`` (in place); the page's draw function puts them back before
    plotly.js sees the data. Returns ``{key: typed-array spec}``."""
    specs: list[tuple[dict, str, dict]] = []  # (parent, key in parent, spec)

    def walk(obj: Any) -> None:
        items = obj.items() if isinstance(obj, dict) else enumerate(obj)
        for k, v in items:
            if isinstance(v, dict) and len(v.get("bdata", "")) >= SHARE_MIN_CHARS:
                specs.append((obj, k, v))
            elif isinstance(v, dict | list):
                walk(v)

    walk(figures)
    count: dict[tuple, int] = {}
    for _, _, spec in specs:
        sig = (spec["bdata"], spec["dtype"], spec.get("shape"))
        count[sig] = count.get(sig, 0) + 1
    shared: dict[str, dict[str, str]] = {}
    for parent, k, spec in specs:
        sig = (spec["bdata"], spec["dtype"], spec.get("shape"))
        if count[sig] < 2:
            continue
        key = hashlib.sha256("|".join(map(str, sig)).encode()).hexdigest()[:12]
        shared.setdefault(key, spec)
        parent[k] = {"damperlabArray": key}
    return shared


def write_images(
    figs: Mapping[str, go.Figure],
    folder: str | Path,
    formats: Sequence[str] = ("png",),
    *,
    scale: float = 2.0,
    width: int | None = None,
    height: int | None = None,
) -> dict[str, object]:
    """Write every figure as ``folder/<name>.<format>`` with kaleido, in one browser session.

    Never raises for a missing or broken Chromium: the failures are returned.

    Parameters
    ----------
    figs
        ``{name: figure}``; ``name`` becomes the file stem (letters, digits, ``-_.``).
    folder
        Output folder (created).
    formats
        Any of png, jpg, jpeg, webp, svg, pdf.
    scale, width, height
        Pixel scale and size [px] (default: the figure's layout size, else 900 x 500).

    Returns
    -------
    dict
        ``{"written": [Path, ...], "failed": {file name: reason}}``.
    """
    bad = [f for f in formats if f not in IMAGE_FORMATS]
    if bad or not formats:
        raise InputError(f"formats: choose from {IMAGE_FORMATS}, got {list(formats)}")
    for name in figs:
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", name) or name.startswith("."):
            raise InputError(f"figs: name {name!r} must be letters, digits, '-', '_', '.'")
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    specs = []
    for name, fig in figs.items():
        for fmt in formats:
            specs.append(
                dict(
                    fig=fig.to_dict(),
                    path=out / f"{name}.{fmt}",
                    opts=dict(
                        format=fmt,
                        width=int(width or fig.layout.width or 900),
                        height=int(height or fig.layout.height or 500),
                        scale=float(scale),
                    ),
                )
            )
    for s in specs:  # a stale file of an earlier export must not count as written
        Path(s["path"]).unlink(missing_ok=True)
    failed: dict[str, str] = {}
    try:
        import kaleido

        # mathjax=False: no MathJax from a CDN (the figures use no LaTeX); plotly.js is
        # the copy shipped with plotly.py (a file URL), so no network request at all
        kaleido.write_fig_from_object_sync(specs, kopts={"mathjax": False})
    except Exception as exc:
        reason = f"{type(exc).__name__}: {exc}".strip().splitlines()[0][:300]
        for s in specs:
            if not Path(s["path"]).is_file():
                failed[Path(s["path"]).name] = reason
    written = []
    for s in specs:
        p = Path(s["path"])
        if p.is_file() and p.stat().st_size > 0:
            written.append(p)
        else:
            failed.setdefault(p.name, "kaleido wrote no file")
    return {"written": written, "failed": failed}
