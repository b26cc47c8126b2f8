"""The pre-run held-force check's three settings (engine.study.held_check)."""

from __future__ import annotations

import math

import pytest
from test_doe_coding import STUDY

from engine.study.held_check import design_settings
from engine.study.spec import parse_study


def test_the_centre_of_a_log_factor_is_the_designs_geometric_centre():
    s = parse_study(STUDY, source="chi.toml")  # P2 linear 1..4, chi log 1e-6..1e-4 (axial)
    got = design_settings(s)
    assert got["lowest"] == pytest.approx({"P2": 1.0, "chi": 1e-6}, rel=1e-12)
    assert got["highest"] == pytest.approx({"P2": 4.0, "chi": 1e-4}, rel=1e-12)
    # log: sqrt(1e-6 * 1e-4) = 1e-5, not the arithmetic 5.05e-5; linear: the midpoint
    assert got["centre"]["chi"] == pytest.approx(math.sqrt(1e-6 * 1e-4), rel=1e-12)
    assert got["centre"]["P2"] == pytest.approx(2.5, rel=1e-12)
    d = s.build_design()
    row = d.table.loc[d.table["PtType"] == 0].iloc[0]  # the design's own centre point
    assert got["centre"] == pytest.approx({"P2": row["P2"], "chi": row["chi"]}, rel=1e-12)


class _CountingPool:
    """A ``concurrent.futures`` executor that runs each task at once and counts them."""

    def __init__(self):
        self.calls = 0

    def submit(self, fn, *args):
        import concurrent.futures as cf

        self.calls += 1
        f = cf.Future()
        f.set_result(fn(*args))
        return f


def _shipped():
    from pathlib import Path

    from engine.study.spec import load_study

    return load_study(Path(__file__).resolve().parents[1] / "studies" / "piston_intake_valve.toml")


def test_the_three_dyno_tests_in_worker_processes_give_the_same_forces_as_in_process():
    """The app hands the check an executor (one worker process): the same numbers, one
    task per setting."""
    from engine.study.held_check import force_spread

    study = _shipped()
    here = force_spread(study)
    pool = _CountingPool()
    there = force_spread(study, executor=pool)
    assert pool.calls == 3
    assert there == here
    assert set(here) >= {"Fc_0.3", "Fr_0.3"} and set(here["Fc_0.3"]) == {
        "lowest",
        "centre",
        "highest",
    }


def test_a_check_that_raises_stops_the_work_while_the_worker_runs():
    import concurrent.futures as cf

    from engine.errors import Cancelled
    from engine.study.held_check import force_spread

    class NeverDone:
        def __init__(self):
            self.futures = []

        def submit(self, fn, *args):
            f = cf.Future()  # never finished: the check must end the wait
            self.futures.append(f)
            return f

    calls = []

    def check():
        calls.append(1)
        if len(calls) > 2:
            raise Cancelled("study changed")

    pool = NeverDone()
    with pytest.raises(Cancelled):
        force_spread(_shipped(), check, executor=pool, poll_s=0.01)
    assert all(f.cancelled() for f in pool.futures) and len(pool.futures) == 3


def test_the_app_checks_in_one_worker_process_kept_for_the_next_check():
    """Every check of a server waits on the same worker (no process start and engine
    import after each edit), and a dead worker is replaced."""
    import os

    from app import heldcheck

    try:
        a = heldcheck._worker()
        assert heldcheck._worker() is a
        pid = a.submit(os.getpid).result(120)
        assert pid != os.getpid() and a.submit(os.getpid).result(60) == pid
        os.kill(pid, 9)  # the worker dies: the pool breaks, the next check gets a new one
        from concurrent.futures.process import BrokenProcessPool

        with pytest.raises(BrokenProcessPool):
            a.submit(os.getpid).result(60)
        b = heldcheck._worker()
        assert b is not a and b.submit(os.getpid).result(120) not in (pid, os.getpid())
    finally:
        heldcheck._shutdown()
