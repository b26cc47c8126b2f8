"""Thin, cached calls into the engine for the pages; errors become messages.

Nothing here computes a number itself: it calls :mod:`engine` and caches the answer
(``st.cache_data`` for results that pickle cheaply, ``st.cache_resource`` for fitted
models). :func:`errors` turns a :class:`engine.errors.DamperlabError` into an
``st.error`` that says what to change; no traceback reaches the page.
"""

from __future__ import annotations

import itertools
import weakref
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import streamlit as st

from engine.errors import DamperlabError, InputError


# ------------------------------------------------------------------ errors
@contextmanager
def errors(what: str) -> Iterator[None]:
    """Show an exception raised inside the block as one ``st.error`` (no traceback).

    Streamlit's own control flow (``st.rerun``, ``st.stop``) passes through.
    """
    try:
        yield
    except DamperlabError as exc:
        st.error(f"{what}: {exc}")
    except Exception as exc:  # a bug or an unexpected input: still a message, not a trace
        st.error(
            f"{what} failed ({type(exc).__name__}: {exc}). Check the inputs above; if they "
            "look right this is a bug worth reporting."
        )


# ------------------------------------------------------------------ parameters
@st.cache_resource(show_spinner=False)
def parameter_specs() -> pd.DataFrame:
    """Every numeric parameter of the tree: path, unit, default, allowed range, doc."""
    from engine.params import iter_specs

    rows = [
        {
            "path": s.path,
            "unit": s.unit,
            "default": s.default,
            "lo": s.lo,
            "hi": s.hi,
            "doc": s.doc,
        }
        for s in iter_specs()
        if s.type is not str
    ]
    return pd.DataFrame(rows)


def base_params() -> Any:
    """The baseline parameter set (the model's defaults)."""
    from engine.params import default_params

    return default_params()


def params_with(values: Mapping[str, float]) -> Any:
    """The baseline with ``{path: value}`` changes (validated by the engine)."""
    return base_params().with_values(dict(values))


def _freeze(values: Mapping[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    """Hashable, sorted ``{path: value}`` (numbers as float, strings kept)."""
    return tuple(
        sorted((str(k), v if isinstance(v, str) else float(v)) for k, v in (values or {}).items())
    )


# ------------------------------------------------------------------ simulation
@st.cache_data(max_entries=12, show_spinner=False)
def _simulate(values: tuple[tuple[str, float], ...], duration: float, seed: int, solver: str):
    from engine.simulate import simulate

    return simulate(params_with(dict(values)), solver=solver, duration=duration, seed=seed)


def simulate_setting(
    values: Mapping[str, float] | None = None,
    *,
    duration: float = 10.0,
    seed: int = 1,
    solver: str = "fast",
) -> Any:
    """``engine.simulate.simulate`` at the baseline with ``values`` changed (cached).

    Returns the :class:`engine.simulate.SimulationResult` (``ok`` False with its message
    when the solver failed).
    """
    return _simulate(_freeze(values), float(duration), int(seed), str(solver))


@st.cache_data(max_entries=32, show_spinner=False)
def _modes(values: tuple[tuple[str, float], ...], friction: str) -> list[dict[str, Any]]:
    from engine.modes import modes

    out = []
    for m in modes(params_with(dict(values)), friction=friction):
        if m.neutral or not m.oscillatory:
            continue
        out.append(
            {"frequency_hz": m.frequency_hz, "damping_ratio": m.damping_ratio, "part": m.dominant}
        )
    return out


def oscillatory_modes(values: Mapping[str, float] | None = None, friction: str = "rest"):
    """Oscillatory modes of the linearized model: list of {frequency_hz, damping_ratio, part}."""
    return _modes(_freeze(values), friction)


@st.cache_data(max_entries=32, show_spinner=False)
def _dyno(values: tuple[tuple[str, float], ...], velocities: tuple[float, ...]) -> pd.DataFrame:
    from engine.characteristic import characteristic

    pts = characteristic(params_with(dict(values)), velocities)
    return pd.DataFrame([p.as_dict() for p in pts])


def dyno_table(values: Mapping[str, float] | None, velocities: Sequence[float]) -> pd.DataFrame:
    """Dyno force-velocity table (columns of :class:`engine.characteristic.DynoPoint`)."""
    return _dyno(_freeze(values), tuple(float(v) for v in velocities))


# ------------------------------------------------------------------ valves
def valve_groups(paths: Sequence[str]) -> dict[str, list[str]]:
    """``{valve path: [factor paths]}`` for the factors that are disc-valve parameters."""
    out: dict[str, list[str]] = {}
    for p in paths:
        parts = p.split(".")
        if len(parts) == 3 and parts[0] == "valves" and parts[2] in ("P1", "Q1", "P2", "Q2", "G"):
            out.setdefault(".".join(parts[:2]), []).append(p)
    return out


def valve_curves(
    valve: str, settings: Mapping[str, Mapping[str, float]], n: int = 200
) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], dict[str, dict[str, tuple[float, float]]]]:
    """Pressure-flow curves of one valve at several settings, for ``valve_pq_curves``.

    Parameters
    ----------
    valve
        Valve path, e.g. ``valves.piston_intake``.
    settings
        ``{label: {path: value}}`` (e.g. low / centre / high).

    Returns
    -------
    curves, knots
        ``{label: (dp_bar, q_lpm)}`` on ``n`` pressure drops up to P2 + 2 bar of the widest
        setting, and ``{label: {"Q1": (q, dp), "Q2/P2": (q, dp)}}``.
    """
    from engine.physics.valves import disc_characteristic

    chars = {}
    for label, values in settings.items():
        params = params_with(values)
        node = params
        for part in valve.split("."):
            node = getattr(node, part)
        chars[label] = (node, disc_characteristic(node, label))
    dp_max = max(float(c.dp_bar[-1]) for _, c in chars.values())
    dp = np.linspace(0.0, dp_max, n)
    curves, knots = {}, {}
    for label, (node, char) in chars.items():
        curves[label] = (dp, char.flow(dp))
        knots[label] = {"Q1": (node.Q1, node.P1), "Q2/P2": (node.Q2, node.P2)}
    return curves, knots


