"""Dynamic disc valves: a disc (or stack) as a moving mass on its preloaded stiffness.

Each dynamic valve (``valves.<name>.dynamics = "disc"``) has two states, its lift ``x``
[m] above the seat and its velocity. Its equation, in its own flow direction (pressure
drop ``dp`` across it):

    m x'' = dp A - F_pre - k x - c x' + F_contact(x, x'),    F_pre = P2 A

``m`` the disc's mass with the oil moving with it, ``k = m (2 pi f_n)^2`` the stack's
stiffness, ``c = 2 zeta sqrt(k m)``. Seat (``x < 0``) and stop (``x > lift_max``) are
linear spring-dashpot contacts of stiffness ``seat_ratio k`` whose damping gives the
coefficient of restitution ``e`` (``zeta_c = -ln e / sqrt(pi^2 + ln^2 e)``, Hunt and
Crossley 1975); a contact only pushes, never pulls. Contact rather than an
instantaneous restitution law because both solvers then see an impact as what it is, a
fast mode: the error control shortens the step through it, no event detection is needed
and none can be missed. At rest the disc sits pressed into its seat by its preload.

Flow: the bleed in parallel with the opening. The bleed carries the valve's static
curve up to its blow-off pressure ``P2`` and continues above it as an orifice
(``q_b = Q2 + 2 d0 P2 (sqrt(dp / P2) - 1)``, C1 at ``P2`` with the static slope ``d0``
and concave, so it never grows faster than the static curve). The opening passes
``alpha(x) sqrt(dp)`` (the same regularized root as the servo-valve), where the area
function ``alpha`` is built so that at the equilibrium lift of a pressure drop,
``x_eq(dp) = (dp - P2) A / k``, bleed and opening together give the static curve
exactly: ``alpha(x_eq(dp)) = (q_static(dp) - q_b(dp)) / sqrt(dp)``. The quasi-static
limit of the dynamic valve is therefore the static curve (``tests/test_disc_valve.py``),
and a study over Q1, Q2, P2 means the same valve in both models. An open disc passes
flow both ways: when the pressure drop reverses before it has closed, the oil flows back
through the opening (the backflow of a late-closing valve).
"""

from __future__ import annotations

import math

import numpy as np

from engine.params import DiscValve
from engine.physics import layout as L
from engine.physics._jit import jit_inline
from engine.physics.parts import sqrt_reg
from engine.physics.valves import BAR, pchip_slopes, table_eval, table_flow

#: regularization of the opening's square root [Pa] (laminar below about this drop)
DP_REG_OPENING = 0.1 * BAR
#: knots of each opening table (quadratic spacing, dense near the seat)
N_OPENING_KNOTS = 48
#: knots of the bleed's orifice continuation above P2
N_BLEED_KNOTS = 24


@jit_inline
def disc_accel(dp, x, v, P, base):
    """Acceleration [m/s^2] of the disc whose parameters start at ``P[base]``."""
    force = dp * P[base + L.D_A] - P[base + L.D_F] - P[base + L.D_K] * x - P[base + L.D_C] * v
    if x < 0.0:
        contact = -P[base + L.D_KC] * x - P[base + L.D_CC] * v
        if contact > 0.0:
            force += contact
    elif x > P[base + L.D_XMAX]:
        contact = -P[base + L.D_KC] * (x - P[base + L.D_XMAX]) - P[base + L.D_CC] * v
        if contact < 0.0:
            force += contact
    return force / P[base + L.D_M]


@jit_inline
def opening_flow(x, dp, tab, r, n):
    """Flow [m^3/s] through the opening at lift ``x`` [m], pressure drop ``dp`` [Pa];
    the opening's area function is row ``r`` (``n`` knots) of the packed ``tab``."""
    if x <= 0.0:
        return 0.0
    alpha = table_flow(x, tab, r, n)
    if alpha <= 0.0:
        return 0.0
    return alpha * sqrt_reg(dp, DP_REG_OPENING)


