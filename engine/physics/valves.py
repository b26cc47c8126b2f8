"""Static pressure–flow characteristics of the damper's restrictions.

Every restriction is a monotone curve ``q(dp)`` in its own flow direction, given by knots
``(dp [bar], q [l/min])``: generated from the parameters of a disc valve
(:class:`engine.params.DiscValve`) or read from a flow-bench CSV. Two one-way valves
that sit in the same wall (piston: rebound control + intake; base: compression control
+ intake) form one *connection* whose table spans negative and positive pressure drops:
the forward valve for ``dp > 0`` and the mirrored reverse valve for ``dp < 0``.

Interpolation: monotone piecewise cubic Hermite (PCHIP, Fritsch–Carlson, the
derivatives of :class:`scipy.interpolate.PchipInterpolator`, computed by
:func:`pchip_slopes`), linear beyond the end
knots with the end derivatives. The curve is monotone, C1 and has a finite slope at
zero pressure drop, so the chamber equations stay finite.

The right-hand side reads the curves from one packed array (:func:`pack_tables`): per
row the knots, values and slopes, each segment's cubic in power form (no division at
run time) and a uniform bucket index that finds the segment of a pressure drop in
constant time (:func:`table_flow`). A binary search over the knots cost about 15 ns per
curve in the hot loop, mostly mispredicted branches (measured, ``docs/solver.md``).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.errors import ParameterError
from engine.params import DiscValve
from engine.physics._jit import jit, jit_inline

BAR = 1e5  # Pa
LPM = 1e-3 / 60.0  # m^3/s per l/min


@dataclass(frozen=True)
class Characteristic:
    """A one-way valve curve: pressure drop [bar] and flow [l/min] knots, increasing."""

    dp_bar: np.ndarray
    q_lpm: np.ndarray
    label: str = ""

    def flow(self, dp_bar: np.ndarray | float) -> np.ndarray:
        """Flow [l/min] at pressure drops [bar] (>= 0), with the model's interpolation."""
        table = connection_table(self, None)
        x = np.atleast_1d(np.asarray(dp_bar, dtype=float)) * BAR
        q = np.array([table_eval(xi, table[0], table[1], table[2], table.shape[1])[0] for xi in x])
        return (q / LPM).reshape(np.shape(dp_bar))


def disc_characteristic(valve: DiscValve, label: str = "") -> Characteristic:
    """Knots of a parametric disc valve: (0,0), (P1,Q1), (P2,Q2), (P2+1,Q2+G), (P2+2,Q2+2G)."""
    if valve.kind == "table":
        try:
            return read_characteristic_csv(valve.table, label=label)
        except ParameterError as exc:
            raise ParameterError(f"valves.{label}.table: {exc}") from None
    dp = np.array([0.0, valve.P1, valve.P2, valve.P2 + 1.0, valve.P2 + 2.0])
    q = np.array([0.0, valve.Q1, valve.Q2, valve.Q2 + valve.G, valve.Q2 + 2.0 * valve.G])
    return Characteristic(dp, q, label)


def read_characteristic_csv(path: str | Path, label: str = "") -> Characteristic:
    """Read a flow-bench table: two numeric columns, pressure drop [bar] and flow [l/min].

    A header row is allowed. The points must increase strictly in both columns and be
    non-negative; (0, 0) is added when the table does not start there.
    """
    path = Path(path)
    name = f"valve table {path}"
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise ParameterError(f"{name}: file not found") from None
    rows = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
    points: list[tuple[float, float]] = []
    for i, row in enumerate(rows, start=1):
        try:
            dp, q = float(row[0]), float(row[1])
        except (ValueError, IndexError):
            if i == 1:
                continue  # header
            raise ParameterError(
                f"{name}, line {i}: expected two numbers (dp [bar], q [l/min]), got {row!r}"
            ) from None
        if not (np.isfinite(dp) and np.isfinite(q)) or dp < 0 or q < 0:
            raise ParameterError(f"{name}, line {i}: dp and q must be finite and >= 0")
        points.append((dp, q))
    if len(points) < 2:
        raise ParameterError(f"{name}: needs at least 2 points, found {len(points)}")
    arr = np.array(points)
    if arr[0, 0] > 0:
        arr = np.vstack([[0.0, 0.0], arr])
    if np.any(np.diff(arr[:, 0]) <= 0) or np.any(np.diff(arr[:, 1]) <= 0):
        raise ParameterError(
            f"{name}: pressure drop and flow must both increase strictly (a monotone valve)"
        )
    if arr[0, 1] != 0.0:
        raise ParameterError(f"{name}: the flow at zero pressure drop must be 0")
    return Characteristic(arr[:, 0], arr[:, 1], label)


