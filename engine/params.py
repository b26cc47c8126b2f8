"""The model's parameter tree: every physical and analysis parameter, typed and documented.

Each parameter is addressed by a stable dotted path (``valves.piston_intake.Q1``),
has a unit, an allowed range and a documented default with its source. The tree is
immutable: :meth:`Params.with_values` returns a validated copy, so a study can derive
hundreds of settings from one baseline without touching it.

Units on the user side are the ones a damper engineer reads on a flow bench or a
drawing (bar, l/min, mm, cm^3); :func:`engine.physics.model.compile_model` converts to SI.

Sources of the defaults (typical passenger-car strut damper and a 25 kN rig):

* [P] the paper this project implements: a model-based minimization of the vibration of
  a double-tube damper on a servo-hydraulic tester with the damping force held (its
  section 2: the damper model after Czop and Sławik, the Hydropuls MSP25 rig, 28 MPa
  supply, 25 kN actuator, pink noise 10 mm p-p, analysis 0–700 Hz, band 100–250 Hz,
  p0 = 1e5 Pa, v_ref = 0.01 m/s in the friction law).
* [Dixon] J. C. Dixon, *The Shock Absorber Handbook*, 2nd ed., Wiley 2007: damper
  geometry (bore 32 mm, rod 20 mm for a strut), gas charge (about 5 bar absolute, free
  gas 80–150 cm^3), the homogeneous emulsion model and its gas fraction (chi 1e-6–1e-4),
  disc-valve and check-valve construction, damping forces of the order used here.
* [Totten] G. E. Totten, V. J. De Negri (eds.), *Handbook of Hydraulic Fluid
  Technology*, 2nd ed., CRC Press 2011: mineral-oil density 850–880 kg/m^3 and bulk
  modulus 1.3–1.7 GPa; air and nitrogen solubility in mineral oil.
* [ASTM] ASTM D2779, *Standard Test Method for Estimation of Solubility of Gases in
  Petroleum Liquids*, and R. Battino, T. R. Rettich, T. Tominaga, "The solubility of
  nitrogen and air in liquids", J. Phys. Chem. Ref. Data 13 (1984) 563: Ostwald
  coefficient of nitrogen in mineral oil about 0.07–0.1 near room temperature.
* [GBS] H. Gholizadeh, R. Burton, G. Schoenau, "Fluid bulk modulus: a literature
  survey", Int. J. Fluid Power 12(3) (2011) 5–16: gas comes out of solution fast
  (milliseconds to tens of ms) and dissolves back slowly (seconds and longer).
* [Merritt] H. E. Merritt, *Hydraulic Control Systems*, Wiley 1967: servo-valve
  dynamics (100–200 Hz spool), valve-controlled cylinder loop gain.
* [Harris] C. M. Harris, A. G. Piersol, *Harris' Shock and Vibration Handbook*, 5th
  ed., McGraw-Hill 2002 (rubber and elastomeric isolators): a filled rubber mount's
  dynamic stiffness is 1.2–2 times its static stiffness, loss factor 0.05–0.3.
* [HC] K. H. Hunt, F. R. E. Crossley, "Coefficient of restitution interpreted as
  damping in vibroimpact", J. Appl. Mech. 42 (1975) 440–445.
* [E] engineering choice or estimate (rig masses and stiffnesses of a 25 kN tester, a
  strut's top mount, disc-valve dynamics), explained in the field's doc; none of them
  is calibrated on a measured damper.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from engine.errors import ParameterError

# --------------------------------------------------------------------------------------
# field declaration


def _p(
    default: float | int | str,
    unit: str,
    lo: float | None = None,
    hi: float | None = None,
    doc: str = "",
    source: str = "",
    choices: tuple[str, ...] | None = None,
) -> Any:
    """Declare one parameter: default, unit, allowed closed range or choices, doc, source."""
    return field(
        default=default,
        metadata={
            "unit": unit,
            "lo": lo,
            "hi": hi,
            "doc": doc,
            "source": source,
            "choices": choices,
        },
    )


@dataclass(frozen=True)
class Fluid:
    """Damper oil and its dissolved/entrained gas (Dixon homogeneous emulsion)."""

    rho_L0: float = _p(870.0, "kg/m^3", 700, 1100, "oil density at p0", "[Totten] 850–880")
    beta_L: float = _p(
        1500.0, "MPa", 300, 3000, "oil bulk modulus (pure liquid)", "[Totten] 1.3–1.7 GPa"
    )
    chi: float = _p(
        1e-5,
        "-",
        1e-8,
        1e-2,
        "gas mass fraction of the emulsion (mass of gas / mass of oil and gas), the same in "
        "every chamber",
        "[Dixon] 1e-6–1e-4; [P]: Henry's law then refined on measured loops",
    )
    gas_molar_mass: float = _p(0.028013, "kg/mol", 0.002, 0.2, "molar mass of the gas", "N2")
    temperature: float = _p(
        293.15, "K", 230.0, 420.0, "oil and gas temperature (isothermal)", "[P]"
    )
    p0: float = _p(
        1.0,
        "bar",
        0.5,
        1.5,
        "reference pressure of rho_L0 and ambient pressure on the rod",
        "[P] p0 = 1e5 Pa",
    )
    gas_release: str = _p(
        "none",
        "",
        choices=("none", "henry"),
        doc="'none': the gas content of every chamber is fixed (chi); 'henry': the oil is "
        "saturated with the charge gas at damper.p_gas, gas comes out of solution below "
        "saturation and dissolves back above it (free and dissolved gas per chamber)",
    )
    ostwald: float = _p(
        0.08, "-", 0.001, 1.0, "Ostwald coefficient of the gas in the oil: dissolved gas "
        "volume at saturation per oil volume, both at the chamber's pressure", "[ASTM] N2 in "
        "mineral oil 0.07–0.1",
    )  # fmt: skip
    release_time: float = _p(
        0.01, "s", 1e-4, 100.0, "time constant of gas coming out of a supersaturated oil",
        "[GBS] milliseconds to tens of ms; [E] value",
    )  # fmt: skip
    absorption_time: float = _p(
        10.0, "s", 1e-3, 1e5, "time constant of free gas dissolving in an undersaturated oil "
        "(at the chamber's initial free-gas content; proportional to the free gas present)",
        "[GBS] seconds and longer; [E] value",
    )  # fmt: skip


@dataclass(frozen=True)
class Damper:
    """Double-tube damper geometry, gas charge and seal friction."""

    bore: float = _p(32.0, "mm", 15.0, 80.0, "pressure-tube bore (piston diameter)", "[Dixon]")
    rod: float = _p(20.0, "mm", 6.0, 40.0, "piston-rod diameter (strut)", "[Dixon]")
    v_reb0: float = _p(
        50.0, "cm^3", 5.0, 2000.0, "rebound-chamber volume at the mid position", "[E] ~100 mm"
    )
    v_com0: float = _p(
        120.0, "cm^3", 5.0, 3000.0, "compression-chamber volume at the mid position", "[E] ~150 mm"
    )
    v_res_oil0: float = _p(
        150.0, "cm^3", 10.0, 3000.0, "emulsion volume in the reserve chamber at rest", "[E]"
    )
    v_gas0: float = _p(
        120.0,
        "cm^3",
        10.0,
        2000.0,
        "free-gas volume in the reserve chamber at rest",
        "[Dixon] 80–150",
    )
    p_gas: float = _p(
        5.0, "bar", 1.2, 40.0, "static gas pressure (absolute) at rest", "[Dixon] ~5 bar"
    )
    friction_max: float = _p(
        40.0, "N", 0.0, 1000.0, "maximum seal/guide friction force Ffric_max", "[E] strut 30–80 N"
    )
    friction_vref: float = _p(
        0.01, "m/s", 1e-4, 0.2, "reference velocity of the tanh friction law", "[P] 0.01 m/s"
    )


@dataclass(frozen=True)
class DiscValve:
    """One restriction's static pressure–flow characteristic, in its own flow direction.

    Parametric (``kind = "disc"``): a monotone C1 curve through the knots
    (0, 0), (P1, Q1), (P2, Q2), (P2 + 1 bar, Q2 + G) and on with slope G:

    * below P1 the bleed starts from zero with a finite slope (laminar entry);
    * P1–P2 is the bleed region with the disc closed: Q1 is the flow at the pressure
      drop P1, Q2 the flow at the blow-off pressure P2, where the pressure balances the
      disc preload;
    * above P2 the disc lifts and the spring stiffness sets a shallow pressure rise:
      G l/min more for every bar.

    Between knots the curve is a monotone piecewise cubic (PCHIP, Fritsch–Carlson), so
    it is monotone and smooth; beyond the last knot it continues with slope G.

    Tabulated (``kind = "table"``): ``table`` names a CSV of pressure drop [bar] vs flow
    [l/min] from a flow bench; the same monotone interpolation is used through its points.
    """

    kind: str = _p("disc", "", choices=("disc", "table"), doc="parametric disc or measured table")
    P1: float = _p(0.5, "bar", 0.001, 50.0, "pressure drop at which the bleed flow Q1 is defined")
    Q1: float = _p(1.0, "l/min", 0.001, 200.0, "bleed flow at P1 (disc closed)")
    P2: float = _p(2.5, "bar", 0.002, 100.0, "blow-off pressure (disc preload balanced)")
    Q2: float = _p(7.0, "l/min", 0.002, 300.0, "flow at blow-off, through the bleeds")
    G: float = _p(10.0, "l/min/bar", 0.01, 1000.0, "flow gain above blow-off (spring stiffness)")
    table: str = _p("", "path", doc="CSV of dp [bar], q [l/min] when kind = 'table'")
    dynamics: str = _p(
        "static",
        "",
        choices=("static", "disc"),
        doc="'static': the curve above, the paper's assumption (iv); 'disc': the disc is a "
        "moving mass on its preloaded stack (docs/physics.md), with this curve as its "
        "quasi-static limit (kind = 'disc' only: a table has no blow-off pressure)",
    )
    mass: float = _p(
        2.0, "g", 0.05, 100.0, "moving mass of the disc or stack with the oil moving with it",
        "[E] a few grams of steel shims plus the entrained oil ([Dixon] valve construction)",
    )  # fmt: skip
    frequency: float = _p(
        1000.0, "Hz", 20.0, 20000.0, "natural frequency of the mass on the stack stiffness",
        "[E] shim stacks ~1-2 kHz, spring-loaded intake discs a few hundred Hz",
    )  # fmt: skip
    damping: float = _p(
        0.3, "-", 0.0, 5.0, "viscous damping ratio of the disc (squeeze film, oil drag)",
        "[E]",
    )  # fmt: skip
    area: float = _p(
        100.0, "mm^2", 1.0, 5000.0, "pressure area of the disc (ports under it)",
        "[E] ports of a 32 mm piston",
    )  # fmt: skip
    lift_max: float = _p(
        1.0, "mm", 0.01, 20.0, "lift at the stop (backing washer, spring seat)",
        "[E] beyond the lift of the dyno test's 1 m/s",
    )  # fmt: skip
    seat_ratio: float = _p(
        4.0, "-", 0.5, 1000.0, "contact stiffness of the seat and of the stop over the stack "
        "stiffness", "[E] seat and disc compliance; higher is stiffer and slower to integrate",
    )  # fmt: skip
    restitution: float = _p(
        0.3, "-", 0.01, 0.99, "coefficient of restitution of a disc hitting its seat or stop "
        "(sets the contact damping)", "[HC] linear contact; [E] value, oil-damped steel",
    )  # fmt: skip


def _valve(
    P1: float, Q1: float, P2: float, Q2: float, G: float, *, mass: float, frequency: float,
    area: float, lift_max: float,
) -> Any:  # fmt: skip
    return field(
        default_factory=lambda: DiscValve(
            "disc",
            P1,
            Q1,
            P2,
            Q2,
            G,
            "",
            mass=mass,
            frequency=frequency,
            area=area,
            lift_max=lift_max,
        )
    )


@dataclass(frozen=True)
class RodGuide:
    """Leakage through the rod guide from the rebound to the reserve chamber (both ways)."""

    conductance: float = _p(
        0.02, "l/min/bar", 0.0, 10.0, "laminar leakage of the rod-guide gap", "[E]"
    )


@dataclass(frozen=True)
class Valves:
    """The five restrictions of a double-tube damper.

    Defaults give a passenger-car strut of about 750 N rebound and 350 N compression
    damping at 0.3 m/s with the 32/20 mm geometry ([Dixon] ch. 5 ranges); the piston
    intake valve's default sits at the centre of the paper's study ranges.
    """

    # disc dynamics: control valves are stiff shim stacks (kHz), the intakes light discs on
    # soft springs (a few hundred Hz); each stop lies beyond the lift at 1 m/s on the dyno
    piston_rebound: DiscValve = _valve(  # noqa: RUF009
        1.0, 0.9, 12.0, 4.0, 1.5, mass=4.0, frequency=1500.0, area=150.0, lift_max=1.0
    )
    piston_intake: DiscValve = _valve(  # noqa: RUF009
        0.5, 1.1, 2.5, 7.0, 10.0, mass=2.0, frequency=600.0, area=100.0, lift_max=2.0
    )
    base_compression: DiscValve = _valve(  # noqa: RUF009
        1.0, 1.0, 6.0, 4.0, 2.0, mass=3.0, frequency=1500.0, area=100.0, lift_max=1.0
    )
    base_intake: DiscValve = _valve(  # noqa: RUF009
        0.1, 1.0, 0.3, 3.0, 20.0, mass=1.0, frequency=600.0, area=150.0, lift_max=2.0
    )
    rod_guide: RodGuide = field(default_factory=RodGuide)


@dataclass(frozen=True)
class Rig:
    """Serial mass chain of the tester: actuator rod + fixture, tube, rod + top mount, load cell."""

    m_actuator: float = _p(
        15.0, "kg", 1.0, 500.0, "actuator piston, rod and fixture", "[E] 10–25 kg for a 25 kN rig"
    )
    m_tube: float = _p(
        2.0, "kg", 0.2, 20.0, "damper tube (reserve tube with its oil)", "[E] 1.5–3 kg"
    )
    m_rod: float = _p(
        0.8,
        "kg",
        0.05,
        10.0,
        "piston rod, piston and the travelling part of the top mount",
        "[E] 0.5–1 kg",
    )
    m_loadcell: float = _p(
        1.5, "kg", 0.02, 50.0, "load cell's moving part and the top-mount housing", "[E]"
    )
    k_adapter: float = _p(2e8, "N/m", 1e6, 1e11, "fixture between actuator rod and tube", "[E]")
    c_adapter: float = _p(300.0, "N s/m", 0.0, 1e6, "fixture damping", "[E]")
    k_topmount: float = _p(
        1.5e6,
        "N/m",
        1e4,
        1e9,
        "top-mount stiffness (rig.topmount = 'kelvin')",
        "[E] strut mount 1–3e6 N/m",
    )
    c_topmount: float = _p(
        150.0, "N s/m", 0.0, 1e5,
        "top-mount damping (rig.topmount = 'kelvin'; loss factor 0.13 at 200 Hz)", "[E]",
    )  # fmt: skip
    topmount: str = _p(
        "kelvin",
        "",
        choices=("kelvin", "zener"),
        doc="'kelvin': spring k_topmount and dashpot c_topmount in parallel; 'zener': a "
        "standard linear solid (rubber) given by its datasheet figures tm_k_static, "
        "tm_k_dynamic, tm_loss_factor at tm_f_ref",
    )
    tm_k_static: float = _p(
        1.2e6, "N/m", 1e4, 1e9, "Zener top mount: static (0 Hz) stiffness",
        "[Harris] dynamic-to-static ratio 1.2–2; [E] value",
    )  # fmt: skip
    tm_k_dynamic: float = _p(
        1.5e6, "N/m", 1e4, 1e9, "Zener top mount: dynamic stiffness |K*| at tm_f_ref "
        "(above tm_k_static)", "[E] the Kelvin default's 1.5e6 N/m",
    )  # fmt: skip
    tm_loss_factor: float = _p(
        0.15, "-", 0.001, 5.0, "Zener top mount: loss factor Im K* / Re K* at tm_f_ref",
        "[Harris] 0.05–0.3 for filled rubber; [E] value",
    )  # fmt: skip
    tm_f_ref: float = _p(
        200.0, "Hz", 0.1, 5000.0, "Zener top mount: frequency of the datasheet figures",
        "[E] inside the 100–250 Hz vibration band",
    )  # fmt: skip
    k_loadcell: float = _p(
        3e8, "N/m", 1e6, 1e11, "load-cell stiffness to the frame", "[E] 1e8–1e9 N/m"
    )
    c_loadcell: float = _p(400.0, "N s/m", 0.0, 1e6, "load-cell and crosshead damping", "[E]")


@dataclass(frozen=True)
class Actuator:
    """Double-acting, double-rod actuator cylinder of the tester."""

    area: float = _p(8.9, "cm^2", 0.5, 200.0, "piston area, each side", "[P] 25 kN / 28 MPa")
    v_chamber0: float = _p(
        150.0, "cm^3", 5.0, 1e5, "volume of each chamber at mid stroke with its hoses", "[E]"
    )
    beta: float = _p(
        1000.0, "MPa", 100.0, 3000.0, "effective bulk modulus of oil, hoses and seals", "[E]"
    )
    leakage: float = _p(
        0.1,
        "l/min/bar",
        0.0,
        10.0,
        "cross-port leakage of valve and piston: damps the oil-column mode (zeta ~0.16)",
        "[E] typical servo-valve null leakage",
    )
    c_viscous: float = _p(500.0, "N s/m", 0.0, 1e6, "seal viscous friction", "[E]")


@dataclass(frozen=True)
class ServoValve:
    """Four-way critical-centre servo-valve with second-order spool dynamics."""

    supply: float = _p(280.0, "bar", 10.0, 700.0, "supply pressure (gauge)", "[P] 28 MPa")
    tank: float = _p(0.0, "bar", 0.0, 20.0, "return pressure (gauge)", "[E]")
    rated_flow: float = _p(
        100.0, "l/min", 1.0, 2000.0, "flow at full opening and rated pressure drop", "[P] 90 l/min"
    )
    rated_dp: float = _p(70.0, "bar", 1.0, 350.0, "rated valve pressure drop (both lands)", "[E]")
    bandwidth: float = _p(
        150.0, "Hz", 5.0, 2000.0, "spool natural frequency", "[Merritt] 100–200 Hz"
    )
    damping: float = _p(0.7, "-", 0.05, 5.0, "spool damping ratio", "[E]")


@dataclass(frozen=True)
class Controller:
    """PID displacement controller with high-pass-filtered velocity feed-forward (IST8000-like).

    Tuned as a rig engineer would: the feed-forward supplies the spool opening that the
    command velocity needs (gain 1 = the valve/area ratio at the no-load pressure drop);
    its gain is set for the flattest command-to-displacement response (0.7: within 1 dB up
    to 45 Hz; at 1.0 the loaded valve's feed-forward overshoots by 3 dB at 45 Hz, and
    that tracking error raises the vibration level by about 3 dB); the proportional gain is the
    largest that keeps the oil-column mode (about 120 Hz) damped at zeta >= 0.15
    (velocity constant kp K_v = 150 1/s, a crossover near 24 Hz: the classic limit
    K_v < 2 zeta_h omega_h of a valve-controlled cylinder, Merritt 1967 ch. 7); the
    integral corner sits a decade lower (ki / kp = 20 1/s).
    """

    kp: float = _p(0.04, "1/mm", 0.0, 10.0, "proportional gain: spool fraction per mm error", "[E]")
    ki: float = _p(0.8, "1/(mm s)", 0.0, 100.0, "integral gain", "[E] corner ~2 Hz")
    kd: float = _p(0.0, "s/mm", 0.0, 1.0, "derivative gain", "[E]")
    derivative_filter: float = _p(500.0, "Hz", 1.0, 1e4, "first-order filter of the D term", "[E]")
    ff_gain: float = _p(
        0.7,
        "-",
        0.0,
        2.0,
        "velocity feed-forward, relative to the no-load valve/area gain",
        "[E] flattest tracking: within 1 dB to 45 Hz (1.0 overshoots 3 dB at 45 Hz)",
    )
    ff_highpass: float = _p(
        0.1, "Hz", 0.001, 20.0, "high-pass corner of the feed-forward path", "[P] blocks the mean"
    )
    mode: str = _p(
        "rig",
        "",
        choices=("rig", "ideal"),
        doc="'rig': closed-loop servo-hydraulic tester; 'ideal': tube displacement = command",
    )


@dataclass(frozen=True)
class Excitation:
    """Displacement command applied to the actuator."""

    kind: str = _p("pink", "", choices=("pink", "sine"), doc="pink noise or a sine stroke")
    duration: float = _p(10.0, "s", 0.05, 600.0, "length of the record", "[E] docs/physics.md")
    seed: int = _p(1, "-", 0, 2**31 - 1, "seed of the pink-noise phases")
    band_lo: float = _p(0.5, "Hz", 0.01, 500.0, "lower band edge of the pink noise", "[P]")
    band_hi: float = _p(50.0, "Hz", 0.1, 1000.0, "upper band edge of the pink noise", "[P] 0–50")
    peak_to_peak: float = _p(10.0, "mm", 0.01, 200.0, "peak-to-peak displacement", "[P] 10 mm")
    ramp: float = _p(0.5, "s", 0.0, 10.0, "raised-cosine fade-in and fade-out", "[E]")
    sine_frequency: float = _p(1.5, "Hz", 0.01, 200.0, "frequency of the sine stroke", "[E]")
    sine_amplitude: float = _p(5.0, "mm", 0.001, 200.0, "amplitude of the sine stroke", "[E]")
    sample_rate: float = _p(2000.0, "Hz", 100.0, 1e5, "sample rate of the command table", "[E]")


@dataclass(frozen=True)
class Analysis:
    """Output sampling and the PSD of the piston-rod acceleration."""

    output_rate: float = _p(10000.0, "Hz", 1000.0, 1e6, "rate of the stored time series", "[E]")
    fs: float = _p(2000.0, "Hz", 1400.0, 1e5, "analysis rate after decimation", "[P] 0–700 Hz")
    f_max: float = _p(700.0, "Hz", 10.0, 5e4, "upper end of the reported PSD", "[P]")
    segment: float = _p(
        0.5, "s", 0.01, 100.0, "Welch segment length", "[E] 2 Hz bins, 37 averages in 10 s"
    )
    overlap: float = _p(0.5, "-", 0.0, 0.95, "Welch segment overlap", "[E]")
    window: str = _p(
        "hann", "", choices=("hann", "hamming", "blackman", "boxcar", "flattop"), doc="Welch window"
    )
    discard: float = _p(0.5, "s", 0.0, 100.0, "start of the record left out (transient)", "[E]")
    band_lo: float = _p(100.0, "Hz", 0.0, 5e4, "lower edge of the vibration band", "[P]")
    band_hi: float = _p(250.0, "Hz", 0.0, 5e4, "upper edge of the vibration band", "[P]")


@dataclass(frozen=True)
class Params:
    """The whole parameter tree. Build with :func:`default_params`, change with ``with_values``."""

    fluid: Fluid = field(default_factory=Fluid)
    damper: Damper = field(default_factory=Damper)
    valves: Valves = field(default_factory=Valves)
    rig: Rig = field(default_factory=Rig)
    actuator: Actuator = field(default_factory=Actuator)
    servo_valve: ServoValve = field(default_factory=ServoValve)
    controller: Controller = field(default_factory=Controller)
    excitation: Excitation = field(default_factory=Excitation)
    analysis: Analysis = field(default_factory=Analysis)

    # ---- dotted-path access -------------------------------------------------------------

    def get(self, path: str) -> Any:
        """Value at a dotted path, e.g. ``params.get("valves.piston_intake.Q1")``."""
        spec = parameter_spec(path)
        node: Any = self
        for part in spec.path.split("."):
            node = getattr(node, part)
        return node

    def with_values(self, values: Mapping[str, Any]) -> Params:
        """A validated copy with the given ``{dotted path: value}`` changes."""
        tree = self.to_dict()
        for path, value in values.items():
            spec = parameter_spec(path)
            node = tree
            parts = spec.path.split(".")
            for part in parts[:-1]:
                node = node[part]
            node[parts[-1]] = spec.coerce(value)
        return Params.from_dict(tree)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (TOML-ready)."""
        return dataclasses.asdict(self)

    def flat(self) -> dict[str, Any]:
        """``{dotted path: value}`` for every parameter."""
        return {spec.path: self.get(spec.path) for spec in iter_specs()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "") -> Params:
        """Build from a nested dict (missing entries take their defaults); validated."""
        where = f"{source}: " if source else ""
        flat: dict[str, Any] = {}

        def walk(node: Mapping[str, Any], prefix: str) -> None:
            for key, value in node.items():
                path = f"{prefix}{key}"
                if isinstance(value, Mapping):
                    walk(value, path + ".")
                else:
                    flat[path] = value

        walk(data, "")
        kwargs: dict[str, Any] = {}
        for path, value in flat.items():
            try:
                spec = parameter_spec(path)
            except ParameterError as exc:
                raise ParameterError(f"{where}{exc}") from None
            kwargs[spec.path] = spec.coerce(value, where=where)
        params = _build(kwargs)
        validate(params, where=where)
        return params

    # ---- TOML ---------------------------------------------------------------------------

    @classmethod
    def from_toml(cls, path: str | Path) -> Params:
        """Load a parameter file; entries not in the file take their defaults."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ParameterError(f"parameter file not found: {path}") from None
        except tomllib.TOMLDecodeError as exc:
            raise ParameterError(f"{path}: not valid TOML: {exc}") from None
        for valve in (data.get("valves") or {}).values():  # tables relative to the file
            if isinstance(valve, dict) and isinstance(valve.get("table"), str) and valve["table"]:
                table = Path(valve["table"])
                if not table.is_absolute():
                    valve["table"] = str((path.parent / table).resolve())
        return cls.from_dict(data, source=str(path))

    def to_toml(self, path: str | Path | None = None) -> str:
        """The full tree as TOML text; written atomically to ``path`` when given."""
        import tomli_w

        text = tomli_w.dumps(self.to_dict())
        if path is not None:
            from engine.io import write_text_atomic

            write_text_atomic(Path(path), text)
        return text


def default_params() -> Params:
    """The model's defaults (a validated tree)."""
    return Params()


