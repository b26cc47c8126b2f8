"""The study being edited in the app: a plain dict with the study file's fields.

The draft is what the Study page edits and saves. Its layout follows the study file
(TOML): ``name``, ``[[factors]]`` (``path``, ``low``, ``high``, ``unit``), ``[design]``,
``[[responses]]``, ``[goals]``, ``[simulation]``, ``[analysis]``, ``[search]``. The
checks here (all through the engine: parameter specs, design builders, valve
validation) show every problem of the factors inline while they are edited;
:func:`engine_study` is the study loader's verdict on the whole draft (the same checks
as ``damperlab run``).
"""

from __future__ import annotations

import copy
from typing import Any

from engine.errors import DamperlabError, InputError
from engine.factors import SCALES as FACTOR_SCALES
from engine.rsm.terms import MODELS as MODEL_NAMES
from engine.study import spec


def paper_study_text() -> str:
    """The text of the paper's study file packaged with damperlab (with its comments)."""
    from engine.study.spec import default_study_path

    return default_study_path().read_text(encoding="utf-8")


def paper_study() -> dict[str, Any]:
    """The paper's study as a draft: the study file packaged with damperlab."""
    import tomllib

    return tomllib.loads(paper_study_text())


#: the study file's vocabulary is the engine's (the same objects, never copies)
METRICS = spec.METRICS
RESPONSE_KINDS = spec.RESPONSE_KINDS
HOLD_MODES = spec.HOLD_MODES
MARGIN_MODES = spec.MARGIN_MODES
SEED_MODES = spec.SEED_MODES
SOLVERS = spec.SOLVERS
DESIGN_TYPES = spec.DESIGN_TYPES
SCREENING_TYPES = spec.SCREENING_TYPES
MODELS = MODEL_NAMES
#: how the Study page names each of :data:`DESIGN_TYPES`
DESIGN_LABELS = {
    "ccd": "Central composite",
    "bbd": "Box-Behnken",
    "factorial": "2-level factorial",
    "plackett-burman": "Plackett-Burman (screening)",
    "dsd": "Definitive screening (screening)",
}
#: resolutions a screening factorial may ask for (None: chosen by fraction)
RESOLUTIONS = (None, 3, 4, 5)
ALPHAS = ("rotatable", "orthogonal", "face", "custom")


def new_draft(template: dict[str, Any] | None = None) -> dict[str, Any]:
    """A deep copy of ``template`` (default: the paper's study)."""
    return copy.deepcopy(template) if template is not None else paper_study()


def short_name(path: str, taken: set[str] | None = None) -> str:
    """Column name of a factor: the last component of its path (``Q1``), made unique."""
    name = path.rsplit(".", 1)[-1]
    taken = taken or set()
    if name in taken:
        name = path.replace(".", "_")
    return name


def factor_names(draft: dict[str, Any]) -> list[str]:
    """Column names of the draft's factors, in order."""
    out: list[str] = []
    for f in draft.get("factors", []):
        out.append(str(f.get("name") or short_name(str(f.get("path", "")), set(out))))
    return out


def factor_problems(draft: dict[str, Any]) -> list[str]:
    """Every problem with the factors table, each naming the factor and what to change."""
    from engine.params import parameter_spec

    problems: list[str] = []
    seen: set[str] = set()
    factors = draft.get("factors", [])
    if len(factors) < 2:
        problems.append("a response-surface study needs at least 2 factors: add a row")
    for i, f in enumerate(factors, start=1):
        path = str(f.get("path") or "").strip()
        if not path:
            problems.append(f"factor {i}: choose a parameter")
            continue
        try:
            spec = parameter_spec(path)
        except DamperlabError as exc:
            problems.append(f"factor {i}: {exc}")
            continue
        if path in seen:
            problems.append(f"factor {i} ({path}): listed twice; remove one row")
        seen.add(path)
        if spec.type is str:
            problems.append(f"factor {i} ({path}): not a numeric parameter ({spec.allowed()})")
            continue
        low, high = f.get("low"), f.get("high")
        if low is None or high is None or low != low or high != high:
            problems.append(f"factor {i} ({path}): enter both low and high")
            continue
        if low >= high:
            problems.append(f"factor {i} ({path}): low = {low:g} must be below high = {high:g}")
        for which, value in (("low", low), ("high", high)):
            if (spec.lo is not None and value < spec.lo) or (
                spec.hi is not None and value > spec.hi
            ):
                problems.append(
                    f"factor {i} ({path}): {which} = {value:g} is outside the allowed "
                    f"{spec.allowed()}"
                )
    return problems


