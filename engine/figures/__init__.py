"""Every plotly figure of damperlab, shared by the Streamlit app and the HTML report.

The functions take plain data (numpy arrays, pandas DataFrames, dicts and callables), not
engine objects, and return ``plotly.graph_objects.Figure`` in one look (white template,
boxed axes, labelled axes with units). ``engine/__init__`` does not import this package,
so the engine loads without plotly unless a figure is made.

Conventions
-----------
- A *factor* is a dict ``{"name", "low", "high", "unit"}``: the plotted range, in uncoded
  units. ``predict(frame) -> array`` takes a DataFrame with one column per factor name and
  returns one prediction per row (e.g. a fitted model's ``predict``).
- ``hold`` gives the values of the factors not plotted; default: the centre of the range.
- Grids follow plotly: ``z[i, j] = predict(x = xs[j], y = ys[i])``.
- The Pareto chart labels terms with MiniTab's letters (A, B, AB, AA; I skipped) and a
  box mapping letters to factor names; ``letters=False`` writes the term names instead.
- Valve curves are drawn as a flow bench draws them: x = flow [l/min], y = pressure drop
  [bar]. PSDs are in dB re 1 (m/s^2)^2/Hz.
"""

from __future__ import annotations

from engine.figures._common import COLORSCALE, PALETTE, TEMPLATE
from engine.figures.export import figures_to_html, plotlyjs_script, write_images
from engine.figures.optimize import (
    optimization_plot,
)
from engine.figures.screening import effects_pareto, half_normal_plot
from engine.figures.signals import (
    force_loops,
    fv_characteristic,
    modes_bar,
    psd_plot,
    time_series,
    valve_pq_curves,
)
from engine.figures.stages import add_stage_regions, add_stage_regions_to_pairs
from engine.figures.stats import (
    convergence_trajectories,
    four_in_one,
    interaction_plot,
    main_effects,
    pareto_chart,
    pareto_of_fit,
    path_plot,
    term_letters,
)
from engine.figures.surfaces import (
    contour_plot,
    contour_subsurfaces,
    feasible_region,
    overlaid_contour,
    response_isosurface,
    response_slices,
    surface_3d,
)

__all__ = [
    "COLORSCALE",
    "PALETTE",
    "TEMPLATE",
    "add_stage_regions",
    "add_stage_regions_to_pairs",
    "contour_plot",
    "contour_subsurfaces",
    "convergence_trajectories",
    "effects_pareto",
    "feasible_region",
    "figures_to_html",
    "force_loops",
    "four_in_one",
    "fv_characteristic",
    "half_normal_plot",
    "interaction_plot",
    "main_effects",
    "modes_bar",
    "optimization_plot",
    "overlaid_contour",
    "pareto_chart",
    "pareto_of_fit",
    "path_plot",
    "plotlyjs_script",
    "psd_plot",
    "response_isosurface",
    "response_slices",
    "surface_3d",
    "term_letters",
    "time_series",
    "valve_pq_curves",
    "write_images",
]
