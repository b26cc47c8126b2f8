"""Benchmark of the fast solver against the scipy reference (issue 3). Run on demand:

    .venv/bin/python tests/benchmarks/solver_speed.py [--repeat 5] [--reference-repeat 1]
        [--baseline REV [--rounds 3] [--baseline-only]]

For a 10 s pink-noise run of the default model (rig and ideal-excitation modes, and the
rig with every option of engine part 3 on: dynamic discs, gas release, Zener mount): wall
time of `simulate` (everything it does) and of the solver loop alone, medians over
repeats; the reference's wall time; their ratio; the real-time factor; the fast solver's
agreement with the reference over the 10 s (vibration level, band RMS); right-hand-side
evaluations per simulated second and the cost of one, measured in the same run by a
compiled loop that only evaluates the right-hand side; the floor (one evaluation per
10 kHz output sample) and the ratio to it. The first-call compile/load time is apart.
The machine is shared: read the medians and the ratios, not single numbers; the CPU time
of each run (``time.process_time``) is printed beside its wall time, as it depends less
on the other jobs of a loaded machine.

``--baseline REV`` (a git revision, e.g. the main branch) measures the engine at ``REV``
against this checkout in the same run: both exported to a temporary folder, child
processes alternating between them (so the machine's load hits both alike), each doing
a warm-up, ``--repeat`` simulations of 10 s (wall and CPU time, best and median), the
cost of one right-hand side (a compiled loop over the states of a run, thread CPU time,
best of 7) and, per round, a fresh ``damperlab simulate --json --duration 10`` process
(wall and CPU time, disk cache warm); the table gives both and the ratio.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from engine.params import default_params
from engine.physics import layout as L
from engine.physics._jit import jit_alloc
from engine.physics.coupled import rhs
from engine.physics.extended import rhs_ext
from engine.physics.model import compile_model
from engine.simulate import build_command, simulate

#: every option of engine part 3 on
ALL_OPTIONS = {
    **{f"valves.{name}.dynamics": "disc" for name in L.DISC_VALVES},
    "fluid.gas_release": "henry",
    "rig.topmount": "zener",
}


@jit_alloc
def _rhs_loop(ys, dt, P, tab, ntab, cx, cv, cdt, ext):
    # the static or the extended right-hand side, as the fast loop calls it
    dy = np.empty(ys.shape[1])
    aux = np.empty(L.N_AUX_EXT)
    acc = 0.0
    for i in range(ys.shape[0]):
        if ext:
            rhs_ext(i * dt, ys[i], P, tab, ntab, cx, cv, cdt, dy, aux)
        else:
            rhs(i * dt, ys[i], P, tab, ntab, cx, cv, cdt, dy, aux)
        acc += dy[L.V_ROD]
    return acc


def rhs_cost_ns(params, repeat=7) -> float:
    """Cost [ns] of one right-hand-side evaluation on the states of a real run: the
    least thread CPU time of ``repeat`` passes (the least disturbed by other jobs)."""
    from engine.solver import get_solver

    model = compile_model(params)
    cmd = build_command(params, duration=10.0)
    traj = get_solver("fast").integrate(model, cmd, 1e-4)
    ys = np.ascontiguousarray(traj.y)
    args = (1e-4, model.P, model.tables, model.n_knots, cmd.x, cmd.v, cmd.dt, model.extended)
    _rhs_loop(ys[:10], *args)
    times = []
    for _ in range(repeat):
        t0 = time.thread_time()
        _rhs_loop(ys, *args)
        times.append(time.thread_time() - t0)
    return min(times) / ys.shape[0] * 1e9


def first_call_fresh_process(cache_dir: str) -> float:
    """Wall time [s] of imports + the first short simulate in a new process."""
    code = (
        "import time; t0 = time.perf_counter();"
        "from engine.params import default_params; from engine.simulate import simulate;"
        "simulate(default_params(), duration=0.1, psd=False);"
        "print(time.perf_counter() - t0)"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env)  # fmt: skip
    return float(out.stdout.strip().splitlines()[-1])


def bench(modes: dict, repeat: int, ref_repeat: int) -> list[dict]:
    """Fast runs interleaved across the modes (the machine's noise hits them alike)."""
    for params in modes.values():
        simulate(params, duration=0.2, psd=False)  # load compiled code
    runs = {label: [] for label in modes}
    cpu = {label: [] for label in modes}
    for _ in range(repeat):
        for label, params in modes.items():
            # keep the metrics only, as a study's workers do (they return metrics and PSD)
            c0 = time.process_time()
            runs[label].append(simulate(params, duration=10.0).metrics)
            cpu[label].append(time.process_time() - c0)
    rows = []
    for label, params in modes.items():
        fast_runs = runs[label]
        fast_total = statistics.median(m["wall_s"] for m in fast_runs)
        fast_best = min(m["wall_s"] for m in fast_runs)
        fast_loop = statistics.median(m["solver_wall_s"] for m in fast_runs)
        n_rhs = fast_runs[0]["n_rhs"]
        ref = [simulate(params, duration=10.0, solver="reference").metrics
               for _ in range(ref_repeat)]  # fmt: skip
        ref_total = statistics.median(m["wall_s"] for m in ref) if ref else math.nan
        fast_cpu = statistics.median(cpu[label])
        cost = rhs_cost_ns(params)
        floor_s = 10.0 * params.analysis.output_rate * cost * 1e-9
        rows.append({
            "mode": label,
            "fast simulate [s]": fast_total,
            "fast simulate best [s]": fast_best,
            "real-time factor (best)": 10.0 / fast_best,
            "fast loop [s]": fast_loop,
            "reference [s]": ref_total,
            "ratio ref/fast": ref_total / fast_total,
            "real-time factor": 10.0 / fast_total,
            "fast simulate CPU [s]": fast_cpu,
            "real-time factor (CPU)": 10.0 / fast_cpu,
            "rhs per sim. s": n_rhs / 10.0,
            "rhs cost [ns]": cost,
            "floor [s]": floor_s,
            "fast/floor": fast_total / floor_s,
            "dB fast-ref": (fast_runs[0]["vibration_db"] - ref[0]["vibration_db"]
                            if ref else math.nan),
            "band RMS fast/ref-1 %": (100 * (fast_runs[0]["band_rms"] / ref[0]["band_rms"] - 1)
                                      if ref else math.nan),
            "load (1 min)": os.getloadavg()[0],
        })  # fmt: skip
    return rows


#: this checkout (the benchmark lives in tests/benchmarks)
_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: one child measurement (run with the engine of one tree on the path); argv[1]: options
_CHILD = r"""
import json, os, sys, time
import numba, numpy as np
from engine.params import default_params
from engine.physics import layout as L
from engine.physics.coupled import rhs
from engine.physics.extended import rhs_ext
from engine.physics.model import compile_model
from engine.simulate import build_command, simulate
from engine.solver import get_solver
opts = json.loads(sys.argv[1])
p = default_params().with_values(opts["values"])
simulate(p, duration=1.0)
runs = []
for _ in range(opts["repeat"]):
    c0 = time.process_time()
    m = simulate(p, duration=10.0).metrics
    runs.append([m["wall_s"], time.process_time() - c0, m["solver_wall_s"]])
model = compile_model(p)
cmd = build_command(p, duration=10.0)
ys = np.ascontiguousarray(get_solver("fast").integrate(model, cmd, 1e-4).y)
EXT = model.extended
@numba.njit
def loop(ys, P, tab, ntab, cx, cv, cdt):
    dy = np.empty(ys.shape[1]); aux = np.empty(L.N_AUX_EXT); acc = 0.0
    for i in range(ys.shape[0]):
        if EXT:
            rhs_ext(i * 1e-4, ys[i], P, tab, ntab, cx, cv, cdt, dy, aux)
        else:
            rhs(i * 1e-4, ys[i], P, tab, ntab, cx, cv, cdt, dy, aux)
        acc += dy[L.V_ROD]
    return acc
a = (model.P, model.tables, model.n_knots, cmd.x, cmd.v, cmd.dt)
loop(ys[:10], *a)
best = []
for _ in range(7):
    t0 = time.thread_time(); loop(ys, *a); best.append(time.thread_time() - t0)
print(json.dumps({"runs": runs, "rhs_ns": min(best) / ys.shape[0] * 1e9, "n_rhs": m["n_rhs"],
                  "db": m["vibration_db"], "rms": m["band_rms"], "load": os.getloadavg()[0]}))
"""


def _export(rev: str, into: str) -> str:
    """The engine package of git revision ``rev`` (of this repository) in ``into``."""
    archive = subprocess.run(["git", "archive", rev, "engine"], capture_output=True, check=True,
                             cwd=_ROOT).stdout  # fmt: skip
    os.makedirs(into)
    subprocess.run(["tar", "-x", "-C", into], input=archive, check=True)
    return into


def _child(tree: str, cache: str, values: dict, repeat: int) -> dict:
    env = dict(os.environ, PYTHONPATH=tree, NUMBA_CACHE_DIR=cache)
    out = subprocess.run([sys.executable, "-c", _CHILD, json.dumps({"values": values,
                          "repeat": repeat})], capture_output=True, text=True, check=True,
                         env=env, cwd=tree)  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def _fresh_cli(tree: str, cache: str) -> tuple[float, float]:
    """Wall and CPU time [s] of a fresh ``damperlab simulate --json --duration 10``."""
    env = dict(os.environ, PYTHONPATH=tree, NUMBA_CACHE_DIR=cache)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "engine", "simulate", "--json", "--duration", "10"],
                   capture_output=True, check=True, env=env, cwd=tree)  # fmt: skip
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return wall, cpu


