"""The reproductions of issue 11 on a real (1 s) study: a damaged store is checked,
refused in one line and repaired to the undamaged numbers; the file system's refusals
are one line with exit 2 and lose nothing; one writer per folder; workers die with their
parent and never import from the user's working directory.

File system simulation (the tests run as root, which ignores permission bits): a real
tmpfs mount (remounted read-only, or tiny and filled to the last byte) when this machine
lets the tests mount (else those tests skip), and always a patched writer: ``tempfile.mkstemp``
of :mod:`engine.io` raising ``PermissionError``, and SQLite's ``PRAGMA max_page_count``
(SQLite's own ``SQLITE_FULL``) for a full disk.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import psutil
import pytest
from test_study_runner import mini, results

from engine.cli import main
from engine.study import store as store_mod
from engine.study.lock import LOCK_NAME
from engine.study.pipeline import run_pipeline
from engine.study.planning import plan_runs
from engine.study.spec import parse_study
from engine.study.store import RunStore

REPO = Path(__file__).resolve().parent.parent

#: an unguarded launcher like a hand-written console script: a worker that ran
#: ``__main__`` again would run the whole command again
LAUNCHER = "import sys\nfrom engine.cli import main\nsys.exit(main())\n"


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished study folder (the undamaged reference) and its study file."""
    root = tmp_path_factory.mktemp("finished")
    study_file = root / "mini.toml"
    study_file.write_text(mini())
    out = root / "out"
    run_pipeline(parse_study(mini(), source=str(study_file)), out, workers=2)
    return study_file, out


def _copy(finished, dst: Path, drop: int = 0) -> Path:
    """A copy of the finished folder without ``drop`` of its design runs."""
    shutil.copytree(finished[1], dst)
    if drop:
        study = parse_study(mini(), source="mini.toml")
        with RunStore(dst) as st:
            assert st.drop([r.key for r in plan_runs(study)[1 : 1 + drop]]) == drop
            st._con.execute("VACUUM")  # no free pages left for the runs to come
    return dst


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def _rows(out: Path) -> list:
    """Every stored run and blob, raw (the damaged one as it is)."""
    import sqlite3

    con = sqlite3.connect(out / "runs.sqlite")
    con.text_factory = bytes
    try:
        return [
            con.execute("SELECT * FROM runs ORDER BY key").fetchall(),
            con.execute("SELECT * FROM arrays ORDER BY key").fetchall(),
        ]
    finally:
        con.close()


def _blob_of_a_design_run(out: Path) -> tuple[str, bytes]:
    study = parse_study(mini(), source="mini.toml")
    key = plan_runs(study)[3].key
    with RunStore(out, readonly=True) as st:
        row = st._query("SELECT npz FROM arrays WHERE key=?", (key,))
    return key, bytes(row[0][0])


