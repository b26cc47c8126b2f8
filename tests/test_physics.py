"""Physics against hand calculations and conservation laws."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.errors import ParameterError
from engine.params import DiscValve, default_params
from engine.physics import layout as L
from engine.physics.coupled import rhs_array
from engine.physics.fluid import bulk_modulus, density, emulsion_constants, pressure_from_volume
from engine.physics.model import compile_model
from engine.physics.valves import (
    MAX_BUCKETS,
    Characteristic,
    _pchip_table,
    connection_table,
    disc_characteristic,
    pack_tables,
    pchip_slopes,
    read_characteristic_csv,
    table_eval,
    table_flow,
)

N2 = 0.028013
CONSTS = emulsion_constants(870.0, 1.5e9, 1e-5, N2, 293.0, 1e5)


def test_dixon_bulk_modulus_hand_values():
    # issue 2: rho_L0 = 870 kg/m3, beta_L = 1.5 GPa, N2 at 293 K, chi = 1e-5
    # hand calc: beta_E = 1 / (rho (a/p^2 + b beta / (c+p)^2)) -> ~13 MPa at 1 bar, ~271 MPa at 5
    assert bulk_modulus(1e5, *CONSTS) / 1e6 == pytest.approx(13.2, rel=0.02)
    assert bulk_modulus(5e5, *CONSTS) / 1e6 == pytest.approx(271.0, rel=0.01)
    # pure-oil limit at high pressure
    assert bulk_modulus(2e7, *CONSTS) / 1e9 == pytest.approx(1.5, rel=0.03)


@given(p=st.floats(1e3, 3e7), V=st.floats(1e-6, 1e-3))
def test_pressure_inverts_density(p, V):
    m = density(p, *CONSTS) * V
    assert pressure_from_volume(m, V, 0.0, *CONSTS) == pytest.approx(p, rel=1e-9)


@given(p=st.floats(1e4, 5e6), V_oil=st.floats(1e-5, 1e-3), V_gas=st.floats(1e-5, 1e-3))
def test_reserve_pressure_with_free_gas(p, V_oil, V_gas):
    m = density(p, *CONSTS) * V_oil
    G = p * V_gas  # isothermal free gas: p V = m R T / M
    assert pressure_from_volume(m, V_oil + V_gas, G, *CONSTS) == pytest.approx(p, rel=1e-9)


def test_pressure_stays_positive_under_extreme_expansion():
    m = density(1e5, *CONSTS) * 1e-4
    assert pressure_from_volume(m, 10e-4, 0.0, *CONSTS) > 0.0


def test_rest_is_equilibrium_and_force_is_gas_force():
    params = default_params()
    model = compile_model(params)
    dy = rhs_array(0.0, model.y0, model.P, model.tables, model.n_knots, np.zeros(4),
                   np.zeros(4), 1.0)  # fmt: skip
    # relative to the natural scale of each derivative, nothing moves
    assert np.max(np.abs(dy[[L.M_REB, L.M_COM, L.M_RES]])) < 1e-12
    assert np.max(np.abs(dy[[L.V_ROD, L.V_LC, L.V_TUBE, L.V_ACT]])) < 1e-9
    area_rod = math.pi / 4 * 0.020**2
    assert model.gas_force == pytest.approx(-(5.0 - 1.0) * 1e5 * area_rod, rel=1e-12)


def test_disc_valve_passes_through_its_knots_and_is_monotone():
    valve = DiscValve("disc", 0.5, 1.1, 2.5, 7.0, 10.0, "")
    ch = disc_characteristic(valve)
    assert ch.flow(np.array([0.5, 2.5])) == pytest.approx([1.1, 7.0], rel=1e-12)
    grid = np.linspace(0, 10, 2001)
    q = ch.flow(grid)
    assert np.all(np.diff(q) > 0)
    # above blow-off the curve continues with slope G
    assert (ch.flow(np.array([9.0]))[0] - ch.flow(np.array([8.0]))[0]) == pytest.approx(10.0)


@settings(max_examples=60)
@given(
    p1=st.floats(0.05, 2.0), dp=st.floats(0.05, 10.0), q1=st.floats(0.01, 5.0),
    dq=st.floats(0.01, 30.0), g=st.floats(0.05, 100.0),
)  # fmt: skip
def test_connection_table_monotone_with_finite_slope_at_zero(p1, dp, q1, dq, g):
    fwd = disc_characteristic(DiscValve("disc", p1, q1, p1 + dp, q1 + dq, g, ""))
    rev = disc_characteristic(DiscValve("disc", 0.1, 1.0, 0.3, 3.0, 20.0, ""))
    tab = connection_table(fwd, rev)
    x = np.linspace(tab[0, 0] * 1.2, tab[0, -1] * 1.2, 3001)
    q = np.array([table_eval(xi, tab[0], tab[1], tab[2], tab.shape[1])[0] for xi in x])
    assert np.all(np.diff(q) >= -1e-18)
    slope0 = table_eval(0.0, tab[0], tab[1], tab[2], tab.shape[1])[1]
    assert 0 < slope0 < np.inf


@settings(max_examples=200, deadline=None)
@given(
    gaps=st.lists(st.floats(1e-3, 10.0), min_size=1, max_size=40),
    data=st.data(),
)
def test_pchip_slopes_are_scipys_to_the_bit(gaps, data):
    """The valve tables' slopes without scipy.interpolate: bit for bit the derivative of
    scipy's PchipInterpolator at the knots, on monotone, wavy and flat pieces."""
    from scipy.interpolate import PchipInterpolator

    x = np.concatenate([[0.0], np.cumsum(gaps)]) - 1.0
    values = st.floats(-5.0, 5.0) | st.sampled_from([0.0, 1.0])
    y = np.array(data.draw(st.lists(values, min_size=x.size, max_size=x.size)))
    want = PchipInterpolator(x, y).derivative()(x)
    assert np.array_equal(pchip_slopes(x, y), want)


