"""Right-hand side of an extended model: dynamic discs, gas release, a Zener top mount.

The same equations as :func:`engine.physics.coupled.rhs` (see its module doc), with,
where an option is on:

* dynamic disc valves (:mod:`engine.physics.disc`): each connection's flow is its bleed
  table plus the openings of its dynamic discs; each disc's lift and velocity are states;
* gas release (:mod:`engine.physics.gas`): per chamber, free and dissolved gas are
  states; the pressure of a chamber follows its own free gas; flows carry both;
* a Zener top mount (standard linear solid): a spring ``k0`` in parallel with a Maxwell
  arm (spring ``k1`` in series with a dashpot, relaxation time ``tau``) whose force is a
  state, ``dF_M/dt = k1 (v_lc - v_rod) - F_M / tau``, ``T_tm = F0 + k0 (x_lc - x_rod) +
  F_M``.

States of options that are off stay zero (their derivatives are zero). The static
default never runs this function: ``rhs`` branches here on ``P[I_EXT]`` only.
"""

from __future__ import annotations

import math

from engine.physics import layout as L
from engine.physics._jit import jit
from engine.physics.disc import disc_accel, opening_flow
from engine.physics.fluid import density, pressure_from_volume
from engine.physics.gas import cushion_exchange, exchange
from engine.physics.parts import command_at, tester
from engine.physics.valves import table_flow


