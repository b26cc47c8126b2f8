"""``damperlab path OUT_DIR --kind steepest|ridge --steps N``: simulate a path out of the region."""

from __future__ import annotations

import argparse

HELP = "simulate points along the path of steepest descent or the minimum ridge of a study's fit"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options."""
    from engine.study.path import KINDS

    parser.add_argument("out_dir", metavar="OUT_DIR", help="the study's output folder")
    parser.add_argument(
        "--kind",
        choices=KINDS,
        default="steepest",
        help="steepest descent (Box-Wilson, default) or the minimum ridge (Draper)",
    )
    parser.add_argument("--steps", type=int, default=6, metavar="N", help="steps (default 6)")
    parser.add_argument(
        "--step",
        type=float,
        metavar="H",
        help="coded length of a step (default: the path ends at twice the design's radius)",
    )
    parser.add_argument(
        "--workers", type=int, metavar="N", help="worker processes (default: all cores)"
    )
    parser.add_argument("--json", action="store_true", help="print the points as one JSON object")


def run(args: argparse.Namespace) -> int:
    """Simulate the path, write ``path_<kind>.json`` into the folder, print the points."""
    from pathlib import Path

    from engine.cli._common import print_json
    from engine.errors import StudyError
    from engine.io import dumps, write_text_atomic
    from engine.study.folder import study_of_dir
    from engine.study.lock import RETRY_ADVICE, study_lock
    from engine.study.path import run_path

    if args.workers is not None and args.workers < 1:
        raise StudyError(f"--workers {args.workers}: must be >= 1")
    study = study_of_dir(args.out_dir)
    with study_lock(args.out_dir, advice=RETRY_ADVICE):  # the runs and path_KIND.json
        res = run_path(
            study,
            args.out_dir,
            kind=args.kind,
            steps=args.steps,
            step=args.step,
            workers=args.workers,
        )
        d = res.to_dict()
        write_text_atomic(Path(args.out_dir) / f"path_{args.kind}.json", dumps(d, indent=1))
    if args.json:
        print_json(d)
        return 0
    m = study.goals.minimize
    names = study.factor_names
    print(f"{args.kind} path, step {d['step']:.3g} coded")
    print("step  radius  " + "  ".join(f"{n:>9s}" for n in names)
          + f"  {'predicted':>9s}  {'simulated':>9s}  limits")  # fmt: skip
    for p in d["points"]:
        vals = "  ".join(f"{p['settings'][n]:9.4g}" for n in names)
        pred, sim = p["predicted"].get(m), p["simulated"].get(m)
        bad = [n for n, ok in p["within"].items() if not ok]
        lim = "held" if not bad else "breaks " + ", ".join(bad)
        print(
            f"{p['step']:4d}  {p['radius']:6.3f}  {vals}  {_num(pred):>9s}  {_num(sim):>9s}  {lim}"
        )
    print(
        f"best simulated: step {d['best']}; stops improving at step "
        f"{d['stops_improving_at'] if d['stops_improving_at'] is not None else '- (never)'}; "
        f"best within the force limits: step {d['best_within_limits']}"
    )
    for n in d["notes"]:
        print(f"note: {n}")
    return 0


def _num(v) -> str:
    return "–" if v is None else f"{v:.4g}"
