"""Dynamic disc valves, each property on its own (issue 13 items 1 and 4).

A harness integrates one valve: its disc (``disc.disc_accel``) and its flow (bleed table
plus ``disc.opening_flow``), with the pressure drop either prescribed or set by a flow
into a compliant volume, using the very functions and tables the coupled model uses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from engine.characteristic import characteristic
from engine.errors import ParameterError
from engine.params import default_params
from engine.physics import layout as L
from engine.physics.disc import DP_REG_OPENING, disc_accel, opening_flow, stop_pressure
from engine.physics.model import compile_model
from engine.physics.parts import sqrt_reg
from engine.physics.valves import BAR, table_eval

ALL_DISCS = {f"valves.{name}.dynamics": "disc" for name in L.DISC_VALVES}


class Valve:
    """One dynamic valve of the compiled default model, in its own flow direction."""

    def __init__(self, name: str, **changes):
        values = {f"valves.{name}.dynamics": "disc"}
        values.update({f"valves.{name}.{k}": v for k, v in changes.items()})
        self.model = compile_model(default_params().with_values(values))
        self.j = L.DISC_VALVES.index(name)
        self.sign = L.DISC_SIGN[self.j]
        self.base = L.I_DISC0 + self.j * L.DISC_STRIDE
        self.block = self.model.P[self.base : self.base + L.DISC_STRIDE]
        conn = L.DISC_CONN[self.j]
        self.static = self._row(conn)
        self.bleed = self._row(L.ROW_BLEED0 + conn)
        r = L.ROW_OPENING0 + self.j
        self.opening_args = (self.model.tables, r, self.model.n_knots[r])
        self.p2 = self.block[L.D_F] / self.block[L.D_A]

    def _row(self, r):
        n = self.model.n_knots[r]
        return tuple(np.ascontiguousarray(self.model.tables[r, i, :n]) for i in range(3))

    def q_static(self, dp):
        t = self.static
        return self.sign * table_eval(self.sign * dp, t[0], t[1], t[2], t[0].size)[0]

    def q(self, dp, x):
        """Flow [m^3/s] through bleed and opening at pressure drop ``dp``, lift ``x``."""
        b = self.bleed
        bleed = self.sign * table_eval(self.sign * dp, b[0], b[1], b[2], b[0].size)[0]
        return bleed + opening_flow(x, dp, *self.opening_args)

    def accel(self, dp, x, v):
        return disc_accel(dp, x, v, self.model.P, self.base)

    @property
    def omega(self):
        return math.sqrt(self.block[L.D_K] / self.block[L.D_M])

    @property
    def zeta(self):
        return self.block[L.D_C] / (2 * math.sqrt(self.block[L.D_K] * self.block[L.D_M]))


@pytest.mark.parametrize("name", L.DISC_VALVES)
def test_slow_flow_ramp_traces_the_static_curve(name):
    """Flow ramped into a compliant volume over 2 s: the pressure drop the valve builds
    gives the static curve's flow within 2 % at every sample above 5 % of the range."""
    v = Valve(name)
    dp_top = v.p2 + 0.8 * (stop_pressure(v.block) - v.p2)
    q_top = v.q_static(dp_top)
    T = 2.0
    stiff = 1.5e9 / 1e-3  # bulk modulus / volume [Pa/m^3]: 1 l of oil

    def f(t, s):
        dp, x, xd = s
        q_in = q_top * min(t / T, 1.0)
        return [stiff * (q_in - v.q(dp, x)), xd, v.accel(dp, x, xd)]

    x0 = -v.block[L.D_F] / (v.block[L.D_K] + v.block[L.D_KC])
    sol = solve_ivp(f, (0, T), [0.0, x0, 0.0], method="Radau", rtol=1e-8, atol=[1.0, 1e-12, 1e-9],
                    t_eval=np.linspace(0, T, 400))  # fmt: skip
    assert sol.success
    dp, x = sol.y[0], sol.y[1]
    q_valve = np.array([v.q(a, b) for a, b in zip(dp, x, strict=True)])
    q_curve = np.array([v.q_static(a) for a in dp])
    sel = q_valve > 0.05 * q_top
    assert np.max(np.abs(q_valve[sel] / q_curve[sel] - 1)) < 0.02
    assert np.max(x) > 0.5 * v.block[L.D_XMAX]  # the disc did open: the test covers the lift


@pytest.mark.parametrize("name", ["piston_intake", "piston_rebound"])
def test_quasi_static_lift_flow_is_the_static_curve(name):
    """At the equilibrium lift of each pressure drop, bleed + opening = static curve."""
    v = Valve(name)
    for dp in np.linspace(v.p2 * 1.001, stop_pressure(v.block), 25):
        x_eq = (dp - v.p2) * v.block[L.D_A] / v.block[L.D_K]
        assert v.accel(dp, x_eq, 0.0) == pytest.approx(0.0, abs=1e-6 * v.omega**2 * x_eq)
        assert v.q(dp, x_eq) == pytest.approx(v.q_static(dp), rel=2e-3)
    below = np.linspace(0.01, 0.999, 20) * v.p2  # the bleed alone carries the curve
    for dp in below:
        assert v.q(dp, 0.0) == pytest.approx(v.q_static(dp), rel=1e-12)


