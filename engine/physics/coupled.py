"""Right-hand side of the coupled damper + servo-hydraulic tester model.

``rhs(t, y, P, tab, ntab, cx, cv, cdt, dy, aux)`` writes ``dy = f(t, y)`` of the static
model and the auxiliary outputs ``aux`` (forces, pressures, rod acceleration ...);
``evaluate`` (same arguments) is the right-hand side of any model, static or extended
(:mod:`engine.physics.extended`, which shares the rig equations of
:func:`engine.physics.parts.tester`; ``tests/test_physics.py`` checks that both give the
same derivatives for the same model). It is a plain
function of the time, the state and flat parameter arrays (see :mod:`layout`), compiled
with numba, so that every solver (the scipy reference, the compiled fast loop, the
linearization of :mod:`engine.modes`) integrates the very same equations.

Sign conventions: positions up; the damper's rod is on top (fixed through the top mount
and load cell to the frame), its tube below on the actuator. The damper extension is
``s = x_rod - x_tube`` (rebound +), its force ``F_d`` is the tension in the damper
(rebound +, compression -), the gas force makes it negative at rest.

Damper (mass form; paper section 2.2.3):
    dm_reb/dt = -rho_up q_piston - rho_up q_guide
    dm_com/dt = +rho_up q_piston - rho_up q_base
    dm_res/dt = +rho_up q_base   + rho_up q_guide
    V_reb = V_reb0 - A_ann s,  V_com = V_com0 + A_piston s,  V_res fixed (emulsion + free gas)
    F_d = p_reb A_ann - p_com A_piston + p0 A_rod + F_fric tanh(ds/dt / v_fric)
Mass chain (static preload F0 = F_d at rest carried by every element):
    m_lc a_lc = T_lc - T_tm,   T_lc = F0 - k_lc x_lc - c_lc v_lc
    m_rod a_rod = T_tm - F_d,  T_tm = F0 + k_tm (x_lc - x_rod) + c_tm (v_lc - v_rod)
    m_tube a_tube = F_d - T_ad, T_ad = F0 + k_ad (x_tube - x_act) + c_ad (v_tube - v_act)
    m_act a_act = T_ad + (p_A - p_B) A_act - c_act v_act
Actuator chambers (volumetric model, oil compressibility):
    dp_A/dt = beta / V_A (q_A - A_act v_act - q_leak), V_A = V_A0 + A_act x_act, B likewise
Servo-valve: 4-way critical centre, q = K_sv x_spool sqrt(land dp) (regularized root);
spool: x'' = w^2 (u - x) - 2 z w x',  u = clip(PID + FF, -1, 1).
Controller: e = x_cmd - x_act; u = kp e + ki int(e) + kd D[e] + K_ff (dx_hp/dt), where
x_hp is the command through a first-order high-pass (the feed-forward blocks the mean).
Ideal mode (P[I_IDEAL] = 1): the tube follows the command exactly; rig states are frozen.
"""

from __future__ import annotations

import math

import numpy as np

from engine.physics._jit import jit, jit_alloc
from engine.physics.extended import rhs_ext
from engine.physics.fluid import density, pressure_from_volume
from engine.physics.layout import (
    A_ACC_ROD,
    A_F_DAMPER,
    A_F_LOADCELL,
    A_P_COM,
    A_P_REB,
    A_P_RES,
    A_Q_BASE,
    A_Q_GUIDE,
    A_Q_PISTON,
    A_S,
    A_SDOT,
    A_SPOOL_CMD,
    A_V_CMD,
    A_V_GAS,
    A_X_CMD,
    CONN_BASE,
    CONN_GUIDE,
    CONN_PISTON,
    I_A_ACT,
    I_A_ANN,
    I_A_PISTON,
    I_A_ROD,
    I_BETA_ACT,
    I_C_ACT,
    I_C_AD,
    I_C_LC,
    I_C_LEAK,
    I_C_TM,
    I_DP_REG,
    I_EM_A,
    I_EM_BBETA,
    I_EM_C,
    I_EXT,
    I_F0,
    I_F_FRIC,
    I_G_FREE,
    I_IDEAL,
    I_K_AD,
    I_K_FF,
    I_K_LC,
    I_K_SV,
    I_K_TM,
    I_KD,
    I_KI,
    I_KP,
    I_M_ACT,
    I_M_LC,
    I_M_ROD,
    I_M_TUBE,
    I_P0,
    I_P_S,
    I_P_T,
    I_V_A0,
    I_V_B0,
    I_V_COM0,
    I_V_FRIC,
    I_V_REB0,
    I_V_RES,
    I_W_D,
    I_W_HP,
    I_W_SV,
    I_Z_SV,
    M_COM,
    M_REB,
    M_RES,
    N_AUX,
    N_AUX_EXT,
    P_A,
    P_B,
    V_ACT,
    V_LC,
    V_ROD,
    V_SPOOL,
    V_TUBE,
    X_ACT,
    X_HP,
    X_LC,
    X_ROD,
    X_SPOOL,
    X_TUBE,
    Z_DER,
    Z_INT,
)  # fmt: skip
from engine.physics.parts import command_at, sqrt_reg
from engine.physics.valves import table_flow