def test_a_flipped_psd_blob_is_named_by_check_refused_and_repaired_exactly(
    finished, tmp_path, capsys
):
    out = _copy(finished, tmp_path / "o")
    study_file = str(finished[0])
    key, blob = _blob_of_a_design_run(out)
    path = out / "runs.sqlite"
    data = bytearray(path.read_bytes())
    i = data.find(blob) + len(blob) // 2
    data[i : i + 16] = bytes(b ^ 0xFF for b in data[i : i + 16])  # 16 flipped bytes
    path.write_bytes(bytes(data))
    stored = _rows(out)

    assert main(["check", str(out)]) == 2
    text = capsys.readouterr().out
    assert f"damaged run {key}: arrays checksum mismatch" in text
    assert "integrity: ok" in text  # SQLite's own check does not see it
    assert main(["report", str(out)]) == 2
    assert key in _one_line(capsys.readouterr().err)
    assert main(["run", study_file, "--out", str(out), "--json"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert key in line and "--repair" in line
    assert _rows(out) == stored  # refused: no run changed

    assert main(["run", study_file, "--out", str(out), "--json", "--repair", "--workers", "1"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["simulated"] == 1
    assert f"dropped damaged run {key}" in cap.err
    pd.testing.assert_frame_equal(results(out), results(finished[1]))
    assert main(["check", str(out)]) == 0


def test_a_truncated_store_is_refused_then_moved_aside_and_rebuilt_exactly(
    finished, tmp_path, capsys
):
    out = _copy(finished, tmp_path / "o")
    path = out / "runs.sqlite"
    cut = path.read_bytes()[: int(path.stat().st_size * 0.75)]
    path.write_bytes(cut)
    for cmd in (["report", str(out)], ["check", str(out)], ["run", str(finished[0]), "--out",
                str(out), "--json"]):  # fmt: skip
        assert main(cmd) == 2
        line = _one_line(capsys.readouterr().err)
        assert str(path) in line and "--repair" in line
    assert path.read_bytes() == cut
    args = ["run", str(finished[0]), "--out", str(out), "--json", "--repair", "--workers", "2"]
    assert main(args) == 0
    cap = capsys.readouterr()
    assert 0 < json.loads(cap.out)["simulated"] < 12  # what could be read was kept
    (aside,) = out.glob("runs.sqlite.damaged-*[0-9]")
    assert aside.read_bytes() == cut  # never deleted
    pd.testing.assert_frame_equal(results(out), results(finished[1]))


def test_an_out_that_is_an_existing_file_is_one_line(finished, tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("mine")
    assert main(["run", str(finished[0]), "--out", str(f), "--json"]) == 2
    assert "existing file" in _one_line(capsys.readouterr().err)
    assert f.read_text() == "mine"


def test_a_refused_write_of_the_folder_is_one_line_and_loses_nothing(
    finished, tmp_path, capsys, monkeypatch
):
    import engine.io

    out = _copy(finished, tmp_path / "o")
    before = (out / "runs.sqlite").read_bytes()

    def refuse(*_a, dir=None, **_k):
        raise PermissionError(errno.EACCES, "Permission denied", str(dir))

    monkeypatch.setattr(engine.io.tempfile, "mkstemp", refuse)
    assert main(["run", str(finished[0]), "--out", str(out), "--json"]) == 2
    assert "Permission denied" in _one_line(capsys.readouterr().err)
    assert main(["report", str(out)]) == 2
    assert "Permission denied" in _one_line(capsys.readouterr().err)
    monkeypatch.undo()
    assert (out / "runs.sqlite").read_bytes() == before


def test_a_full_disk_while_storing_is_one_line_and_the_resume_is_exact(
    finished, tmp_path, capsys, monkeypatch
):
    out = _copy(finished, tmp_path / "o", drop=2)
    with RunStore(out, readonly=True) as st:
        kept = {k: st.get(k) for k in st.keys()}
    real = store_mod._connect

    def no_growth(target, **kw):  # SQLite's own SQLITE_FULL once the file would grow
        con = real(target, **kw)
        n = con.execute("PRAGMA page_count").fetchone()[0]
        con.execute(f"PRAGMA max_page_count={n}")
        return con

    monkeypatch.setattr(store_mod, "_connect", no_growth)
    args = ["run", str(finished[0]), "--out", str(out), "--json", "--workers", "1"]
    assert main(args) == 2
    assert "disk is full" in _one_line(capsys.readouterr().err)
    monkeypatch.undo()
    with RunStore(out, readonly=True) as st:
        assert st.verify().ok and {k: st.get(k) for k in st.keys()} == kept
    assert main(args) == 0  # space freed: the resume simulates only what is missing
    assert json.loads(capsys.readouterr().out)["simulated"] == 2
    pd.testing.assert_frame_equal(results(out), results(finished[1]))


@contextlib.contextmanager
def _tmpfs(where: Path, size: str):
    where.mkdir()
    p = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True
    )
    if p.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({p.stderr.decode().strip()})")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def test_a_read_only_mount_is_one_line_and_loses_nothing(finished, tmp_path, capsys):
    with _tmpfs(tmp_path / "m", "4m") as m:
        out = _copy(finished, m / "o")
        before = {p.name: p.read_bytes() for p in out.iterdir()}
        assert subprocess.run(["mount", "-o", "remount,ro", str(m)]).returncode == 0
        for cmd in (["run", str(finished[0]), "--out", str(out), "--json"],
                    ["report", str(out)], ["run", str(finished[0]), "--out",
                    str(m / "new"), "--json"]):  # fmt: skip
            assert main(cmd) == 2
            assert "Read-only file system" in _one_line(capsys.readouterr().err)
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before
        assert main(["check", str(out)]) == 0  # reading still works
        capsys.readouterr()


def test_a_full_tmpfs_is_one_line_and_the_resume_after_freeing_space_is_exact(
    finished, tmp_path, capsys
):
    with _tmpfs(tmp_path / "m", "1m") as m:
        out = _copy(finished, m / "o", drop=1)
        with RunStore(out, readonly=True) as st:
            kept = {k: st.get(k) for k in st.keys()}
        filler = m / "filler"
        fd = os.open(filler, os.O_WRONLY | os.O_CREAT)
        with contextlib.suppress(OSError):
            while True:
                os.write(fd, b"\0" * 4096)
        os.close(fd)
        args = ["run", str(finished[0]), "--out", str(out), "--json", "--workers", "1"]
        args.append("--no-report")  # a report (plotly inline) would not fit in 1 MB
        assert main(args) == 2
        assert "No space left" in _one_line(capsys.readouterr().err)
        filler.unlink()
        with RunStore(out, readonly=True) as st:  # nothing lost
            assert st.verify().ok and {k: st.get(k) for k in st.keys()} == kept
        assert main(args) == 0
        assert json.loads(capsys.readouterr().out)["simulated"] == 1
        pd.testing.assert_frame_equal(results(out), results(finished[1]))


def _launch(
    tmp_path: Path, args: list[str], cwd: Path, *, module: bool = False
) -> subprocess.Popen:
    """``damperlab ARGS`` through the unguarded launcher (or ``python -m engine``)."""
    launcher = tmp_path / "bin" / "launch_damperlab.py"
    launcher.parent.mkdir(exist_ok=True)
    launcher.write_text(LAUNCHER)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    head = [sys.executable, "-m", "engine"] if module else [sys.executable, str(launcher)]
    return subprocess.Popen(
        [*head, *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_two_runs_on_one_folder_one_writer_none_simulated_twice(finished, tmp_path):
    out = _copy(finished, tmp_path / "o", drop=8)  # the first holds the folder 8 runs long
    with RunStore(out, readonly=True) as st:
        n_before = len(st.attempts())
    args = ["run", str(finished[0]), "--out", str(out), "--json", "--workers", "1"]
    first = _launch(tmp_path, args, tmp_path)
    procs = [first]
    try:
        lock = out / LOCK_NAME
        end = time.monotonic() + 60
        while f"pid {first.pid} " not in lock.read_text() and time.monotonic() < end:
            assert first.poll() is None, first.communicate()
            time.sleep(0.05)
        second = _launch(tmp_path, args, tmp_path)
        waiter = _launch(tmp_path, [*args, "--wait"], tmp_path)
        procs += [second, waiter]
        o2, e2 = second.communicate(timeout=120)
        assert second.returncode == 2 and o2 == "", (second.returncode, e2[-300:], first.poll())
        line = _one_line(e2)
        assert f"pid {first.pid} " in line and "--wait" in line
        o1, e1 = first.communicate(timeout=300)
        assert first.returncode == 0, e1
        assert json.loads(o1)["simulated"] == 8
        o3, e3 = waiter.communicate(timeout=120)
        assert waiter.returncode == 0 and "Traceback" not in e3 and "waiting for pid" in e3
        assert json.loads(o3)["simulated"] == 0  # it waited, then found every run stored
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(10)
    with RunStore(out, readonly=True) as st:
        new = st.attempts()[n_before:]
        assert len(st.keys()) == 12
    keys = [a["key"] for a in new]
    assert len(keys) == len(set(keys)) == 8  # no run simulated twice
    assert all(a["stored"] == 1 for a in new)
    pd.testing.assert_frame_equal(results(out), results(finished[1]))


def _alive(pids: list[int]) -> list[int]:
    out = []
    for pid in pids:
        try:
            if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                out.append(pid)
        except psutil.NoSuchProcess:
            pass
    return out


def _workers(me: psutil.Process, executor: str) -> tuple[list[psutil.Process], list[int]]:
    """The study's simulating workers (the forkserver's children; a ``LocalCluster``'s
    spawned processes, once busy) and every PID of its process family."""
    kids = me.children(recursive=True)
    if executor == "local":
        servers = [k for k in kids if "forkserver" in " ".join(k.cmdline())]
        workers = [w for s in servers for w in s.children()]
    else:
        workers = [k for k in kids if "spawn_main" in " ".join(k.cmdline())]
        workers = workers if all(w.cpu_percent(0.2) > 5 for w in workers) else []
    return workers, [k.pid for k in kids] + [w.pid for w in workers]


@pytest.mark.parametrize("executor", ["local", "dask"])
def test_kill_9_of_the_study_ends_its_forkserver_tracker_and_workers(finished, tmp_path, executor):
    out = _copy(finished, tmp_path / "o", drop=4)
    args = ["run", str(finished[0]), "--out", str(out), "--json", "--workers", "2"]
    proc = _launch(tmp_path, [*args, "--executor", executor], tmp_path, module=True)
    family: list[int] = []
    try:
        me = psutil.Process(proc.pid)
        end = time.monotonic() + 120
        workers: list[psutil.Process] = []
        while time.monotonic() < end and proc.poll() is None:
            workers, pids = _workers(me, executor)
            if len(workers) >= 2:
                family = pids
                break
            time.sleep(0.05)
        assert len(workers) >= 2, "the pool never started"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        end = time.monotonic() + 20
        while _alive(family) and time.monotonic() < end:
            time.sleep(0.2)
        assert _alive(family) == [], "processes outlived the killed study"
    finally:
        for pid in [proc.pid, *family]:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        proc.communicate()


@pytest.mark.parametrize("executor", ["local", "dask"])
def test_a_users_inspect_py_in_the_working_directory_is_not_imported(finished, tmp_path, executor):
    out = _copy(finished, tmp_path / "o", drop=1)
    cwd = tmp_path / "user"
    cwd.mkdir()
    (cwd / "inspect.py").write_text('raise SystemExit("the user\'s inspect.py was imported")\n')
    args = ["run", str(finished[0]), "--out", str(out), "--json", "--workers", "1"]
    args += ["--executor", executor]  # dask: a LocalCluster, whose nannies spawn workers
    proc = _launch(tmp_path, args, cwd)
    o, e = proc.communicate(timeout=300)
    assert proc.returncode == 0, e
    assert "inspect.py" not in e and "Traceback" not in e
    assert json.loads(o)["simulated"] == 1


def test_a_workers_path_drops_the_working_directory_and_keeps_the_engine(tmp_path):
    from engine.study.execution import _engine_root, worker_sys_path

    cwd = str(tmp_path)
    got = worker_sys_path(["", ".", cwd, "/usr/lib/python3.11", cwd + "/", "/x"], cwd)
    assert got[0] == _engine_root() and (Path(got[0]) / "engine" / "__init__.py").is_file()
    assert got[1:] == ["/usr/lib/python3.11", "/x"]
