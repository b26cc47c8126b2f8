"""Compile a parameter tree into the flat SI arrays that the right-hand side reads.

:func:`compile_model` converts units, builds the valve connection tables, computes the
static state (all chambers at the gas pressure, every element carrying the gas force)
and returns a :class:`CompiledModel` that solvers and the linearization share.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from engine.params import Params
from engine.physics import layout as L
from engine.physics.disc import bleed_table, disc_block, opening_table, rest_lift
from engine.physics.fluid import R_GAS, density, emulsion_constants
from engine.physics.gas import saturation_coefficient
from engine.physics.valves import (
    BAR,
    LPM,
    Characteristic,
    connection_table,
    disc_characteristic,
    pack_tables,
)

MM = 1e-3
CM2 = 1e-4
CM3 = 1e-6
MPA = 1e6


@dataclass(frozen=True)
class CompiledModel:
    """Flat arrays of one parameter set: ``P`` (SI), valve tables, initial state."""

    P: np.ndarray
    #: (rows, 6, width), see :func:`engine.physics.valves.pack_tables`: knots [Pa], flows
    #: [m^3/s], slopes [m^3/(s Pa)], the segments' cubic coefficients, the bucket index
    tables: np.ndarray
    n_knots: np.ndarray  # (N_CONN,) number of knots used in each row
    y0: np.ndarray
    valves: dict[str, Characteristic]
    ideal: bool
    #: gas mass fraction of the emulsion at rest and the cushion's gas mass [kg]
    chi: float = 0.0
    cushion_gas: float = 0.0

    @property
    def extended(self) -> bool:
        """An option of engine part 3 is on (see :mod:`engine.physics.layout`)."""
        return bool(self.P[L.I_EXT] > 0.5)

    @property
    def gas_release(self) -> bool:
        """Free and dissolved gas are states."""
        return self.extended and bool(self.P[L.I_GAS] > 0.5)

    @property
    def n_aux(self) -> int:
        """Number of auxiliary outputs the right-hand side writes."""
        return L.N_AUX_EXT if self.extended else L.N_AUX

    def dynamic_discs(self) -> list[str]:
        """Names of the valves whose disc is a moving mass."""
        if not self.extended:
            return []
        return [name for j, name in enumerate(L.DISC_VALVES)
                if self.P[L.I_DISC0 + j * L.DISC_STRIDE + L.D_ON] > 0.5]  # fmt: skip

    @property
    def gas_force(self) -> float:
        """Static gas force [N], as a dyno reports it (negative: it pushes the damper out)."""
        return float(self.P[L.I_F0])

    def state_scale(self) -> np.ndarray:
        """Natural size of each state (for tolerances): masses at rest, 10 mm, 1 m/s,
        100 bar, a full spool opening, 1 mm s of integrated error."""
        scale = np.ones(L.N_STATE)
        scale[[L.M_REB, L.M_COM, L.M_RES]] = self.y0[[L.M_REB, L.M_COM, L.M_RES]]
        scale[[L.X_ACT, L.X_TUBE, L.X_ROD, L.X_LC, L.X_HP, L.Z_DER]] = 1e-2
        scale[[L.P_A, L.P_B]] = 1e7
        scale[L.V_SPOOL] = 1e3
        scale[L.Z_INT] = 1e-3
        if not self.extended:
            return scale
        ext = np.ones(L.N_STATE_EXT)
        ext[: L.N_STATE] = scale
        for j in range(L.N_DISC):
            base = L.I_DISC0 + j * L.DISC_STRIDE
            x_max = max(self.P[base + L.D_XMAX], 1e-4)
            omega = np.sqrt(max(self.P[base + L.D_K], 1.0) / max(self.P[base + L.D_M], 1e-6))
            ext[L.X_DISC0 + 2 * j] = x_max
            ext[L.X_DISC0 + 2 * j + 1] = x_max * omega
        ext[L.F_MAXWELL] = 100.0
        gas = self.y0[L.GF_REB : L.G_CUSH + 1]
        ext[L.GF_REB : L.G_CUSH + 1] = np.where(gas > 0, gas, 1.0)
        return ext

    def total_mass(self, y: np.ndarray) -> np.ndarray:
        """Total fluid mass [kg] of states ``y`` (..., n_state): the three chambers'
        emulsion and, when it exchanges gas with the oil, the reserve's gas cushion."""
        total = y[..., L.M_REB] + y[..., L.M_COM] + y[..., L.M_RES]
        return total + y[..., L.G_CUSH] if self.gas_release else total

    def total_gas(self, y: np.ndarray, fluid: np.ndarray | None = None) -> np.ndarray:
        """Total gas mass [kg]: free and dissolved in every chamber plus the cushion (with
        gas release off: the emulsion's fixed fraction chi plus the fixed cushion; pass
        the :meth:`total_mass` of ``y`` as ``fluid`` to spare computing it again)."""
        if self.gas_release:
            return np.sum(y[..., L.GF_REB : L.G_CUSH + 1], axis=-1)
        fluid = self.total_mass(y) if fluid is None else fluid
        return self.chi * fluid + self.cushion_gas


