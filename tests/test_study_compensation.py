"""Compensation of the whole force curve: the spec, the least squares, not-compensable runs.

The dyno test is a simulation (about 0.1 s per point); these tests keep to one or two
compensating parameters and two or three held points.
"""

from __future__ import annotations

import pytest

from engine.characteristic import dyno_point
from engine.errors import StudyError
from engine.params import default_params
from engine.study.evaluation import compensate, evaluate
from engine.study.pipeline import run_pipeline
from engine.study.planning import compensation_target
from engine.study.spec import parse_study

STUDY = """
name = "curve"
[[factors]]
path = "valves.piston_intake.P2"
name = "P2"
low = 1.0
high = 4.0
[[factors]]
path = "valves.piston_intake.Q2"
name = "Q2"
low = 4.0
high = 10.0
[design]
type = "ccd"
alpha = "face"
center = 1
seed = 1
[simulation]
duration = 1.0
scatter_seeds = 0
[[responses]]
name = "vibration"
kind = "vibration"
[[responses]]
name = "Fc_0.1"
kind = "force"
velocity = 0.1
[[responses]]
name = "Fc_0.3"
kind = "force"
velocity = 0.3
[goals]
minimize = "vibration"
hold = "compensate"
COMP
"""

CURVE = """
[[goals.compensate.parameters]]
path = "valves.base_compression.P2"
low = 1.5
high = 15.0
[[goals.compensate.parameters]]
path = "valves.base_compression.Q1"
low = 0.2
high = 3.5
"""


def study(comp: str = CURVE):
    return parse_study(STUDY.replace("COMP", comp), source="curve.toml")


def force(params, v: float) -> float:
    return abs(dyno_point(params, v).compression_N)


# ----------------------------------------------------------------------------- spec


def test_the_curve_form_holds_every_held_force_and_the_old_form_one_point():
    s = study()
    c = s.goals.compensate
    assert c.curve and c.paths == ["valves.base_compression.P2", "valves.base_compression.Q1"]
    assert c.points == ((0.1, "compression"), (0.3, "compression"))
    old = study(
        '[goals.compensate]\nparameter = "valves.base_compression.P2"\nlow = 1.5\nhigh = 15.0\n'
    )
    assert not old.goals.compensate.curve and old.goals.compensate.points == ((0.3, "compression"),)
    # a different compensation is a different run key
    assert c.to_dict() != old.goals.compensate.to_dict()


@pytest.mark.parametrize(
    ("comp", "where"),
    [
        ("[goals.compensate]\nparameters = []\n", "goals.compensate.parameters"),
        (
            "".join(
                f'[[goals.compensate.parameters]]\npath = "valves.base_compression.{p}"\n'
                f"low = {lo}\nhigh = {hi}\n"
                for p, lo, hi in [
                    ("P2", 2, 9),
                    ("Q1", 0.3, 2),
                    ("Q2", 3, 9),
                    ("G", 1, 5),
                    ("P1", 0.5, 1.2),
                ]
            ),
            "goals.compensate.parameters",
        ),
        (
            '[[goals.compensate.parameters]]\npath = "valves.piston_intake.P2"\n'
            "low = 1.5\nhigh = 3.0\n",
            "goals.compensate.parameters[0].path",
        ),
        (
            '[[goals.compensate.parameters]]\npath = "valves.base_compression.P2"\n'
            "low = 5.0\nhigh = 3.0\n",
            "goals.compensate.parameters[0]",
        ),
        (
            '[[goals.compensate.parameters]]\npath = "valves.base_compression.P2"\n'
            "low = 1.5\nhigh = 15.0\nvelocity = 0.3\n",
            "goals.compensate.parameters[0]",
        ),
        (  # Q1 up to 5 and Q2 down to 4: a corner with Q1 >= Q2 is not a valve
            '[[goals.compensate.parameters]]\npath = "valves.base_compression.Q1"\n'
            "low = 0.5\nhigh = 5.0\n[[goals.compensate.parameters]]\n"
            'path = "valves.base_compression.Q2"\nlow = 4.0\nhigh = 9.0\n',
            "goals.compensate.parameters",
        ),
    ],
)
def test_bad_compensation_tables_name_the_field(comp, where):
    with pytest.raises(StudyError) as exc:
        study(comp)
    assert where in str(exc.value)


# ----------------------------------------------------------------------------- least squares


def _task_comp(s, targets):
    base = {"velocity": 0.0, "rebound_N": 0.0, "compression_N": 0.0}
    dyno = [{**base, "velocity": v, "compression_N": -t} for v, t in targets.items()]

    class Base:  # the stored baseline's dyno points, all compensation_target reads
        ok = True
        message = ""

    Base.dyno = dyno
    return compensation_target(s, Base)


