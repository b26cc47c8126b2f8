"""``damperlab report OUT_DIR``: the HTML report (and tables) of a study's stored runs."""

from __future__ import annotations

import argparse

HELP = "write the self-contained HTML report of a study output folder (no simulation)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options."""
    parser.add_argument("out_dir", metavar="OUT_DIR", help="the study's output folder")
    parser.add_argument(
        "--images", action="store_true", help="also PNG figures and report.pdf (needs Chromium)"
    )
    parser.add_argument("--json", action="store_true", help="print the written files as JSON")


def run(args: argparse.Namespace) -> int:
    """Write the report."""
    import time

    started = time.perf_counter()
    from engine.cli._common import print_json
    from engine.report import report_from_dir
    from engine.study.folder import study_of_dir
    from engine.study.lock import RETRY_ADVICE, study_lock

    study_of_dir(args.out_dir)  # a study folder (one line if not) before its lock
    with study_lock(args.out_dir, advice=RETRY_ADVICE):  # no report beside a running writer
        res = report_from_dir(args.out_dir, images=args.images, started=started)
    files = {
        "report": str(res["html"]),
        "xlsx": str(res["xlsx"]),
        "csv": [str(p) for p in res["csv"]],
        "png": [str(p) for p in res["png"]],
        "pdf": None if res["pdf"] is None else str(res["pdf"]),
        "skipped": res["skipped"],
        "report_bytes": res["report_bytes"],
        "timings": res["timings"],
    }
    if args.json:
        print_json(files)
    else:
        print(f"report: {files['report']}")
        print(f"tables: {files['xlsx']} and {len(files['csv'])} CSV files")
        if args.images:
            print(f"images: {len(files['png'])} PNG; pdf: {files['pdf'] or 'skipped'}")
        for what, why in files["skipped"].items():
            print(f"skipped {what}: {why}")
    return 0
