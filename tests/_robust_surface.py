"""A known response of control and noise factors standing in for the simulation
(``simulation.evaluator``) in the robust app tests.

Control: Q1 0.5-2.0 l/min and P2 1.5-3.5 bar (coded z1, z2 on the cube of a 2^2 design);
noise: log10(fluid.chi) (coded n1, centre 1e-5) and damper.friction_max 20-60 N (n2). The
level rises with Q1 and P2 (the nominal optimum is at low Q1 and P2), and the chi effect
shrinks as Q1 grows (a control x noise interaction): mean + 2 sd of the level is least at
high Q1 (the robust optimum). A small seed-dependent term stands in
for the excitation's scatter, so paired seeds differ.
"""

from __future__ import annotations

import math

#: the baseline's held force [N] at z = 0, nominal noise
F0 = 400.0


def coded(params: dict) -> tuple[float, float, float, float]:
    """(z1, z2, n1, n2) of a flat parameter set."""
    z1 = (float(params["valves.piston_intake.Q1"]) - 1.25) / 0.75
    z2 = (float(params["valves.piston_intake.P2"]) - 2.5) / 1.0
    n1 = math.log10(float(params["fluid.chi"])) + 5.0
    n2 = (float(params["damper.friction_max"]) - 40.0) / 20.0
    return z1, z2, n1, n2


def level(z1: float, z2: float, n1: float, n2: float, seed: int) -> float:
    """The level [dB]: linear in the noise, its chi slope 1.2 - 0.8 z1."""
    scatter = 0.05 * math.sin(12.9898 * seed)
    return 6.0 + 0.9 * z1 + 0.4 * z2 + n1 * (1.2 - 0.8 * z1) + 0.3 * n2 + scatter


def evaluate(params: dict, dyno: list) -> dict:
    """Metric ``vibration_db`` = :func:`level`; a force that moves 2 % per coded unit of Q1."""
    z1, z2, n1, n2 = coded(params)
    seed = int(params.get("excitation.seed", 1))
    f = F0 * (1.0 + 0.02 * z1 + 0.01 * z2 + 0.005 * n2)
    return {
        "metrics": {"vibration_db": level(z1, z2, n1, n2, seed)},
        "dyno": [{"velocity": v, "rebound_N": 2.0 * f, "compression_N": -f} for v in dyno],
    }
