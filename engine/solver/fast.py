"""The fast solver: the whole time loop compiled with numba.

Method: Bogacki–Shampine 3(2), an explicit embedded Runge–Kutta pair with error control
(FSAL: three right-hand-side evaluations per step), steps capped at the output interval
and landing on every output sample, so the rod acceleration of each sample is read from
the last stage at no extra cost.

Why this method (measured, see ``docs/solver.md``): ``damperlab modes`` shows the model
is not stiff at rest: the emulsion's low bulk modulus (about 270 MPa at the 5 bar gas
charge) keeps the chamber/valve eigenvalues near 1e3 1/s, and the fastest mode is the
load cell (2.26 kHz, |lambda| = 1.4e4 1/s). Along a pink-noise run, however, the
Jacobian's spectral radius grows 2–6.5 times (the emulsion stiffens with pressure, the
intake valve's curve steepens at blow-off, up to 9e4 1/s at Q1 = 0.1, Q2 = 10, P2 = 1).
A fixed step would have to be set for the worst moment of the worst setting; the error
controller instead shortens the step only there (it keeps the explicit method stable:
an unstable step shows up as a large error estimate and is rejected). An implicit
method would pay an LU per step for stiffness the model does not have most of the time.
Every Runge–Kutta method conserves linear invariants, so the total fluid mass is kept to
rounding (the three chamber masses are integrated states).

The loop runs in chunks so that Python can enforce a wall-time limit and report
progress; the compiled chunk releases the GIL.
"""

from __future__ import annotations

import math
import time

import numpy as np

from engine.physics import layout as L
from engine.physics._jit import jit
from engine.physics.coupled import evaluate, rhs
from engine.physics.extended import rhs_ext
from engine.physics.model import CompiledModel
from engine.solver import Solver, Trajectory, guard, output_grid
from engine.solver.memory import retain_freed_memory

#: default relative tolerance (agreement with the reference: see tests/test_solver_agreement)
RTOL = 1e-5
#: an explicit step must resolve the fastest mode at rest; beyond this many steps per
#: output sample the fast solver refuses (use the reference)
MAX_SUBSTEPS = 32

# Bogacki–Shampine 3(2) tableau (Bogacki & Shampine 1989), FSAL
_A = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.75, 0.0]])
_B = np.array([2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0])
# error weights b - b_hat, the 4th entry multiplies the FSAL stage f(t + h, y_new)
_E = np.array([2.0 / 9.0 - 7.0 / 24.0, 1.0 / 3.0 - 0.25, 4.0 / 9.0 - 1.0 / 3.0, -0.125])
_C = np.array([0.0, 0.5, 0.75])
#: status of a step that cannot shrink further
_COLLAPSED = 99
#: ``0.9 err^(-1/3) > 5`` below this error (0.18^3 = 0.005832, rounded down)
_ERR_CAP = 0.00583


