"""A minimal XLSX writer for the report's tables: one sheet per DataFrame, the header row
then the values, no styles.

The cells are those ``DataFrame.to_excel(index=False)`` writes through openpyxl (checked
by reading both back, tests/test_xlsx.py): numbers as numbers (16 significant digits, as
openpyxl writes them), booleans as booleans, text as inline strings, a missing value (None,
NaN, NA, NaT) and an empty text as an empty cell, an infinite float as the text ``inf``
/ ``-inf``. Writing the Office Open XML parts directly takes a few milliseconds where
importing openpyxl and building its workbook takes a few hundred (a quarter of the
report's write time). Characters XML cannot hold (control characters other than tab
and line breaks) are dropped, where openpyxl refuses the whole file.
"""

from __future__ import annotations

import datetime as _dt
import io
import math
import re
import zipfile
from collections.abc import Mapping

import numpy as np
import pandas as pd

_MAIN = "http://schemas.openxmlformats.org/spreadsheetml/2006/main"
_REL = "http://schemas.openxmlformats.org/officeDocument/2006/relationships"
_PKG_REL = "http://schemas.openxmlformats.org/package/2006/relationships"
_CT = "application/vnd.openxmlformats-officedocument.spreadsheetml"
_ILLEGAL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f]")
#: Excel's sheet-name rules: at most 31 characters, none of []:*?/\
SHEET_NAME_MAX = 31


def escape(text: str, quote: bool = False) -> str:
    """``text`` escaped for XML (``&``, ``<``, ``>``; with ``quote`` also ``"``), as
    ``xml.sax.saxutils.escape`` does (whose import pulls in urllib, http and ssl)."""
    text = text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return text.replace('"', "&quot;") if quote else text


def column_letter(k: int) -> str:
    """Excel's column name of the 0-based column ``k`` (A, ..., Z, AA, AB, ...)."""
    out = ""
    k += 1
    while k:
        k, r = divmod(k - 1, 26)
        out = chr(65 + r) + out
    return out


def _text(ref: str, s: str) -> str:
    s = _ILLEGAL.sub("", s)
    space = ' xml:space="preserve"' if s != s.strip() else ""
    return f'<c r="{ref}" t="inlineStr"><is><t{space}>{escape(s)}</t></is></c>'


def cell(ref: str, v: object) -> str:
    """The ``<c>`` element of one value at ``ref``."""
    if v is None or v is pd.NA or v is pd.NaT:
        return f'<c r="{ref}" t="inlineStr"/>'
    if isinstance(v, bool | np.bool_):
        return f'<c r="{ref}" t="b"><v>{int(bool(v))}</v></c>'
    if isinstance(v, int | np.integer):
        return f'<c r="{ref}" t="n"><v>{int(v):.16g}</v></c>'
    if isinstance(v, float | np.floating):
        f = float(v)
        if math.isnan(f):
            return f'<c r="{ref}" t="inlineStr"/>'
        if math.isinf(f):
            return _text(ref, "inf" if f > 0 else "-inf")
        return f'<c r="{ref}" t="n"><v>{f:.16g}</v></c>'
    if isinstance(v, str):
        return _text(ref, v) if v else f'<c r="{ref}" t="inlineStr"/>'
    if isinstance(v, _dt.datetime | _dt.date | pd.Timestamp):
        return _text(ref, v.isoformat())
    return _text(ref, str(v))


def sheet_xml(df: pd.DataFrame) -> str:
    """One worksheet: the column names in row 1, then every row of ``df``."""
    cols = [column_letter(j) for j in range(df.shape[1])]
    values = df.to_numpy(dtype=object, na_value=None) if df.shape[1] else np.empty((len(df), 0))
    rows = []
    for i, row in enumerate([list(df.columns), *values], start=1):
        cells = "".join(cell(f"{c}{i}", v) for c, v in zip(cols, row, strict=True))
        rows.append(f'<row r="{i}">{cells}</row>')
    dim = f"A1:{cols[-1]}{len(df) + 1}" if cols else "A1"
    return (
        f'<worksheet xmlns="{_MAIN}"><dimension ref="{dim}"/>'
        f"<sheetData>{''.join(rows)}</sheetData></worksheet>"
    )


