"""Dask ``LocalCluster`` workers end with the process that drives the study.

Dask's own guard (a pipe that a thread of the worker reads) needs the GIL, so a worker
whose task holds the GIL outlived a killed study by the length of that task. The worker
under test holds the GIL in libc's ``sleep`` (called through ``ctypes.PyDLL``, which keeps
the GIL), so only a guard that needs no Python code in the worker can end it in time.
A whole ``damperlab run --executor dask`` killed with ``kill -9``:
tests/test_study_reliability.py.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from test_study_reliability import _alive

REPO = Path(__file__).resolve().parent.parent

#: the study's stand-in: a Dask executor whose one worker holds the GIL for 120 s
DRIVER = """\
import ctypes, os, sys, time
from engine.study.execution import open_executor


def hold(path):
    with open(path + ".tmp", "w") as f:
        f.write(str(os.getpid()))
    os.replace(path + ".tmp", path)
    ctypes.PyDLL(None).sleep(120)  # libc sleep with the GIL held


if __name__ == "__main__":
    with open_executor("dask", workers=1) as ex:
        ex.submit(hold, sys.argv[1])
        time.sleep(300)
"""


def _gone_within(pids: list[int], seconds: float) -> list[int]:
    """The PIDs still alive after waiting up to ``seconds`` for all of them to end."""
    end = time.monotonic() + seconds
    while _alive(pids) and time.monotonic() < end:
        time.sleep(0.1)
    return _alive(pids)


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO)}


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["kill-9", "term"])
def test_a_dask_worker_holding_the_gil_ends_with_its_killed_parent(tmp_path, sig):
    script = tmp_path / "driver.py"
    script.write_text(DRIVER)
    marker = tmp_path / "worker.pid"
    proc = subprocess.Popen(
        [sys.executable, str(script), str(marker)],
        cwd=tmp_path,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    worker = None
    try:
        end = time.monotonic() + 120
        while not marker.exists() and time.monotonic() < end:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.1)
        worker = int(marker.read_text())
        assert psutil.Process(worker).ppid() == proc.pid  # a LocalCluster worker of ours
        time.sleep(0.5)  # inside the GIL-holding call
        os.kill(proc.pid, sig)
        proc.wait(10)
        assert _gone_within([worker], 5.0) == [], "the worker outlived its killed parent"
    finally:
        for pid in [proc.pid, worker]:
            if pid is not None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
        proc.communicate()
