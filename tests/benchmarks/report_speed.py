"""Speed of the study report (issue 12 item 2): this code against a baseline, in one run.

Per repeat, this code and the baseline alternate (so a change of the machine's load hits
both alike), each in fresh processes on its own copy of the study folder:

- ``report_s`` / ``report_cpu_s``: ``engine.report.write_report`` after the analysis, in a
  process (the imports the report triggers included; the CPU seconds are the one-core
  figure on a loaded machine), and ``report_bytes``;
- ``report_cmd_s`` / ``report_cmd_cpu_s``: ``damperlab report OUT --json`` end to end,
  with the ``timings`` it prints (``report_cmd_analyse_s``, ``report_cmd_report_s``).

Printed: the medians of ``--repeat`` repeats, the ratio baseline / new, and the load
(``os.getloadavg``) before and after. The baseline is another checkout of the code
(``--baseline-src``, e.g. ``git archive <commit> | tar -x -C ../base``); the store is
shared when the model code is the same (else give ``--baseline-store``). Usage, from the
repository root::

    PYTHONPATH=$PWD python tests/benchmarks/report_speed.py --store out/piston_intake_valve \\
        --baseline-src ../base --repeat 5
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from analysis_speed import SNIPPETS, _cmd, _run, _timings

ROOT = Path(__file__).resolve().parents[2]


def one(src: Path, folder: Path, work: Path) -> dict[str, float]:
    """One repeat of every figure for the code at ``src`` on ``folder``."""
    d = json.loads(_run(src, ["-c", SNIPPETS["analyse_report"], str(folder)], work)[1])
    res = {k: d[k] for k in ("report_s", "report_cpu_s", "report_bytes")}
    rep = ["-m", "engine", "report", str(folder), "--json"]
    c, out = _cmd(src, rep, work, "report_cmd_s")
    return {**res, **c, **_timings("report_cmd", out)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", type=Path, required=True, help="study folder (damperlab run)")
    ap.add_argument("--src", type=Path, default=ROOT, help="this code (default: this checkout)")
    ap.add_argument("--baseline-src", type=Path, help="the baseline's code")
    ap.add_argument("--baseline-store", type=Path, help="its study folder (default: --store)")
    ap.add_argument("--repeat", type=int, default=5)
    ns = ap.parse_args(argv)
    print(f"load before: {os.getloadavg()}  (cores: {os.cpu_count()})", flush=True)
    work = Path(tempfile.mkdtemp(prefix="report_speed_"))
    codes = {"new": (ns.src, ns.store)}
    if ns.baseline_src:
        codes["baseline"] = (ns.baseline_src, ns.baseline_store or ns.store)
    samples: dict[str, dict[str, list[float]]] = {k: {} for k in codes}
    try:
        folders = {}
        for name, (_, store) in codes.items():
            folders[name] = work / name
            shutil.copytree(store, folders[name])
        for i in range(ns.repeat):
            for name, (src, _) in codes.items():
                for k, v in one(src, folders[name], work).items():
                    samples[name].setdefault(k, []).append(float(v))
            print(f"repeat {i + 1}/{ns.repeat} done, load {os.getloadavg()[0]:.2f}", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"load after:  {os.getloadavg()}")
    new = {k: statistics.median(v) for k, v in samples["new"].items()}
    base = {k: statistics.median(v) for k, v in samples.get("baseline", {}).items()}
    print(f"medians of {ns.repeat} repeats (fresh processes)")
    print(f"{'figure':<26}{'new':>12}{'baseline':>12}{'base/new':>10}")
    for k, v in new.items():
        b = base.get(k)
        ratio = f"{b / v:10.2f}" if b and v else f"{'':>10}"
        bs = f"{b:12.4g}" if b is not None else f"{'':>12}"
        print(f"{k:<26}{v:12.4g}{bs}{ratio}")
    print("report_s samples (new):", [round(x, 3) for x in samples["new"]["report_s"]])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
