"""One writer per study folder: an OS lock on ``OUT_DIR/.damperlab.lock``.

:func:`study_lock` takes ``fcntl.flock(LOCK_EX)`` on the lock file and writes the
holder's PID, host and start time into it. The OS releases the lock when the holder's
file descriptor closes, also when the process is killed (``kill -9`` leaves no stale
lock: the file stays, the lock does not). A second process is refused with a
:class:`~engine.errors.StudyBusy` naming the holder's PID, or waits for it (``wait``).
Taken by :func:`engine.study.pipeline.run_pipeline` around everything that writes the
store, and by every other writer of a study folder through :func:`one_writer` (the
search, the path, the follow-up, Morris) and around the files their callers write
(``damperlab run``'s report, ``followup.json``, ``path_KIND.json``).
"""

from __future__ import annotations

import contextlib
import functools
import os
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from engine.errors import StoreError, StudyBusy

LOCK_NAME = ".damperlab.lock"

#: (folder, thread) pairs whose lock this process holds: a nested ``study_lock`` of the
#: same folder in the same thread (``optimize`` holds it around ``run_pipeline``) is free
_HELD: dict[tuple[str, int], int] = {}

#: what a refused writer is told to do (``damperlab run`` and the pipeline offer --wait)
WAIT_ADVICE = "wait for it to end or pass --wait"
RETRY_ADVICE = "wait for it to end, then try again"

F = TypeVar("F", bound=Callable[..., Any])


def _holder(fd: int) -> str:
    """The holder's line of the lock file (``pid 1234 on host since ...``), or ``?``."""
    try:
        text = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip()
    except OSError:
        text = ""
    return text or "an unknown process"


@contextlib.contextmanager
def study_lock(
    out_dir: str | Path,
    *,
    wait: bool = False,
    waiting: Callable[[str], None] | None = None,
    advice: str = WAIT_ADVICE,
    create: bool = False,
) -> Iterator[Path]:
    """Hold the study folder's lock for the ``with`` block (re-entrant within one thread;
    another thread of the same process is another holder).

    ``wait``: block until the holder ends instead of refusing; ``waiting(holder)`` is
    called once before blocking (a message for the user). Raises
    :class:`~engine.errors.StudyBusy` (not waiting): one line naming the folder, the
    holder's PID and ``advice``. ``create``: make the folder first when it is missing
    (as :func:`engine.study.pipeline.run_pipeline` does).
    """
    import fcntl
    import threading

    if create and not Path(out_dir).exists():
        try:
            Path(out_dir).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"study folder {out_dir}: cannot create it ({exc})") from None
    path = Path(out_dir) / LOCK_NAME
    mine = (os.path.realpath(path), threading.get_ident())
    if mine in _HELD:
        _HELD[mine] += 1
        try:
            yield path
        finally:
            _HELD[mine] -= 1
        return
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        raise StoreError(f"study folder {out_dir}: cannot create its lock file ({exc})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            if not wait:
                raise StudyBusy(
                    f"study folder {out_dir} is in use by {holder}: one writer per folder; "
                    + advice
                ) from None
            if waiting is not None:
                waiting(holder)
            fcntl.flock(fd, fcntl.LOCK_EX)
        stamp = time.strftime("%Y-%m-%d %H:%M:%S")
        line = f"pid {os.getpid()} on {socket.gethostname()} since {stamp}\n".encode()
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, line, 0)
        except OSError:
            pass  # the lock holds without its note (e.g. a full disk)
        _HELD[mine] = 1
        try:
            yield path
        finally:
            del _HELD[mine]
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
    finally:
        os.close(fd)  # releases the lock


def one_writer(func: F) -> F:
    """Decorate a writer ``func(study, out_dir, ...)`` of a study folder: it runs holding
    the folder's lock (created first, as :func:`engine.study.pipeline.run_pipeline`
    creates it), so a second writer is refused with :class:`~engine.errors.StudyBusy`
    before it writes anything. Nested writers in one thread share the lock."""

    @functools.wraps(func)
    def held(study: Any, out_dir: str | Path, *args: Any, **kwargs: Any) -> Any:
        with study_lock(out_dir, advice=RETRY_ADVICE, create=True):
            return func(study, out_dir, *args, **kwargs)

    return held  # type: ignore[return-value]
