"""study_status: plan versus store, from fake stored results (no simulation)."""

from __future__ import annotations

from pathlib import Path

from engine.study.planning import baseline_run, confirm_run, plan_runs, point_run
from engine.study.spec import parse_study
from engine.study.status import MISSING, study_status
from engine.study.store import RunStore

STUDY = """
name = "status"
[[factors]]
path = "valves.piston_intake.Q2"
name = "Q2"
low = 4.0
high = 10.0
[[factors]]
path = "valves.piston_intake.P2"
name = "P2"
low = 1.0
high = 4.0
[design]
levels = "axial"
center = 1
[simulation]
duration = 1.0
scatter_seeds = 1
[[responses]]
name = "vibration"
kind = "vibration"
[[responses]]
name = "Fc"
kind = "force"
velocity = 0.3
[goals]
minimize = "vibration"
"""


def _put(st: RunStore, plan, ok: bool = True) -> None:
    outcome = {"ok": ok, "message": "" if ok else "diverged (test)", "metrics": {}, "dyno": []}
    st.put(plan.key, plan.inputs, outcome)


def test_counts_per_run_state_current_extra_and_stale(tmp_path: Path):
    study = parse_study(STUDY, source="status.toml")
    base = baseline_run(study)
    runs = plan_runs(study)
    assert study_status(study, None).to_simulate == 1 + len(runs) == 11
    longer = parse_study(STUDY.replace("duration = 1.0", "duration = 2.0"), source="s.toml")
    with RunStore(tmp_path) as st:
        _put(st, base)
        _put(st, runs[0])
        _put(st, runs[1], ok=False)
        _put(st, point_run(study, {"Q2": 5.0, "P2": 2.0}))  # a search point: current
        _put(st, confirm_run(study, {"Q2": 6.0, "P2": 3.0}, None))  # a confirmation: current
        _put(st, plan_runs(longer)[0])  # an earlier version of the study: stale
        s = study_status(study, st)
    assert (s.planned, s.ok, s.failed, s.to_simulate, s.stored) == (11, 2, 1, 8, 3)
    assert (s.current_extra, s.stale) == (2, 1)
    assert s.runs[0].plan.key == base.key and s.runs[2].message == "diverged (test)"
    table = s.table(running=True)
    assert list(table["Status"][:3]) == ["ok", "ok", "failed"]
    assert set(table["Status"][3:]) == {"running"} and MISSING not in set(table["Status"])
    assert list(table["Key"]) == [r.plan.key for r in s.runs]


def test_compensation_waits_for_the_baseline_and_says_so(tmp_path: Path):
    hold = (
        'hold = "compensate"\n[goals.compensate]\nparameter = "valves.base_compression.P2"\n'
        "low = 1.5\nhigh = 15.0\nvelocity = 0.3\n"
    )
    study = parse_study(
        STUDY.replace('minimize = "vibration"\n', f'minimize = "vibration"\n{hold}'),
        source="c.toml",
    )
    s = study_status(study, None)
    assert s.planned == 1 and "baseline" in s.note


ROBUST = (
    STUDY.replace("scatter_seeds = 1", "scatter_seeds = 0")
    + """
[[noise]]
path = "fluid.chi"
low = 1e-6
high = 1e-4
scale = "log"
[[noise]]
path = "damper.friction_max"
low = 20.0
high = 60.0
distribution = "uniform"
[robust]
array = "crossed"
samples = 4
seed_pairs = 3
"""
)


