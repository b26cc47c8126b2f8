"""``damperlab run``: a study file -> simulations -> fits -> optimum -> confirmation -> report."""

from __future__ import annotations

import argparse
import sys

HELP = "run a study (default: the paper's piston intake valve study) and write its report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options."""
    parser.add_argument(
        "study",
        nargs="?",
        metavar="STUDY.toml",
        help="study file (default: the packaged piston_intake_valve study)",
    )
    parser.add_argument(
        "--executor",
        choices=("local", "dask"),
        default="local",
        help="local processes (default) or Dask distributed",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="Dask scheduler to join, e.g. tcp://10.0.0.5:8786 (else a LocalCluster)",
    )
    parser.add_argument(
        "--workers", type=int, metavar="N", help="worker processes (default: all cores)"
    )
    parser.add_argument("--out", metavar="DIR", help="output folder (default ./out/<study name>)")
    parser.add_argument(
        "--images", action="store_true", help="also PNG figures and report.pdf (needs Chromium)"
    )
    parser.add_argument("--no-report", action="store_true", help="skip the report")
    parser.add_argument(
        "--retry-failed", action="store_true", help="simulate runs stored as failed again"
    )
    parser.add_argument(
        "--repair",
        action="store_true",
        help="drop stored runs that cannot be read (simulated again); move a store SQLite "
        "cannot read aside and start a new one with every readable run",
    )
    parser.add_argument(
        "--wait",
        action="store_true",
        help="wait for another process running in the same --out folder instead of refusing",
    )
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def run(args: argparse.Namespace) -> int:
    """Run the study and print its summary."""
    import time
    from pathlib import Path

    started = time.perf_counter()

    from engine.errors import StudyError
    from engine.study.lock import study_lock
    from engine.study.outputs import (
        default_out_dir,
        forget_outputs,
        prepare_out_dir,
        record_outputs,
    )
    from engine.study.spec import default_study_path, load_study

    if args.workers is not None and args.workers < 1:
        raise StudyError(f"--workers {args.workers}: must be >= 1")
    if args.scheduler and args.executor != "dask":
        raise StudyError("--scheduler needs --executor dask")
    study = load_study(args.study if args.study else default_study_path())
    out = Path(args.out) if args.out else default_out_dir(study)
    prepare_out_dir(out)
    report = not args.no_report
    reuse = not (args.images or args.retry_failed or args.repair)
    # one writer from the first file to the last: the runs, the report and summary.json
    with study_lock(out, wait=args.wait, waiting=_say_waiting):
        if reuse and (s := reused_summary(study, out, report, started)) is not None:
            return _print(s, args.json)
        forget_outputs(out)
        from engine.report import write_study_outputs
        from engine.study.pipeline import run_pipeline

        outcome = run_pipeline(
            study,
            out,
            executor=args.executor,
            workers=args.workers,
            scheduler=args.scheduler,
            bar=not args.json,
            retry_failed=args.retry_failed,
            repair=args.repair,
        )
        for line in outcome.repairs:
            print(f"damperlab run: repair: {line}", file=sys.stderr)
        s = write_study_outputs(outcome, report=report, images=args.images, started=started)
        if reuse and outcome.stats.lost == 0:
            record_outputs(study, out, report=report)
    return _print(s, args.json)


def reused_summary(study, out, report: bool, started: float) -> dict | None:
    """The summary of an unchanged study's run whose outputs are up to date
    (:mod:`engine.study.outputs`): the earlier one with this run's entries, written to
    ``summary.json``; None when the study must run."""
    import time

    from engine.io import dumps, write_text_atomic
    from engine.study.outputs import reusable_summary

    t0 = time.perf_counter()
    s = reusable_summary(study, out, report=report)
    if s is None:
        return None
    now = time.perf_counter()
    s["cached"] = int(s["cached"]) + int(s["simulated"])
    s["simulated"] = s["lost"] = 0
    s["wall_s"] = now - started
    s["timings"] = {"simulate_s": round(now - t0, 4), "analyse_s": 0.0, "report_s": 0.0,
                    "total_s": round(now - started, 4)}  # fmt: skip
    s["reused_outputs"] = True
    write_text_atomic(out / "summary.json", dumps(s, indent=2))
    return s


