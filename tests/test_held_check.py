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
