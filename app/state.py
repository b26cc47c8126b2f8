"""Session state of the workbench: every ``st.session_state`` key the pages share.

Pages never invent keys: they read and write through these helpers, so what a user set
on one page is there when they come back. Widget values that must survive a page
switch use keys starting with ``"w:"``; :func:`keep_widget_values` re-assigns them at
the top of every script run (Streamlit otherwise drops the state of widgets that were
not drawn on the last run).
"""

from __future__ import annotations

from typing import Any

import streamlit as st

from app import draft as drafts

STUDY = "study"  # the draft being edited (dict)
STUDY_FILE = "study_file"  # its file name in the studies folder, or ""
STUDY_SAVED = "study_saved"  # the draft as last loaded/saved (dict), to flag unsaved edits
STUDY_TEXT = "study_text"  # the TOML text it was opened from or saved as ("" for a new one)
EDITOR_VERSION = "editor_version"  # bumps to re-create data editors after an applied edit
RUNS = "runs"  # the table of runs the analysis pages use (pandas DataFrame) or None
RUNS_SOURCE = "runs_source"  # where RUNS came from (text)
RUNS_META = "runs_meta"  # {"factors": [{name, low, high, unit}], "responses": [...], ...}
RUNS_DIGEST = "runs_digest"  # (the table of runs, the digest of its content)
JOBS = "jobs"  # background jobs by name ("study", "nlp", "compare"): app.jobs.Job
MESSAGES = "flash"  # messages to show once on the next run: [(kind, text)]
INITIAL_FILE = "initial_file"  # study named on the command line (opened once)

WIDGET_PREFIX = "w:"


def init(initial_file: str | None = None) -> None:
    """Create every key with its default (idempotent)."""
    ss = st.session_state
    if STUDY not in ss:  # a new session: the study named on the command line opens once
        ss[STUDY] = drafts.new_draft()
        ss[STUDY_FILE] = ""
        ss[STUDY_SAVED] = drafts.new_draft()
        ss[STUDY_TEXT] = drafts.paper_study_text()
        if initial_file:
            ss[INITIAL_FILE] = initial_file
    ss.setdefault(EDITOR_VERSION, 0)
    ss.setdefault(RUNS, None)
    ss.setdefault(RUNS_SOURCE, "")
    ss.setdefault(RUNS_META, {})
    ss.setdefault(JOBS, {})
    ss.setdefault(MESSAGES, [])


def keep_widget_values() -> None:
    """Keep the ``"w:"`` widget values across page switches."""
    ss = st.session_state
    for key in list(ss.keys()):
        if isinstance(key, str) and key.startswith(WIDGET_PREFIX):
            ss[key] = ss[key]


def wkey(page: str, name: str) -> str:
    """Key of a widget whose value survives page switches."""
    return f"{WIDGET_PREFIX}{page}.{name}"


def study() -> dict[str, Any]:
    """The study draft (mutable dict, edited in place by the Study page)."""
    return st.session_state[STUDY]


def set_study(data: dict[str, Any], file_name: str = "", text: str = "") -> None:
    """Replace the draft (after open/new) and forget widget values of the old one.

    ``text``: the TOML it was read from (a save keeps its comments)."""
    ss = st.session_state
    ss[STUDY] = drafts.new_draft(data)
    ss[STUDY_SAVED] = drafts.new_draft(data)
    ss[STUDY_FILE] = file_name
    ss[STUDY_TEXT] = text
    for key in [k for k in ss.keys() if isinstance(k, str) and k.startswith(wkey("study", ""))]:
        del ss[key]
    bump_editors()


def mark_saved(file_name: str, text: str = "") -> None:
    """Record that the draft was saved as ``file_name`` (with the TOML ``text``)."""
    ss = st.session_state
    ss[STUDY_FILE] = file_name
    ss[STUDY_SAVED] = drafts.new_draft(ss[STUDY])
    ss[STUDY_TEXT] = text


def study_text() -> str:
    """The TOML text the draft was opened from or last saved as ("" for a new study)."""
    return st.session_state.get(STUDY_TEXT, "")


def saved_name() -> str:
    """The study ``name`` as last opened or saved."""
    return str(st.session_state.get(STUDY_SAVED, {}).get("name") or "")


def unsaved() -> bool:
    """True when the draft differs from what was last opened or saved."""
    return st.session_state[STUDY] != st.session_state[STUDY_SAVED]


def study_file() -> str:
    """File name of the draft in the studies folder ("" when never saved)."""
    return st.session_state.get(STUDY_FILE, "")


def editor_key(name: str) -> str:
    """Current key of a data editor (changes after an edit was applied to the draft)."""
    return f"editor.{name}.{st.session_state.get(EDITOR_VERSION, 0)}"


def bump_editors() -> None:
    """Make every data editor start again from the draft on the next run."""
    st.session_state[EDITOR_VERSION] = st.session_state.get(EDITOR_VERSION, 0) + 1


def set_runs(table: Any, source: str, meta: dict[str, Any]) -> None:
    """Set the table of runs that Analyze, Surfaces and Optimize work on."""
    ss = st.session_state
    ss[RUNS] = table
    ss[RUNS_SOURCE] = source
    ss[RUNS_META] = meta


def runs() -> Any:
    """The table of runs (DataFrame) or None."""
    return st.session_state.get(RUNS)


def runs_digest() -> str:
    """Digest of the table of runs' content ("" without one): the key the fits are cached
    under, so a rerun hashes a short string instead of the whole table.

    Computed once per table: the table is kept beside its digest and compared by identity,
    so a new table (whoever set it) gets its own digest.
    """
    table = runs()
    if table is None:
        return ""
    got = st.session_state.get(RUNS_DIGEST)
    if got is not None and got[0] is table:
        return got[1]
    from app.services import table_digest

    digest = table_digest(table)
    st.session_state[RUNS_DIGEST] = (table, digest)
    return digest


def runs_meta() -> dict[str, Any]:
    """Factors and responses of the table of runs."""
    return st.session_state.get(RUNS_META) or {}


def runs_source() -> str:
    """Where the table of runs came from."""
    return st.session_state.get(RUNS_SOURCE, "")


def flash(kind: str, text: str) -> None:
    """Queue a message (``success``, ``info``, ``warning``, ``error``) for the next run."""
    st.session_state.setdefault(MESSAGES, []).append((kind, text))


def show_flashes() -> None:
    """Show and clear the queued messages."""
    for kind, text in st.session_state.get(MESSAGES, []):
        getattr(st, kind)(text)
    st.session_state[MESSAGES] = []


def job(name: str) -> Any:
    """The background job ``name`` (an :class:`app.jobs.Job`) or None."""
    return st.session_state.setdefault(JOBS, {}).get(name)


def set_job(name: str, value: Any) -> None:
    """Remember the background job ``name``."""
    st.session_state.setdefault(JOBS, {})[name] = value


def seeded(page: str, name: str, value: Any) -> str:
    """Key of a persistent widget, given its first value when it has none yet.

    Pass the returned key to the widget and no ``value=``: Streamlit then takes the value
    from the session (no "default value and session state" warning).
    """
    key = wkey(page, name)
    if key not in st.session_state:
        st.session_state[key] = value
    return key