@jit
def rhs_ext(t, y, P, tab, ntab, cx, cv, cdt, dy, aux):
    """Write ``dy = f(t, y)`` and the ``N_AUX_EXT`` outputs of an extended model."""
    x_cmd, v_cmd = command_at(t, cx, cv, cdt)
    ideal = P[L.I_IDEAL] > 0.5
    if ideal:
        x_tube = x_cmd
        v_tube = v_cmd
    else:
        x_tube = y[L.X_TUBE]
        v_tube = y[L.V_TUBE]
    x_rod = y[L.X_ROD]
    v_rod = y[L.V_ROD]

    # ---- chambers
    s = x_rod - x_tube
    s_dot = v_rod - v_tube
    A_p = P[L.I_A_PISTON]
    A_ann = P[L.I_A_ANN]
    V_reb = P[L.I_V_REB0] - A_ann * s
    V_com = P[L.I_V_COM0] + A_p * s
    V_res = P[L.I_V_RES]
    M_reb = y[L.M_REB]
    M_com = y[L.M_COM]
    M_res = y[L.M_RES]
    c = P[L.I_EM_C]
    gas = P[L.I_GAS] > 0.5
    if gas:
        rtm = P[L.I_GAS_RTM]
        bl = P[L.I_GAS_BL]
        g_reb = y[L.GF_REB] * rtm
        g_com = y[L.GF_COM] * rtm
        g_res = y[L.GF_RES] * rtm
        g_cush = y[L.G_CUSH] * rtm
        b_reb = (M_reb - y[L.GF_REB]) * bl
        b_com = (M_com - y[L.GF_COM]) * bl
        b_res = (M_res - y[L.GF_RES]) * bl
        p_reb = pressure_from_volume(1.0, V_reb, g_reb, 0.0, b_reb, c)
        p_com = pressure_from_volume(1.0, V_com, g_com, 0.0, b_com, c)
        p_res = pressure_from_volume(1.0, V_res, g_res + g_cush, 0.0, b_res, c)
        rho_reb = M_reb / (g_reb / p_reb + b_reb / (c + p_reb))
        rho_com = M_com / (g_com / p_com + b_com / (c + p_com))
        rho_res = M_res / (g_res / p_res + b_res / (c + p_res))
    else:
        a = P[L.I_EM_A]
        bb = P[L.I_EM_BBETA]
        g_cush = P[L.I_G_FREE]
        p_reb = pressure_from_volume(M_reb, V_reb, 0.0, a, bb, c)
        p_com = pressure_from_volume(M_com, V_com, 0.0, a, bb, c)
        p_res = pressure_from_volume(M_res, V_res, g_cush, a, bb, c)
        rho_reb = density(p_reb, a, bb, c)
        rho_com = density(p_com, a, bb, c)
        rho_res = density(p_res, a, bb, c)
        g_reb = M_reb * a
        g_com = M_com * a
        g_res = M_res * a

    # ---- restrictions: bleeds, then the openings of the dynamic discs
    dp_pis = p_reb - p_com
    dp_bas = p_com - p_res
    dp_gui = p_reb - p_res
    r = L.ROW_BLEED0
    q_pis = table_flow(dp_pis, tab, r + L.CONN_PISTON, ntab[r + L.CONN_PISTON])
    q_bas = table_flow(dp_bas, tab, r + L.CONN_BASE, ntab[r + L.CONN_BASE])
    q_gui = table_flow(dp_gui, tab, L.CONN_GUIDE, ntab[L.CONN_GUIDE])
    for j in range(L.N_DISC):
        base = L.I_DISC0 + j * L.DISC_STRIDE
        ix = L.X_DISC0 + 2 * j
        if P[base + L.D_ON] > 0.5:
            sign = L.DISC_SIGN[j]
            on_piston = L.DISC_CONN[j] == L.CONN_PISTON
            dp = sign * (dp_pis if on_piston else dp_bas)
            x = y[ix]
            v = y[ix + 1]
            dy[ix] = v
            dy[ix + 1] = disc_accel(dp, x, v, P, base)
            row = L.ROW_OPENING0 + j
            q = sign * opening_flow(x, dp, tab, row, ntab[row])
            if on_piston:
                q_pis += q
            else:
                q_bas += q
            aux[L.A_LIFT0 + j] = x
        else:
            dy[ix] = 0.0
            dy[ix + 1] = 0.0
            aux[L.A_LIFT0 + j] = 0.0

    md_pis = q_pis * (rho_reb if q_pis > 0.0 else rho_com)
    md_bas = q_bas * (rho_com if q_bas > 0.0 else rho_res)
    md_gui = q_gui * (rho_reb if q_gui > 0.0 else rho_res)
    dy[L.M_REB] = -md_pis - md_gui
    dy[L.M_COM] = md_pis - md_bas
    dy[L.M_RES] = md_bas + md_gui

    if gas:
        # free and dissolved gas travel in the upstream chamber's proportions
        for i_reb in (L.GF_REB, L.GD_REB):  # free, then dissolved: reb, com, res in a row
            i_com = i_reb + 1
            i_res = i_reb + 2
            f_pis = md_pis * (y[i_reb] / M_reb if q_pis > 0.0 else y[i_com] / M_com)
            f_bas = md_bas * (y[i_com] / M_com if q_bas > 0.0 else y[i_res] / M_res)
            f_gui = md_gui * (y[i_reb] / M_reb if q_gui > 0.0 else y[i_res] / M_res)
            dy[i_reb] = -f_pis - f_gui
            dy[i_com] = f_pis - f_bas
            dy[i_res] = f_bas + f_gui
        ref = L.I_GAS_REF0
        x_reb = exchange(M_reb, y[L.GF_REB], y[L.GD_REB], p_reb, P, P[ref])
        x_com = exchange(M_com, y[L.GF_COM], y[L.GD_COM], p_com, P, P[ref + 1])
        x_res = exchange(M_res, y[L.GF_RES], y[L.GD_RES], p_res, P, P[ref + 2])
        x_cush = cushion_exchange(M_res, y[L.GF_RES], y[L.GD_RES], p_res, P)
        dy[L.GD_REB] += x_reb
        dy[L.GF_REB] -= x_reb
        dy[L.GD_COM] += x_com
        dy[L.GF_COM] -= x_com
        dy[L.GD_RES] += x_res + x_cush
        dy[L.GF_RES] -= x_res
        dy[L.G_CUSH] = -x_cush
        dy[L.M_RES] += x_cush
    else:
        for k in range(L.GF_REB, L.G_CUSH + 1):
            dy[k] = 0.0

    F_d = (
        p_reb * A_ann
        - p_com * A_p
        + P[L.I_P0] * P[L.I_A_ROD]
        + P[L.I_F_FRIC] * math.tanh(s_dot / P[L.I_V_FRIC])
    )

    # ---- rod, top mount, load cell
    F0 = P[L.I_F0]
    x_lc = y[L.X_LC]
    v_lc = y[L.V_LC]
    if P[L.I_ZENER] > 0.5:
        f_m = y[L.F_MAXWELL]
        T_tm = F0 + P[L.I_ZEN_K0] * (x_lc - x_rod) + f_m
        dy[L.F_MAXWELL] = P[L.I_ZEN_K1] * (v_lc - v_rod) - f_m / P[L.I_ZEN_TAU]
    else:
        T_tm = F0 + P[L.I_K_TM] * (x_lc - x_rod) + P[L.I_C_TM] * (v_lc - v_rod)
        dy[L.F_MAXWELL] = 0.0
    T_lc = F0 - P[L.I_K_LC] * x_lc - P[L.I_C_LC] * v_lc
    acc_rod = (T_tm - F_d) / P[L.I_M_ROD]
    dy[L.X_ROD] = v_rod
    dy[L.V_ROD] = acc_rod
    dy[L.X_LC] = v_lc
    dy[L.V_LC] = (T_lc - T_tm) / P[L.I_M_LC]

    spool_cmd = tester(y, P, x_cmd, v_cmd, x_tube, v_tube, F_d, ideal, dy)

    aux[L.A_ACC_ROD] = acc_rod
    aux[L.A_F_DAMPER] = F_d
    aux[L.A_F_LOADCELL] = T_lc
    aux[L.A_P_REB] = p_reb
    aux[L.A_P_COM] = p_com
    aux[L.A_P_RES] = p_res
    aux[L.A_V_GAS] = g_cush / p_res
    aux[L.A_X_CMD] = x_cmd
    aux[L.A_V_CMD] = v_cmd
    aux[L.A_S] = s
    aux[L.A_SDOT] = s_dot
    aux[L.A_Q_PISTON] = q_pis
    aux[L.A_Q_BASE] = q_bas
    aux[L.A_Q_GUIDE] = q_gui
    aux[L.A_SPOOL_CMD] = spool_cmd
    aux[L.A_F_TOPMOUNT] = T_tm
    aux[L.A_VG_REB] = g_reb / p_reb
    aux[L.A_VG_COM] = g_com / p_com
    aux[L.A_VG_RES] = g_res / p_res