# ------------------------------------------------------------------ the study and its store
def file_stamp(path: Path) -> tuple[int, int] | None:
    """(mtime in ns, size) of a file, None when there is none: it changes when the file does."""
    try:
        st_ = path.stat()
    except (OSError, ValueError):  # no such file, or not a path at all
        return None
    return (st_.st_mtime_ns, st_.st_size) if path.is_file() else None


def _strings(value: Any) -> Iterator[str]:
    """Every string inside nested dicts and lists."""
    if isinstance(value, str):
        yield value
    elif isinstance(value, Mapping):
        for v in value.values():
            yield from _strings(v)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _strings(v)


def _files_stamp(draft: Mapping[str, Any], base_dir: Path) -> tuple[Any, ...]:
    """Stamps of every file a study may name (a parameter file, a baseline, a calibration
    file): each string of the draft that could be a path, resolved as the loader resolves
    it (absolute, or against the studies folder or the working folder)."""
    out = []
    for value in dict.fromkeys(_strings(draft)):
        if not value or len(value) > 400 or not any(c in value for c in "./\\"):
            continue
        p = Path(value)
        where = [p] if p.is_absolute() else [base_dir / p, Path.cwd() / p]
        out.append((value, tuple(file_stamp(w) for w in where)))
    return tuple(out)


@st.cache_resource(max_entries=16, show_spinner=False)
def _parsed_study(text: str, source: str, base_dir: str, files: tuple[Any, ...]) -> Any:
    from engine.study.spec import parse_study

    return parse_study(text, source=source, base_dir=Path(base_dir))


def study_of(draft: Mapping[str, Any], source: str = "study") -> Any:
    """:func:`app.draft.engine_study` of the draft, cached per study text and the files it
    names (a new parameter file, baseline or calibration file parses it again).

    Raises
    ------
    StudyError
        As :func:`app.draft.engine_study` (an error is not cached).
    """
    from app.draft import to_toml
    from app.files import studies_dir

    text = to_toml(dict(draft))
    base = studies_dir()
    return _parsed_study(text, source, str(base), _files_stamp(draft, base))


def store_stamp(out_dir: Path) -> tuple[Any, ...]:
    """Stamps of a study folder's run store (the database and its write-ahead log): they
    change with every run written."""
    out = Path(out_dir)
    return tuple(file_stamp(out / n) for n in ("runs.sqlite", "runs.sqlite-wal"))


@st.cache_resource(max_entries=16, show_spinner=False)
def _store_status(token: str, out_dir: str, stamp: tuple[Any, ...], _study: Any) -> Any:
    from app.runner import store_status

    return store_status(_study, Path(out_dir))


def store_status(study: Any, out_dir: Path) -> Any:
    """:func:`app.runner.store_status` (the engine's ``study_status``), cached per study
    object (those of :func:`study_of` are cached) and the store's stamps: planning the
    study and reading the store happen again only when a run was written."""
    return _store_status(fit_token(study), str(out_dir), store_stamp(out_dir), study)


def run_status(study: Any, out_dir: Path, workers: int = 0) -> pd.DataFrame:
    """:func:`app.runner.run_status` from the cached :func:`store_status`."""
    from app.runner import status_table

    return status_table(store_status(study, out_dir), workers)


# ------------------------------------------------------------------ statistics
def table_digest(table: pd.DataFrame) -> str:
    """Digest of a table's content: column names, dtypes, index and values (hex, 32 chars)."""
    import hashlib

    h = hashlib.blake2b(digest_size=16)
    h.update(repr([(str(c), str(t)) for c, t in table.dtypes.items()]).encode())
    h.update(pd.util.hash_pandas_object(table, index=True).to_numpy().tobytes())
    return h.hexdigest()