def test_two_parameters_bring_two_forces_back_to_the_baseline():
    """A stiffer intake valve (P2 4 bar) raises the compression forces; re-tuning the base
    valve's P2 and Q1 brings both held forces back to the baseline's within 0.5 %."""
    s = study()
    base = default_params()
    targets = {0.1: force(base, 0.1), 0.3: force(base, 0.3)}
    comp = _task_comp(s, targets)
    moved = base.with_values({"valves.piston_intake.P2": 4.0})
    assert force(moved, 0.3) > 1.05 * targets[0.3]  # the move breaks the tolerance
    params, rec = compensate(moved, comp)
    assert rec["method"] == "least_squares" and rec["compensable"]
    assert rec["max_force_error_pct"] < 0.5
    for v, t in targets.items():  # the record's forces are what the dyno gives
        assert force(params, v) == pytest.approx(t, rel=5e-3)
    assert set(rec["values"]) == set(s.goals.compensate.paths)


def test_one_parameter_one_point_least_squares_agrees_with_the_root_find():
    """The one-point root find is the 1-parameter, 1-point case of the least squares."""
    base = default_params()
    target = force(base, 0.3)
    moved = base.with_values({"valves.piston_intake.P2": 3.5})
    old = {"parameter": "valves.base_compression.P2", "low": 1.5, "high": 15.0}
    old.update({"velocity": 0.3, "direction": "compression", "target_N": target, "xtol": 1e-4})
    _, root = compensate(moved, old)
    curve = {
        "parameters": [{"path": "valves.base_compression.P2", "low": 1.5, "high": 15.0}],
        "points": [{"velocity": 0.3, "direction": "compression", "target_N": target}],
    }
    _, ls = compensate(moved, curve)
    assert root["method"] == "brentq" and ls["method"] == "least_squares"
    assert abs(root["deviation_pct"]) < 0.05 and abs(ls["max_force_error_pct"]) < 0.3
    assert ls["value"] == pytest.approx(root["value"], rel=0.02)


def test_an_unreachable_target_is_a_stored_run_marked_not_compensable():
    """A bracket that cannot reach the target: the run is simulated with the bound nearest
    the target and marked not compensable (it used to fail)."""
    base = default_params()
    target = 3.0 * force(base, 0.3)  # no base-valve P2 in [1.5, 2.0] gives three times that
    comp = {"parameter": "valves.base_compression.P2", "low": 1.5, "high": 2.0}
    comp.update({"velocity": 0.3, "direction": "compression", "target_N": target})
    comp["tolerance"] = 0.05
    _, rec = compensate(base, comp)
    assert not rec["compensable"] and rec["value"] == 2.0  # the stiffer end is nearer
    assert rec["max_force_error_pct"] > 5.0
    task = {
        "params": base.with_values({"excitation.duration": 1.0}).to_dict(),
        "solver": "fast",
        "dyno": [0.3],
        "dyno_amplitude_m": 0.025,
        "compensation": comp,
    }
    out = evaluate(task)
    assert out["ok"] and out["compensation"]["compensable"] is False
    assert abs(out["dyno"][0]["compression_N"]) == pytest.approx(rec["force_N"], rel=1e-9)


# ----------------------------------------------------------------------------- a study


def test_a_curve_study_runs_holds_or_marks_every_run_and_reports_runs(tmp_path):
    s = study()
    o = run_pipeline(s, tmp_path, workers=1)
    d = o.summary().to_dict()
    assert d["n_failed"] == 0 and len(d["runs"]) == 9
    tol = 100 * s.goals.tolerance
    for r in d["runs"]:
        c = r["compensation"]
        assert set(c) == {"values", "max_force_error_pct", "compensable"}
        assert c["compensable"] == (c["max_force_error_pct"] <= tol + 1e-9)
        assert set(r["settings"]) == {"P2", "Q2"}
    table = o.analysis.table
    comp = table[table["Compensable"] == True]  # noqa: E712
    assert len(comp) >= 1
    for name in ("Fc_0.1", "Fc_0.3"):  # the compensable runs hold every held force
        b = o.analysis.baseline.values[name]
        assert (abs(comp[name] / b - 1) <= s.goals.tolerance + 1e-6).all()
    # every held force stays a constraint of the optimizer (the curve is held to ±tol only)
    assert set(o.analysis.optimum.limits) == {"Fc_0.1", "Fc_0.3"}
    assert any("compensable" in n for n in d["notes"])
    again = run_pipeline(s, tmp_path, workers=1)
    assert again.stats.simulated == 0