def test_robust_runs_are_counted_by_kind_and_recognised_in_the_store(tmp_path: Path):
    from engine.study.robust_planning import (
        monte_carlo_runs,
        noise_samples,
        plan_robust_runs,
        seed_pair_runs,
    )
    from engine.study.status import KINDS, LATER

    study = parse_study(ROBUST, source="robust.toml")
    base = baseline_run(study)
    design = plan_runs(study)
    array = plan_robust_runs(study)
    z = noise_samples(study)
    nominal, robust = {"Q2": 6.0, "P2": 3.0}, {"Q2": 8.0, "P2": 2.0}
    pairs = seed_pair_runs(study, nominal)
    mc_base = monte_carlo_runs(study, "baseline", None, z)
    mc_nom = monte_carlo_runs(study, "nominal", nominal, z)
    mc_rob = monte_carlo_runs(study, "robust", robust, z)
    # 9-run CCD + baseline; 9 x 4 crossed array; 2 x 3 seed pairs; 3 x 4 Monte Carlo
    s = study_status(study, None)
    assert (len(design), len(array)) == (9, 36)
    assert s.planned == 1 + 9 + 36 + 6 + 12 == s.to_simulate
    counts = s.kind_counts()
    assert {k: c["planned"] for k, c in counts.items()} == {
        "baseline": 1, "design": 9, "noise array": 36, "seed pair": 6, "Monte Carlo": 12
    }  # fmt: skip
    later = [r for r in s.runs if not r.plan.key]  # the optima's runs: settings unknown
    assert len(later) == 3 + 4 + 4 and {r.message for r in later} == {LATER}
    with RunStore(tmp_path) as st:
        for p in [base, *design, *array[:30], *pairs, *mc_base, *mc_nom[:3], *mc_rob[:2]]:
            _put(st, p)
        _put(st, array[30], ok=False)
        _put(st, confirm_run(study, nominal, None))  # the study's confirmation: extra
        s = study_status(study, st)
    counts = s.kind_counts()
    assert counts["noise array"] == {"planned": 36, "stored": 31, "to_simulate": 5}
    assert counts["seed pair"] == {"planned": 6, "stored": 6, "to_simulate": 0}
    assert counts["Monte Carlo"] == {"planned": 12, "stored": 4 + 3 + 2, "to_simulate": 3}
    assert (s.planned, s.stored, s.to_simulate, s.failed) == (64, 56, 8, 1)
    assert all(r.plan.key for r in s.runs)  # every optimum recognised by its runs
    keys = {r.plan.key: r for r in s.runs}
    assert {keys[p.key].plan.label for p in mc_rob} == {f"robust {i}" for i in range(1, 5)}
    assert {keys[p.key].plan.label for p in mc_nom} == {f"nominal {i}" for i in range(1, 5)}
    assert (s.current_extra, s.stale) == (1, 0)
    table = s.table(extra=True)
    assert (
        list(table["Kind"]).count("confirmation") == 1 and table["Kind"].iloc[-1] == "confirmation"
    )
    assert set(table["Kind"]) <= set(KINDS.values())
    assert list(table.columns) == [
        "Kind", "Role", "Run", "Q2", "P2", "chi", "friction_max", "Seed", "Status", "Message",
        "Key",
    ]  # fmt: skip
    assert len(s.table()) == s.planned
    # another version of the study is planned afresh (the plans are cached by content)
    more = parse_study(ROBUST.replace("samples = 4", "samples = 6"), source="robust.toml")
    assert study_status(more, None).kind_counts()["Monte Carlo"]["planned"] == 18
    assert study_status(study, None).kind_counts()["Monte Carlo"]["planned"] == 12


def test_a_study_without_noise_plans_no_robust_run():
    s = study_status(parse_study(STUDY, source="status.toml"), None)
    assert set(s.kind_counts()) == {"baseline", "design", "scatter seed"}


def test_a_robust_optimum_at_the_nominal_setting_shares_its_monte_carlo(tmp_path: Path):
    from engine.study.robust_planning import monte_carlo_runs, noise_samples, seed_pair_runs

    study = parse_study(ROBUST, source="robust.toml")
    z = noise_samples(study)
    nominal = {"Q2": 10.0, "P2": 1.0}  # a corner: the robust optimum may be the same
    with RunStore(tmp_path) as st:
        for p in [*seed_pair_runs(study, nominal), *monte_carlo_runs(study, "n", nominal, z)]:
            _put(st, p)
        s = study_status(study, st)
        mc = s.kind_counts()["Monte Carlo"]
        assert (mc["planned"], mc["stored"]) == (12, 8)  # the baseline's 4 still to run
        labels = [r.plan.label for r in s.runs if r.plan.role == "montecarlo"]
        assert labels[-4:] == [f"robust (= nominal) {i}" for i in range(1, 5)]
        # with part of the nominal's Monte Carlo stored, the robust one is still to choose
        st.drop([monte_carlo_runs(study, "n", nominal, z)[0].key])
        s = study_status(study, st)
    later = [r for r in s.runs if r.plan.role == "montecarlo" and not r.plan.key]
    assert [r.plan.label for r in later] == [f"robust {i}" for i in range(1, 5)]