def _pchip_edge(h0, h1, m0, m1):
    # one-sided three-point estimate of an end slope, shape-preserving (Moler, pchiptx.m)
    d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    if np.sign(d) != np.sign(m0):
        return 0.0
    if np.sign(m0) != np.sign(m1) and abs(d) > 3.0 * abs(m0):
        return 3.0 * m0
    return d


def pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The slopes at the knots of the monotone PCHIP interpolant of ``(x, y)``
    (Fritsch & Carlson 1980; Fritsch & Butland's weighted harmonic mean, Moler's ends):
    the values of ``scipy.interpolate.PchipInterpolator(x, y).derivative()(x)`` to the
    last bit (the last one as scipy's piecewise polynomial evaluates it at its right end),
    without importing scipy.interpolate (0.3-0.6 s of a fresh process)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    h = x[1:] - x[:-1]
    m = (y[1:] - y[:-1]) / h
    if x.size == 2:
        return np.array([m[0], m[0]])
    d = np.zeros_like(y)
    sm = np.sign(m)
    flat = (sm[1:] != sm[:-1]) | (m[1:] == 0) | (m[:-1] == 0)
    w1 = 2 * h[1:] + h[:-1]
    w2 = h[1:] + 2 * h[:-1]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        whmean = (w1 / m[:-1] + w2 / m[1:]) / (w1 + w2)
        d[1:-1][~flat] = 1.0 / whmean[~flat]
    d[0] = _pchip_edge(h[0], h[1], m[0], m[1])
    d[-1] = _pchip_edge(h[-1], h[-2], m[-1], m[-2])
    # scipy reads the last slope off the last cubic at its right end, s = h
    t = (d[-2] + d[-1] - 2 * m[-1]) / h[-1]
    c0 = t / h[-1]
    c1 = (m[-1] - d[-2]) / h[-1] - t
    s = h[-1]
    d[-1] = d[-2] + (2 * c1) * s + (3 * c0) * (s * s)
    return d


def _pchip_table(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(3, n) array of knots, values and PCHIP derivatives."""
    d = pchip_slopes(x, y)
    d = np.maximum(d, 1e-6 * (y[-1] - y[0]) / (x[-1] - x[0]))  # finite, positive slopes
    return np.vstack([x, y, d])


def connection_table(forward: Characteristic, reverse: Characteristic | None) -> np.ndarray:
    """SI table (3, n) of a wall with a forward valve and, optionally, a reverse valve.

    ``dp > 0`` flows through ``forward``; ``dp < 0`` through ``reverse`` (mirrored). With
    no reverse valve the forward curve is mirrored (a symmetric restriction).
    """
    fx, fy = forward.dp_bar * BAR, forward.q_lpm * LPM
    back = reverse if reverse is not None else forward
    rx, ry = back.dp_bar * BAR, back.q_lpm * LPM
    x = np.concatenate([-rx[:0:-1], fx])
    y = np.concatenate([-ry[:0:-1], fy])
    return _pchip_table(x, y)


#: rows of a packed table (:func:`pack_tables`): knots, values, slopes, the quadratic and
#: cubic coefficients of each segment (power form in ``x - knot``), the bucket index
T_X, T_Q, T_D, T_C2, T_C3, T_IDX = range(6)
#: bucket index header: buckets per unit of x, the last bucket; the buckets follow
IDX_SCALE, IDX_LAST, IDX0 = 0, 1, 2
#: at most this many buckets per row (denser knots take a few more comparisons)
MAX_BUCKETS = 1024


def _bucket_index(x: np.ndarray) -> np.ndarray:
    """``[scale, last, seg_0, ...]``: bucket ``b`` covers ``[x0 + b/scale, x0 + (b+1)/scale)``
    and holds the segment of its left edge (knots as in ``x``, increasing)."""
    span = x[-1] - x[0]
    gap = np.min(np.diff(x))
    m = int(min(MAX_BUCKETS, max(4, math.ceil(span / gap) + 1)))
    edges = x[0] + span * np.arange(m) / m
    seg = np.clip(np.searchsorted(x, edges, side="right") - 1, 0, x.size - 2)
    return np.concatenate([[m / span, m - 1], seg.astype(float)])


def pack_tables(rows: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The packed array ``(len(rows), 6, width)`` of tables ``(3, n)`` (knots, values,
    slopes) and the number of knots of each row; see :data:`T_X` for the rows."""
    rows = [np.asarray(r, dtype=float)[:3] for r in rows]
    index = [_bucket_index(r[0]) for r in rows]
    width = max(max(r.shape[1] for r in rows), max(i.size for i in index))
    tables = np.zeros((len(rows), 6, width))
    n = np.zeros(len(rows), dtype=np.int64)
    for i, (r, idx) in enumerate(zip(rows, index, strict=True)):
        k = r.shape[1]
        x, y, d = r
        h = np.diff(x)
        slope = np.diff(y) / h
        tables[i, :3, :k] = r
        tables[i, :3, k:] = r[:, -1:]  # padding never read (n bounds the index)
        tables[i, T_C2, : k - 1] = (3.0 * slope - 2.0 * d[:-1] - d[1:]) / h
        tables[i, T_C3, : k - 1] = (d[:-1] + d[1:] - 2.0 * slope) / (h * h)
        tables[i, T_IDX, : idx.size] = idx
        n[i] = k
    return tables, n


@jit_inline
def table_flow(x: float, tab: np.ndarray, r: int, n: int) -> float:
    """Value at ``x`` of row ``r`` (``n`` knots) of a packed table: the same curve as
    :func:`table_eval` (to rounding), the segment found by the bucket index."""
    x0 = tab[r, T_X, 0]
    if x <= x0:
        return tab[r, T_Q, 0] + tab[r, T_D, 0] * (x - x0)
    x1 = tab[r, T_X, n - 1]
    if x >= x1:
        return tab[r, T_Q, n - 1] + tab[r, T_D, n - 1] * (x - x1)
    b = min(int((x - x0) * tab[r, T_IDX, IDX_SCALE]), int(tab[r, T_IDX, IDX_LAST]))
    k = int(tab[r, T_IDX, IDX0 + b])
    while k < n - 2 and x >= tab[r, T_X, k + 1]:
        k += 1
    while k > 0 and x < tab[r, T_X, k]:
        k -= 1
    d = x - tab[r, T_X, k]
    return tab[r, T_Q, k] + d * (tab[r, T_D, k] + d * (tab[r, T_C2, k] + d * tab[r, T_C3, k]))


@jit
def table_eval(x: float, kx: np.ndarray, ky: np.ndarray, kd: np.ndarray, n: int):
    """Flow and slope ``(q, dq/dx)`` of a Hermite table at ``x`` (linear beyond the ends);
    the reference form of the curve (building tables, tests), by binary search."""
    if x <= kx[0]:
        return ky[0] + kd[0] * (x - kx[0]), kd[0]
    if x >= kx[n - 1]:
        return ky[n - 1] + kd[n - 1] * (x - kx[n - 1]), kd[n - 1]
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if kx[mid] <= x:
            lo = mid
        else:
            hi = mid
    h = kx[hi] - kx[lo]
    s = (x - kx[lo]) / h
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = s3 - 2.0 * s2 + s
    h01 = -2.0 * s3 + 3.0 * s2
    h11 = s3 - s2
    q = h00 * ky[lo] + h10 * h * kd[lo] + h01 * ky[hi] + h11 * h * kd[hi]
    dq = (
        (6.0 * s2 - 6.0 * s) * (ky[lo] - ky[hi]) / h
        + (3.0 * s2 - 4.0 * s + 1.0) * kd[lo]
        + (3.0 * s2 - 2.0 * s) * kd[hi]
    )
    return q, dq
