"""``damperlab follow-up OUT_DIR``: follow-up designs around the optimum until it is confirmed."""

from __future__ import annotations

import argparse

HELP = "follow the optimum of a study with new designs in smaller regions until it is confirmed"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options."""
    from engine.study.followup import DEFAULT_RADIUS, DESIGNS, MAX_STAGES, MIN_RADIUS, TOL

    parser.add_argument("out_dir", metavar="OUT_DIR", help="the study's output folder")
    parser.add_argument(
        "--radius",
        type=float,
        default=DEFAULT_RADIUS,
        metavar="R",
        help=f"half-width of the first follow-up region, coded (default {DEFAULT_RADIUS})",
    )
    parser.add_argument(
        "--min-radius",
        type=float,
        default=MIN_RADIUS,
        metavar="R",
        help=f"smallest region half-width, coded (default {MIN_RADIUS})",
    )
    parser.add_argument(
        "--design", choices=DESIGNS, default="ccd", help="CCD (default) or D-optimal runs"
    )
    parser.add_argument(
        "--beyond",
        action="store_true",
        help="let the regions leave the study's ranges (up to the parameters' allowed ranges)",
    )
    parser.add_argument(
        "--max-stages",
        type=int,
        default=MAX_STAGES,
        metavar="N",
        help=f"most stages, the study included (default {MAX_STAGES})",
    )
    parser.add_argument(
        "--tol",
        type=float,
        default=TOL,
        metavar="D",
        help=f"converged when the optimum moves at most D coded between stages (default {TOL})",
    )
    parser.add_argument(
        "--workers", type=int, metavar="N", help="worker processes (default: all cores)"
    )
    parser.add_argument("--json", action="store_true", help="print the stages as one JSON object")


def run(args: argparse.Namespace) -> int:
    """Run the stages, write ``followup.json`` into the folder, print them."""
    from pathlib import Path

    from engine.cli._common import print_json
    from engine.errors import StudyError
    from engine.io import dumps, write_text_atomic
    from engine.study.folder import study_of_dir
    from engine.study.followup import follow_up
    from engine.study.lock import RETRY_ADVICE, study_lock

    if args.workers is not None and args.workers < 1:
        raise StudyError(f"--workers {args.workers}: must be >= 1")
    if args.max_stages < 2:
        raise StudyError(f"--max-stages {args.max_stages}: must be >= 2")
    study = study_of_dir(args.out_dir)
    with study_lock(args.out_dir, advice=RETRY_ADVICE):  # the runs and followup.json
        res = follow_up(
            study,
            args.out_dir,
            radius=args.radius,
            min_radius=args.min_radius,
            design=args.design,
            beyond=args.beyond,
            max_stages=args.max_stages,
            tol=args.tol,
            workers=args.workers,
        )
        d = res.to_dict()
        write_text_atomic(Path(args.out_dir) / "followup.json", dumps(d, indent=1))
    if args.json:
        print_json(d)
        return 0
    m = study.goals.minimize
    print(f"stage  design     radius  runs  new  {m:>10s}  confirmed  holds  interior  moved")
    for s in d["stages"]:
        opt = s["optimum"] or {}
        pred = (opt.get("predicted") or {}).get(m)
        conf = (s["confirmed"] or {}).get(m)
        print(
            f"{s['stage']:5d}  {s['design']:9s}  {s['region']['radius']:6.3g}  {s['n_runs']:4d}  "
            f"{s['n_simulated']:3d}  {_num(pred):>10s}  {_num(conf):>9s}  "
            f"{_yes(s['holds_limits']):5s}  {_yes(s['interior']):8s}  {_num(s.get('moved'))}"
        )
    final = d["stages"][-1]
    settings = ", ".join(
        f"{k} = {v:.4g}" for k, v in (final["optimum"] or {}).get("settings", {}).items()
    )
    print(f"stopped: {d['stopped']}; final optimum: {settings}")
    if d.get("best_stage") is not None and d["best_stage"] != final["stage"]:
        print(f"best confirmed (every limit held): stage {d['best_stage']}")
    print(f"simulated {d['simulated']}, reused {d['cached']} stored; followup.json written")
    return 0


def _num(v) -> str:
    return "–" if v is None else f"{v:.4g}"


def _yes(v) -> str:
    return "–" if v is None else ("yes" if v else "no")
