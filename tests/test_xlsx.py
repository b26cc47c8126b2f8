"""engine/xlsx.py writes the cells pandas + openpyxl write (read back, both compared)."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.xlsx import column_letter, sheet_names, workbook_bytes


def _reference(tables: dict[str, pd.DataFrame]) -> bytes:
    buf = io.BytesIO()
    with pd.ExcelWriter(buf, engine="openpyxl") as xw:
        for sheet, df in zip(sheet_names(list(tables)), tables.values(), strict=True):
            df.to_excel(xw, sheet_name=sheet, index=False)
    return buf.getvalue()


def _read(data: bytes) -> dict[str, pd.DataFrame]:
    return pd.read_excel(io.BytesIO(data), sheet_name=None, engine="openpyxl")


def _same(ours: bytes, ref: bytes) -> None:
    """Equal frames read back, and equal cells (openpyxl's values, row by row)."""
    import openpyxl

    a, b = _read(ours), _read(ref)
    assert list(a) == list(b)
    for name in a:
        pd.testing.assert_frame_equal(a[name], b[name], check_exact=True, obj=name)
    wa = openpyxl.load_workbook(io.BytesIO(ours))
    wb = openpyxl.load_workbook(io.BytesIO(ref))
    for name in wa.sheetnames:
        rows_a = list(wa[name].iter_rows(values_only=True))
        rows_b = list(wb[name].iter_rows(values_only=True))
        assert rows_a == rows_b, name


def test_column_letters():
    assert [column_letter(k) for k in (0, 25, 26, 27, 51, 52, 701, 702)] == [
        "A", "Z", "AA", "AB", "AZ", "BA", "ZZ", "AAA",
    ]  # fmt: skip


def test_mixed_table_equals_pandas_openpyxl():
    df = pd.DataFrame(
        {
            "name": ["Q1", 'a <b> & "c"', "  padded ", None],
            "value": [0.1, 1e-300, np.nan, 123456789.123456789],
            "n": [1, 2, 3, -(2**40)],
            "held": [True, False, True, False],
            "maybe": pd.array([1, None, 3, 4], dtype="Int64"),
            "big": [np.inf, -np.inf, 2.5, 0.0],
            "obj": [None, 1.5, "x", True],
        }
    )
    tables = {"mixed": df, "empty": pd.DataFrame({"a": []}), "x" * 40: df.iloc[:1]}
    _same(workbook_bytes(tables), _reference(tables))


def test_sheet_names_follow_the_report_rule():
    assert sheet_names(["a/b", "c" * 40, "c" * 40]) == ["a_b", "c" * 31, "c" * 28 + "_2"]


def test_control_characters_are_dropped_not_fatal():
    data = workbook_bytes({"t": pd.DataFrame({"s": ["a\x01b\tc"]})})
    assert _read(data)["t"]["s"][0] == "ab\tc"


def test_the_file_is_a_valid_package():
    data = workbook_bytes({"one": pd.DataFrame({"x": [1.0]}), "two": pd.DataFrame({"y": ["z"]})})
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        assert z.testzip() is None
        names = set(z.namelist())
    assert {"[Content_Types].xml", "_rels/.rels", "xl/workbook.xml"} <= names
    import openpyxl

    wb = openpyxl.load_workbook(io.BytesIO(data))
    assert wb.sheetnames == ["one", "two"] and wb["two"]["A2"].value == "z"


_text = st.text(
    st.characters(blacklist_categories=("Cs", "Cc"), blacklist_characters="\x7f"), max_size=12
)
_cell = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**53), 2**53),
    st.floats(-1e300, 1e300),
    st.just(float("nan")),
    _text,
)


@settings(max_examples=20, deadline=None)
@given(
    st.lists(
        st.tuples(_text.filter(lambda s: s.strip() != ""), st.lists(_cell, min_size=3, max_size=3)),
        min_size=1,
        max_size=5,
        unique_by=lambda c: c[0],
    ),
    st.sampled_from(["float", "object"]),
)
def test_any_table_reads_back_as_pandas_openpyxl_writes_it(columns, kind):
    data = {}
    for name, values in columns:
        if kind == "float":
            values = [float(v) if isinstance(v, int | float) else np.nan for v in values]
        data[name] = values
    df = pd.DataFrame(data)
    tables = {"t": df}
    try:
        ref = _reference(tables)
    except Exception as exc:  # openpyxl refuses some texts (e.g. '=' formulas it parses)
        pytest.skip(f"openpyxl cannot write it: {exc}")
    _same(workbook_bytes(tables), ref)