def compare(rev: str, repeat: int, rounds: int, modes: dict[str, dict]) -> None:
    """Print the engine at ``rev`` against this checkout, measured in the same run."""
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"baseline": _export(rev, os.path.join(tmp, "base")), "new": _ROOT}
        caches = {k: os.path.join(tmp, f"numba-{k}") for k in trees}
        res = {(k, m): [] for k in trees for m in modes}
        cli = {k: [] for k in trees}
        for tree in trees:  # fill each tree's numba cache (not timed)
            _fresh_cli(trees[tree], caches[tree])
        for _ in range(rounds):
            for mode, values in modes.items():
                for k in trees:
                    res[k, mode].append(_child(trees[k], caches[k], values, repeat))
            for k in trees:
                cli[k].append(_fresh_cli(trees[k], caches[k]))
    rows = []
    for mode in modes:
        for k in trees:
            runs = [r for c in res[k, mode] for r in c["runs"]]
            rows.append((mode, k, {
                "simulate best [s]": min(r[0] for r in runs),
                "simulate median [s]": statistics.median(r[0] for r in runs),
                "real-time factor (best)": 10.0 / min(r[0] for r in runs),
                "simulate CPU best [s]": min(r[1] for r in runs),
                "loop best [s]": min(r[2] for r in runs),
                "rhs cost best [ns]": min(c["rhs_ns"] for c in res[k, mode]),
                "rhs per sim. s": res[k, mode][0]["n_rhs"] / 10.0,
                "vibration dB": res[k, mode][0]["db"],
                "band RMS": res[k, mode][0]["rms"],
                "load (1 min)": statistics.median(c["load"] for c in res[k, mode]),
            }))  # fmt: skip
    print(f"baseline {rev} against this checkout, same run: {rounds} rounds of {repeat} "
          "10 s simulations per tree and mode, alternating")  # fmt: skip
    for mode in modes:
        base = next(r for m, k, r in rows if m == mode and k == "baseline")
        new = next(r for m, k, r in rows if m == mode and k == "new")
        print(f"-- {mode}")
        print(f"{'':26}{'baseline':>14}{'new':>14}{'baseline/new':>14}")
        for key in base:
            ratio = base[key] / new[key] if new[key] else math.nan
            print(f"{key:<26}{base[key]:>14.6g}{new[key]:>14.6g}{ratio:>14.4g}")
    print("-- fresh `damperlab simulate --json --duration 10` (disk cache warm)")
    for k in trees:
        walls, cpus = zip(*cli[k], strict=True)
        print(f"{k:<10} wall best {min(walls):.3f} s median {statistics.median(walls):.3f} s, "
              f"CPU best {min(cpus):.3f} s")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument(
        "--reference-repeat",
        type=int,
        default=1,
        help="reference runs per mode (0: none, the fast solver's figures only)",
    )
    ap.add_argument("--baseline", help="a git revision to measure against, same run")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds (--baseline)")
    ap.add_argument("--baseline-only", action="store_true", help="only the comparison")
    args = ap.parse_args()
    if args.baseline:
        compare(args.baseline, args.repeat, args.rounds,
                {"rig": {}, "all options": ALL_OPTIONS})  # fmt: skip
        if args.baseline_only:
            return
    with tempfile.TemporaryDirectory() as cache:
        cold = first_call_fresh_process(cache)
        warm = first_call_fresh_process(cache)
    rows = bench(
        {
            "rig": default_params(),
            "ideal": default_params().with_values({"controller.mode": "ideal"}),
            "all options": default_params().with_values(ALL_OPTIONS),
        },
        args.repeat,
        args.reference_repeat,
    )
    keys = list(rows[0])
    width = max(len(k) for k in keys)
    print(f"10 s pink noise, default model; medians of {args.repeat} fast runs, "
          f"{args.reference_repeat} reference run(s)")  # fmt: skip
    print(f"first call in a fresh process (imports + compile or cache load; not in the "
          f"times below): {cold:.2f} s empty cache, {warm:.2f} s disk cache")  # fmt: skip
    for k in keys:
        cells = [f"{r[k]:>12.4g}" if isinstance(r[k], float) else f"{r[k]:>12}" for r in rows]
        print(f"{k:<{width}}  " + "  ".join(cells))


if __name__ == "__main__":
    main()