def sheet_names(names: list[str]) -> list[str]:
    """Valid, unique sheet names for table names (the report's rule: []:*?/\\ replaced by
    ``_``, cut to 31 characters, a clash renamed ``<first 28>_<n>``)."""
    used: set[str] = set()
    out = []
    for name in names:
        sheet = re.sub(r"[\[\]:*?/\\]", "_", name)[:SHEET_NAME_MAX]
        while sheet in used:
            sheet = sheet[:28] + f"_{len(used)}"
        used.add(sheet)
        out.append(sheet)
    return out


_STYLES = (
    f'<styleSheet xmlns="{_MAIN}"><fonts count="1"><font><sz val="11"/><name val="Calibri"/>'
    '<family val="2"/></font></fonts><fills count="2"><fill><patternFill patternType="none"/>'
    '</fill><fill><patternFill patternType="gray125"/></fill></fills><borders count="1">'
    "<border><left/><right/><top/><bottom/><diagonal/></border></borders>"
    '<cellStyleXfs count="1"><xf numFmtId="0" fontId="0" fillId="0" borderId="0"/>'
    '</cellStyleXfs><cellXfs count="1"><xf numFmtId="0" fontId="0" fillId="0" borderId="0" '
    'xfId="0"/></cellXfs><cellStyles count="1"><cellStyle name="Normal" xfId="0" '
    'builtinId="0"/></cellStyles></styleSheet>'
)


def workbook_bytes(tables: Mapping[str, pd.DataFrame]) -> bytes:
    """The XLSX file of ``tables`` (``{name: DataFrame}``, one sheet each, in order)."""
    names = sheet_names(list(tables))
    n = len(names)
    overrides = "".join(
        f'<Override PartName="/xl/worksheets/sheet{k}.xml" ContentType="{_CT}.worksheet+xml"/>'
        for k in range(1, n + 1)
    )
    content_types = (
        '<?xml version="1.0" encoding="UTF-8" standalone="yes"?>'
        '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
        '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.'
        'relationships+xml"/><Default Extension="xml" ContentType="application/xml"/>'
        f'<Override PartName="/xl/workbook.xml" ContentType="{_CT}.sheet.main+xml"/>'
        f'<Override PartName="/xl/styles.xml" ContentType="{_CT}.styles+xml"/>{overrides}</Types>'
    )
    root_rels = (
        f'<Relationships xmlns="{_PKG_REL}"><Relationship Id="rId1" '
        f'Type="{_REL}/officeDocument" Target="xl/workbook.xml"/></Relationships>'
    )
    sheets = "".join(
        f'<sheet name="{escape(name, quote=True)}" sheetId="{k}" r:id="rId{k}"/>'
        for k, name in enumerate(names, start=1)
    )
    workbook = (
        f'<workbook xmlns="{_MAIN}" xmlns:r="{_REL}"><bookViews><workbookView/></bookViews>'
        f"<sheets>{sheets}</sheets></workbook>"
    )
    wb_rels = (
        f'<Relationships xmlns="{_PKG_REL}">'
        + "".join(
            f'<Relationship Id="rId{k}" Type="{_REL}/worksheet" Target="worksheets/sheet{k}.xml"/>'
            for k in range(1, n + 1)
        )
        + f'<Relationship Id="rId{n + 1}" Type="{_REL}/styles" Target="styles.xml"/>'
        "</Relationships>"
    )
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("[Content_Types].xml", content_types)
        z.writestr("_rels/.rels", root_rels)
        z.writestr("xl/workbook.xml", workbook)
        z.writestr("xl/_rels/workbook.xml.rels", wb_rels)
        z.writestr("xl/styles.xml", _STYLES)
        for k, df in enumerate(tables.values(), start=1):
            z.writestr(f"xl/worksheets/sheet{k}.xml", sheet_xml(df))
    return buf.getvalue()
