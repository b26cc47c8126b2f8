"""Execution: run planned runs on any executor and commit each result to the store.

* :func:`open_executor` gives the local process pool (default) or a Dask executor; the
  pool's workers never import from the working directory nor run ``__main__`` again
  (:func:`_neutral_start`) and end when the study's process dies (:func:`_worker_init`;
  a ``LocalCluster``'s workers too, through this module as their Dask preload,
  :func:`dask_setup`);
* :func:`lazy_executor` opens one only when a run needs simulating;
* :func:`execute` submits the runs the store lacks to a ``concurrent.futures.Executor``
  and commits every result the moment it arrives (progress bar and callback).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from multiprocessing import context as _mpc
from pathlib import Path
from typing import Any

from engine.errors import StudyError
from engine.study.evaluation import evaluate
from engine.study.planning import PlannedRun
from engine.study.store import RunStore

#: executors of ``damperlab run --executor``
EXECUTORS = ("local", "dask")

#: ``progress(event)`` after every run (see :func:`execute`); it may raise
#: :class:`engine.errors.Cancelled` to stop
Progress = Callable[[dict[str, Any]], None]


#: modules the forkserver imports once, so that every worker starts with them loaded
_PRELOAD = ["engine.study.evaluation", "engine.simulate", "engine.characteristic"]

_START_LOCK = threading.Lock()


def _engine_root() -> str:
    """The folder that holds the ``engine`` package (the one import path workers need)."""
    return str(Path(__file__).resolve().parent.parent.parent)


def worker_sys_path(path: Sequence[str], cwd: str) -> list[str]:
    """A worker's ``sys.path``: the parent's without the working directory (``""``, ``.``
    or ``cwd`` itself: a user's ``inspect.py`` there must not shadow the standard
    library), with the engine's own folder first."""
    root = _engine_root()
    here = os.path.realpath(cwd)
    out = [root]
    for entry in path:
        if entry in ("", ".") or os.path.realpath(entry) == here or entry in out:
            continue
        out.append(entry)
    return out


@contextlib.contextmanager
def _neutral_start() -> Iterator[None]:
    """While a worker process starts: its preparation data names no ``__main__`` (the
    user's script, or an unguarded console script, is never run again inside a worker)
    and a path without the working directory; a forkserver started now runs with
    ``PYTHONSAFEPATH`` (its ``-c`` would put the working directory first) and the
    engine's folder on ``PYTHONPATH``."""
    from multiprocessing import spawn

    original = spawn.get_preparation_data

    def prepared(name: str) -> dict[str, Any]:
        data = original(name)
        data.pop("init_main_from_path", None)
        data.pop("init_main_from_name", None)
        data["sys_path"] = worker_sys_path(data.get("sys_path", sys.path), os.getcwd())
        return data

    saved = {k: os.environ.get(k) for k in ("PYTHONSAFEPATH", "PYTHONPATH")}
    with _START_LOCK:
        spawn.get_preparation_data = prepared
        os.environ["PYTHONSAFEPATH"] = "1"
        os.environ["PYTHONPATH"] = os.pathsep.join(
            worker_sys_path((saved["PYTHONPATH"] or "").split(os.pathsep), os.getcwd())
        )
        try:
            yield
        finally:
            spawn.get_preparation_data = original
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v


def _worker_init(parent_pid: int) -> None:
    """A worker's first act: end when the process that drives the study dies.

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (the worker's parent is the forkserver,
    which ends once no client is left), plus a thread that waits on a pidfd of the
    study's process (``os.pidfd_open``) or, without one, polls it every 0.5 s, and ends
    the worker with ``os._exit`` the moment it is gone (``kill -9`` included). Then the
    forkserver and the resource tracker see their last client go and end too.
    """
    sys.path[:] = worker_sys_path(sys.path, os.getcwd())
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl
            pass
    threading.Thread(
        target=_watch_parent, args=(parent_pid,), name="damperlab-parent-watch", daemon=True
    ).start()


#: environment variable that names the study's PID to the workers of its ``LocalCluster``
PARENT_PID_ENV = "DAMPERLAB_STUDY_PID"