@jit
def rhs(t, y, P, tab, ntab, cx, cv, cdt, dy, aux):
    """Write ``dy = f(t, y)`` and the auxiliary outputs ``aux``; see the module doc."""
    x_cmd, v_cmd = command_at(t, cx, cv, cdt)
    ideal = P[I_IDEAL] > 0.5

    if ideal:
        x_tube = x_cmd
        v_tube = v_cmd
    else:
        x_tube = y[X_TUBE]
        v_tube = y[V_TUBE]
    x_rod = y[X_ROD]
    v_rod = y[V_ROD]

    # ---- damper chambers
    s = x_rod - x_tube
    s_dot = v_rod - v_tube
    A_p = P[I_A_PISTON]
    A_ann = P[I_A_ANN]
    a = P[I_EM_A]
    bb = P[I_EM_BBETA]
    c = P[I_EM_C]
    V_reb = P[I_V_REB0] - A_ann * s
    V_com = P[I_V_COM0] + A_p * s
    p_reb = pressure_from_volume(y[M_REB], V_reb, 0.0, a, bb, c)
    p_com = pressure_from_volume(y[M_COM], V_com, 0.0, a, bb, c)
    p_res = pressure_from_volume(y[M_RES], P[I_V_RES], P[I_G_FREE], a, bb, c)
    rho_reb = density(p_reb, a, bb, c)
    rho_com = density(p_com, a, bb, c)
    rho_res = density(p_res, a, bb, c)

    q_pis = table_flow(p_reb - p_com, tab, CONN_PISTON, ntab[CONN_PISTON])
    q_bas = table_flow(p_com - p_res, tab, CONN_BASE, ntab[CONN_BASE])
    q_gui = table_flow(p_reb - p_res, tab, CONN_GUIDE, ntab[CONN_GUIDE])
    md_pis = q_pis * (rho_reb if q_pis > 0.0 else rho_com)
    md_bas = q_bas * (rho_com if q_bas > 0.0 else rho_res)
    md_gui = q_gui * (rho_reb if q_gui > 0.0 else rho_res)
    dy[M_REB] = -md_pis - md_gui
    dy[M_COM] = md_pis - md_bas
    dy[M_RES] = md_bas + md_gui

    F_d = (
        p_reb * A_ann
        - p_com * A_p
        + P[I_P0] * P[I_A_ROD]
        + P[I_F_FRIC] * math.tanh(s_dot / P[I_V_FRIC])
    )

    # ---- rod, top mount, load cell
    F0 = P[I_F0]
    x_lc = y[X_LC]
    v_lc = y[V_LC]
    T_tm = F0 + P[I_K_TM] * (x_lc - x_rod) + P[I_C_TM] * (v_lc - v_rod)
    T_lc = F0 - P[I_K_LC] * x_lc - P[I_C_LC] * v_lc
    acc_rod = (T_tm - F_d) / P[I_M_ROD]
    dy[X_ROD] = v_rod
    dy[V_ROD] = acc_rod
    dy[X_LC] = v_lc
    dy[V_LC] = (T_lc - T_tm) / P[I_M_LC]

    spool_cmd = 0.0
    if ideal:
        for k in (X_TUBE, V_TUBE, X_ACT, V_ACT, P_A, P_B, X_SPOOL, V_SPOOL, Z_INT, Z_DER, X_HP):
            dy[k] = 0.0
    else:
        # ---- tube and actuator
        x_act = y[X_ACT]
        v_act = y[V_ACT]
        T_ad = F0 + P[I_K_AD] * (x_tube - x_act) + P[I_C_AD] * (v_tube - v_act)
        dy[X_TUBE] = v_tube
        dy[V_TUBE] = (F_d - T_ad) / P[I_M_TUBE]
        p_A = y[P_A]
        p_B = y[P_B]
        A_act = P[I_A_ACT]
        dy[X_ACT] = v_act
        dy[V_ACT] = (T_ad + (p_A - p_B) * A_act - P[I_C_ACT] * v_act) / P[I_M_ACT]

        # ---- servo-valve flows and chamber pressures
        xs = y[X_SPOOL]
        K = P[I_K_SV]
        reg = P[I_DP_REG]
        if xs >= 0.0:
            q_A = K * xs * sqrt_reg(P[I_P_S] - p_A, reg)
            q_B = -K * xs * sqrt_reg(p_B - P[I_P_T], reg)
        else:
            q_A = K * xs * sqrt_reg(p_A - P[I_P_T], reg)
            q_B = -K * xs * sqrt_reg(P[I_P_S] - p_B, reg)
        q_leak = P[I_C_LEAK] * (p_A - p_B)
        V_A = P[I_V_A0] + A_act * x_act
        V_B = P[I_V_B0] - A_act * x_act
        dy[P_A] = P[I_BETA_ACT] / V_A * (q_A - A_act * v_act - q_leak)
        dy[P_B] = P[I_BETA_ACT] / V_B * (q_B + A_act * v_act + q_leak)

        # ---- controller and spool
        e = x_cmd - x_act
        w_d = P[I_W_D]
        w_hp = P[I_W_HP]
        hp_rate = v_cmd - w_hp * y[X_HP]
        spool_cmd = (
            P[I_KP] * e + P[I_KI] * y[Z_INT] + P[I_KD] * w_d * (e - y[Z_DER]) + P[I_K_FF] * hp_rate
        )
        u = min(1.0, max(-1.0, spool_cmd))
        w = P[I_W_SV]
        dy[X_SPOOL] = y[V_SPOOL]
        dy[V_SPOOL] = w * w * (u - xs) - 2.0 * P[I_Z_SV] * w * y[V_SPOOL]
        dy[Z_INT] = e
        dy[Z_DER] = w_d * (e - y[Z_DER])
        dy[X_HP] = hp_rate

    aux[A_ACC_ROD] = acc_rod
    aux[A_F_DAMPER] = F_d
    aux[A_F_LOADCELL] = T_lc
    aux[A_P_REB] = p_reb
    aux[A_P_COM] = p_com
    aux[A_P_RES] = p_res
    aux[A_V_GAS] = P[I_G_FREE] / p_res
    aux[A_X_CMD] = x_cmd
    aux[A_V_CMD] = v_cmd
    aux[A_S] = s
    aux[A_SDOT] = s_dot
    aux[A_Q_PISTON] = q_pis
    aux[A_Q_BASE] = q_bas
    aux[A_Q_GUIDE] = q_gui
    aux[A_SPOOL_CMD] = spool_cmd


