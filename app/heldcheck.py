"""Before the run, in the app: does every held damping force change over the design?

The check itself is :mod:`engine.study.held_check`. Here it runs in a background job
that waits on one worker process (about a second per setting; the process is started once
per server and kept), so neither the page nor the server's interpreter works on it; its
verdict shows on the Study page and on the Run page, beside the button that starts the
study, from the next script run on (the page does not poll: a rerun in the middle of
editing a table would disturb the edit).
"""

from __future__ import annotations

import atexit
import threading
from typing import Any

import streamlit as st

from engine.study.held_check import constant_forces, force_spread, held_forces

_POOL: list[Any] = []  # the one worker process of every check of this server
_POOL_LOCK = threading.Lock()


def _worker() -> Any:
    """The server's held-check worker: one process, started with the first check and
    kept for the next ones (a check after an edit costs no process start and no engine
    import); started again when it died. The first numba load or compile of a fresh
    install and the dyno tests' Python parts never compete with the pages for the server's
    interpreter. It ends with the server (:func:`engine.study.execution.process_pool`)."""
    from engine.study.execution import process_pool

    with _POOL_LOCK:
        if _POOL and getattr(_POOL[0], "_broken", False):
            _POOL.pop().shutdown(wait=False, cancel_futures=True)
        if not _POOL:
            _POOL.append(process_pool(1))
            atexit.register(_shutdown)  # before the interpreter tears its modules down
        return _POOL[0]


def _shutdown() -> None:
    """Stop the worker (at the server's exit)."""
    with _POOL_LOCK:
        while _POOL:
            _POOL.pop().shutdown(wait=False, cancel_futures=True)


def show(study: Any) -> None:
    """Start the check of ``study`` in the background (once per study text) and show its
    verdict when it is there: a warning naming each held force the design does not move."""
    from app import state
    from app.jobs import Job

    if not held_forces(study):
        return
    sig = study.text  # the same study on the Study and the Run page (their sources differ)
    job = state.job("heldcheck")
    if job is None or getattr(job, "sig", None) != sig:
        if job is not None and job.running:
            job.cancel()  # the study changed: its check is moot

        def work(job, study):
            return force_spread(
                study, lambda: job.check_cancelled("study changed"), executor=_worker()
            )

        job = Job("heldcheck", work, study)
        job.sig = sig
        state.set_job("heldcheck", job)
    if job.running:
        st.caption(
            "Checking in the background that every held force changes over the design "
            "(dyno test); the result shows with the next change or page visit."
        )
    elif job.status in ("failed", "stopped"):
        st.caption(f"Held forces not checked: {job.error}")
    else:
        const = constant_forces(job.result or {})
        if const:
            st.warning(
                "Held force(s) that do not change over the design: "
                + ", ".join(f"{n} ({v:.4g} N at every setting)" for n, v in const.items())
                + ". The factors do not move them, so holding them constrains nothing and "
                "they cannot be fitted (the analysis leaves them out). Hold the other forces "
                "(Study page, Held forces) or add a factor that moves them."
            )
        else:
            st.caption(
                "Every held force changes over the design (dyno test at the lowest, centre "
                "and highest design levels)."
            )