def restitution_damping_ratio(e: float) -> float:
    """Damping ratio of a linear contact whose coefficient of restitution is ``e``."""
    ln = math.log(e)
    return -ln / math.sqrt(math.pi**2 + ln * ln)


def disc_block(valve: DiscValve) -> np.ndarray:
    """The ``DISC_STRIDE`` SI parameters of a dynamic valve (see :mod:`layout`)."""
    m = valve.mass * 1e-3
    k = m * (2.0 * math.pi * valve.frequency) ** 2
    A = valve.area * 1e-6
    kc = valve.seat_ratio * k
    block = np.zeros(L.DISC_STRIDE)
    block[L.D_ON] = 1.0
    block[L.D_M] = m
    block[L.D_K] = k
    block[L.D_C] = 2.0 * valve.damping * math.sqrt(k * m)
    block[L.D_A] = A
    block[L.D_F] = valve.P2 * BAR * A
    block[L.D_KC] = kc
    block[L.D_CC] = 2.0 * restitution_damping_ratio(valve.restitution) * math.sqrt(kc * m)
    block[L.D_XMAX] = valve.lift_max * 1e-3
    return block


def rest_lift(block: np.ndarray) -> float:
    """Lift [m] at rest (no pressure drop): pressed into the seat by the preload."""
    return -block[L.D_F] / (block[L.D_K] + block[L.D_KC])


def stop_pressure(block: np.ndarray) -> float:
    """Pressure drop [Pa] at which the quasi-static lift reaches the stop."""
    return block[L.D_F] / block[L.D_A] + block[L.D_K] * block[L.D_XMAX] / block[L.D_A]


def _eval(table: np.ndarray, x: float) -> float:
    return table_eval(x, table[0], table[1], table[2], table.shape[1])[0]


def bleed_table(static: np.ndarray, p2_forward: float | None, p2_reverse: float | None):
    """A connection's bleed table (3, n) from its static table: beyond the blow-off
    pressure [Pa] of each dynamic side, the orifice continuation replaces the curve."""
    x, y, d = (row.copy() for row in static)
    keep = np.ones(x.size, dtype=bool)
    extra = []
    for p2, sign in ((p2_forward, 1.0), (p2_reverse, -1.0)):
        if p2 is None:
            continue
        i = int(np.argmin(np.abs(x - sign * p2)))
        if not math.isclose(x[i], sign * p2, rel_tol=1e-9):
            raise ValueError("the blow-off pressure is not a knot of the static table")
        q2, d0 = sign * y[i], d[i]
        keep &= sign * x <= p2 * (1 + 1e-12)
        span = max(20.0 * p2, 200.0 * BAR)
        p = p2 + span * np.linspace(0.0, 1.0, N_BLEED_KNOTS + 1)[1:] ** 2
        q = q2 + 2.0 * d0 * p2 * (np.sqrt(p / p2) - 1.0)
        slope = d0 * np.sqrt(p2 / p)
        extra.append(np.vstack([sign * p, sign * q, slope]))
    out = np.hstack([np.vstack([x[keep], y[keep], d[keep]]), *extra])
    order = np.argsort(out[0])
    return out[:, order]


def opening_table(static: np.ndarray, bleed: np.ndarray, block: np.ndarray, sign: float):
    """The area function (3, n) of one dynamic valve: lift [m] -> flow per sqrt(Pa)."""
    p2 = block[L.D_F] / block[L.D_A]
    span = 1.5 * (stop_pressure(block) - p2) + 2.0 * BAR
    p = p2 + span * np.linspace(0.0, 1.0, N_OPENING_KNOTS) ** 2
    q_open = np.array([sign * (_eval(static, sign * pi) - _eval(bleed, sign * pi)) for pi in p])
    q_open = np.maximum(q_open, 0.0)
    root = np.array([float(sqrt_reg(pi, DP_REG_OPENING)) for pi in p])
    alpha = q_open / root
    lift = (p - p2) * block[L.D_A] / block[L.D_K]
    slope = pchip_slopes(lift, alpha)
    return np.vstack([lift, alpha, slope])
