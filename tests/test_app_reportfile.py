"""The Report page's success line and file caption (app/reportfile.py)."""

from __future__ import annotations

import re

from app.reportfile import report_file_caption, size_text, written_message


def test_size_text_decimal_units():
    assert size_text(950) == "950 B"
    assert size_text(412_345) == "412 kB"
    assert size_text(3_625_879) == "3.63 MB"


def test_written_message_names_file_size_and_the_engine_timings(tmp_path):
    page = tmp_path / "report.html"
    page.write_bytes(b"x" * 2_500_000)
    res = {
        "html": page,
        "report_bytes": 2_500_000,
        "timings": {"simulate_s": 0.0, "analyse_s": 0.71, "report_s": 0.94, "total_s": 1.7},
    }
    text = written_message(1.82, res)
    assert text.startswith("The report was written in 1.8 s: ")
    assert str(page) in text and "(2.50 MB; analysis 0.7 s, report 0.9 s)" in text
    # without timings (an older result): the size from the file itself
    text = written_message(2.0, {"html": str(page)})
    assert "(2.50 MB)" in text and "analysis" not in text


def test_caption_of_the_file_in_the_folder(tmp_path):
    page = tmp_path / "report.html"
    page.write_bytes(b"y" * 1500)
    text = report_file_caption(page)
    assert re.fullmatch(r"report\.html: 2 kB, written \d{4}-\d\d-\d\d \d\d:\d\d:\d\d", text), text