def evaluate(t, y, P, tab, ntab, cx, cv, cdt, dy, aux) -> None:
    """The right-hand side of any model, called from Python (the reference solver, the
    guard's look-ahead): :func:`rhs`, or :func:`engine.physics.extended.rhs_ext` when
    ``P[I_EXT]`` says an option of engine part 3 is on.

    The compiled fast loop makes this choice itself, once per chunk, so that the static
    ``rhs`` stays as it was, small enough to be inlined into the loop (a branch inside
    ``rhs``, or its rig equations split into a function of their own, measured 10-40 %
    slower on the static default)."""
    (rhs_ext if P[I_EXT] > 0.5 else rhs)(t, y, P, tab, ntab, cx, cv, cdt, dy, aux)


@jit_alloc
def _rhs_array_static(t, y, P, tab, ntab, cx, cv, cdt):
    dy = np.empty(y.shape[0])
    aux = np.empty(N_AUX)
    rhs(t, y, P, tab, ntab, cx, cv, cdt, dy, aux)
    return dy


@jit_alloc
def _rhs_array_ext(t, y, P, tab, ntab, cx, cv, cdt):
    dy = np.empty(y.shape[0])
    aux = np.empty(N_AUX_EXT)
    rhs_ext(t, y, P, tab, ntab, cx, cv, cdt, dy, aux)
    return dy


def rhs_array(t, y, P, tab, ntab, cx, cv, cdt) -> np.ndarray:
    """``f(t, y)`` of any model as a new array (for the linearization)."""
    if P[I_EXT] > 0.5:
        return _rhs_array_ext(t, y, P, tab, ntab, cx, cv, cdt)
    return _rhs_array_static(t, y, P, tab, ntab, cx, cv, cdt)
