"""Every plotly figure of the app, drawn one way: in its own look, as the report shows it.

The engine's figures carry the damperlab template (white, boxed axes, Arial; MiniTab's
look, :mod:`engine.figures._common`). Streamlit's default ``theme="streamlit"`` replaces
it in the browser with Streamlit's colours and fonts, so a figure on a page would differ
from the same figure in the HTML report, and rewriting the template costs the browser
time on every draw. ``theme=None`` keeps the figure as built.
"""

from __future__ import annotations

from typing import Any

import streamlit as st

#: plotly.js options of every chart: no plotly logo, PNG export at twice the size
CONFIG: dict[str, Any] = {
    "displaylogo": False,
    "toImageButtonOptions": {"format": "png", "scale": 2},
}


def show(fig: Any, *, key: str, width: str = "stretch") -> None:
    """``st.plotly_chart`` of ``fig`` in its own template (see the module doc)."""
    show_in(st, fig, key=key, width=width)


def show_in(where: Any, fig: Any, *, key: str, width: str = "stretch") -> None:
    """:func:`show` in a container of the page (a column: ``c1 = st.columns(2)[0]``)."""
    where.plotly_chart(fig, width=width, theme=None, key=key, config=CONFIG)
