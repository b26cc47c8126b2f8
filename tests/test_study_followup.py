"""Follow-up stages on known functions (a cheap evaluator stands in for the simulation).

The objective is not a quadratic, so the first CCD's quadratic has lack of fit and puts
its optimum off the true minimum, which lies inside the study's ranges but outside the
first design's cube. The stages (CCDs centred on the optimum, fitted on their region)
must reach the true minimum within 0.05 coded; with a held force the confirmed optimum
must hold its limit with no constant-offset correction.
"""

from __future__ import annotations

import concurrent.futures as cf

import _known_surfaces as ks
import numpy as np
import pytest
from scipy.optimize import minimize

from engine.errors import StudyError
from engine.study.followup import follow_up
from engine.study.spec import parse_study

STUDY = """
name = "known"
[[factors]]
path = "valves.piston_intake.Q1"
name = "Q1"
low = 0.1
high = 2.1
[[factors]]
path = "valves.piston_intake.P2"
name = "P2"
low = 1.0
high = 4.0
[design]
type = "ccd"
alpha = "rotatable"
levels = "axial"
center = 1
seed = 1
[simulation]
duration = 1.0
scatter_seeds = 0
evaluator = "_known_surfaces:evaluate"
[[responses]]
name = "f"
kind = "metric"
metric = "vibration_db"
[[responses]]
name = "Fc_0.3"
kind = "force"
velocity = 0.3
[goals]
minimize = "f"
HOLD
"""


def study(hold: str):
    return parse_study(STUDY.replace("HOLD", hold), source="known.toml")


def test_the_evaluator_is_the_known_function_and_the_coding_is_the_studys():
    s = study('hold = "none"')
    z = s.coding().code_settings({"Q1": 1.1 + 0.5, "P2": 2.5 - 0.3})
    assert z == pytest.approx(ks.coded({"valves.piston_intake.Q1": 1.6,
                                        "valves.piston_intake.P2": 2.2}))  # fmt: skip
    assert abs(ks.A) > 1 and abs(ks.B) > 1 and max(abs(ks.A), abs(ks.B)) < ks.ALPHA


def test_a_bad_evaluator_is_one_line_naming_the_field():
    with pytest.raises(StudyError, match=r"simulation\.evaluator"):
        parse_study(
            STUDY.replace("HOLD", 'hold = "none"').replace(
                "_known_surfaces:evaluate", "_known_surfaces:nothing"
            ),
            source="k.toml",
        )


def _true_minimum(cons=None):
    fun = lambda z: ks.objective_coded(*z)  # noqa: E731
    bounds = [(-ks.ALPHA, ks.ALPHA)] * 2
    res = minimize(fun, np.zeros(2), bounds=bounds, constraints=cons or (), method="SLSQP",
                   options={"ftol": 1e-12, "maxiter": 500})  # fmt: skip
    return res.x


def test_stages_reach_the_true_minimum_of_a_non_quadratic(tmp_path):
    s = study('hold = "none"')
    with cf.ThreadPoolExecutor(2) as ex:
        res = follow_up(s, tmp_path, executor=ex)
    first, final = res.stages[0], res.final
    truth = np.array([ks.A, ks.B])
    assert np.allclose(_true_minimum(), truth, atol=1e-4)
    z1 = np.array([first.coded["Q1"], first.coded["P2"]])
    z = np.array([final.coded["Q1"], final.coded["P2"]])
    # the first fit is off (lack of fit of the quadratic), the stages are not
    assert np.max(np.abs(z1 - truth)) > 0.05
    assert np.max(np.abs(z - truth)) <= 0.05, (z, res.stopped)
    assert len(res.stages) >= 2 and res.final.converged and res.stopped == "converged"
    for st in res.stages[1:]:  # every stage's region lies inside the study's ranges
        lo, hi = np.array(st.region["low"]), np.array(st.region["high"])
        assert np.all(lo >= -ks.ALPHA - 1e-9) and np.all(hi <= ks.ALPHA + 1e-9)
        assert st.n_runs > 0
    d = res.to_dict()
    for st in d["stages"]:
        assert {"region", "n_runs", "n_simulated", "optimum", "confirmed", "holds_limits",
                "interior"} <= set(st)  # fmt: skip
    # running it again simulates nothing and gives the same stages
    with cf.ThreadPoolExecutor(2) as ex:
        again = follow_up(s, tmp_path, executor=ex)
    assert again.stats.simulated == 0
    assert [st["n_simulated"] for st in again.to_dict()["stages"]] == [0] * len(again.stages)
    assert again.final.coded == res.final.coded