def dask_setup(worker: Any) -> None:
    """Dask preload hook (``preload=["engine.study.execution"]``): a ``LocalCluster``
    worker ends with the study's process, as a pool worker does (:func:`_worker_init`).

    Dask's own guard is a thread of the worker that reads a pipe from the parent; it needs
    the GIL, so a worker whose task held the GIL outlived a killed study by that task's
    length. ``PR_SET_PDEATHSIG`` needs no Python code in the worker. The study's PID comes
    from :data:`PARENT_PID_ENV` (the nanny's ``env``, kept over worker restarts), else the
    worker's parent.
    """
    _worker_init(int(os.environ.get(PARENT_PID_ENV) or os.getppid()))


def _watch_parent(pid: int) -> None:
    """Block until process ``pid`` ends, then end this process at once."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        os._exit(1)
    except (AttributeError, OSError):  # no pidfd: poll
        while True:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:  # pragma: no cover - reused by another user
                os._exit(1)
            time.sleep(0.5)
    import select

    select.select([fd], [], [])
    os._exit(1)


class _SpawnProcess(_mpc.SpawnProcess):
    """A spawned worker that starts under :func:`_neutral_start`."""

    def start(self) -> None:
        with _neutral_start():
            super().start()


class _SpawnContext(_mpc.SpawnContext):
    Process = _SpawnProcess


if hasattr(_mpc, "ForkServerProcess"):

    class _ForkServerProcess(_mpc.ForkServerProcess):
        """A forkserver worker that starts under :func:`_neutral_start`."""

        def start(self) -> None:
            with _neutral_start():
                super().start()

    class _ForkServerContext(_mpc.ForkServerContext):
        Process = _ForkServerProcess


def _mp_context():
    """The pool's multiprocessing context (forkserver, else spawn) whose processes start
    under :func:`_neutral_start`."""
    import multiprocessing as mp

    if "forkserver" in mp.get_all_start_methods():
        ctx = _ForkServerContext()
        ctx.set_forkserver_preload(_PRELOAD)
        return ctx
    return _SpawnContext()


def process_pool(workers: int) -> cf.ProcessPoolExecutor:
    """A process pool of ``workers`` run workers (forkserver, else spawn; each ends with
    this process): the ``local`` executor of :func:`open_executor`, or a long-lived pool
    its caller shuts down."""
    return cf.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=_mp_context(),
        initializer=_worker_init,
        initargs=(os.getpid(),),
    )


@contextlib.contextmanager
def open_executor(
    kind: str = "local", *, workers: int | None = None, scheduler: str | None = None
) -> Iterator[cf.Executor]:
    """An executor for the runs, shut down on exit.

    ``local``: a process pool (forkserver, else spawn) of ``workers`` processes (default
    ``os.cpu_count()``). ``dask``: joins ``scheduler`` (``tcp://host:port``) or starts a
    ``LocalCluster`` of ``workers`` single-threaded processes that end with this one
    (:func:`dask_setup`).
    """
    if kind not in EXECUTORS:
        raise StudyError(f"--executor {kind!r}: expected one of {', '.join(EXECUTORS)}")
    if workers is not None and workers < 1:
        raise StudyError(f"--workers {workers}: must be >= 1")
    n = workers or os.cpu_count() or 1
    if kind == "local":
        if scheduler:
            raise StudyError("--scheduler needs --executor dask")
        pool = process_pool(n)
        try:
            yield pool
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - a dependency
        raise StudyError("--executor dask needs the 'distributed' package") from None
    cluster = None
    try:
        if scheduler:
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise StudyError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        else:
            with _neutral_start():  # its nannies spawn the workers: the same hygiene
                cluster = LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    preload=[__name__],  # dask_setup: the workers end with this process
                    env={PARENT_PID_ENV: str(os.getpid())},
                )
            client = Client(cluster)
        try:
            ex = client.get_executor(pure=False)
            yield ex
            ex.shutdown(wait=True)
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


@dataclass
class ExecStats:
    """What :func:`execute` did: how many runs it simulated, stored, found stored, lost."""

    planned: int = 0
    cached: int = 0
    simulated: int = 0
    failed: int = 0
    lost: int = 0
    wall_s: float = 0.0
    messages: list[str] = field(default_factory=list)

    def add(self, other: ExecStats) -> None:
        """Sum another batch into this one."""
        for k in ("planned", "cached", "simulated", "failed", "lost", "wall_s"):
            setattr(self, k, getattr(self, k) + getattr(other, k))
        self.messages += other.messages


def execute(
    runs: Sequence[PlannedRun],
    store: RunStore,
    executor: cf.Executor | None,
    *,
    progress: Progress | None = None,
    bar: bool = False,
    retry_failed: bool = False,
) -> ExecStats:
    """Simulate the runs the store lacks; commit each result as it arrives.

    Runs with the same key are simulated once. A failed run is stored failed with its
    message (and not retried unless ``retry_failed``); an executor failure (a worker
    died, a cancelled future) is counted as ``lost`` and not stored, so the next run
    retries it. ``progress(event)`` is called after every run with ``done``, ``total``,
    ``key``, ``role``, ``label``, ``status``, ``message``.
    """
    started = time.perf_counter()
    stats = ExecStats(planned=len(runs))
    have = store.keys("ok") | (set() if retry_failed else store.keys("failed"))
    todo: dict[str, PlannedRun] = {}
    for r in runs:
        if r.key in have:
            stats.cached += 1
        elif r.key not in todo:
            todo[r.key] = r
        else:
            stats.cached += 1  # a duplicate of a run in this batch
    if not todo:
        stats.wall_s = time.perf_counter() - started
        return stats
    if executor is None:
        raise StudyError("runs to simulate but no executor given")
    tqdm_bar = None
    if bar:
        from tqdm import tqdm

        tqdm_bar = tqdm(
            total=len(todo), unit="run", desc="simulating", leave=True, dynamic_ncols=True
        )
    futures = {executor.submit(evaluate, r.task): r for r in todo.values()}
    done = 0
    try:
        for fut in cf.as_completed(futures):
            r = futures[fut]
            try:
                outcome = fut.result()
            except Exception as exc:  # the executor lost it: not stored, retried next time
                stats.lost += 1
                msg = f"{r.label}: not run ({type(exc).__name__}: {exc})"
                stats.messages.append(msg)
                status, message = "lost", msg
            else:
                store.put(r.key, r.inputs, outcome, replace_failed=retry_failed)
                stats.simulated += 1
                status = "ok" if outcome["ok"] else "failed"
                message = outcome["message"]
                if not outcome["ok"]:
                    stats.failed += 1
                    stats.messages.append(f"{r.label}: {message}")
            done += 1
            if tqdm_bar is not None:
                tqdm_bar.update(1)
                if status != "ok":
                    tqdm_bar.write(f"{r.label}: {status}: {message}")
            if progress is not None:
                progress(
                    {
                        "done": done,
                        "total": len(todo),
                        "key": r.key,
                        "role": r.role,
                        "label": r.label,
                        "status": status,
                        "message": message,
                    }
                )
    except BaseException:
        for f in futures:
            f.cancel()
        raise
    finally:
        if tqdm_bar is not None:
            tqdm_bar.close()
    stats.wall_s = time.perf_counter() - started
    return stats


@contextlib.contextmanager
def lazy_executor(
    executor: str | cf.Executor = "local",
    workers: int | None = None,
    scheduler: str | None = None,
) -> Iterator[cf.Executor]:
    """Lazily opened executor: a pool is only started when a run needs simulating."""
    if isinstance(executor, cf.Executor):
        yield executor
        return
    holder = _LazyExecutor(executor, workers, scheduler)
    try:
        yield holder
    finally:
        holder.close()


class _LazyExecutor(cf.Executor):
    """Starts the real executor on the first ``submit`` (an unchanged study costs nothing)."""

    def __init__(self, kind: str, workers: int | None, scheduler: str | None):
        if kind not in EXECUTORS:
            raise StudyError(f"--executor {kind!r}: expected one of {', '.join(EXECUTORS)}")
        self._args = (kind, workers, scheduler)
        self._cm = None
        self._ex: cf.Executor | None = None

    def submit(self, fn, /, *args, **kwargs):
        if self._ex is None:
            kind, workers, scheduler = self._args
            self._cm = open_executor(kind, workers=workers, scheduler=scheduler)
            self._ex = self._cm.__enter__()
        return self._ex.submit(fn, *args, **kwargs)

    def close(self) -> None:
        if self._cm is not None:
            import sys

            self._cm.__exit__(*sys.exc_info())
            self._cm = self._ex = None

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self.close()