@jit
def _run_chunk(y, k0, t, h, i0, i1, dt_out, rtol, atol, P, tab, ntab, cx, cv, cdt, y_out,
               aux_out, counters, init, work, aux):  # fmt: skip
    """Advance ``y`` over output samples ``i0 .. i1-1`` (sample ``i0 - 1`` at time ``t``).

    ``k0`` holds f(t, y) on entry (computed here, with sample 0, when ``init``) and on
    exit. ``y_out`` (n_state, n_out) and ``aux_out`` (n_aux, n_out) take the samples, one
    contiguous row per series; ``work`` (5, n_state) and ``aux`` (n_aux) are scratch (the
    loop allocates nothing). Returns ``(status, index, t, h)``: status 0 ok, the failed
    :func:`engine.solver.guard.check` of sample ``index``, or ``_COLLAPSED`` when the step
    cannot shrink further (``y`` and ``k0`` then hold the last accepted state).
    ``counters`` accumulates [rhs evaluations, accepted steps, rejected steps].
    """
    n = y.shape[0]
    n_aux = aux.shape[0]
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    tmp = work[3]
    ynew = work[4]
    ext = P[L.I_EXT] > 0.5  # the static or the extended rhs, the same for the whole chunk
    if init:
        if ext:
            rhs_ext(t, y, P, tab, ntab, cx, cv, cdt, k0, aux)
        else:
            rhs(t, y, P, tab, ntab, cx, cv, cdt, k0, aux)
        counters[0] += 1
        for m in range(n):
            y_out[m, 0] = y[m]
        for m in range(n_aux):
            aux_out[m, 0] = aux[m]
    for i in range(i0, i1):
        t_target = i * dt_out
        while True:
            hh = min(h, t_target - t)
            last = hh >= (t_target - t) * (1.0 - 1e-9)
            for m in range(n):
                tmp[m] = y[m] + hh * _A[1, 0] * k0[m]
            if ext:
                rhs_ext(t + _C[1] * hh, tmp, P, tab, ntab, cx, cv, cdt, k1, aux)
            else:
                rhs(t + _C[1] * hh, tmp, P, tab, ntab, cx, cv, cdt, k1, aux)
            for m in range(n):
                tmp[m] = y[m] + hh * _A[2, 1] * k1[m]
            if ext:
                rhs_ext(t + _C[2] * hh, tmp, P, tab, ntab, cx, cv, cdt, k2, aux)
            else:
                rhs(t + _C[2] * hh, tmp, P, tab, ntab, cx, cv, cdt, k2, aux)
            for m in range(n):
                ynew[m] = y[m] + hh * (_B[0] * k0[m] + _B[1] * k1[m] + _B[2] * k2[m])
            t_new = t_target if last else t + hh
            if ext:
                rhs_ext(t_new, ynew, P, tab, ntab, cx, cv, cdt, k3, aux)
            else:
                rhs(t_new, ynew, P, tab, ntab, cx, cv, cdt, k3, aux)
            counters[0] += 3
            err = 0.0
            for m in range(n):
                e = hh * (_E[0] * k0[m] + _E[1] * k1[m] + _E[2] * k2[m] + _E[3] * k3[m])
                sc = atol[m] + rtol * max(abs(y[m]), abs(ynew[m]))
                err += (e / sc) * (e / sc)
            err = math.sqrt(err / n)
            if not math.isfinite(err):
                err = 1e10
            if err <= 1.0:
                counters[1] += 1
                t = t_new
                for m in range(n):
                    y[m] = ynew[m]
                    k0[m] = k3[m]
                # the growth is capped at 5: below this error 0.9 err^(-1/3) exceeds it
                # (most steps; the power costs more than the rest of the control)
                if err < _ERR_CAP:
                    fac = 5.0
                else:
                    fac = 0.9 * max(err, 1e-12) ** (-1.0 / 3.0)
                h_next = hh * min(5.0, max(0.2, fac))
                h = min(dt_out, max(h_next, h) if last else h_next)
                if last:
                    break
            else:
                counters[2] += 1
                h = hh * max(0.2, 0.9 * err ** (-1.0 / 3.0))
                if h < 1e-12:
                    return _COLLAPSED, i, t, h
        # sample i: state and the outputs of the last stage, then the physical guard
        for m in range(n):
            y_out[m, i] = y[m]
        for m in range(n_aux):
            aux_out[m, i] = aux[m]
        status = guard.check(y, aux, P)
        if status != 0:
            return status, i, t, h
    return 0, i1, t, h


def too_stiff(model: CompiledModel, dt_out: float) -> str:
    """Why the fast solver refuses ``model`` (``""`` when it does not).

    An explicit method needs steps below ``2.5 / |lambda|`` of the fastest mode; the mode
    at rest is the floor (it grows in motion). Beyond ``MAX_SUBSTEPS`` steps per output
    sample the run would be slow for no good reason: the parameters are absurd, or the
    reference solver is the right tool.
    """
    from engine.modes import jacobian, state_groups

    lam, vec = np.linalg.eig(jacobian(model))
    k = int(np.argmax(np.abs(lam)))
    h = 2.5 / abs(lam[k])
    if dt_out / h <= MAX_SUBSTEPS:
        return ""
    part = np.abs(vec[:, k]) / np.abs(vec[:, k]).sum()
    where = state_groups(model)[int(np.argmax(part))]
    return (
        f"the model is too stiff for the fast solver: its fastest mode ({where}, "
        f"|lambda| = {abs(lam[k]):.3g} 1/s) needs steps of {h * 1e6:.3g} us, below "
        f"{dt_out / MAX_SUBSTEPS * 1e6:.3g} us; check the {where} parameters or use "
        "--solver reference"
    )