def test_not_compensable_runs_are_marked_apart_on_the_contour_plots():
    import pandas as pd

    from engine import figures as F

    fac = [
        {"name": "Q1", "low": 0.1, "high": 2.1, "unit": "l/min"},
        {"name": "P2", "low": 1.0, "high": 4.0, "unit": "bar"},
    ]
    pts = pd.DataFrame({"Q1": [0.5, 1.0, 2.0], "P2": [1.5, 2.5, 3.5]})
    pts["Compensable"] = [True, False, True]
    fig = F.contour_subsurfaces(lambda s: s["Q1"] + s["P2"], fac, n_grid=5, mark_points=pts)
    marks = {t.name: t for t in fig.data if t.name in ("design points", "not compensable")}
    assert list(marks["design points"].x) == [0.5, 2.0]
    assert list(marks["not compensable"].x) == [1.0] and list(marks["not compensable"].y) == [2.5]


# ----------------------------------------------------------------------------- restarts


def _trap(c: float = 20.0):
    """A force model on two parameters whose first force has a local minimum of its
    error at x1 = 0.309 (error 10.9 %, above a 5 % tolerance) and its zero at x1 = 0.85:
    f1 = 1 + c (x1 - 0.85) ((x1 - 0.3)^2 + 0.01), f2 = 1 + 0.5 (x2 - 0.5); targets 1, 1.
    Returns the model and the distinct points it was evaluated at."""
    calls: list[tuple[float, ...]] = []

    def forces(x):
        calls.append(tuple(float(v) for v in x))
        x1, x2 = x
        return [1.0 + c * (x1 - 0.85) * ((x1 - 0.3) ** 2 + 0.01), 1.0 + 0.5 * (x2 - 0.5)]

    return forces, calls


def _worst(forces, x):
    return max(abs(f - 1.0) for f in forces(x))


def test_a_single_start_stays_in_the_local_minimum_and_the_restarts_find_the_solution():
    from engine.study.evaluation import _least_squares

    bounds = [(0.0, 1.0), (0.0, 1.0)]
    forces, _ = _trap()
    x, starts = _least_squares(forces, bounds, [0.3, 0.2], [1.0, 1.0])
    assert starts == 1 and x[0] == pytest.approx(0.309, abs=0.01)
    assert _worst(forces, x) > 0.10  # stuck: 10.9 %, not compensable at 5 %

    forces, calls = _trap()
    x, starts = _least_squares(
        forces, bounds, [0.3, 0.2], [1.0, 1.0], tolerance=0.05, max_evaluations=120
    )
    assert starts >= 2 and x[0] == pytest.approx(0.85, abs=0.01)
    assert x[1] == pytest.approx(0.5, abs=0.01)
    assert _worst(forces, x) < 0.005
    assert len(set(calls)) <= 120
    # deterministic: the same inputs give the same values
    again, _ = _least_squares(
        _trap()[0], bounds, [0.3, 0.2], [1.0, 1.0], tolerance=0.05, max_evaluations=120
    )
    assert again == x


def test_no_restart_when_the_first_start_holds_the_tolerance():
    from engine.study.evaluation import _least_squares

    bounds = [(0.0, 1.0), (0.0, 1.0)]
    forces, calls = _trap()
    single, _ = _least_squares(forces, bounds, [0.8, 0.2], [1.0, 1.0])
    n_single = len(set(calls))
    forces, calls = _trap()
    x, starts = _least_squares(
        forces, bounds, [0.8, 0.2], [1.0, 1.0], tolerance=0.05, max_evaluations=120
    )
    assert starts == 1 and x == single and len(set(calls)) == n_single


def test_an_unreachable_curve_keeps_the_best_start_within_the_budget():
    """With x1 in [0, 0.8] the root x1 = 0.85 is out of the box: every start misses (the
    local minimum, 10.9 %, is the best there is; x1 = 0.8 gives 26 %), the restarts stop
    at the budget and the best solution is kept."""
    from engine.study.evaluation import _least_squares

    bounds = [(0.0, 0.8), (0.0, 1.0)]
    forces, calls = _trap()
    x, starts = _least_squares(
        forces, bounds, [0.75, 0.2], [1.0, 1.0], tolerance=0.05, max_evaluations=120
    )
    assert len(set(calls)) <= 120 and starts >= 2
    assert x[0] == pytest.approx(0.309, abs=0.01)
    assert _worst(forces, x) == pytest.approx(0.109, abs=0.002)


def test_the_curve_compensation_key_carries_its_budget():
    """Restarts are a different compensation: the spec's key material names the budget,
    so runs stored with the single-start least squares are simulated again."""
    from engine.study.spec import COMPENSATION_EVALUATIONS_PER_PARAMETER

    d = study().goals.compensate.to_dict()
    assert d["max_evaluations"] == 2 * COMPENSATION_EVALUATIONS_PER_PARAMETER