def _print(s: dict, as_json: bool) -> int:
    from engine.cli._common import print_json

    if as_json:
        print_json(s)
    else:
        print_summary(s)
    return 0


def _say_waiting(holder: str) -> None:
    print(f"damperlab run: waiting for {holder} (--wait)", file=sys.stderr, flush=True)


def print_summary(s: dict) -> None:
    """The human-readable summary of a study run."""
    from engine.study.robust_results import robust_text

    print(
        f"study {s['study']}: {s['n_runs']} runs ({s['n_design_runs']} design, "
        f"{s['n_scatter_runs']} extra centre seeds), {s['n_failed']} failed; simulated "
        f"{s['simulated']}, reused {s['cached']} stored; {s['wall_s']:.1f} s"
    )
    for f in s.get("failed") or []:
        print(f"  failed {f['run']}: {f['message']}")
    if s["responses"]:
        print("fits:")
    for name, r in s["responses"].items():
        if r.get("fitted"):
            print(
                f"  {name:12s} R-sq {r['R-sq']:6.2f} %  R-sq(adj) {r['R-sq(adj)']:6.2f} %  "
                f"R-sq(pred) {_pct(r.get('R-sq(pred)'))}  S {r['S']:.4g}"
            )
        else:
            print(f"  {name:12s} not fitted: {r.get('reason')}")
    opt = s.get("optimum")
    if opt:
        settings = ", ".join(f"{k} = {v:.4g}" for k, v in opt["settings"].items())
        print(
            f"optimum ({'feasible' if opt['feasible'] else 'INFEASIBLE'}; binding: "
            f"{', '.join(opt['active']) or 'none'}): {settings}"
        )
        for i, c in enumerate(opt.get("corrections") or [], start=1):
            offs = ", ".join(f"{k} {v:+.3g}" for k, v in c["offsets"].items())
            print(f"  confirmation {i} broke a force limit (max {c['max_force_change_pct']:.2f} %)"
                  f": forces corrected by {offs}, solved and confirmed again")  # fmt: skip
        conf = opt.get("confirmed") or {}
        for name, p in opt["predicted"].items():
            c = conf.get(name)
            print(f"  {name:12s} predicted {p:10.4g}   confirmed {_num(c)}")
    comp = s.get("comparison")
    if comp and comp.get("delta_minimized") is not None:
        sc = (s.get("scatter") or {}).get("responses", {}).get(comp["minimized"])
        scat = f" (seed-to-seed scatter {sc['std']:.2f} {sc['unit']})" if sc else ""
        print(
            f"{comp['minimized']}: optimum - original = {comp['delta_minimized']:+.2f} "
            f"{comp['unit']}{scat}; damping force change max "
            f"{comp['max_abs_force_deviation_pct']:.2f} % "
            f"({'within' if comp['within_tolerance'] else 'OUTSIDE'} tolerance)"
        )
    if s.get("screening"):
        print_screening(s["screening"])
    for note in s.get("notes") or []:
        print(f"note: {note}")
    for line in robust_text(s.get("robust")):
        print(line)
    if s.get("reused_outputs"):
        print("outputs up to date (study, runs and code unchanged): analysis and report reused")
    if s.get("report"):
        print(f"report: {s['report']}")


def print_screening(sc: dict) -> None:
    """The screening lines: per response its active factors and largest effects (the
    groups are the closing note of the pipeline)."""
    print(f"screening ({sc['analysis']}, alpha = {sc['significance']:g}):")
    for name, r in sc["responses"].items():
        if not r["fitted"]:
            print(f"  {name:12s} not fitted: {r['reason']}")
            continue
        top = sorted(r["main"], key=lambda m: m["Rank"])[:3]
        largest = ", ".join(f"{m['Term']} {m['Effect']:+.3g}" for m in top)
        print(
            f"  {name:12s} active: {', '.join(r['active']) or 'none':40s} "
            f"largest effects: {largest} {r['unit']}"
        )


def _pct(v) -> str:
    return "     –  " if v is None else f"{v:6.2f} %"


def _num(v) -> str:
    return "–" if v is None else f"{v:.4g}"