def _heading(model, t, y, k0, t_next, cx, cv, cdt) -> int:
    """Guard status where a collapsed step was heading by the next sample (Euler from the
    last accepted state, as the reference does); non-finite when it names nothing."""
    y_next = y + (t_next - t) * k0
    aux = np.empty(model.n_aux)
    evaluate(t_next, y_next, model.P, model.tables, model.n_knots, cx, cv, cdt,
             np.empty(y.size), aux)  # fmt: skip
    status = int(guard.check(y_next, aux, model.P))
    return status if status != guard.OK else guard.NON_FINITE


class FastSolver(Solver):
    """The compiled Bogacki–Shampine 3(2) loop (see the module doc)."""

    name = "fast"
    rtol = RTOL

    def refusal(self, model: CompiledModel, dt_out: float) -> str:
        """:func:`too_stiff`."""
        return too_stiff(model, dt_out)

    def integrate(self, model, command, dt_out, *, rtol=None, wall_limit_s=None,
                  progress=None, chunk_s: float = 1.0) -> Trajectory:  # fmt: skip
        """Integrate from rest over ``command``; outputs every ``dt_out`` [s]."""
        rtol = self.rtol if rtol is None else rtol
        retain_freed_memory()
        cx = np.ascontiguousarray(command.x, dtype=float)
        cv = np.ascontiguousarray(command.v, dtype=float)
        cdt = float(command.dt)
        t_grid = output_grid(command.duration_s, dt_out)
        n_out = t_grid.size
        n_state = model.y0.size
        y = model.y0.copy()
        # one contiguous row per series (the trajectory holds the transposed views)
        y_out = np.empty((n_state, n_out))
        aux_out = np.empty((model.n_aux, n_out))
        work = np.empty((5, n_state))
        aux = np.empty(model.n_aux)
        atol = model.state_scale() * rtol
        counters = np.zeros(3, dtype=np.int64)
        k0 = np.empty(n_state)
        # a zero-length call compiles (or loads from the cache) outside the timed loop
        c0 = time.perf_counter()
        _run_chunk(y, k0, 0.0, dt_out, 1, 1, dt_out, rtol, atol, model.P, model.tables,
                   model.n_knots, cx, cv, cdt, y_out, aux_out, counters, False, work,
                   aux)  # fmt: skip
        compile_s = time.perf_counter() - c0
        start = time.perf_counter()
        per_chunk = max(1, round(chunk_s / dt_out))
        t, h, i = 0.0, dt_out, 1
        while i < n_out:
            i1 = min(n_out, i + per_chunk)
            status, where, t, h = _run_chunk(y, k0, t, h, i, i1, dt_out, rtol, atol, model.P,
                                             model.tables, model.n_knots, cx, cv, cdt, y_out,
                                             aux_out, counters, i == 1, work, aux)  # fmt: skip
            info = {"method": "bs3", "rtol": rtol, "n_steps": int(counters[1]),
                    "n_rejected": int(counters[2])}  # fmt: skip
            if status == _COLLAPSED:
                status = _heading(model, t, y, k0, t_grid[where], cx, cv, cdt)
            if status != 0:
                wall = time.perf_counter() - start
                return Trajectory(t_grid[:where], y_out[:, :where].T, aux_out[:, :where].T, False,
                                  guard.message(status, t_grid[where]), int(counters[0]),
                                  wall, compile_s, info)  # fmt: skip
            i = i1
            if progress is not None:
                progress(i / n_out)
            if (wall_limit_s is not None and time.perf_counter() - start > wall_limit_s
                    and i < n_out):  # fmt: skip
                wall = time.perf_counter() - start
                return Trajectory(t_grid[:i], y_out[:, :i].T, aux_out[:, :i].T, False,
                                  f"wall-time limit of {wall_limit_s:g} s exceeded at t = "
                                  f"{t_grid[i - 1]:.3f} s", int(counters[0]), wall, compile_s,
                                  info)  # fmt: skip
        wall = time.perf_counter() - start
        return Trajectory(t_grid, y_out.T, aux_out.T, True, "", int(counters[0]), wall, compile_s,
                          info)  # fmt: skip


def cache_stats() -> dict[str, dict[str, int]]:
    """numba's on-disk cache hits and misses of the compiled functions in this process."""
    from engine.physics.coupled import _rhs_array_static

    out = {}
    for name, func in (("fast_loop", _run_chunk), ("rhs_array", _rhs_array_static)):
        hits = sum(func.stats.cache_hits.values())
        misses = sum(func.stats.cache_misses.values())
        out[name] = {"hits": int(hits), "misses": int(misses)}
    return out
