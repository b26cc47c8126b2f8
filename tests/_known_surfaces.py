"""Known response functions that stand in for the simulation (``simulation.evaluator``).

Two factors, the paper's ranges: Q1 0.1-2.1 l/min and P2 1-4 bar as the axial points of a
rotatable CCD (alpha = sqrt 2), so the cube sits at z = +-1 and the ranges at +-sqrt 2.
The objective is convex and not a quadratic; its minimum is at z = (A, B), inside the
ranges but outside the first design's cube.
"""

from __future__ import annotations

import math

ALPHA = math.sqrt(2.0)
A, B = 1.15, -1.05
#: the baseline's held force [N] (at the centre, z = 0)
F0 = 400.0


def coded(params: dict) -> tuple[float, float]:
    """(z1, z2) of a flat parameter set: Q1 and P2 coded on the study's cube."""
    q1 = float(params["valves.piston_intake.Q1"])
    p2 = float(params["valves.piston_intake.P2"])
    return (q1 - 1.1) / (1.0 / ALPHA), (p2 - 2.5) / (1.5 / ALPHA)


def objective_coded(z1: float, z2: float) -> float:
    """exp(0.8 u) - 0.8 u + 0.6 (v + 0.3 u)^2 + 0.15 v^4, u = z1 - A, v = z2 - B: min 1 at 0."""
    u, v = z1 - A, z2 - B
    return math.exp(0.8 * u) - 0.8 * u + 0.6 * (v + 0.3 * u) ** 2 + 0.15 * v**4


def force_coded(z1: float, z2: float) -> float:
    """A held force [N]: F0 at the centre, rising with z1, not a quadratic in z2."""
    return F0 * (1.0 + 0.08 * z1 + 0.03 * z1**2 + 0.04 * math.sin(z2))


def evaluate(params: dict, dyno: list) -> dict:
    """The evaluator: metric ``vibration_db`` = the objective; dyno forces at every velocity."""
    z1, z2 = coded(params)
    f = force_coded(z1, z2)
    return {
        "metrics": {"vibration_db": objective_coded(z1, z2)},
        "dyno": [{"velocity": v, "rebound_N": 2.0 * f, "compression_N": -f} for v in dyno],
    }


#: seed-to-seed offsets of :func:`evaluate_noisy` (seed 1, the design's, has none)
SEED_OFFSETS = {1: 0.0, 2: 0.5, 3: -0.4, 4: 0.3, 5: -0.6, 6: 0.2}


def evaluate_noisy(params: dict, dyno: list) -> dict:
    """:func:`evaluate` with a seed-to-seed offset of the objective (standard deviation
    0.424 over seeds 1-6): the centre's extra seeds measure a scatter far above the gain
    that a follow-up stage can still make near the minimum (at most a few hundredths)."""
    out = evaluate(params, dyno)
    seed = int(params["excitation.seed"])
    out["metrics"]["vibration_db"] += SEED_OFFSETS[seed]
    return out