def test_a_constrained_follow_up_holds_the_force_without_offsets(tmp_path):
    s = study('hold = "constraint"\ntolerance = 0.05\nmargin = "fit"')
    assert s.analysis.corrections == 0  # no constant-offset rounds
    with cf.ThreadPoolExecutor(2) as ex:
        res = follow_up(s, tmp_path, executor=ex)
    final = res.final
    assert final.holds_limits and final.confirmation is not None
    f = final.confirmation.values["Fc_0.3"]
    assert abs(f / ks.F0 - 1) <= 0.05 + 1e-9
    assert all(not o.corrections for o in [st.optimum for st in res.stages] if o is not None)
    # the true constrained minimum: on the force limit
    dev = lambda z: ks.force_coded(*z) - ks.F0  # noqa: E731
    cons = [
        {"type": "ineq", "fun": lambda z: 0.05 * ks.F0 - dev(z)},
        {"type": "ineq", "fun": lambda z: 0.05 * ks.F0 + dev(z)},
    ]
    truth = _true_minimum(cons)
    assert ks.force_coded(*truth) == pytest.approx(1.05 * ks.F0, rel=1e-6)
    z = np.array([final.coded["Q1"], final.coded["P2"]])
    assert np.max(np.abs(z - truth)) <= 0.05, (z, truth, res.stopped)


# ----------------------------------------------------------------------------- path runs


def test_a_steepest_descent_path_improves_then_stops_where_the_truth_says(tmp_path):
    from engine.study.path import run_path

    s = study('hold = "none"')
    with cf.ThreadPoolExecutor(2) as ex:
        res = run_path(s, tmp_path, kind="steepest", steps=6, executor=ex)
    d = res.to_dict()
    assert len(d["points"]) == 7 and d["points"][0]["radius"] == pytest.approx(0.0, abs=1e-12)
    for p in d["points"]:  # the simulated response is the known function at the point
        z = ks.coded({"valves.piston_intake.Q1": p["settings"]["Q1"],
                      "valves.piston_intake.P2": p["settings"]["P2"]})  # fmt: skip
        assert p["simulated"]["f"] == pytest.approx(ks.objective_coded(*z), rel=1e-12)
        assert np.allclose(z, p["coded"], atol=1e-9)
        assert set(p) >= {"settings", "predicted", "simulated", "limits", "holds_limits"}
    y = [p["simulated"]["f"] for p in d["points"]]
    stop = d["stops_improving_at"]
    assert stop is None or (y[stop] >= y[stop - 1] and all(np.diff(y[:stop]) < 0))
    assert d["best"] == int(np.argmin(y))
    with cf.ThreadPoolExecutor(2) as ex:  # every point is stored: nothing is simulated again
        assert run_path(s, tmp_path, kind="steepest", steps=6, executor=ex).stats.simulated == 0


def test_a_ridge_path_lies_on_spheres_of_growing_radius(tmp_path):
    from engine.study.path import run_path

    s = study('hold = "none"')
    with cf.ThreadPoolExecutor(2) as ex:
        res = run_path(s, tmp_path, kind="ridge", steps=4, step=0.4, executor=ex)
    radii = [p["radius"] for p in res.points]
    assert radii == pytest.approx([0.0, 0.4, 0.8, 1.2, 1.6], abs=1e-6)


