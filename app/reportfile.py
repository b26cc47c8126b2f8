"""What the Report page says about the written report: the success line (time, file,
size, the analysis / report split) and the caption of the file in the folder."""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any


def size_text(n_bytes: int) -> str:
    """A file size for people: ``3.63 MB``, ``412 kB``, ``950 B`` (decimal units)."""
    if n_bytes >= 1_000_000:
        return f"{n_bytes / 1e6:.2f} MB"
    if n_bytes >= 1_000:
        return f"{n_bytes / 1e3:.0f} kB"
    return f"{n_bytes} B"


def written_message(elapsed_s: float, res: dict[str, Any]) -> str:
    """The success line once the report is written: the time it took, the file, its
    size and the analysis / report split of ``report_from_dir``'s timings."""
    path = Path(res["html"])
    size = res.get("report_bytes") or path.stat().st_size
    t = res.get("timings") or {}
    split = (
        f"; analysis {t['analyse_s']:.1f} s, report {t['report_s']:.1f} s"
        if "analyse_s" in t and "report_s" in t
        else ""
    )
    return (
        f"The report was written in {elapsed_s:.1f} s: {path} ({size_text(size)}{split}). "
        "Download it below."
    )


def report_file_caption(path: Path) -> str:
    """What is in the folder now: the report's file, size and time of writing."""
    st_ = path.stat()
    when = dt.datetime.fromtimestamp(st_.st_mtime).strftime("%Y-%m-%d %H:%M:%S")
    return f"{path.name}: {size_text(st_.st_size)}, written {when}"