@settings(max_examples=80, deadline=None)
@given(
    gaps=st.lists(st.floats(1e-4, 10.0), min_size=1, max_size=60),
    rises=st.lists(st.floats(1e-3, 5.0), min_size=60, max_size=60),
    start=st.floats(-50.0, 0.0),
    u=st.lists(st.floats(-0.2, 1.2), min_size=50, max_size=50),
)
def test_packed_table_is_the_hermite_curve(gaps, rises, start, u):
    """The hot loop's lookup (bucket index, power-form cubics) gives the reference curve
    of ``table_eval`` to rounding: inside, on every knot, beyond the ends, and on knots
    far denser than the bucket index (gaps 1e-4 to 10: up to 1e5 times the finest)."""
    x = start + np.concatenate([[0.0], np.cumsum(gaps)])
    y = np.concatenate([[0.0], np.cumsum(rises[: len(gaps)])])
    tab = _pchip_table(x, y)
    other = _pchip_table(np.array([0.0, 1.0, 3.0]), np.array([0.0, 2.0, 3.0]))
    packed, n = pack_tables([other, tab])
    span = x[-1] - x[0]
    points = np.concatenate([x, x[0] + span * np.asarray(u), np.nextafter(x, np.inf)])
    scale = np.max(np.abs(y))
    for xi in points:
        want = table_eval(xi, tab[0], tab[1], tab[2], tab.shape[1])[0]
        got = table_flow(xi, packed, 1, n[1])
        assert abs(got - want) <= 1e-12 * scale * (1.0 + abs(xi - x[0]) / span), (xi, got, want)
    assert 4 <= packed[1, 5, 1] + 1 <= MAX_BUCKETS  # the number of buckets


