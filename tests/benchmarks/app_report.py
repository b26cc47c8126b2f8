"""The report written from the app against the CLI, in one run (issue 17: "writing the
report 7.3 s with no sign that it finished").

In one process with the app loaded (Streamlit's AppTest of app/main.py, the shipped study),
the Report page's "Write the report" is pressed ``--repeat`` times; each time is the job's
``elapsed`` (from the press to the end of ``engine.report.report_from_dir`` in its thread,
the function ``damperlab report`` calls) with the engine's own ``timings``. Between them,
``damperlab report OUT --json`` runs as a fresh process (wall time and its ``timings``).
Printed: medians, the ratio app / CLI and the machine's load. Usage, from the repository
root, with a study folder of the shipped study (``damperlab run
studies/piston_intake_valve.toml --out DIR``)::

    PYTHONPATH=$PWD python tests/benchmarks/app_report.py --store DIR --repeat 5
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", type=Path, required=True, help="study folder of the shipped study")
    ap.add_argument("--repeat", type=int, default=5)
    ns = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "tests"))
    from test_app_support import errors, new_app

    work = Path(tempfile.mkdtemp(prefix="app_report_"))
    try:
        out = work / "out" / "piston_intake_valve"
        shutil.copytree(ns.store, out)
        os.chdir(work)
        os.environ["DAMPERLAB_STUDIES"] = str(work / "studies")
        print(f"load before: {os.getloadavg()}  (cores: {os.cpu_count()})", flush=True)
        at = new_app().run()
        at.switch_page("views/report.py").run()
        assert errors(at) == [], errors(at)
        s: dict[str, list[float]] = {}
        for i in range(ns.repeat):
            at.button(key="report.write").click().run()
            job = at.session_state["jobs"]["report"]
            if not job.wait(600) or job.status != "done":
                raise SystemExit(f"the app's report job: {job.status} {job.error}")
            at.run()
            said = [m.value for m in at.success if m.value.startswith("The report was written")]
            t = job.result["timings"]
            for k, v in (
                ("app_s", job.elapsed),
                ("app_analyse_s", t["analyse_s"]),
                ("app_report_s", t["report_s"]),
            ):
                s.setdefault(k, []).append(v)
            env = {**os.environ, "PYTHONPATH": str(ROOT)}
            t0 = time.perf_counter()
            p = subprocess.run(
                [sys.executable, "-m", "engine", "report", str(out), "--json"],
                capture_output=True,
                text=True,
                env=env,
                check=True,
            )
            s.setdefault("cli_s", []).append(time.perf_counter() - t0)
            ct = json.loads(p.stdout)["timings"]
            s.setdefault("cli_analyse_s", []).append(ct["analyse_s"])
            s.setdefault("cli_report_s", []).append(ct["report_s"])
            print(f"repeat {i + 1}: app {job.elapsed:.2f} s, said {said[:1]}", flush=True)
        print(f"load after:  {os.getloadavg()}")
        med = {k: statistics.median(v) for k, v in s.items()}
        print(f"medians of {ns.repeat}")
        for k, v in med.items():
            print(f"{k:<16}{v:8.3f}")
        print(f"{'app_s / cli_s':<16}{med['app_s'] / med['cli_s']:8.2f}")
        return 0
    finally:
        os.chdir(ROOT)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
