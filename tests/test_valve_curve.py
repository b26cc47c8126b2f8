"""The numpy valve curve of the figures equals the simulation's compiled one."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.params import DiscValve
from engine.physics.valves import disc_characteristic
from engine.valve_curve import curve_flow


@settings(max_examples=40, deadline=None)
@given(
    p1=st.floats(0.2, 5.0),
    dp2=st.floats(0.2, 10.0),
    q1=st.floats(0.5, 20.0),
    dq2=st.floats(0.5, 40.0),
    g=st.floats(0.1, 30.0),
)
def test_numpy_curve_equals_table_eval(p1, dp2, q1, dq2, g):
    valve = DiscValve(P1=p1, Q1=q1, P2=p1 + dp2, Q2=q1 + dq2, G=g)
    ch = disc_characteristic(valve)
    dp = np.concatenate([np.linspace(0.0, 2.0 * (p1 + dp2) + 3.0, 301), ch.dp_bar])
    np.testing.assert_allclose(curve_flow(ch, dp), ch.flow(dp), rtol=1e-12, atol=1e-9)


def test_curve_passes_through_the_knots_and_extends_linearly():
    valve = DiscValve(P1=1.0, Q1=4.0, P2=3.0, Q2=10.0, G=2.0)
    ch = disc_characteristic(valve)
    np.testing.assert_allclose(curve_flow(ch, ch.dp_bar), ch.q_lpm, atol=1e-9)
    far = curve_flow(ch, np.array([10.0, 11.0]))
    assert abs((far[1] - far[0]) - 2.0) < 1e-6  # slope G beyond P2 + 2 bar
