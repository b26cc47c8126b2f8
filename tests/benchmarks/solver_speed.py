"""Benchmark of the fast solver against the scipy reference (issue 3). Run on demand:

    .venv/bin/python tests/benchmarks/solver_speed.py [--repeat 5] [--reference-repeat 1]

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
"""

from __future__ import annotations

import argparse
import math
import os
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


def rhs_cost_ns(params, repeat=5) -> float:
    """Median cost [ns] of one right-hand-side evaluation on the states of a real run."""
    from engine.solver import get_solver

    model = compile_model(params)
    cmd = build_command(params, duration=10.0)
    traj = get_solver("fast").integrate(model, cmd, 1e-4)
    ys = np.ascontiguousarray(traj.y)
    args = (1e-4, model.P, model.tables, model.n_knots, cmd.x, cmd.v, cmd.dt, model.extended)
    _rhs_loop(ys[:10], *args)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        _rhs_loop(ys, *args)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) / ys.shape[0] * 1e9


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
            # keep the metrics only: holding 26 MB of time series per run makes every next
            # run write to fresh pages, and a first touch costs about 10 us per 4 KB page
            # on this machine (0.07 s per run), which a study's workers never pay
            c0 = time.process_time()
            runs[label].append(simulate(params, duration=10.0).metrics)
            cpu[label].append(time.process_time() - c0)
    rows = []
    for label, params in modes.items():
        fast_runs = runs[label]
        fast_total = statistics.median(m["wall_s"] for m in fast_runs)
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument(
        "--reference-repeat",
        type=int,
        default=1,
        help="reference runs per mode (0: none, the fast solver's figures only)",
    )
    args = ap.parse_args()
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