def doe_factors(draft: dict[str, Any]) -> list[Any]:
    """The draft's factors as :class:`engine.doe.Factor` (raises InputError when invalid)."""
    from engine.doe import Factor

    problems = factor_problems(draft)
    if problems:
        raise InputError("; ".join(problems))
    names = factor_names(draft)
    return [
        Factor(
            n,
            float(f["low"]),
            float(f["high"]),
            str(f.get("unit", "")),
            str(f.get("scale") or "linear"),
        )
        for n, f in zip(names, draft["factors"], strict=True)
    ]


def build_design(draft: dict[str, Any]) -> Any:
    """The experimental design of the draft (``engine.doe.Design``)."""
    from engine.doe import (
        box_behnken,
        central_composite,
        definitive_screening,
        factorial,
        plackett_burman,
    )

    factors = doe_factors(draft)
    d = draft.get("design", {})
    kind = d.get("type", "ccd")
    seed = d.get("seed")
    center = d.get("center")
    common = {
        "blocks": int(d.get("blocks", 1)),
        "replicates": int(d.get("replicates", 1)),
        "seed": None if seed is None else int(seed),
        "randomize": bool(d.get("randomize", True)),
    }
    if kind == "ccd":
        alpha = d.get("alpha")
        return central_composite(
            factors,
            alpha=alpha,
            center=None if center is None else int(center),
            levels=d.get("levels", "cube"),
            **common,
        )
    if kind == "bbd":
        return box_behnken(factors, center=None if center is None else int(center), **common)
    if kind == "factorial":
        res, runs = d.get("resolution"), d.get("runs")
        return factorial(
            factors,
            center=int(center or 0),
            resolution=None if res is None else int(res),
            runs=None if runs is None else int(runs),
            **common,
        )
    screening = {k: v for k, v in common.items() if k != "blocks"}
    if kind == "plackett-burman":
        runs = d.get("runs")
        return plackett_burman(
            factors, runs=None if runs is None else int(runs), center=int(center or 0), **screening
        )
    if kind == "dsd":
        return definitive_screening(
            factors,
            center=int(center or 0),
            fake_factors=int(d.get("fake_factors") or 0),
            **screening,
        )
    raise InputError(f"design type {kind!r}: expected one of {', '.join(DESIGN_TYPES)}")


def design_point_problems(draft: dict[str, Any], design: Any, base: Any = None) -> list[str]:
    """Design runs whose setting makes an invalid parameter set (e.g. Q1 >= Q2)."""
    from engine.params import default_params

    base = base or default_params()
    names = factor_names(draft)
    paths = [f["path"] for f in draft["factors"]]
    problems = []
    for _, row in design.table.iterrows():
        values = {p: float(row[n]) for p, n in zip(paths, names, strict=True)}
        try:
            base.with_values(values)
        except DamperlabError as exc:
            problems.append(f"run {int(row['RunOrder'])} (StdOrder {int(row['StdOrder'])}): {exc}")
    return problems


def settings_of(draft: dict[str, Any], which: str) -> dict[str, float]:
    """``{path: value}`` at the ``low``, ``centre`` or ``high`` end of every factor.

    With ``levels = "axial"`` low/high are the extreme (axial) settings themselves.
    """
    out = {}
    for f in draft.get("factors", []):
        lo, hi = float(f["low"]), float(f["high"])
        out[f["path"]] = {"low": lo, "centre": (lo + hi) / 2, "high": hi}[which]
    return out


def response_names(draft: dict[str, Any]) -> list[str]:
    """Names of the draft's responses."""
    return [str(r.get("name")) for r in draft.get("responses", []) if r.get("name")]


def to_toml(draft: dict[str, Any]) -> str:
    """The draft as study-file TOML text (None values left out: they take the defaults)."""
    import tomli_w

    return tomli_w.dumps(drop_none(draft))


