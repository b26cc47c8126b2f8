"""End to end in a real browser: streamlit run + Debian's Chromium driven by Playwright.

Sets a factor range in the factors table, runs a short study, sees the Pareto chart and
the optimum, downloads the HTML report and checks its bytes; a replicated study (2
replicates, seeds "replicates") shows Lack-of-Fit and Pure Error on Analyze and in its
report; a small robust study (a known function of control and noise factors instead of
the simulation) shows its robust optimum beside the nominal one on Optimize. Every
request the pages make is recorded: any host but the app's own server fails the test
(the app works offline). The server binds to 127.0.0.1 on a free port and is always
killed. Skipped (with the reason) only when /usr/bin/chromium or Playwright's Python
package is missing.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(workdir: Path, port: int, path: tuple[Path, ...] = ()) -> subprocess.Popen:
    """``streamlit run app/main.py`` headless on 127.0.0.1:port, cwd ``workdir``;
    ``path``: folders put before the import path (e.g. a test evaluator's)."""
    env = dict(os.environ)
    env["DAMPERLAB_STUDIES"] = str(workdir / "studies")
    if path:
        env["PYTHONPATH"] = os.pathsep.join(
            [*map(str, path), *filter(None, [env.get("PYTHONPATH")])]
        )
    from engine.cli.app import server_flags

    cmd = [
        sys.executable, "-m", "streamlit", "run", str(ROOT / "app" / "main.py"),
        "--server.port", str(port), "--server.address", "127.0.0.1",
        "--server.fileWatcherType", "none", *server_flags(),  # as `damperlab app` starts it
    ]  # fmt: skip
    log = open(workdir / "server.log", "wb")
    proc = subprocess.Popen(
        cmd, cwd=workdir, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
    )
    proc.log_path = workdir / "server.log"
    return proc


def _print_server_log(proc: subprocess.Popen, lines: int = 60) -> None:
    path = getattr(proc, "log_path", None)
    if path is None or not Path(path).exists():
        return
    tail = Path(path).read_text(encoding="utf-8", errors="replace").splitlines()[-lines:]
    print(f"--- the last {len(tail)} lines of {path} ---", *tail, sep="\n")


def wait_healthy(port: int, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    """Poll /_stcore/health until the server answers ok."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"streamlit exited with {proc.returncode}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/_stcore/health", timeout=2) as r:
                if r.read().strip() == b"ok":
                    return
        except OSError:
            time.sleep(0.3)
    raise TimeoutError("streamlit did not become healthy")


def stop_server(proc: subprocess.Popen) -> None:
    """Kill the server's process group (the server and its worker processes); when a test
    is failing (called from its ``finally``), print the end of the server's log first
    (pytest shows it under the failure)."""
    if sys.exc_info()[0] is not None:
        _print_server_log(proc)
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)


def settle(page, timeout: float = 60_000) -> None:
    """Wait until the script run finished."""
    page.wait_for_selector(
        "[data-testid='stApp'][data-test-script-state='notRunning']", timeout=timeout
    )
    page.wait_for_timeout(300)


def goto_page(page, title: str) -> None:
    """Click a page in the sidebar navigation."""
    page.locator("[data-testid='stSidebarNav'] a").filter(has_text=title).first.click()
    settle(page)


def set_number(page, label: str, value: str) -> None:
    """Type into the number input with this label and commit it."""
    box = page.get_by_label(label, exact=True)
    box.fill(value)
    box.press("Enter")
    settle(page)


def edit_grid_cell(page, grid_index: int, row: int, col: int, value: str) -> None:
    """Type a value into a data-editor cell (glide grid: select by click, move by keys)."""
    grid = page.locator("[data-testid='stDataFrame']").nth(grid_index)
    grid.scroll_into_view_if_needed()
    box = grid.bounding_box()
    page.mouse.click(box["x"] + 40, box["y"] + 35 + 17)  # first column of the first row
    page.wait_for_timeout(400)  # the grid takes the focus (a key pressed before is lost)
    for key in ["ArrowDown"] * row + ["ArrowRight"] * col:
        page.keyboard.press(key)
        page.wait_for_timeout(100)
    page.keyboard.press("Enter")  # open the cell editor on the current value
    page.wait_for_timeout(400)  # the overlay editor mounts asynchronously
    page.keyboard.press("Control+A")
    page.keyboard.type(value, delay=60)
    page.wait_for_timeout(200)
    page.keyboard.press("Enter")
    settle(page)


def edit_grid_cell_until(
    page,
    grid_index: int,
    row: int,
    col: int,
    value: str,
    shows: str,
    attempts: int = 3,
    timeout: float = 60_000,
) -> None:
    """:func:`edit_grid_cell`, then wait until the page's text includes ``shows`` (the
    edit's visible effect). When it does not show (on a loaded machine a key can be lost
    and the value land in the next cell: CI typed a low instead of a high), the page is
    loaded again, which opens a new session on the default study, and the edit is typed
    again. Fails with the page's text when it never shows."""
    condition = f"() => document.body.innerText.includes({shows!r})"
    for attempt in range(attempts):
        edit_grid_cell(page, grid_index, row, col, value)
        try:
            page.wait_for_function(condition, timeout=timeout)
            return
        except Exception:
            if attempt == attempts - 1:
                text = page.inner_text("body")
                raise AssertionError(
                    f"{shows!r} never showed after typing {value!r} into grid {grid_index} "
                    f"cell ({row}, {col}) {attempts} times; the page shows:\n{text[:4000]}"
                ) from None
            page.keyboard.press("Escape")
            page.reload()  # a new session: the edit starts again from the default study
            settle(page)


def record_requests(page) -> list[str]:
    """Every URL the page requests from now on (appended as they happen)."""
    urls: list[str] = []
    page.on("request", lambda r: urls.append(r.url))
    return urls


def foreign(urls: list[str], port: int) -> list[str]:
    """The requests that went anywhere but the app's own server (data:/blob: are local)."""
    own = (f"http://127.0.0.1:{port}/", f"ws://127.0.0.1:{port}/", "data:", "blob:")
    return sorted({u for u in urls if not u.startswith(own)})


def choose(page, label: str, option: str, attempts: int = 3) -> None:
    """Pick ``option`` in the select box with this label (the list is opened again when
    a rerun closed it before the option showed)."""
    for attempt in range(attempts):
        settle(page)
        page.get_by_label(label, exact=True).first.click()
        item = page.get_by_role("option", name=option, exact=True)
        try:
            item.wait_for(timeout=10_000)
        except Exception:
            if attempt == attempts - 1:
                raise
            page.keyboard.press("Escape")
            continue
        item.click()
        break
    settle(page)


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.skip(f"{CHROMIUM} is not installed (apt install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
        try:
            yield b
        finally:
            b.close()


def test_set_a_range_run_a_study_see_pareto_and_optimum_download_the_report(browser, tmp_path):
    port = _free_port()
    proc = start_server(tmp_path, port)
    try:
        wait_healthy(port, proc)
        page = browser.new_page(viewport={"width": 1400, "height": 900}, accept_downloads=True)
        page.set_default_timeout(60_000)
        urls = record_requests(page)
        page.goto(f"http://127.0.0.1:{port}/")
        settle(page)
        assert page.get_by_role("heading", name="Study").first.is_visible()

        # a factor range in the factors table: Q1 high 2.1 -> 1.9 l/min (columns:
        # parameter, name, low, high)
        # the cube levels of the design preview follow the new axial level (no timing
        # test: tests/benchmarks/app_interactions.py is; a CI run timed out waiting for it)
        edit_grid_cell_until(page, 0, row=0, col=3, value="1.9", shows="Q1 0.4649")
        set_number(page, "Duration [s]", "1")
        set_number(page, "Extra centre seeds", "0")
        assert page.get_by_text("The study is valid").first.is_visible()

        goto_page(page, "Run")
        page.get_by_role("button", name="Run the study").click()
        page.get_by_text("The study finished").first.wait_for(timeout=180_000)
        settle(page)
        assert page.get_by_text("Stored, still apply").first.is_visible()

        goto_page(page, "Analyze")
        page.locator(".js-plotly-plot").filter(has_text="Pareto").first.wait_for()
        assert page.get_by_text("Coded Coefficients").first.is_visible()
        assert page.get_by_text("R-sq(pred)").first.is_visible()

        goto_page(page, "Optimize")
        page.get_by_text("The study's constrained optimum").first.wait_for()
        page.get_by_role("button", name="Optimize", exact=True).click()
        settle(page)
        page.get_by_text("Composite desirability D").first.wait_for()
        page.locator(".js-plotly-plot").filter(has_text="Optimization Plot").first.wait_for()

        goto_page(page, "Report")
        button = page.get_by_role("button", name="Download the HTML report")
        button.wait_for()
        with page.expect_download() as info:
            button.click()
        data = Path(info.value.path()).read_bytes()
        head = data[:300].lstrip().lower()
        assert head.startswith((b"<!doctype html", b"<html")), head[:60]
        assert b"plotly" in data.lower()
        assert b"Q1" in data and len(data) > 1_000_000  # plotly.js inlined: opens offline
        errors = page.locator("[data-testid='stException']").count()
        assert errors == 0
        for title in ("Surfaces", "Compare", "Study"):  # every page visited
            goto_page(page, title)
        assert urls and foreign(urls, port) == []
    finally:
        stop_server(proc)


def test_a_replicated_study_shows_lack_of_fit_and_pure_error(browser, tmp_path):
    port = _free_port()
    proc = start_server(tmp_path, port)
    try:
        wait_healthy(port, proc)
        page = browser.new_page(viewport={"width": 1400, "height": 900}, accept_downloads=True)
        page.set_default_timeout(60_000)
        urls = record_requests(page)
        page.goto(f"http://127.0.0.1:{port}/")
        settle(page)
        set_number(page, "Replicates", "2")
        choose(page, "Seeds", "replicates")
        set_number(page, "Duration [s]", "1")
        set_number(page, "Extra centre seeds", "0")
        assert page.get_by_text("The study is valid").first.is_visible()

        goto_page(page, "Run")
        page.get_by_role("button", name="Run the study").click()
        page.get_by_text("The study finished").first.wait_for(timeout=400_000)
        settle(page)
        assert page.get_by_text("31 planned run(s) and 1 confirmation run(s)").first.is_visible()

        goto_page(page, "Analyze")
        page.locator(".js-plotly-plot").filter(has_text="Pareto").first.wait_for()
        assert page.get_by_text("blocks: Replicate").first.is_visible()
        page.get_by_text("Session text (as MiniTab prints it)").click()
        session = page.locator("[data-testid='stCode']").filter(has_text="Analysis of Variance")
        session.first.wait_for()
        text = session.first.inner_text()
        assert "Lack-of-Fit" in text and "Pure Error" in text, text
        assert "nan" not in text.lower() and "+ -" not in text and "e-0" not in text

        goto_page(page, "Surfaces")
        page.locator(".js-plotly-plot").first.wait_for()
        goto_page(page, "Optimize")
        page.get_by_text("The study's constrained optimum").first.wait_for()

        goto_page(page, "Report")
        button = page.get_by_role("button", name="Download the HTML report")
        button.wait_for()
        with page.expect_download() as info:
            button.click()
        data = Path(info.value.path()).read_bytes()
        assert data.count(b"Lack-of-Fit") >= 6 and data.count(b"Pure Error") >= 6
        assert page.locator("[data-testid='stException']").count() == 0
        assert foreign(urls, port) == []
    finally:
        stop_server(proc)


def test_a_robust_study_shows_the_robust_optimum_beside_the_nominal_one(browser, tmp_path):
    from test_app_robust import NOISE, TINY

    (tmp_path / "studies").mkdir()
    (tmp_path / "studies" / "robust_app.toml").write_text(TINY.replace("NOISE", NOISE))
    port = _free_port()
    proc = start_server(tmp_path, port, path=(ROOT / "tests",))  # _robust_surface
    try:
        wait_healthy(port, proc)
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.set_default_timeout(60_000)
        urls = record_requests(page)
        page.goto(f"http://127.0.0.1:{port}/")
        settle(page)
        choose(page, "Open a study from the studies folder", "robust_app.toml")
        buttons = page.locator("[data-testid^='stBaseButton']")
        buttons.filter(has_text=re.compile(r"^Open$")).first.click()
        settle(page)
        page.get_by_text("36 noise-array runs").first.wait_for()

        goto_page(page, "Run")
        page.get_by_text("noise array 36 / 0 / 36").first.wait_for()
        page.get_by_role("button", name="Run the study").click()
        page.get_by_text("The study finished").first.wait_for(timeout=240_000)
        settle(page)

        goto_page(page, "Optimize")
        page.get_by_text("Robust optimum beside the nominal one").first.wait_for()
        for text in ("Nominal optimum", "Robust optimum", "over 8 noise samples (Monte Carlo)",
                     "(propagation of error)", "Feasible by the prediction"):  # fmt: skip
            page.get_by_text(text).first.wait_for()
        assert page.get_by_text("P(gain > 1.5 dB) =").count() == 2  # both optima
        plots = page.locator(".js-plotly-plot")
        plots.filter(has_text="Gain over the baseline under the noise").first.wait_for()
        plots.filter(has_text="Predicted gain over the noise").first.wait_for()
        assert page.locator("[data-testid='stException']").count() == 0
        assert foreign(urls, port) == []
    finally:
        stop_server(proc)
