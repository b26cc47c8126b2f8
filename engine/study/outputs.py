"""Whether a study folder's outputs are up to date: an unchanged study is not analysed again.

``damperlab run`` writes ``outputs.json`` beside the report: a digest of everything the
analysis and the report are made of, and the sha256 of each output file. A later
``damperlab run`` of the same study into the same folder whose digest is the same, and
whose output files are still those bytes, reuses them: no planning, no analysis, no
report; ``summary.json`` is the earlier one with this run's entries (``simulated`` 0,
every earlier run ``cached``, ``wall_s``, ``timings``, ``reused_outputs``).

The digest (:func:`outputs_digest`) covers

* the study file's text and path, the output folder, whether a report is written;
* every file of the ``engine`` package (code and data: the model version, hence the run
  keys, the analysis and the report are all made of these) and the versions of Python
  and of the libraries that compute or draw (:data:`LIBRARIES`);
* the run store: every stored run's key and status (a stored run is never replaced, a
  failed one only by a retry, which changes its status);
* every other input file of the folder (e.g. ``search.json``): every file but the outputs,
  the store and the study's copy (:data:`NOT_INPUTS`), which are rewritten from the study.

Anything else (``--images``, ``--retry-failed``, a run lost by the last execution) takes
the full path. This module imports no numerics: the check costs milliseconds.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from engine.study.lock import LOCK_NAME

OUTPUTS_JSON = "outputs.json"
#: libraries whose version changes what an analysis computes or a report draws
LIBRARIES = ("numpy", "scipy", "pandas", "plotly", "openpyxl", "numba", "statsmodels")
#: files and folders of a study folder that are not inputs of its analysis and report
NOT_INPUTS = frozenset(
    {
        OUTPUTS_JSON,
        "summary.json",
        "report.html",
        "report.pdf",
        "tables.xlsx",
        "tables",
        "figures",
        "study.toml",
        "study.json",
        LOCK_NAME,  # the writer's lock: its holder's line changes with every run
    }
)
_ENGINE = Path(__file__).resolve().parent.parent


def default_out_dir(study) -> Path:
    """``./out/<study name>``."""
    return Path.cwd() / "out" / study.name


def _hash_files(digest, root: Path, paths: Iterable[Path]) -> None:
    for path in sorted(paths):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())


def _engine_files() -> list[Path]:
    return [p for p in _ENGINE.rglob("*") if p.is_file() and "__pycache__" not in p.parts]


def _versions() -> dict[str, str | None]:
    from importlib import metadata

    out: dict[str, str | None] = {"python": sys.version}
    for name in LIBRARIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def outputs_digest(study, out_dir: Path, *, report: bool) -> str | None:
    """sha256 of what the outputs of ``study`` in ``out_dir`` are made of (see the module
    docstring); None when the folder has no run store yet."""
    from engine.study.store import STORE_NAME, RunStore

    out = Path(out_dir).resolve()
    if not (out / STORE_NAME).is_file():
        return None
    d = hashlib.sha256()
    head = {
        "format": 1,
        "study": study.text,
        "source": str(study.source),
        "out": str(out),
        "report": bool(report),
        "versions": _versions(),
    }
    d.update(json.dumps(head, sort_keys=True).encode())
    _hash_files(d, _ENGINE, _engine_files())
    with RunStore(out, readonly=True) as store:
        failed = store.keys("failed")
        for key in sorted(store.keys()):
            d.update(f"{key}:{'failed' if key in failed else 'ok'}\n".encode())
    inputs = [
        p
        for p in out.rglob("*")
        if p.is_file()
        and p.relative_to(out).parts[0] not in NOT_INPUTS
        and not p.name.startswith(STORE_NAME)
    ]
    _hash_files(d, out, inputs)
    return d.hexdigest()


def _output_files(out: Path, report: bool) -> list[Path]:
    files = [out / "study.toml", out / "study.json"]
    if not report:
        return files
    return [*files, out / "report.html", out / "tables.xlsx", *sorted(out.glob("tables/*.csv"))]


def record_outputs(study, out_dir: Path, *, report: bool) -> None:
    """Write ``outputs.json`` after a complete run (its digest and its files' sha256)."""
    from engine.io import write_text_atomic

    out = Path(out_dir).resolve()
    digest = outputs_digest(study, out, report=report)
    if digest is None:
        return
    files = {
        p.relative_to(out).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in _output_files(out, report)
    }
    write_text_atomic(out / OUTPUTS_JSON, json.dumps({"digest": digest, "files": files}))


def forget_outputs(out_dir: Path) -> None:
    """Remove ``outputs.json`` (the outputs are being rewritten)."""
    (Path(out_dir) / OUTPUTS_JSON).unlink(missing_ok=True)


def reusable_summary(study, out_dir: Path, *, report: bool) -> dict[str, Any] | None:
    """The earlier ``summary.json`` when the outputs are up to date, else None."""
    out = Path(out_dir).resolve()
    try:
        rec = json.loads((out / OUTPUTS_JSON).read_text(encoding="utf-8"))
        summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
        files = dict(rec["files"])
        digest = rec["digest"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not isinstance(summary, dict) or not {"simulated", "cached"} <= summary.keys():
        return None
    if sorted(files) != sorted(p.relative_to(out).as_posix() for p in _output_files(out, report)):
        return None
    try:
        for name, sha in files.items():
            if hashlib.sha256((out / name).read_bytes()).hexdigest() != sha:
                return None
    except OSError:
        return None
    if outputs_digest(study, out, report=report) != digest:
        return None
    return summary


def prepare_out_dir(out: Path) -> None:
    """Create the output folder; one :class:`StoreError` line when it is an existing file
    or the file system refuses it."""
    from engine.errors import StoreError

    if out.exists() and not out.is_dir():
        raise StoreError(f"output folder {out} is an existing file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StoreError(f"output folder {out}: cannot create it ({exc.strerror or exc})") from None