def test_path_and_follow_up_commands_print_json(tmp_path, monkeypatch, capsys):
    import json
    import os
    from pathlib import Path

    from engine.cli import main
    from engine.study.pipeline import run_pipeline

    here = str(Path(__file__).parent)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([here, os.environ.get("PYTHONPATH", "")]))
    s = study('hold = "none"')
    with cf.ThreadPoolExecutor(2) as ex:
        run_pipeline(s, tmp_path, executor=ex)
    assert main(["follow-up", str(tmp_path), "--workers", "1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["stages"][0]["stage"] == 1 and len(d["stages"]) >= 2
    assert (tmp_path / "followup.json").is_file()
    assert main(["follow-up", str(tmp_path), "--workers", "1", "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["simulated"] == 0 and again["stages"][-1]["optimum"] == d["stages"][-1]["optimum"]
    assert main(["path", str(tmp_path), "--kind", "steepest", "--steps", "3", "--json"]) == 0
    p = json.loads(capsys.readouterr().out)
    assert len(p["points"]) == 4 and (tmp_path / "path_steepest.json").is_file()
    # the report: a part per stage, the held-force table, the path's points
    from engine.report import report_from_dir

    page = report_from_dir(tmp_path)["html"].read_text(encoding="utf-8")
    assert 'id="stages"' in page
    for st in d["stages"]:
        assert f"<h3>Stage {st['stage']} (" in page
    assert "Path runs: steepest" in page
    assert (tmp_path / "tables" / "stages.csv").is_file()
    # bad input: one line, exit code 2
    assert main(["follow-up", str(tmp_path / "nothing")]) == 2
    assert "study.json" in capsys.readouterr().err
    assert main(["follow-up", str(tmp_path), "--radius", "0"]) == 2
    assert "--radius" in capsys.readouterr().err


def test_d_optimal_stages_also_reach_the_true_minimum(tmp_path):
    """The same follow-up with D-optimal runs (as many as the region's CCD) augmenting the
    runs already inside each region."""
    s = study('hold = "none"')
    with cf.ThreadPoolExecutor(2) as ex:
        res = follow_up(s, tmp_path, design="d-optimal", executor=ex)
    assert all(st.design == "d-optimal" for st in res.stages[1:])
    z = np.array([res.final.coded["Q1"], res.final.coded["P2"]])
    assert np.max(np.abs(z - np.array([ks.A, ks.B]))) <= 0.05, (z, res.stopped)


def test_bad_follow_up_options_are_study_errors(tmp_path):
    s = study('hold = "none"')
    for kw, word in (({"radius": -1}, "--radius"), ({"design": "bbd"}, "--design"),
                     ({"radius": 0.2, "min_radius": 0.3}, "--min-radius")):  # fmt: skip
        with pytest.raises(StudyError, match=word):
            follow_up(s, tmp_path, **kw)


# ----------------------------------------------------------------------------- stopping


def _stage(number, *, radius=0.5, confirmed=None, holds=True, p=1e-6, converged=False):
    from engine.study.followup import StageResult
    from engine.study.results import RunSummary

    conf = None
    if confirmed is not None:
        conf = RunSummary(status="ok", key="k", values={"f": confirmed})
    return StageResult(
        stage=number, design="ccd", region={"radius": radius}, n_runs=9, n_simulated=9,
        n_fitted=9, fit={"P": p}, optimum=None, coded={"Q1": 0.0, "P2": 0.0},
        confirmation=conf, check=None, interior=converged, holds_limits=holds,
        agrees=None, moved=0.0 if converged else 1.0,
    )  # fmt: skip


def test_stop_reasons_in_their_order():
    from engine.study.followup import stop_reason

    kw = {"min_radius": 0.1, "scatter": 0.3, "alpha": 0.05}
    first = _stage(1, radius=None, confirmed=5.0)
    # a gain above the scatter: go on
    assert stop_reason([first, _stage(2, confirmed=4.5)], "f", **kw) == ""
    # a gain within the scatter (0.2 <= 0.3): no improvement distinguishable from noise
    why = stop_reason([first, _stage(2, confirmed=4.8)], "f", **kw)
    assert "distinguishable from noise" in why and "0.3" in why
    # ... measured against the best earlier stage that held its limits, not the last one
    stages = [first, _stage(2, confirmed=4.0), _stage(3, confirmed=4.5, holds=False)]
    assert "noise" in stop_reason([*stages, _stage(4, confirmed=3.9)], "f", **kw)
    assert stop_reason([*stages, _stage(4, confirmed=3.6)], "f", **kw) == ""
    # a confirmation that breaks a limit is no reason to stop; without a measured scatter
    # the gain is not judged
    assert stop_reason([first, _stage(2, confirmed=4.9, holds=False)], "f", **kw) == ""
    assert stop_reason([first, _stage(2, confirmed=4.9)], "f", **{**kw, "scatter": None}) == ""
    # a fit that is not significant stops it, whatever the confirmation
    why = stop_reason([first, _stage(2, confirmed=4.0, p=0.3)], "f", **kw)
    assert "not significant" in why and "P = 0.3" in why
    # a stage at the minimum radius is the last one
    why = stop_reason([first, _stage(2, radius=0.1, confirmed=4.0)], "f", **kw)
    assert "radius reached its minimum" in why
    # a stage without an optimum (its fit failed) is the last one: nothing to centre on
    failed = _stage(2, confirmed=None)
    failed.coded, failed.notes = None, ["f: singular fit"]
    assert stop_reason([first, failed], "f", **kw) == "stage 2 has no optimum: f: singular fit"
    # converged comes first
    assert stop_reason([first, _stage(2, radius=0.1, converged=True)], "f", **kw) == "converged"


def test_a_stage_at_the_minimum_radius_is_the_last_one(tmp_path):
    """radius = min_radius = 0.5: stage 2 is not converged (its optimum moved from stage
    1's by more than 0.05), and the radius cannot shrink: the follow-up stops there
    instead of shifting boxes of the same size until max_stages."""
    s = study('hold = "none"')
    with cf.ThreadPoolExecutor(2) as ex:
        res = follow_up(s, tmp_path, radius=0.5, min_radius=0.5, executor=ex)
    assert len(res.stages) == 2 and not res.final.converged
    assert res.stopped == "the radius reached its minimum (0.5 coded)"


def test_a_gain_within_the_seed_scatter_stops_the_follow_up(tmp_path):
    """The objective with a seed-to-seed offset (std 0.424 over the centre's six seeds):
    stage 2's confirmed gain over stage 1 (near the minimum: a few hundredths) is within
    the scatter, so the follow-up stops at stage 2 and names the best stage; without the
    scatter seeds the same objective goes on to convergence (the test above)."""
    text = STUDY.replace("HOLD", 'hold = "none"').replace("scatter_seeds = 0", "scatter_seeds = 5")
    s = parse_study(text.replace(":evaluate", ":evaluate_noisy"), source="noisy.toml")
    with cf.ThreadPoolExecutor(2) as ex:
        res = follow_up(s, tmp_path, executor=ex)
    assert res.scatter == pytest.approx(np.std(list(ks.SEED_OFFSETS.values()), ddof=1))
    assert len(res.stages) == 2, res.stopped
    assert res.stopped.startswith("no further improvement distinguishable from noise")
    y = [st.confirmation.values["f"] for st in res.stages]
    assert y[0] - y[1] <= res.scatter
    assert res.best is res.stages[int(np.argmin(y))]
    d = res.to_dict()
    assert d["best_stage"] == res.best.stage and d["seed_scatter"] == pytest.approx(res.scatter)
    assert d["stages"][1]["fit"]["P"] < 0.05  # the local fit is significant: not that stop


def test_the_reports_contour_figures_draw_the_stage_regions(tmp_path):
    from engine.report import report_figures
    from engine.study import RunStore, analyse

    s = study('hold = "constraint"\ntolerance = 0.05\nmargin = "fit"')
    with cf.ThreadPoolExecutor(2) as ex:
        res = follow_up(s, tmp_path, executor=ex)
    stages = res.to_dict()["stages"]
    with RunStore(tmp_path, readonly=True) as store:
        a = analyse(s, store)

    def stage_names(figs, title):
        (fig,) = [f for _, t, f in figs if t.startswith(title)]
        return {t.name for t in fig.data if (t.name or "").startswith("stage ")}

    want = {f"stage {st['stage']}" for st in stages}
    figs = report_figures(a, stages=stages)
    assert stage_names(figs, "Contour sub-surfaces: f") == want
    assert stage_names(figs, "Feasible region (force limits)") == want
    plain = report_figures(a)
    assert stage_names(plain, "Contour sub-surfaces: f") == set()