def drop_none(node: Any) -> Any:
    """``node`` without None values (dicts and lists, recursively): TOML has no null."""
    if isinstance(node, dict):
        return {k: drop_none(v) for k, v in node.items() if v is not None}
    if isinstance(node, list):
        return [drop_none(v) for v in node if v is not None]
    return node


def study_base(draft: dict[str, Any]) -> tuple[Any, Any]:
    """(base parameter set, baseline parameter set) of the study: its parameter file and
    overrides, and its baseline (``goals.baseline``); the model defaults while the draft
    is not a valid study."""
    from engine.params import default_params

    try:
        study = engine_study(draft, "study")
    except DamperlabError:
        return default_params(), default_params()
    return study.base_params, study.baseline_params


def engine_study(draft: dict[str, Any], source: str = "study") -> Any:
    """The draft validated by :func:`engine.study.spec.parse_study` (a ``Study``).

    Raises
    ------
    StudyError
        Naming the field and the reason (the same checks as ``damperlab run``).
    """
    from app.files import studies_dir
    from engine.study.spec import parse_study

    return parse_study(to_toml(draft), source=source, base_dir=studies_dir())


# ----------------------------------------------------------------------------- noise
# The [[noise]] tables and the [robust] table of a robust study (docs/robust.md): the
# Study page edits them as rows; every check is the engine's (engine_study).

NOISE_DISTRIBUTIONS = spec.NOISE_DISTRIBUTIONS
ARRAYS = spec.ARRAYS
ROBUST_OBJECTIVES = spec.ROBUST_OBJECTIVES
NOISE_TERMS = spec.NOISE_TERMS
SCALES = FACTOR_SCALES
#: the noise editor's columns: the [[noise]] keys it edits (``from`` shown, not edited)
NOISE_COLUMNS = ("path", "name", "low", "high", "scale", "distribution", "sd", "from")


def noise_rows(draft: dict[str, Any]) -> list[dict[str, Any]]:
    """The draft's ``[[noise]]`` entries as editor rows (:data:`NOISE_COLUMNS`; a key the
    entry leaves out is None: it takes the engine's default)."""
    return [{c: n.get(c) for c in NOISE_COLUMNS} for n in draft.get("noise") or []]


def _blank(v: Any) -> bool:
    return v is None or (isinstance(v, float) and v != v) or (isinstance(v, str) and not v.strip())


def noise_from_rows(
    rows: list[dict[str, Any]], old: list[dict[str, Any]], index: list[Any] | None = None
) -> list[dict[str, Any]]:
    """``[[noise]]`` entries from edited rows. ``index[j]``: the position in ``old`` that
    row ``j`` was shown from (the editor's index; default ``j``; a new row has none), so
    the row keeps that entry's other keys (e.g. ``unit``). A blank cell leaves its key
    out (the engine's default); a row with nothing in it is dropped. Nothing is checked
    here: the engine checks the study."""
    out = []
    for j, row in enumerate(rows):
        if all(_blank(row.get(c)) for c in NOISE_COLUMNS):
            continue
        i = j if index is None else index[j]
        was = old[i] if isinstance(i, int) and 0 <= i < len(old) else {}
        entry = dict(was)
        for c in NOISE_COLUMNS:
            v = row.get(c)
            if _blank(v):
                entry.pop(c, None)
            elif c in ("low", "high", "sd"):
                entry[c] = float(v)
            else:
                entry[c] = str(v).strip()
        if "name" not in was and entry.get("name") == short_name(str(entry.get("path", ""))):
            entry.pop("name")  # the default name: left out, as the file had it
        out.append(entry)
    return out


def noise_field_rows(message: str, draft: dict[str, Any]) -> str:
    """The engine's refusal with each ``noise[i]`` it names read as the editor's row
    (``noise[0]`` is row 1, its parameter) — the engine counts from 0."""
    import re

    noise = draft.get("noise") or []

    def row(m: re.Match) -> str:
        i = int(m.group(1))
        path = noise[i].get("path", "") if i < len(noise) else ""
        return f"{m.group(0)} (row {i + 1}{', ' + str(path) if path else ''})"

    return re.sub(r"noise\[(\d+)\](\.\w+)?", row, message, count=1)


def is_robust_refusal(message: str) -> bool:
    """True when the engine's refusal is about the noise factors or the [robust] table."""
    return any(w in message for w in (": noise", ": robust", "noise factor"))
