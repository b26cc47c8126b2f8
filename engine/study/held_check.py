"""Before the run: does every held damping force change over the design?

A held force that the factors do not move (the rebound force at 0.3 m/s when only the
piston intake valve is varied) constrains nothing and cannot be fitted: the study would
leave it out of the surfaces and the optimizer after the run. The app's Study page asks
here first (app/heldcheck.py runs this in a background job). The dyno test
(:func:`engine.characteristic.characteristic`, the same as a run's) is evaluated at three
settings of the design, every factor at its lowest, centre and highest design level
(natural units, the study's base parameter set; the centre is the design's, coded 0: the
geometric mean of a log-scale factor's levels, :class:`engine.factors.Coding`); a force
equal at all three to ``RTOL`` is flagged. About a second per setting; the app runs the
three in a worker process (its server's interpreter stays free for the pages).
"""

from __future__ import annotations

from typing import Any

#: a force equal to this relative tolerance at the three settings is "constant"
RTOL = 1e-6
SETTINGS = ("lowest", "centre", "highest")


def design_settings(study: Any) -> dict[str, dict[str, float]]:
    """``{"lowest"|"centre"|"highest": {factor: value}}`` over the study's design points:
    each factor's smallest and largest design value, and the design's centre (coded 0)."""
    design = study.build_design()
    names = study.factor_names
    lo = {n: float(design.table[n].min()) for n in names}
    hi = {n: float(design.table[n].max()) for n in names}
    centre = design.coding().centre
    return {"lowest": lo, "centre": {n: float(centre[n]) for n in names}, "highest": hi}


def held_forces(study: Any) -> list[Any]:
    """The held force responses the check applies to (not the compensated reference force,
    which compensation keeps equal to the baseline's by design)."""
    g = study.goals
    if g.hold == "none":
        return []
    comp = g.compensate if g.hold == "compensate" else None
    out = []
    for r in study.responses:
        if r.kind != "force" or r.name not in g.held:
            continue
        if comp is not None and (r.velocity, r.direction) == (comp.velocity, comp.direction):
            continue
        out.append(r)
    return out


def dyno_forces(params: Any, velocities: list[float]) -> list[dict[str, float]]:
    """The dyno test of ``params`` at ``velocities`` [m/s]: one dict per test point (the
    unit of work of :func:`force_spread`, run in a worker process when it is given one)."""
    from engine.characteristic import characteristic

    return [p.as_dict() for p in characteristic(params, velocities)]


def force_spread(
    study: Any, check: Any = None, executor: Any = None, poll_s: float = 0.2
) -> dict[str, dict[str, float]]:
    """``{force name: {setting: force [N]}}`` of every held force at the three settings
    (the work of the background job; raises the engine's errors). ``check()`` is called
    before each setting, and every ``poll_s`` seconds while a worker simulates (the job's
    Stop: it raises to end the work early). ``executor`` (a ``concurrent.futures``
    executor, :func:`engine.study.execution.open_executor`) runs the three dyno tests in
    its processes, so the caller's interpreter (the app's server) only waits; without
    one they run here, one after the other."""
    import concurrent.futures as cf

    from engine.study.planning import dyno_force

    forces = held_forces(study)
    if not forces:
        return {}
    velocities = sorted({float(r.velocity) for r in forces})
    settings = design_settings(study)
    dynos: dict[str, list[dict[str, float]]] = {}
    if executor is None:
        for label, values in settings.items():
            if check is not None:
                check()
            dynos[label] = dyno_forces(study.params_at(values), velocities)
    else:
        if check is not None:
            check()
        futures = {
            executor.submit(dyno_forces, study.params_at(values), velocities): label
            for label, values in settings.items()
        }
        try:
            pending = set(futures)
            while pending:
                done, pending = cf.wait(pending, timeout=poll_s)
                for f in done:
                    dynos[futures[f]] = f.result()
                if check is not None:
                    check()
        finally:
            for f in futures:
                f.cancel()
    out: dict[str, dict[str, float]] = {r.name: {} for r in forces}
    for label in settings:
        for r in forces:
            out[r.name][label] = float(dyno_force(dynos[label], float(r.velocity), r.direction))
    return out


def constant_forces(spread: dict[str, dict[str, float]]) -> dict[str, float]:
    """The forces of :func:`force_spread` that do not change: ``{name: value [N]}``."""
    out = {}
    for name, values in spread.items():
        v = list(values.values())
        if v and max(v) - min(v) <= RTOL * max(1.0, max(abs(x) for x in v)):
            out[name] = v[0]
    return out