def compile_model(params: Params) -> CompiledModel:
    """SI arrays and the static initial state of ``params``."""
    fl, dm, vv = params.fluid, params.damper, params.valves
    rig, act, sv, ctl = params.rig, params.actuator, params.servo_valve, params.controller

    p0 = fl.p0 * BAR
    a, b_beta, c = emulsion_constants(
        fl.rho_L0, fl.beta_L * MPA, fl.chi, fl.gas_molar_mass, fl.temperature, p0
    )
    A_piston = math.pi / 4 * (dm.bore * MM) ** 2
    A_rod = math.pi / 4 * (dm.rod * MM) ** 2
    A_ann = A_piston - A_rod
    p_gas = dm.p_gas * BAR
    rho0 = density(p_gas, a, b_beta, c)
    V_reb0, V_com0 = dm.v_reb0 * CM3, dm.v_com0 * CM3
    V_res = (dm.v_res_oil0 + dm.v_gas0) * CM3
    G_free = p_gas * dm.v_gas0 * CM3  # m_gas R T / M of the free gas (isothermal)

    # the static damper force: pressures equal, friction zero
    F0 = p_gas * (A_ann - A_piston) + p0 * A_rod

    valves = {
        name: disc_characteristic(getattr(vv, name), label=name)
        for name in ("piston_rebound", "piston_intake", "base_compression", "base_intake")
    }
    g = vv.rod_guide.conductance
    guide = Characteristic(np.array([0.0, 1.0, 2.0]), np.array([0.0, g, 2.0 * g]), "rod_guide")
    valves["rod_guide"] = guide
    tables, n_knots = pack_tables(
        [
            connection_table(valves["piston_rebound"], valves["piston_intake"]),
            connection_table(valves["base_compression"], valves["base_intake"]),
            connection_table(guide, None),
        ]
    )

    A_act = act.area * CM2
    p_s, p_t = sv.supply * BAR, sv.tank * BAR
    K_sv = sv.rated_flow * LPM / math.sqrt(sv.rated_dp * BAR / 2.0)
    ideal = ctl.mode == "ideal"

    values = {
        "A_piston": A_piston, "A_rod": A_rod, "A_ann": A_ann, "V_reb0": V_reb0, "V_com0": V_com0,
        "V_res": V_res, "G_free": G_free, "em_a": a, "em_bbeta": b_beta, "em_c": c, "p0": p0,
        "F_fric": dm.friction_max, "v_fric": dm.friction_vref,
        "m_act": rig.m_actuator, "m_tube": rig.m_tube, "m_rod": rig.m_rod,
        "m_lc": rig.m_loadcell, "k_ad": rig.k_adapter, "c_ad": rig.c_adapter,
        "k_tm": rig.k_topmount, "c_tm": rig.c_topmount, "k_lc": rig.k_loadcell,
        "c_lc": rig.c_loadcell, "F0": F0,
        "A_act": A_act, "V_A0": act.v_chamber0 * CM3, "V_B0": act.v_chamber0 * CM3,
        "beta_act": act.beta * MPA, "C_leak": act.leakage * LPM / BAR, "c_act": act.c_viscous,
        "p_s": p_s, "p_t": p_t, "K_sv": K_sv, "dp_reg": 0.5 * BAR,
        "w_sv": 2 * math.pi * sv.bandwidth, "z_sv": sv.damping,
        "kp": ctl.kp / MM, "ki": ctl.ki / MM, "kd": ctl.kd / MM,
        "w_d": 2 * math.pi * ctl.derivative_filter,
        "K_ff": ctl.ff_gain * A_act / (K_sv * math.sqrt((p_s - p_t) / 2.0)),
        "w_hp": 2 * math.pi * ctl.ff_highpass, "ideal": 1.0 if ideal else 0.0,
    }  # fmt: skip
    values["ext"] = 0.0
    P = np.array([values[name] for name in L.P_INDEX])

    y0 = np.zeros(L.N_STATE)
    y0[L.M_REB] = rho0 * V_reb0
    y0[L.M_COM] = rho0 * V_com0
    y0[L.M_RES] = rho0 * dm.v_res_oil0 * CM3
    # actuator holds the gas force: (p_A - p_B) A_act = -F0, p_A + p_B = p_s + p_t
    dp_act = -F0 / A_act
    y0[L.P_A] = 0.5 * (p_s + p_t + dp_act)
    y0[L.P_B] = 0.5 * (p_s + p_t - dp_act)
    rtm = R_GAS * fl.temperature / fl.gas_molar_mass
    cushion = G_free / rtm
    model = CompiledModel(P, tables, n_knots, y0, valves, ideal, fl.chi, cushion)
    if _is_extended(params):
        model = _extend(model, params, p_gas, rtm)
    return model