@pytest.mark.parametrize("name", ["piston_intake", "base_compression"])
def test_disc_held_open_rings_at_its_natural_frequency(name):
    """Steady pressure drop (a stiff supply), released 0.05 mm off its equilibrium lift:
    the ringing frequency is the damped natural frequency of mass and stack stiffness."""
    v = Valve(name)
    dp = v.p2 + 0.4 * (stop_pressure(v.block) - v.p2)
    x_eq = (dp - v.p2) * v.block[L.D_A] / v.block[L.D_K]
    f_n = v.omega / (2 * math.pi)
    T = 6 / f_n
    sol = solve_ivp(lambda t, s: [s[1], v.accel(dp, s[0], s[1])], (0, T), [x_eq + 5e-5, 0.0],
                    method="DOP853", rtol=1e-10, atol=1e-14, dense_output=True)  # fmt: skip
    t = np.linspace(0, T, 20001)
    dev = sol.sol(t)[0] - x_eq
    cross = t[1:][np.diff(np.sign(dev)) != 0]
    period = 2 * np.mean(np.diff(cross))
    expected = f_n * math.sqrt(1 - v.zeta**2)
    assert 1 / period == pytest.approx(expected, rel=0.05)
    assert 1 / period == pytest.approx(expected, rel=0.005)  # in fact much closer


def test_reversal_closing_delay_and_backflow_against_the_hand_estimate():
    """The pressure drop across an open intake disc reverses in a step (from 1 bar above
    blow-off to 0.5 bar backwards): the disc closes late and oil flows back through it.

    Hand estimate: a linear oscillator released from ``x0`` toward ``x1 = (dp - P2) A/k``
    below the seat, ``x(t) = x1 + (x0 - x1) e^(-zeta w t)(cos w_d t + zeta/sqrt(1-zeta^2)
    sin w_d t)``; it reaches the seat at ``t_c``, and the backflow is the opening's flow
    ``alpha(x(t)) sqrt(|dp|)`` integrated over ``0..t_c``."""
    v = Valve("piston_intake")
    k, A = v.block[L.D_K], v.block[L.D_A]
    dp0, dp1 = v.p2 + 1.0 * BAR, -0.5 * BAR
    x0, x1 = (dp0 - v.p2) * A / k, (dp1 - v.p2) * A / k
    w, z = v.omega, v.zeta
    wd = w * math.sqrt(1 - z * z)

    def x_hand(t):
        return x1 + (x0 - x1) * math.exp(-z * w * t) * (
            math.cos(wd * t) + z / math.sqrt(1 - z * z) * math.sin(wd * t)
        )

    t_c = brentq(x_hand, 0.0, math.pi / wd)
    grid = np.linspace(0, t_c, 4001)
    q_back = [opening_flow(x_hand(t), dp1, *v.opening_args) for t in grid]
    backflow_hand = -np.trapezoid(q_back, grid)

    def f(t, s):
        return [s[1], v.accel(dp1, s[0], s[1]), -v.q(dp1, s[0]) + v.q(dp1, min(s[0], 0.0))]

    seat = lambda t, s: s[0]  # noqa: E731
    seat.terminal, seat.direction = True, -1
    sol = solve_ivp(f, (0, 5 * t_c), [x0, 0.0, 0.0], method="DOP853", rtol=1e-10,
                    atol=[1e-14, 1e-11, 1e-16], events=seat)  # fmt: skip
    t_close = sol.t_events[0][0]
    backflow = sol.y_events[0][0][2]
    assert t_close == pytest.approx(t_c, rel=0.01)
    assert backflow == pytest.approx(backflow_hand, rel=0.02)
    # orders of magnitude a damper engineer recognizes: a fraction of a millisecond and
    # a few cubic millimetres per reversal
    assert 1e-4 < t_close < 2e-3 and 0.1e-9 < backflow < 100e-9
    assert dp1 < 0 and sqrt_reg(dp1, DP_REG_OPENING) < 0


def test_characteristic_with_every_disc_dynamic_matches_the_static_model():
    static = characteristic(default_params())
    dynamic = characteristic(default_params().with_values(ALL_DISCS))
    for s, d in zip(static, dynamic, strict=True):
        assert d.rebound_N == pytest.approx(s.rebound_N, rel=0.03), s.velocity
        assert d.compression_N == pytest.approx(s.compression_N, rel=0.03), s.velocity


def test_a_table_valve_cannot_be_a_dynamic_disc(tmp_path):
    path = tmp_path / "valve.csv"
    path.write_text("dp_bar,q_lpm\n0.5,1.0\n2.0,6.0\n3.0,16.0\n")
    with pytest.raises(ParameterError, match=r"valves\.piston_intake\.dynamics.*blow-off"):
        default_params().with_values({"valves.piston_intake.kind": "table",
                                      "valves.piston_intake.table": str(path),
                                      "valves.piston_intake.dynamics": "disc"})  # fmt: skip


def test_the_disc_sits_in_its_seat_at_rest_and_the_lift_is_reported():
    from engine.simulate import simulate

    r = simulate(default_params().with_values(ALL_DISCS), duration=1.0, psd=False)
    assert r.ok, r.message
    for name in L.DISC_VALVES:
        lift = r[f"lift_{name}"]
        assert lift[0] < 0  # pressed into the seat by the preload [mm]
        assert lift.max() > 0.01  # it opened during the pink noise
