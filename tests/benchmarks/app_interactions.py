"""Browser benchmark of the workbench's interactions on the shipped study (issue 17).

Run on demand (needs /usr/bin/chromium and Playwright):

    PYTHONPATH=$PWD .venv/bin/python tests/benchmarks/app_interactions.py [--repeat 5]
        [--workdir DIR]   # a folder to reuse: its out/piston_intake_valve store is loaded

Starts ``streamlit run app/main.py`` on a free localhost port in the work folder, runs
the shipped study from the Run page (or loads the stored runs when the folder already
has them), then times each interaction from the widget change to the end of Streamlit's
rerun: a MutationObserver on the app's ``data-test-script-state`` records when the page's
running indicator goes away, and the time is the last "notRunning" after the change
minus the moment of the change (fragment reruns count the same). The moment of the
change is the last click or key press the page received before its rerun started (the
click on the option of a select box, not the one that opened its list; the Enter that
commits a typed number; the arrow key that moves a slider), recorded by a listener in
the page, so Playwright's own time to find and open a widget is not counted. Printed per
interaction: the median of ``--repeat`` repetitions (and min, max), each repetition a
real change (alternating between two values so nothing is a no-op). Opening Optimize is
timed from the click in the navigation, coming from Surfaces each time (the way back is
not timed). Target: every median under 0.5 s on an otherwise idle machine. Printed
beside it: "drawn", the median time until the page stopped changing (the browser may
still draw a plotly figure after the rerun ended: what the eye waits for; a WebGL
canvas's pixels are not seen), and the CPU seconds the server and the browser spent on
the interaction (from /proc: what it costs whatever else the machine runs). The
machine's load and the time of a plain Python loop are printed at the start and end.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from test_app_browser import (  # noqa: E402
    ARGS,
    CHROMIUM,
    _free_port,
    goto_page,
    settle,
    start_server,
    stop_server,
    wait_healthy,
)

OBSERVER = """() => {
  window.__runs = [];
  window.__inputs = [];
  const app = document.querySelector("[data-testid='stApp']");
  new MutationObserver(() => {
    window.__runs.push([app.getAttribute("data-test-script-state"), performance.now()]);
  }).observe(app, {attributes: true, attributeFilter: ["data-test-script-state"]});
  window.__dom = [];
  new MutationObserver(() => window.__dom.push(performance.now())).observe(
    document.querySelector("[data-testid='stMain']") || app,
    {childList: true, subtree: true, attributes: true, characterData: true});
  for (const kind of ["click", "keydown"]) {
    window.addEventListener(kind, () => window.__inputs.push(performance.now()), true);
  }
}"""


def change_moment(t_action: float, inputs: list[float], runs: list) -> float:
    """The moment of the widget change (ms, the page's clock): the last click or key press
    at or after ``t_action`` (when the action began) and before the first rerun started
    after it; ``t_action`` itself when the page saw no such event."""
    started = [t for s, t in runs if s == "running" and t >= t_action]
    first = min(started) if started else float("inf")
    before = [t for t in inputs if t_action <= t <= first]
    return max(before) if before else t_action


def machine_speed_s(repeat: int = 5) -> float:
    """Median seconds of a 3-million-step pure-Python loop: the speed the shared machine
    gives this process now. The load average misses a busy host: on 16 Dec two runs ten
    minutes apart, both at load 0.4, differed by up to 2x, and this loop took 0.285 s right
    after the slow one against 0.211 s later. Read the interactions against it."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        s = 0
        for k in range(3_000_000):
            s += k
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def cpu_by_group() -> dict[str, float]:
    """CPU time (user + system, s) used so far by this process's descendants, by group:
    ``server`` (the Streamlit server and its worker processes), ``browser`` (Chromium)
    and ``driver`` (Playwright's node driver); Linux /proc, empty elsewhere.

    Unlike the wall time, the CPU an interaction costs hardly depends on what else the
    machine runs: on an idle two-core machine the wall time is about this much (the
    server's script run and the browser's drawing mostly follow each other)."""
    try:
        tick = os.sysconf("SC_CLK_TCK")
        procs = {}
        for d in Path("/proc").iterdir():
            if d.name.isdigit():
                try:
                    f = (d / "stat").read_text().rsplit(")", 1)[1].split()
                    cmd = (d / "cmdline").read_bytes().split(b"\0")
                except OSError:
                    continue
                procs[int(d.name)] = (int(f[1]), (int(f[11]) + int(f[12])) / tick, cmd)
    except (OSError, ValueError):
        return {}
    out = {"server": 0.0, "browser": 0.0, "driver": 0.0}
    frontier = [(os.getpid(), None)]
    seen: set[int] = set()
    while frontier:
        parent, group = frontier.pop()
        for pid, (ppid, cpu, cmd) in procs.items():
            if ppid != parent or pid in seen:
                continue
            seen.add(pid)
            text = b" ".join(cmd)
            if b"chrom" in text:  # Chromium is started by the driver
                g = "browser"
            elif group is not None:
                g = group
            else:
                g = "server" if b"streamlit" in text else "driver"
            out[g] += cpu
            frontier.append((pid, g))
    return out


def cpu_seconds() -> float:
    """The CPU seconds of :func:`cpu_by_group`, summed (NaN where /proc is missing)."""
    groups = cpu_by_group()
    return sum(groups.values()) if groups else float("nan")


FRAMES: list[float] = []  # when each websocket message from the server arrived (perf_counter)
IDLE = {"cpu_per_s": 0.0}  # CPU seconds per second that watching an idle page costs


def measure_idle(page, seconds: float = 3.0) -> float:
    """CPU seconds per second the server, the driver and the browser spend while this
    script polls a page that does nothing (subtracted from each interaction's CPU)."""
    cpu0, t0 = cpu_seconds(), time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        page.evaluate("() => [window.__runs, window.__inputs, performance.now()]")
        page.wait_for_timeout(50)
    IDLE["cpu_per_s"] = (cpu_seconds() - cpu0) / (time.perf_counter() - t0)
    return IDLE["cpu_per_s"]


def timed(
    page, action, quiet_ms: float = 400.0, timeout_s: float = 120.0, retry_s: float = 10.0
) -> tuple[float, dict[str, float]]:
    """Seconds from the widget change ``action()`` makes to the last end of a rerun it
    caused, and a dict: the CPU seconds used meanwhile by group (:func:`cpu_by_group`,
    and ``total`` less what watching an idle page costs) and ``drawn_s``, the seconds
    from the change to the last change of the page (the browser may draw a figure after
    the rerun ended; a WebGL canvas's pixels are not seen, its element's are).

    A change the page did not take (no rerun started within ``retry_s``: on a busy machine
    a click can land while the widget is being drawn again) is made again, twice at most;
    the time counts from the change that started the rerun.
    """
    page.evaluate("() => { window.__runs = []; window.__inputs = []; window.__dom = []; }")
    t_action = page.evaluate("() => performance.now()")
    cpu0, wall0 = cpu_by_group(), time.perf_counter()
    action()
    tries = 1
    started = time.time()
    deadline = started + timeout_s
    runs: list = []
    while time.time() < deadline:
        runs, inputs, dom, now = page.evaluate(
            "() => [window.__runs, window.__inputs, window.__dom, performance.now()]"
        )
        change = change_moment(t_action, inputs, runs)
        ends = [t for s, t in runs if s == "notRunning" and t > change]
        if ends and runs[-1][0] == "notRunning" and now - runs[-1][1] > quiet_ms:
            end = max(ends)
        elif (
            not ends
            and time.time() - started > 1.5
            and any(t > wall0 for t in FRAMES)
            and [t for t in dom if t > change]
        ):
            # a rerun so short that the page never showed it running (a fragment's): the
            # server sent its messages, and it ended with the last change it made to the page
            end = max(dom)
            if now - end < quiet_ms:
                page.wait_for_timeout(50)
                continue
        elif not ends and time.time() - started > retry_s and tries < 3:
            t_action = page.evaluate("() => performance.now()")
            action()
            tries += 1
            started = time.time()
            continue
        else:
            page.wait_for_timeout(50)
            continue
        # the browser may go on drawing (plotly) after the rerun ended: wait until the
        # page has not changed for quiet_ms either, and record when it last changed
        last = max([t for t in dom if t > change], default=end)
        if now - last < quiet_ms:
            page.wait_for_timeout(50)
            continue
        cpu1 = cpu_by_group()
        idle = IDLE["cpu_per_s"] * (time.perf_counter() - wall0)
        cpu = {g: cpu1[g] - cpu0.get(g, 0.0) for g in cpu1}
        cpu["total"] = sum(cpu.values()) - idle
        cpu["drawn_s"] = (max(last, end) - change) / 1000.0
        return (end - change) / 1000.0, cpu
    raise TimeoutError(f"the rerun did not end (tries {tries}, states {runs[-5:]})")


def choose(page, label: str, option: str) -> None:
    page.get_by_label(label, exact=True).first.click()
    page.get_by_role("option", name=option, exact=True).click()


def type_number(page, label: str, value: str) -> None:
    box = page.get_by_label(label, exact=True).first
    box.fill(value)
    box.press("Enter")


def nav(page, title: str):
    """An action: click a page in the sidebar."""
    return lambda: (
        page.locator("[data-testid='stSidebarNav'] a").filter(has_text=title).first.click()
    )


def pick(page, label: str, option: str):
    """An action: choose ``option`` in the select box ``label``."""
    return lambda: choose(page, label, option)


def typed(page, label: str, value: str):
    """An action: type ``value`` into the number input ``label``."""
    return lambda: type_number(page, label, value)


def click_text(page, text: str):
    """An action: click the element with this exact text."""
    return lambda: page.get_by_text(text, exact=True).first.click()


def bench(name: str, page, actions, repeat: int, before=None) -> float:
    """Time ``repeat`` actions (cycling through ``actions``); ``before(page)``, untimed,
    runs ahead of each one. Prints the median wall time (min, max) and the median CPU
    seconds of the server and the browser (less what watching an idle page costs)."""
    times, cpus = [], []
    for i in range(repeat):
        if before is not None:
            before(page)
        t, c = timed(page, actions[i % len(actions)])
        times.append(t)
        cpus.append(c)
    med = statistics.median(times)

    def cpu(group: str) -> float:
        return statistics.median(c.get(group, float("nan")) for c in cpus)

    print(
        f"{name:46s} median {med:6.3f} s  (min {min(times):.3f}, max {max(times):.3f}, "
        f"n={repeat}); drawn {cpu('drawn_s'):.3f} s; CPU {cpu('total'):.2f} s "
        f"(server {cpu('server'):.2f}, browser {cpu('browser'):.2f})",
        flush=True,
    )
    return med


def load_stored(page, attempts: int = 3) -> None:
    """Press "Load stored results" until the sidebar counts the runs for analysis (a rerun
    of the page, e.g. the held-force check finishing, can swallow the first click)."""
    for attempt in range(attempts):
        settle(page)
        page.get_by_role("button", name="Load stored results").first.click()
        try:
            page.get_by_text("Runs for analysis").first.wait_for(timeout=20_000)
            settle(page)
            return
        except Exception:
            if attempt == attempts - 1:
                raise


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--workdir", type=Path, default=None)
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    work = args.workdir or Path(tempfile.mkdtemp(prefix="damperlab-bench-"))
    (work / "studies").mkdir(parents=True, exist_ok=True)
    port = _free_port()
    proc = start_server(work, port)
    print(f"work folder {work}; load average {os.getloadavg()[0]:.2f}", flush=True)
    print(f"machine speed: a 3M-step Python loop takes {machine_speed_s():.3f} s", flush=True)
    try:
        wait_healthy(port, proc)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.set_default_timeout(120_000)
            page.on(
                "websocket",
                lambda ws: ws.on("framereceived", lambda _: FRAMES.append(time.perf_counter())),
            )
            page.goto(f"http://127.0.0.1:{port}/")
            settle(page)
            goto_page(page, "Run")
            either = re.compile("Load stored results|Run the study")
            page.get_by_role("button", name=either).first.wait_for()
            stored = page.get_by_role("button", name="Load stored results")
            if stored.count():
                load_stored(page)
            else:
                page.get_by_role("button", name="Run the study").click()
                page.get_by_text("The study finished").first.wait_for(timeout=900_000)
                settle(page)
            page.evaluate(OBSERVER)
            r = args.repeat
            idle = measure_idle(page)
            print(f"watching an idle page costs {idle:.3f} CPU s/s (subtracted)", flush=True)

            goto_page(page, "Analyze")
            responses = [pick(page, "Response", "Fc_0.3"), pick(page, "Response", "vibration")]
            bench("Analyze: switch response", page, responses, r)
            bench(
                "Analyze: backward elimination on/off",
                page,
                [click_text(page, "Backward elimination")],
                r,
            )

            goto_page(page, "Surfaces")
            holds = [typed(page, "P2 [bar], typed", "3.25"), typed(page, "P2 [bar], typed", "2.5")]
            bench("Surfaces: type a hold value (P2)", page, holds, r)
            bench("Surfaces: switch response", page, responses, r)
            views = [
                click_text(page, "Contour + 3D surface"),
                click_text(page, "Contour sub-surfaces"),
            ]
            bench("Surfaces: switch view", page, views, r)

            bench(
                "Optimize: open the page (from Surfaces)",
                page,
                [nav(page, "Optimize")],
                r,
                before=lambda pg: goto_page(pg, "Surfaces"),
            )
            slider = page.get_by_role("slider").first
            slider.scroll_into_view_if_needed()
            moves = [lambda: slider.press("ArrowRight"), lambda: slider.press("ArrowLeft")]
            bench("Optimize: move a setting (optimization plot)", page, moves, r)

            goto_page(page, "Report")
            t0 = time.perf_counter()
            page.get_by_role("button", name="Write the report").click()
            page.get_by_text("The report was written in").first.wait_for(timeout=300_000)
            took = time.perf_counter() - t0
            print(f"{'Report: write the report (until it says so)':48s} {took:6.3f} s", flush=True)
            browser.close()
    finally:
        stop_server(proc)
        print(f"load average at the end {os.getloadavg()[0]:.2f}")
        print(f"machine speed at the end: {machine_speed_s():.3f} s for the same loop")


if __name__ == "__main__":
    main()