def _is_extended(params: Params) -> bool:
    vv = params.valves
    return (
        any(getattr(vv, name).dynamics == "disc" for name in L.DISC_VALVES)
        or params.fluid.gas_release != "none"
        or params.rig.topmount != "kelvin"
    )


def _extend(model: CompiledModel, params: Params, p_gas: float, rtm: float) -> CompiledModel:
    """The extended arrays of a model with an option of engine part 3 on."""
    fl = params.fluid
    P = np.zeros(L.N_PARAM_EXT)
    P[: L.N_PARAM] = model.P
    P[L.I_EXT] = 1.0
    y0 = np.zeros(L.N_STATE_EXT)
    y0[: L.N_STATE] = model.y0

    # dynamic discs: parameters, rest lift, bleed and opening tables
    static_rows = [model.tables[i, :3, : model.n_knots[i]] for i in range(L.N_CONN)]
    blocks: dict[int, np.ndarray] = {}
    for j, name in enumerate(L.DISC_VALVES):
        valve = getattr(params.valves, name)
        if valve.dynamics == "disc":
            blocks[j] = disc_block(valve)
            base = L.I_DISC0 + j * L.DISC_STRIDE
            P[base : base + L.DISC_STRIDE] = blocks[j]
            y0[L.X_DISC0 + 2 * j] = rest_lift(blocks[j])
    bleeds = []
    for conn in range(L.N_CONN):
        p2 = {
            L.DISC_SIGN[j]: block[L.D_F] / block[L.D_A]
            for j, block in blocks.items()
            if L.DISC_CONN[j] == conn
        }
        bleeds.append(bleed_table(static_rows[conn], p2.get(1.0), p2.get(-1.0)))
    openings = []
    for j in range(L.N_DISC):
        if j in blocks:
            conn = L.DISC_CONN[j]
            openings.append(opening_table(static_rows[conn], bleeds[conn], blocks[j],
                                          L.DISC_SIGN[j]))  # fmt: skip
        else:
            openings.append(np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]]))
    tables, n_knots = pack_tables([*static_rows, *bleeds, *openings])

    # Zener top mount from its datasheet figures
    rig = params.rig
    if rig.topmount == "zener":
        k0, k1, tau = zener_constants(rig.tm_k_static, rig.tm_k_dynamic, rig.tm_loss_factor,
                                      rig.tm_f_ref)  # fmt: skip
        P[[L.I_ZENER, L.I_ZEN_K0, L.I_ZEN_K1, L.I_ZEN_TAU]] = [1.0, k0, k1, tau]

    # gas release: every chamber saturated at the gas pressure, bubbles = chi
    sat = saturation_coefficient(fl.ostwald, fl.gas_molar_mass, fl.temperature, fl.rho_L0)
    P[L.I_GAS_SAT] = sat
    P[L.I_GAS_TR] = fl.release_time
    P[L.I_GAS_TA] = fl.absorption_time
    P[L.I_GAS_RTM] = rtm
    P[L.I_GAS_BL] = fl.beta_L * MPA / fl.rho_L0
    if fl.gas_release == "henry":
        P[L.I_GAS] = 1.0
        for k, (im, i_free, i_dis) in enumerate(
            ((L.M_REB, L.GF_REB, L.GD_REB), (L.M_COM, L.GF_COM, L.GD_COM),
             (L.M_RES, L.GF_RES, L.GD_RES))
        ):  # fmt: skip
            mass = y0[im]
            free = fl.chi * mass
            oil = (mass - free) / (1.0 + sat * p_gas)
            y0[i_free] = free
            y0[i_dis] = mass - free - oil
            P[L.I_GAS_REF0 + k] = free
        y0[L.G_CUSH] = model.cushion_gas
    return replace(model, P=P, tables=tables, n_knots=n_knots, y0=y0)


def zener_constants(k_static: float, k_dynamic: float, loss_factor: float,
                    f_ref: float) -> tuple[float, float, float]:  # fmt: skip
    """``(k0, k1, tau)`` of the standard linear solid whose static stiffness is
    ``k_static`` [N/m] and whose complex stiffness ``K* = k0 + k1 i w tau / (1 + i w tau)``
    has ``|K*| = k_dynamic`` and ``Im / Re = loss_factor`` at ``f_ref`` [Hz]."""
    w = 2.0 * math.pi * f_ref
    re = k_dynamic / math.sqrt(1.0 + loss_factor**2)
    im = loss_factor * re
    u = (re - k_static) / im  # w tau
    k1 = im * (1.0 + u * u) / u
    return k_static, k1, u / w


def free_gas_moles(params: Params) -> float:
    """Moles of free gas in the reserve chamber (for reports)."""
    d = params.damper
    return d.p_gas * BAR * d.v_gas0 * CM3 / (R_GAS * params.fluid.temperature)