# --------------------------------------------------------------------------------------
# specs of the leaves


@dataclass(frozen=True)
class ParameterSpec:
    """What is known of one leaf: its path, type, unit, range and documentation."""

    path: str
    type: type
    default: Any
    unit: str
    lo: float | None
    hi: float | None
    doc: str
    source: str
    choices: tuple[str, ...] | None

    def allowed(self) -> str:
        """The allowed values, for error messages."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.type is str:
            return "a string"
        unit = f" {self.unit}" if self.unit and self.unit != "-" else ""
        return f"{self.lo:g} to {self.hi:g}{unit}"

    def coerce(self, value: Any, *, where: str = "") -> Any:
        """Check type and range of ``value`` for this leaf, returning the typed value."""
        bad = f"{where}{self.path} = {value!r}"
        if self.type is str:
            if not isinstance(value, str):
                raise ParameterError(f"{bad}: expected {self.allowed()}")
            if self.choices and value not in self.choices:
                raise ParameterError(f"{bad}: expected {self.allowed()}")
            return value
        if isinstance(value, bool) or not isinstance(value, int | float):
            if isinstance(value, str):
                try:
                    value = float(value) if self.type is float else int(value)
                except ValueError:
                    raise ParameterError(f"{bad}: expected a number, {self.allowed()}") from None
            else:
                raise ParameterError(f"{bad}: expected a number, {self.allowed()}")
        if self.type is int:
            if float(value) != int(value):
                raise ParameterError(f"{bad}: expected an integer, {self.allowed()}")
            value = int(value)
        else:
            value = float(value)
        if (
            not math.isfinite(value)
            or (self.lo is not None and value < self.lo)
            or (self.hi is not None and value > self.hi)
        ):
            raise ParameterError(f"{bad} is out of range: allowed {self.allowed()}")
        return value


def _leaves(cls: type, prefix: str) -> Iterator[ParameterSpec]:
    for f in dataclasses.fields(cls):
        path = f"{prefix}{f.name}"
        default = (
            f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        )
        if dataclasses.is_dataclass(default):
            yield from _leaves(type(default), path + ".")
            continue
        meta = f.metadata
        typ = {"float": float, "int": int, "str": str}.get(str(f.type), type(default))
        yield ParameterSpec(
            path=path,
            type=typ,
            default=default,
            unit=meta.get("unit", ""),
            lo=meta.get("lo"),
            hi=meta.get("hi"),
            doc=meta.get("doc", ""),
            source=meta.get("source", ""),
            choices=meta.get("choices"),
        )


def _valve_leaves() -> Iterator[ParameterSpec]:
    # nested valves use the DiscValve field specs under each valve's path with its defaults
    for f in dataclasses.fields(Valves):
        default = f.default_factory()  # type: ignore[misc]
        for spec in _leaves(type(default), f"valves.{f.name}."):
            yield dataclasses.replace(spec, default=getattr(default, spec.path.rsplit(".", 1)[1]))


def _all_specs() -> dict[str, ParameterSpec]:
    specs: dict[str, ParameterSpec] = {}
    for f in dataclasses.fields(Params):
        if f.name == "valves":
            continue
        default = f.default_factory()  # type: ignore[misc]
        for spec in _leaves(type(default), f"{f.name}."):
            specs[spec.path] = spec
    for spec in _valve_leaves():
        specs[spec.path] = spec
    return specs


_SPECS: dict[str, ParameterSpec] = _all_specs()


def iter_specs() -> Iterator[ParameterSpec]:
    """Every leaf of the tree, in declaration order of the sections."""
    order = [f.name for f in dataclasses.fields(Params)]
    yield from sorted(_SPECS.values(), key=lambda s: order.index(s.path.split(".")[0]))


def parameter_spec(path: str) -> ParameterSpec:
    """The spec of a dotted path; an unknown path suggests the nearest valid names."""
    spec = _SPECS.get(path)
    if spec is not None:
        return spec
    near = difflib.get_close_matches(path, _SPECS, n=3, cutoff=0.5)
    if not near:  # match on the last component, e.g. "Q1" -> valves.*.Q1
        tail = path.rsplit(".", 1)[-1]
        near = [p for p in _SPECS if p.rsplit(".", 1)[-1].lower() == tail.lower()][:5]
    hint = f"; did you mean {', '.join(near)}?" if near else ""
    raise ParameterError(f"unknown parameter path {path!r}{hint}")


def _build(flat: Mapping[str, Any]) -> Params:
    """A Params from ``{path: typed value}`` over the defaults (no cross-field checks)."""
    base = Params()
    sections: dict[str, dict[str, Any]] = {}
    for path, value in flat.items():
        parts = path.split(".")
        sections.setdefault(".".join(parts[:-1]), {})[parts[-1]] = value

    def rebuild(node: Any, prefix: str) -> Any:
        changes: dict[str, Any] = {}
        for f in dataclasses.fields(node):
            child = getattr(node, f.name)
            if dataclasses.is_dataclass(child):
                changes[f.name] = rebuild(child, f"{prefix}{f.name}.")
        changes.update(sections.get(prefix.rstrip("."), {}))
        return dataclasses.replace(node, **changes) if changes else node

    return rebuild(base, "")


# --------------------------------------------------------------------------------------
# cross-field validation


def _fail(path: str, message: str, where: str) -> None:
    raise ParameterError(f"{where}{path}: {message}")


# --------------------------------------------------------------------------------------
# limits of one simulation (every entry point: CLI, study file, --set, the app)

#: longest record one simulation may have [s] (a study file's simulation.duration too)
MAX_DURATION_S = 600.0
#: most samples a record may have, per stored series and in the command table: 600 s at
#: the default 10 kHz; the states and outputs of that record take about 1.6 GB
MAX_SAMPLES = 6_000_000


def check_record(
    duration_s: float, output_rate: float, command_rate: float, *, name: str = "duration"
) -> None:
    """Refuse a record longer than :data:`MAX_DURATION_S` or with more than
    :data:`MAX_SAMPLES` output or command samples, naming the limit (``name`` is the
    option or field that set the duration)."""
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ParameterError(f"{name} = {duration_s!r}: the record length must be > 0 s")
    if duration_s > MAX_DURATION_S:
        raise ParameterError(
            f"{name} = {duration_s:g} s exceeds the simulation limit of {MAX_DURATION_S:g} s "
            "(MAX_DURATION_S): split the record into shorter runs"
        )
    for rate, what in (
        (output_rate, "analysis.output_rate"),
        (command_rate, "excitation.sample_rate"),
    ):
        n = duration_s * rate
        if n > MAX_SAMPLES:
            raise ParameterError(
                f"{name} = {duration_s:g} s at {what} = {rate:g} Hz gives {n:.3g} samples, "
                f"above the simulation limit of {MAX_SAMPLES:,} samples (MAX_SAMPLES): "
                "shorten the record or lower the rate"
            )


def validate(params: Params, *, where: str = "") -> None:
    """Checks that involve several parameters (each leaf is range-checked on its own)."""
    d = params.damper
    if d.rod >= d.bore:
        _fail(
            "damper.rod", f"= {d.rod:g} mm must be smaller than damper.bore = {d.bore:g} mm", where
        )
    if d.p_gas <= params.fluid.p0:
        _fail(
            "damper.p_gas",
            f"= {d.p_gas:g} bar must exceed fluid.p0 = {params.fluid.p0:g} bar",
            where,
        )
    for f in dataclasses.fields(Valves):
        valve = getattr(params.valves, f.name)
        if isinstance(valve, DiscValve):
            validate_valve(valve, f"valves.{f.name}", where=where)
    validate_topmount(params.rig, where=where)
    e = params.excitation
    if e.band_lo >= e.band_hi:
        _fail(
            "excitation.band_lo",
            f"= {e.band_lo:g} Hz must be below excitation.band_hi = {e.band_hi:g} Hz",
            where,
        )
    if e.band_hi >= e.sample_rate / 2:
        _fail(
            "excitation.band_hi",
            f"= {e.band_hi:g} Hz must be below half of excitation.sample_rate "
            f"({e.sample_rate / 2:g} Hz)",
            where,
        )
    a = params.analysis
    try:
        check_record(e.duration, a.output_rate, e.sample_rate, name="excitation.duration")
    except ParameterError as exc:
        raise ParameterError(f"{where}{exc}") from None
    if a.fs < 2 * a.f_max:
        _fail(
            "analysis.fs",
            f"= {a.fs:g} Hz must be at least 2 x analysis.f_max = {2 * a.f_max:g} Hz",
            where,
        )
    if a.output_rate < a.fs:
        _fail(
            "analysis.output_rate",
            f"= {a.output_rate:g} Hz must be at least analysis.fs = {a.fs:g} Hz",
            where,
        )
    if not (0 <= a.band_lo < a.band_hi <= a.f_max):
        _fail(
            "analysis.band_lo",
            f"band {a.band_lo:g}–{a.band_hi:g} Hz must satisfy 0 <= band_lo < band_hi <= "
            f"analysis.f_max = {a.f_max:g} Hz",
            where,
        )


def zener_loss_factor_bound(k_static: float, k_dynamic: float) -> float:
    """Largest loss factor a standard linear solid with static stiffness ``k_static`` can
    have at a frequency where its dynamic stiffness is ``|K*| = k_dynamic``.

    Its storage stiffness is never below the static one, so
    ``k_dynamic / sqrt(1 + eta^2) > k_static``: ``eta < sqrt((k_dyn / k_stat)^2 - 1)``.
    """
    return math.sqrt(max(0.0, (k_dynamic / k_static) ** 2 - 1.0))


def validate_topmount(rig: Rig, *, where: str = "") -> None:
    """Figures of a Zener mount that a standard linear solid can have."""
    if rig.topmount != "zener":
        return
    if not rig.tm_k_dynamic > rig.tm_k_static:
        _fail(
            "rig.tm_k_dynamic",
            f"= {rig.tm_k_dynamic:g} N/m must exceed rig.tm_k_static = {rig.tm_k_static:g} N/m "
            "(a rubber mount stiffens with frequency)",
            where,
        )
    bound = zener_loss_factor_bound(rig.tm_k_static, rig.tm_k_dynamic)
    if not rig.tm_loss_factor < bound:
        _fail(
            "rig.tm_loss_factor",
            f"= {rig.tm_loss_factor:g}: no standard linear solid with static stiffness "
            f"{rig.tm_k_static:g} N/m and dynamic stiffness {rig.tm_k_dynamic:g} N/m has a loss "
            f"factor of {bound:.4g} or more (sqrt((k_dynamic/k_static)^2 - 1))",
            where,
        )


def validate_valve(valve: DiscValve, path: str, *, where: str = "") -> None:
    """A parametric valve must have knots that make a monotone characteristic."""
    if valve.kind == "table" and valve.dynamics == "disc":
        _fail(
            f"{path}.dynamics",
            "= 'disc' needs kind = 'disc': a measured table has no blow-off pressure P2, the "
            "preload a dynamic disc is built on",
            where,
        )
    if valve.kind == "table":
        if not valve.table:
            _fail(f"{path}.table", "kind = 'table' needs a CSV path (dp [bar], q [l/min])", where)
        return
    if not valve.P1 < valve.P2:
        _fail(
            f"{path}.P1",
            f"= {valve.P1:g} bar must be below {path}.P2 = {valve.P2:g} bar "
            "(Q1 is defined below the blow-off pressure)",
            where,
        )
    if not valve.Q1 < valve.Q2:
        _fail(
            f"{path}.Q1",
            f"= {valve.Q1:g} l/min must be below {path}.Q2 = {valve.Q2:g} l/min: a characteristic "
            "with Q1 >= Q2 cannot be monotone",
            where,
        )


# --------------------------------------------------------------------------------------
# parameters a model does not read (the one place that knows which option ignores what)

#: the fields of a DiscValve that only its moving disc reads (``dynamics = "disc"``)
DISC_DYNAMICS_FIELDS = (
    "mass", "frequency", "damping", "area", "lift_max", "seat_ratio", "restitution",
)  # fmt: skip
#: the fields of a parametric (``kind = "disc"``) characteristic
DISC_CURVE_FIELDS = ("P1", "Q1", "P2", "Q2", "G")
#: what the tester's closed loop reads and ``controller.mode = "ideal"`` does not
_LOOP_PATHS = (
    *(f"controller.{n}" for n in ("kp", "ki", "kd", "derivative_filter", "ff_gain",
                                   "ff_highpass")),
    *(f"servo_valve.{f.name}" for f in dataclasses.fields(ServoValve)),
    *(f"actuator.{f.name}" for f in dataclasses.fields(Actuator)),
    "rig.m_actuator", "rig.m_tube", "rig.k_adapter", "rig.c_adapter",
)  # fmt: skip
_KELVIN_PATHS = ("rig.k_topmount", "rig.c_topmount")
_ZENER_PATHS = ("rig.tm_k_static", "rig.tm_k_dynamic", "rig.tm_loss_factor", "rig.tm_f_ref")
_HENRY_PATHS = ("fluid.ostwald", "fluid.release_time", "fluid.absorption_time")
_PINK_PATHS = ("excitation.seed", "excitation.band_lo", "excitation.band_hi",
               "excitation.peak_to_peak", "excitation.ramp")  # fmt: skip
_SINE_PATHS = ("excitation.sine_frequency", "excitation.sine_amplitude")


def inactive_paths(params: Params) -> dict[str, str]:
    """``{dotted path: reason}`` of every parameter that the model, the simulation's
    command and its dyno test do not read under the options of ``params`` (so a factor
    or a noise factor on it would vary nothing).

    The reason names the option and what the model reads instead, e.g.
    ``rig.k_topmount``: "rig.topmount = 'zener': the Zener mount is set by rig.tm_k_static,
    ...". Options: ``rig.topmount``, ``fluid.gas_release``, each valve's ``kind`` and
    ``dynamics``, ``controller.mode`` and ``excitation.kind``.
    """
    out: dict[str, str] = {}

    def add(paths: tuple[str, ...] | list[str], reason: str) -> None:
        out.update(dict.fromkeys(paths, reason))

    rig = params.rig
    if rig.topmount == "zener":
        add(_KELVIN_PATHS, f"rig.topmount = 'zener': the Zener mount is set by "
            f"{', '.join(_ZENER_PATHS)}")  # fmt: skip
    else:
        add(_ZENER_PATHS, f"rig.topmount = 'kelvin': the Kelvin mount is set by "
            f"{', '.join(_KELVIN_PATHS)}")  # fmt: skip
    if params.fluid.gas_release == "none":
        add(_HENRY_PATHS, "fluid.gas_release = 'none': the gas content is fixed (fluid.chi), "
            "no gas comes out of solution or dissolves")  # fmt: skip
    for f in dataclasses.fields(Valves):
        valve = getattr(params.valves, f.name)
        if not isinstance(valve, DiscValve):
            continue
        p = f"valves.{f.name}"
        if valve.kind == "table":
            add(
                [f"{p}.{n}" for n in DISC_CURVE_FIELDS],
                f"{p}.kind = 'table': the measured table {p}.table is its characteristic",
            )
        else:
            add([f"{p}.table"], f"{p}.kind = 'disc': the characteristic is P1, Q1, P2, Q2, G")
        if valve.dynamics == "static":
            add(
                [f"{p}.{n}" for n in DISC_DYNAMICS_FIELDS],
                f"{p}.dynamics = 'static': the valve is its static curve, with no moving disc",
            )
    if params.controller.mode == "ideal":
        add(_LOOP_PATHS, "controller.mode = 'ideal': the tube follows the command, the "
            "tester's actuator, servo-valve and controller are not simulated")  # fmt: skip
    if params.excitation.kind == "pink":
        add(_SINE_PATHS, "excitation.kind = 'pink': the command is pink noise (the dyno test "
            "makes its own sine)")  # fmt: skip
    else:
        add(_PINK_PATHS, "excitation.kind = 'sine': the command is the sine stroke "
            "excitation.sine_frequency, excitation.sine_amplitude")  # fmt: skip
    return out


def refuse_inactive(params: Params, paths: Iterable[str], what: str) -> None:
    """Refuse a parameter the model does not read under the options of ``params``
    (:func:`inactive_paths`) before anything is simulated: :class:`ParameterError`
    ``"{what} {path} is not used by the model: {reason}"`` for the first such path
    (``what`` names the role, e.g. ``--param`` of ``damperlab calibrate``)."""
    unused = inactive_paths(params)
    for path in paths:
        if path in unused:
            raise ParameterError(f"{what} {path} is not used by the model: {unused[path]}")