def test_valve_csv_table(tmp_path):
    path = tmp_path / "valve.csv"
    path.write_text("dp_bar,q_lpm\n0.5,1.0\n2.0,6.0\n3.0,16.0\n")
    ch = read_characteristic_csv(path)
    assert ch.dp_bar[0] == 0 and ch.q_lpm[0] == 0
    assert ch.flow(np.array([2.0]))[0] == pytest.approx(6.0)
    params = default_params().with_values(
        {"valves.piston_intake.kind": "table", "valves.piston_intake.table": str(path)}
    )
    model = compile_model(params)
    assert isinstance(model.valves["piston_intake"], Characteristic)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("dp,q\n1,2\n0.5,3\n", "increase strictly"),
        ("dp,q\n1,abc\n", "expected two numbers"),
        ("dp,q\n1,-2\n2,3\n", ">= 0"),
        ("dp,q\n1,2\n", "at least 2 points"),
    ],
)
def test_bad_valve_csv(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ParameterError, match=message):
        read_characteristic_csv(path)


def test_valve_table_relative_to_the_parameter_file(tmp_path):
    (tmp_path / "intake.csv").write_text("dp_bar,q_lpm\n0.5,1.0\n2.0,6.0\n3.0,16.0\n")
    (tmp_path / "p.toml").write_text(
        '[valves.piston_intake]\nkind = "table"\ntable = "intake.csv"\n'
    )
    from engine.params import Params

    model = compile_model(Params.from_toml(tmp_path / "p.toml"))
    assert model.valves["piston_intake"].q_lpm[-1] == 16.0


def test_bad_valve_table_names_the_parameter(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("dp,q\n1,2\n0.5,3\n")
    params = default_params().with_values(
        {"valves.base_intake.kind": "table", "valves.base_intake.table": str(path)}
    )
    with pytest.raises(ParameterError, match=r"valves\.base_intake\.table: .*increase strictly"):
        compile_model(params)


def test_missing_valve_csv_named():
    with pytest.raises(ParameterError, match="file not found"):
        read_characteristic_csv("/nonexistent/valve.csv")


def test_extended_equations_with_every_option_off_are_the_static_ones():
    """The extended right-hand side shares the rig equations with the static one through
    ``parts.tester``, the static one has them inline (speed): both must agree."""
    from engine.physics.coupled import rhs
    from engine.physics.fluid import R_GAS
    from engine.physics.model import _extend

    params = default_params()
    static = compile_model(params)
    rtm = R_GAS * params.fluid.temperature / params.fluid.gas_molar_mass
    ext = _extend(static, params, params.damper.p_gas * 1e5, rtm)
    assert ext.extended and not ext.gas_release and ext.dynamic_discs() == []
    rng = np.random.default_rng(3)
    cx = np.array([0.0, 1e-3, -2e-3, 0.5e-3])
    cv = np.array([0.0, 0.1, -0.05, 0.02])
    for _ in range(20):
        y = static.y0 * (1 + 1e-3 * rng.standard_normal(L.N_STATE))
        y[[L.X_ROD, L.X_TUBE, L.X_LC, L.X_ACT]] = 1e-3 * rng.standard_normal(4)
        y[[L.V_ROD, L.V_TUBE, L.V_LC, L.V_ACT]] = 0.1 * rng.standard_normal(4)
        y[L.X_SPOOL] = 0.1 * rng.standard_normal()
        dy_s, aux_s = np.empty(L.N_STATE), np.empty(L.N_AUX)
        rhs(0.013, y, static.P, static.tables, static.n_knots, cx, cv, 0.01, dy_s, aux_s)
        ye = ext.y0.copy()
        ye[: L.N_STATE] = y
        dy_e = rhs_array(0.013, ye, ext.P, ext.tables, ext.n_knots, cx, cv, 0.01)
        np.testing.assert_allclose(dy_e[: L.N_STATE], dy_s, rtol=1e-12, atol=1e-300)
        assert np.all(dy_e[L.N_STATE :] == 0.0)
