"""``damperlab optimize``: the study's nonlinear search on the simulation (through its store).

Runs every ``--method`` from the study's start sets A and/or B on the study's own
simulations (:mod:`engine.study.search`), prints the paper's benchmark table (method x
start), the repeatability verdict and the agreement with the response-surface optimum,
writes ``search.json`` / ``search_*.csv`` beside the study's runs and rebuilds the
report with its "Nonlinear programming" section. When the study's runs are not all in
the store yet, the study is run first (as ``damperlab run``; nothing is simulated twice).
"""

from __future__ import annotations

import argparse
import sys

HELP = "nonlinear search of a study's factors on the simulation (methods x starts A/B)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options."""
    parser.add_argument(
        "study",
        nargs="?",
        metavar="STUDY.toml",
        help="study file (default: the packaged piston_intake_valve study)",
    )
    parser.add_argument(
        "--method",
        action="append",
        metavar="NAME",
        help="trust-constr, SLSQP, L-BFGS-B, COBYQA or Nelder-Mead (repeatable; default SLSQP)",
    )
    parser.add_argument(
        "--start", choices=("A", "B", "both"), default="both", help="initial set (default both)"
    )
    parser.add_argument(
        "--objective",
        choices=("vibration", "soft_peak", "band_rms"),
        default="vibration",
        help="hard band peak (default), log-sum-exp soft peak, or band RMS",
    )
    parser.add_argument("--out", metavar="DIR", help="output folder (default ./out/<study name>)")
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="N",
        help="simulate in N processes and run up to N searches at once (default 1)",
    )
    parser.add_argument(
        "--max-evals",
        type=int,
        default=120,
        metavar="N",
        help="distinct evaluations per search (default 120)",
    )
    parser.add_argument(
        "--tolerance",
        type=float,
        default=0.1,
        metavar="CODED",
        help="repeatability/agreement tolerance in coded units (default 0.1)",
    )
    parser.add_argument(
        "--compare-seeds",
        type=int,
        default=5,
        metavar="N",
        help="paired seeds of the original-vs-optimum comparison (default 5; 0 skips)",
    )
    parser.add_argument("--no-report", action="store_true", help="do not rebuild the report")
    parser.add_argument("--json", action="store_true", help="print the outcome as one JSON object")


def run(args: argparse.Namespace) -> int:
    """Run the search and print its summary."""
    from pathlib import Path

    from engine import nlp
    from engine.cli._common import print_json
    from engine.errors import InputError, StudyError
    from engine.report import write_report, write_study_outputs
    from engine.study.analysis import analyse
    from engine.study.lock import RETRY_ADVICE, study_lock
    from engine.study.outputs import default_out_dir, prepare_out_dir
    from engine.study.pipeline import run_pipeline
    from engine.study.search import search_executor, search_study
    from engine.study.spec import default_study_path, load_study
    from engine.study.store import RunStore

    methods = args.method or ["SLSQP"]
    bad = [m for m in methods if m not in nlp.METHODS]
    if bad:
        raise InputError(f"--method {bad[0]!r}: expected one of {', '.join(nlp.METHODS)}")
    if args.workers < 1:
        raise InputError(f"--workers {args.workers}: must be >= 1")
    if args.max_evals < 1:
        raise InputError(f"--max-evals {args.max_evals}: must be >= 1")
    if not args.tolerance > 0:
        raise InputError(f"--tolerance {args.tolerance:g}: must be > 0 coded units")
    if args.compare_seeds < 0 or args.compare_seeds == 1:
        raise InputError(f"--compare-seeds {args.compare_seeds}: 0 (skip) or >= 2")
    study = load_study(args.study if args.study else default_study_path())
    if not study.has_goal:
        raise StudyError(
            f"{study.source}: a screening study without [goals] has nothing to optimize; "
            "run it (damperlab run) and optimize its OUT/rsm_study.toml, or add [goals]"
        )
    out = Path(args.out) if args.out else default_out_dir(study)
    starts = ["A", "B"] if args.start == "both" else [args.start]
    say = (lambda *a: print(*a, file=sys.stderr)) if not args.json else (lambda *a: None)

    prepare_out_dir(out)
    with study_lock(out, advice=RETRY_ADVICE):  # the study's runs, the search's, its files
        analysis = None
        if (out / "runs.sqlite").is_file():
            with RunStore(out, readonly=True) as st:
                analysis = analyse(study, st)
        if analysis is None or _incomplete(analysis):
            say(f"the study's runs are not all in {out}: running the study first (damperlab run)")
            ran = run_pipeline(study, out, workers=args.workers, bar=not args.json)
            write_study_outputs(ran, report=False)  # summary.json, as damperlab run --no-report
            analysis = ran.analysis

        def progress(e: dict) -> None:
            if e.get("event") == "search":
                say(
                    f"  {e['method']} from {e['start']}: {e['evaluations']} evaluations, "
                    f"{e['iterations']} iterations, objective {e['objective']:.4f}, "
                    f"{e['wall_s']:.1f} s"
                )

        say(
            f"searching {', '.join(study.factor_names)} with {', '.join(methods)} from "
            f"{' and '.join(starts)} (objective {args.objective}) on {out}"
        )
        with search_executor(args.workers) as ex:
            outcome = search_study(
                study,
                out,
                methods=methods,
                starts=starts,
                objective=args.objective,
                executor=ex,
                workers=args.workers,
                max_evals=args.max_evals,
                tol_coded=args.tolerance,
                compare_seeds=args.compare_seeds,
                analysis=analysis,
                progress=progress,
            )
    report = None
    if not args.no_report:
        report = write_report(outcome.analysis, out)["html"]
    d = outcome.to_dict()
    d["out_dir"] = str(out)
    d["report"] = None if report is None else str(report)
    if args.json:
        print_json(d)
        return 0
    print_outcome(d)
    return 0


