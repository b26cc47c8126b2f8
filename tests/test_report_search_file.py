"""The report reads search.json only when it is there, by the search module's own name."""

from __future__ import annotations

import json

from engine import report
from engine.study import search


def test_the_report_looks_for_the_search_modules_file(tmp_path):
    assert report.SEARCH_FILE == search.SEARCH_JSON
    assert report._search_outcomes(tmp_path) == {}
    data = {"searches": {"band_rms": {"benchmark": []}}}
    (tmp_path / search.SEARCH_JSON).write_text(json.dumps(data), encoding="utf-8")
    assert report._search_outcomes(tmp_path) == data == search.load_outcomes(tmp_path)
    (tmp_path / search.SEARCH_JSON).write_text("{broken", encoding="utf-8")
    assert report._search_outcomes(tmp_path) == {}
