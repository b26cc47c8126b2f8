"""One writer per study folder for every writer, not only ``damperlab run``.

The search (direct ``search_study``, ``damperlab optimize``, the app's search job), the
path, the follow-up, Morris and the report take the folder's lock
(:mod:`engine.study.lock`): while another process holds it, each is refused with one
line naming the folder and the holder's PID, before writing anything. A cheap evaluator
(:mod:`_known_surfaces`) stands in for the simulation.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_study_followup import STUDY

from engine.cli import main
from engine.errors import StudyBusy
from engine.study.lock import LOCK_NAME
from engine.study.pipeline import run_pipeline
from engine.study.spec import parse_study
from engine.study.store import RunStore

REPO = Path(__file__).resolve().parent.parent
TESTS = Path(__file__).resolve().parent

HOLD = """\
import sys, time
from engine.study.lock import study_lock
with study_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(120)
"""


PROBE = """\
import sys
from engine.errors import StudyBusy
from engine.study.lock import study_lock
try:
    with study_lock(sys.argv[1]):
        print("free")
except StudyBusy as exc:
    print(exc)
"""


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), str(TESTS)])}


def _study(evaluator: str = "_known_surfaces:evaluate"):
    text = STUDY.replace("HOLD", 'hold = "none"')
    return parse_study(text.replace("_known_surfaces:evaluate", evaluator), source="k.toml")


@pytest.fixture(scope="module")
def done(tmp_path_factory) -> Path:
    """A finished study folder of the known functions."""
    out = tmp_path_factory.mktemp("done")
    with cf.ThreadPoolExecutor(2) as ex:
        run_pipeline(_study(), out, executor=ex)
    return out


@pytest.fixture
def held(done):
    """The finished folder while another process holds its lock: (folder, holder PID)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(done)], env=_env(), stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "held"
        yield done, proc.pid
    finally:
        proc.kill()
        proc.wait(10)


def _files(out: Path) -> dict[str, tuple[int, int]]:
    """Every file of the folder but the lock: (size, mtime ns)."""
    return {
        str(p.relative_to(out)): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in sorted(out.rglob("*"))
        if p.is_file() and p.name != LOCK_NAME
    }


def _attempts(out: Path) -> int:
    with RunStore(out, readonly=True) as st:
        return len(st.attempts())


def _search(study, out):
    from engine.study.search import search_study

    return search_study(study, out, max_evals=4)


def _path(study, out):
    from engine.study.path import run_path

    return run_path(study, out, steps=2, executor=cf.ThreadPoolExecutor(1))


def _follow_up(study, out):
    from engine.study.followup import follow_up

    return follow_up(study, out, executor=cf.ThreadPoolExecutor(1))


def _morris(study, out):
    from engine.study.morris import morris_study

    return morris_study(study, out, trajectories=2, executor=cf.ThreadPoolExecutor(1))


def _evaluator(study, out):
    from engine.study.search import study_evaluator

    return study_evaluator(study, out)