def _incomplete(a) -> bool:
    """The baseline, a planned run or the confirmation is missing from the store."""
    if a.baseline.status == "missing" or not len(a.table):
        return True
    if (a.table["Status"] == "missing").any():
        return True
    return a.confirm_plan is not None and a.confirmation is None


def print_outcome(d: dict) -> None:
    """The readable summary: methods x starts, the verdict, the agreement line."""
    names = list(d["bounds"])
    unit = "dB" if d["objective_name"] != "band_rms" else "m/s^2"
    print(
        f"nonlinear search, objective {d['objective_name']} in "
        f"{d['band_hz'][0]:g}–{d['band_hz'][1]:g} Hz"
        + (f", forces held within {_tol(d)}" if d["limits"] else ", forces not held")
    )
    head = f"{'method':13s}{'start':>6s}{'iter':>6s}{'evals':>7s}"
    head += "".join(f"{n:>10s}" for n in names) + f"{'objective':>11s}{'viol %':>8s}{'time s':>8s}"
    print(head)
    for r in d["benchmark"]:
        row = f"{r['method']:13s}{r['start']:>6s}{r['iterations']:>6d}{r['evaluations']:>7d}"
        row += "".join(f"{r['opt_' + n]:>10.4g}" for n in names)
        row += f"{r['objective']:>11.4f}{100 * r['max_violation']:>8.2f}{r['wall_s']:>8.1f}"
        print(row)
    rep = d["repeatability"]
    print(f"repeatability: {rep['statement']}")
    for m, v in rep["methods"].items():
        diffs = ", ".join(f"{k} {x:.3f}" for k, x in v["max_coded_difference"].items())
        print(f"  {m}: max coded difference between starts {diffs}")
    opt = ", ".join(f"{k} = {v:.4g}" for k, v in d["optimum"].items())
    print(
        f"NLP optimum ({d['method']} from {d['start']}): {opt}; {d['objective_name']} "
        f"{d['objective']:.3f} {unit}" + ("" if d["feasible"] else " (INFEASIBLE)")
    )
    if d.get("held_force_change_pct"):
        print(
            "  held forces vs baseline: "
            + ", ".join(f"{k} {v:+.2f} %" for k, v in d["held_force_change_pct"].items())
        )
    rsm = d.get("rsm_optimum")
    a = d["agreement"]
    if rsm:
        ropt = ", ".join(f"{k} = {v:.4g}" for k, v in rsm["settings"].items())
        print(
            f"response-surface optimum: {ropt}; {d['minimize']} predicted "
            f"{_f(rsm['predicted'])}, simulated {_f(rsm['simulated'])}"
        )
        coded = ", ".join(f"{k} {v:+.3f}" for k, v in a["coded_difference"].items())
        resp = ""
        if a.get("scatter"):
            resp = (
                f"; {d['minimize']} difference {a['response_difference']:+.2f} vs scatter "
                f"{a['scatter']:.2f}"
            )
        print(
            f"agreement: {'AGREES' if a['agrees'] else 'DISAGREES'} (coded difference {coded}"
            f"{resp}): {a.get('statement', '')}"
        )
    comp = d.get("comparison") or {}
    for label, what in (("nlp", "NLP optimum"), ("rsm", "response-surface optimum")):
        if label in comp:
            print(f"{what} vs original ({len(comp['seeds'])} seeds): {comp[label]['headline']}")
    for n in d.get("notes") or []:
        print(f"note: {n}")
    print(f"{d['n_simulated']} simulated, {d['n_stored']} found in the store; {d['wall_s']:.1f} s")
    if d.get("report"):
        print(f"report: {d['report']}")


def _tol(d: dict) -> str:
    lo, hi = next(iter(d["limits"].values()))
    return f"±{100 * (hi - lo) / (hi + lo):.3g} % of the baseline"


def _f(v) -> str:
    return "–" if v is None else f"{v:.3f}"
