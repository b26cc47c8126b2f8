"""A valve's pressure–flow curve evaluated with numpy, for figures and tables.

The same curve as the simulation's (:func:`engine.physics.valves.table_eval`: monotone
cubic Hermite between the knots, linear beyond the end knots with the end slopes), but
vectorized over the pressure drops in numpy, so drawing a curve never loads numba's
compiled code (about 0.5 s in a fresh process, far more on a loaded machine).
"""

from __future__ import annotations

import numpy as np

from engine.physics.valves import BAR, LPM, Characteristic, connection_table


def hermite_eval(x: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Values of a Hermite table ``(3, n)`` (knots, values, slopes; SI) at ``x``: the
    cubic Hermite interpolant between knots, linear beyond the ends."""
    kx, ky, kd = (np.asarray(r, dtype=float) for r in table)
    x = np.asarray(x, dtype=float)
    n = kx.size
    lo = np.clip(np.searchsorted(kx, x, side="right") - 1, 0, n - 2)
    hi = lo + 1
    h = kx[hi] - kx[lo]
    s = (x - kx[lo]) / h
    s2 = s * s
    s3 = s2 * s
    q = (
        (2.0 * s3 - 3.0 * s2 + 1.0) * ky[lo]
        + (s3 - 2.0 * s2 + s) * h * kd[lo]
        + (-2.0 * s3 + 3.0 * s2) * ky[hi]
        + (s3 - s2) * h * kd[hi]
    )
    below, above = x <= kx[0], x >= kx[-1]
    q = np.where(below, ky[0] + kd[0] * (x - kx[0]), q)
    return np.where(above, ky[-1] + kd[-1] * (x - kx[-1]), q)


def curve_flow(char: Characteristic, dp_bar: np.ndarray) -> np.ndarray:
    """Flow [l/min] of a one-way valve at pressure drops [bar] (>= 0): the values of
    ``char.flow(dp_bar)`` (the mirrored connection table of the simulation), in numpy."""
    table = connection_table(char, None)
    dp = np.asarray(dp_bar, dtype=float)
    return hermite_eval(dp * BAR, table) / LPM