def _probe(out: Path) -> str:
    """What another process is told when it asks for the folder's lock: ``free`` or the
    refusal."""
    return subprocess.run(
        [sys.executable, "-c", PROBE, str(out)],
        env=_env(),
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout.strip()


def test_a_direct_evaluator_holds_the_folder_until_it_is_closed(done):
    from engine.study.search import study_evaluator

    evaluate = study_evaluator(_study(), done)
    try:
        busy = _probe(done)
        assert busy.startswith(f"study folder {done} is in use by pid {os.getpid()} ")
    finally:
        evaluate.close()
    assert _probe(done) == "free"


@pytest.mark.parametrize("writer", [_search, _path, _follow_up, _morris, _evaluator])
def test_every_writer_is_refused_while_another_holds_the_folder(held, writer):
    out, pid = held
    before = _files(out)
    with pytest.raises(StudyBusy) as err:
        writer(_study(), out)
    msg = str(err.value)
    assert "\n" not in msg and str(out) in msg and f"pid {pid} " in msg
    assert "try again" in msg and "--wait" not in msg  # these writers have no --wait
    assert _files(out) == before  # nothing written, not even half


@pytest.mark.parametrize(
    "args",
    [["path", "--steps", "2"], ["follow-up"], ["report"]],
    ids=["path", "follow-up", "report"],
)
def test_the_cli_writers_are_one_line_exit_2(held, args, capsys, monkeypatch):
    out, pid = held
    monkeypatch.setenv("PYTHONPATH", _env()["PYTHONPATH"])
    before = _files(out)
    assert main([args[0], str(out), *args[1:]]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in cap.err, cap.err
    assert str(out) in lines[0] and f"pid {pid} " in lines[0] and "one writer" in lines[0]
    assert _files(out) == before


def test_optimize_is_refused_in_one_line_without_offering_a_wait(held, tmp_path, capsys):
    out, pid = held
    study_file = tmp_path / "k.toml"
    study_file.write_text(STUDY.replace("HOLD", 'hold = "none"'))
    before = _files(out)
    assert main(["optimize", str(study_file), "--out", str(out), "--json"]) == 2
    cap = capsys.readouterr()
    (line,) = cap.err.strip().splitlines()
    assert str(out) in line and f"pid {pid} " in line and "--wait" not in line
    assert cap.out == "" and _files(out) == before


def test_the_apps_search_job_fails_with_the_message(held):
    from app.jobs import Job
    from app.searches import search_work

    out, pid = held
    before = _files(out)
    job = Job(
        "search",
        search_work,
        STUDY.replace("HOLD", 'hold = "none"'),
        "k.toml",
        str(TESTS),
        str(out),
        methods=["SLSQP"],
        starts=["A"],
        objective="vibration",
        max_evals=4,
        tol_coded=0.1,
        compare_seeds=0,
    )
    assert job.wait(60)
    assert job.status == "failed"
    assert str(out) in job.error and f"pid {pid} " in job.error and "\n" not in job.error
    assert _files(out) == before


def test_a_path_and_a_search_on_one_folder_in_two_processes(tmp_path):
    out = tmp_path / "o"
    study = _study("_slow_surfaces:evaluate")
    with cf.ThreadPoolExecutor(4) as ex:
        run_pipeline(study, out, executor=ex)
    n_before = _attempts(out)
    search = (
        "import sys\n"
        "from engine.errors import StudyBusy\n"
        "from engine.study.folder import study_of_dir\n"
        "from engine.study.search import search_study\n"
        "try:\n"
        "    search_study(study_of_dir(sys.argv[1]), sys.argv[1], max_evals=4)\n"
        "except StudyBusy as exc:\n"
        "    sys.exit(f'refused: {exc}')\n"
    )
    path = [sys.executable, "-m", "engine", "path", str(out), "--steps", "8", "--json"]
    slow = {**_env(), "SLOW_EVAL_S": "1.0"}  # the path's 9 points hold the folder 9 s
    first = subprocess.Popen(
        path, env=slow, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        end = time.monotonic() + 60
        while _attempts(out) == n_before and time.monotonic() < end:
            # the path's own points: past the study's runs, where the lock was free before
            assert first.poll() is None, first.communicate()
            time.sleep(0.05)
        second = subprocess.run(
            [sys.executable, "-c", search, str(out)],
            env=_env(),
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=120,
        )
        overlapped = first.poll() is None  # the path still ran when the search ended
        o1, e1 = first.communicate(timeout=120)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait(10)
    lines = second.stderr.strip().splitlines()
    assert second.returncode == 1 and len(lines) == 1, second.stderr[-400:]  # not refused
    assert lines[0].startswith("refused: study folder") and f"pid {first.pid} " in lines[0]
    assert overlapped and first.returncode == 0, e1
    assert not (out / "search.json").exists()  # the refused search wrote nothing
    d = json.loads(o1)
    assert len(d["points"]) == 9 and (out / "path_steepest.json").is_file()
    with RunStore(out, readonly=True) as st:
        new = st.attempts()[n_before:]
    keys = [a["key"] for a in new]
    assert len(keys) == len(set(keys)) == d["simulated"] > 0  # each run once


def _probing_report(monkeypatch, out: Path) -> list[str]:
    """``write_study_outputs`` patched to ask for the folder's lock from another process
    first; what it was told."""
    import engine.report

    seen: list[str] = []
    write = engine.report.write_study_outputs

    def probing(outcome, **kw):
        seen.append(_probe(out))
        return write(outcome, **kw)

    monkeypatch.setattr(engine.report, "write_study_outputs", probing)
    monkeypatch.setenv("PYTHONPATH", _env()["PYTHONPATH"])  # the evaluator, for the workers
    return seen


def test_run_holds_the_folder_while_it_writes_its_report(tmp_path, monkeypatch, capsys):
    study_file = tmp_path / "k.toml"
    study_file.write_text(STUDY.replace("HOLD", 'hold = "none"'))
    out = tmp_path / "out"
    seen = _probing_report(monkeypatch, out)
    assert main(["run", str(study_file), "--out", str(out), "--workers", "1", "--json"]) == 0
    capsys.readouterr()
    (msg,) = seen
    assert msg.startswith(f"study folder {out} is in use by pid {os.getpid()} ")
    assert _probe(out) == "free"


def test_the_apps_run_holds_the_folder_while_it_writes_its_report(tmp_path, monkeypatch):
    from test_app_followup import FakeJob

    from app.runner import _run_work

    out = tmp_path / "out"
    seen = _probing_report(monkeypatch, out)
    text = STUDY.replace("HOLD", 'hold = "none"')
    _run_work(FakeJob(), text, "k.toml", str(TESTS), str(out), 1)
    (msg,) = seen
    assert msg.startswith(f"study folder {out} is in use by pid {os.getpid()} ")
    assert (out / "report.html").is_file()
    assert _probe(out) == "free"