@st.cache_resource(max_entries=64, show_spinner=False)
def fit(
    digest: str,
    _table: pd.DataFrame,
    response: str,
    factors: tuple[tuple[str, float, float], ...],
    model: str | list[str] = "quadratic",
    reduce: bool = False,
    alpha_to_remove: float = 0.1,
    confidence: float = 95.0,
    blocks: str | None = None,
) -> tuple[Any, list[Any]]:
    """``engine.rsm.fit_rsm`` (and ``backward_eliminate``) of ``_table``, cached.

    ``digest`` (:func:`table_digest` of the table) stands for the table in the cache key:
    the table itself is not hashed on every call. Returns the fit and the elimination
    steps (empty without ``reduce``).
    """
    from engine.rsm import backward_eliminate, fit_rsm

    data = _table.dropna(subset=[response])
    res = fit_rsm(
        data,
        response,
        {n: (lo, hi) for n, lo, hi in factors},
        blocks=blocks,
        model=model,
        confidence=confidence,
    )
    steps: list[Any] = []
    if reduce:
        res, steps = backward_eliminate(res, alpha_to_remove)
    return res, steps


def factor_tuple(meta_factors: Sequence[Mapping[str, Any]]) -> tuple[tuple[str, float, float], ...]:
    """Hashable ``((name, low, high), ...)`` of factor dicts (cube levels)."""
    return tuple((str(f["name"]), float(f["low"]), float(f["high"])) for f in meta_factors)


def guess_meta(table: pd.DataFrame) -> dict[str, Any]:
    """Factors and responses of an uploaded table of runs (a first guess the user edits).

    Design columns (StdOrder, RunOrder, PtType, Blocks, Replicate) are skipped (a Blocks or
    Replicate column with two or more levels is the blocks of the fit); numeric columns with
    few distinct values are taken as factors, the others as responses. With a ``PtType``
    column the cube levels are those of the cube points (PtType 1), else min and max.
    """
    skip = {
        "StdOrder",
        "RunOrder",
        "PtType",
        "Blocks",
        "Replicate",
        "run",
        "status",
        "message",
        "hash",
    }
    numeric = [
        c for c in table.columns if c not in skip and pd.api.types.is_numeric_dtype(table[c])
    ]
    if not numeric:
        raise InputError("the table has no numeric columns: it needs factor and response columns")
    factors, responses = [], []
    for c in numeric:
        (factors if table[c].nunique() <= 7 else responses).append(c)
    if len(factors) < 2:
        factors, responses = numeric[:-1], numeric[-1:]
    cube = table
    if "PtType" in table.columns and (table["PtType"] == 1).sum() >= 2:
        cube = table[table["PtType"] == 1]  # cube points: their levels are coded -1 and +1
    meta_factors = []
    for c in factors:
        lo, hi = float(cube[c].min()), float(cube[c].max())
        meta_factors.append({"name": c, "low": lo, "high": hi, "unit": ""})
    blocks = next(
        (c for c in ("Blocks", "Replicate") if c in table.columns and table[c].nunique() > 1), None
    )
    return {"factors": meta_factors, "responses": responses, "blocks": blocks}


def design_cube(design: Any) -> list[dict[str, Any]]:
    """Factor dicts with the cube levels of a design (what the fit codes as -1/+1)."""
    cube = design.cube_levels()
    return [
        {"name": f.name, "low": cube[f.name][0], "high": cube[f.name][1], "unit": f.unit}
        for f in design.factors
    ]


# ------------------------------------------------------------------ figures
_TOKENS: dict[int, tuple[Any, int]] = {}  # id(fit) -> (weak reference to it, its number)
_NUMBERS = itertools.count(1)


def _number(obj: Any) -> int:
    """A number for ``obj`` no other object gets while it lives (unlike its ``id``, which
    a later object may reuse once this one is gone)."""
    got = _TOKENS.get(id(obj))
    if got is not None and got[0]() is obj:
        return got[1]
    n = next(_NUMBERS)
    key = id(obj)
    # the entry goes with the object (its id is free for reuse only after that)
    _TOKENS[key] = (weakref.ref(obj, lambda _ref: _TOKENS.pop(key, None)), n)
    return n


def fit_token(*fits: Any) -> str:
    """A key for what is built from these fits: the fits come from :func:`fit`'s cache, so
    the same options give the same objects while they are cached."""
    return ",".join(f"{getattr(f, 'response', '')}#{_number(f)}" for f in fits)


@st.cache_resource(max_entries=512, show_spinner=False)
def _derived(kind: str, token: str, args: str, _build: Any) -> Any:
    return _build()


def derived(kind: str, fits: Sequence[Any], args: Any, build: Any) -> Any:
    """``build()`` (a table, a text or a figure made from ``fits``), cached per fit and
    arguments.

    ``args`` is anything with a stable ``repr`` (the hold values, the factor pair, ...):
    switching back to a response or a view, or a rerun that changes nothing of it, shows
    it without building it again. The cached object is shared: never modify it.
    """
    return _derived(kind, fit_token(*fits), repr(args), build)


def figure(kind: str, fits: Sequence[Any], args: Any, build: Any) -> Any:
    """``build()`` (a plotly figure of ``fits``), cached per fit and arguments
    (:func:`derived`): a figure's grids are computed once per fit, factor pair, hold
    values and view. The cached figure is shared: never modify it after this call."""
    return derived(kind, fits, args, build)
