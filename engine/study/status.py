"""What a study's store holds against its plan: the app's Run page asks :func:`study_status`.

Pure reading: no simulation, no writing. A stored run *applies* when its key (its complete
inputs with the model version) is one the study plans today.

A robust study (``[[noise]]``) also plans its noise array, the Monte Carlo (the baseline,
the nominal and the robust optimum under each noise sample) and the seed pairs (the
baseline and the nominal optimum at the noise's mean). The nominal and the robust
optimum come from the analysis, which this module does not run: their runs are
recognised in the store by their inputs (a stored setting whose runs are exactly that
setting's Monte-Carlo or seed-pair plans), and until they are stored they are counted as
placeholders (:data:`LATER`: no key yet, their settings unknown).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from engine.errors import DamperlabError
from engine.study.planning import PlannedRun, baseline_run, confirm_run, plan_runs, point_run
from engine.study.store import RunStore

#: status of a planned run that the store lacks
MISSING = "to run"
#: message of a planned run whose setting the analysis has not chosen yet (no key)
LATER = "its setting comes from the robust analysis (after the noise array)"
#: what the Run page calls each role of a run (its Kind column)
KINDS = {
    "baseline": "baseline",
    "design": "design",
    "scatter": "scatter seed",
    "confirm": "confirmation",
    "search": "search point",
    "followup": "follow-up",
    "path": "path",
    "robust": "noise array",
    "montecarlo": "Monte Carlo",
    "pair": "seed pair",
}


@dataclass(frozen=True)
class RunStatus:
    """One planned run and its state in the store (``ok``, ``failed`` or :data:`MISSING`)."""

    plan: PlannedRun
    status: str
    message: str = ""


@dataclass(frozen=True)
class StudyStatus:
    """Plan versus store.

    Attributes
    ----------
    runs : the planned runs (baseline first, then design and scatter runs) with their state
    current_extra : stored runs outside the plan made with today's inputs (the confirmation
        runs and the points of the nonlinear search)
    stale : stored runs of an earlier version of the study (other settings or inputs, an
        earlier model): kept, but they do not apply
    note : why the plan is incomplete ("" when it is not), e.g. compensation waiting for
        the baseline run
    extra : the ``current_extra`` runs themselves (role ``confirm`` or ``search``), in the
        store's order
    """

    runs: tuple[RunStatus, ...]
    current_extra: int = 0
    stale: int = 0
    note: str = ""
    stored_keys: frozenset[str] = field(default_factory=frozenset)
    extra: tuple[RunStatus, ...] = ()

    @property
    def planned(self) -> int:
        """Planned runs (baseline included)."""
        return len(self.runs)

    @property
    def ok(self) -> int:
        """Planned runs stored ok."""
        return sum(r.status == "ok" for r in self.runs)

    @property
    def failed(self) -> int:
        """Planned runs stored failed."""
        return sum(r.status == "failed" for r in self.runs)

    @property
    def to_simulate(self) -> int:
        """Planned runs the store lacks."""
        return sum(r.status == MISSING for r in self.runs)

    @property
    def stored(self) -> int:
        """Planned runs in the store (ok or failed): the ones that still apply."""
        return self.ok + self.failed

    def kind_counts(self) -> dict[str, dict[str, int]]:
        """Per :data:`KINDS` label of the planned runs: ``planned``, ``stored`` (ok or
        failed) and ``to_simulate`` (plan order of first appearance)."""
        out: dict[str, dict[str, int]] = {}
        for r in self.runs:
            c = out.setdefault(kind_of(r.plan), {"planned": 0, "stored": 0, "to_simulate": 0})
            c["planned"] += 1
            c["stored" if r.status != MISSING else "to_simulate"] += 1
        return out

    def table(self, running: bool = False, extra: bool = False) -> pd.DataFrame:
        """Kind (:data:`KINDS`), Role, Run, the factor settings, Seed, Status (``running``
        instead of :data:`MISSING` while a job works on the study), Message, Key (the full
        key; empty for a run the analysis has not chosen yet). ``extra``: the current
        extra runs (confirmations, search points) follow the planned ones."""
        rows = []
        for r in (*self.runs, *(self.extra if extra else ())):
            status = "running" if running and r.status == MISSING else r.status
            rows.append(
                {
                    "Kind": kind_of(r.plan),
                    "Role": r.plan.role,
                    "Run": r.plan.label,
                    **dict(r.plan.settings),
                    "Seed": r.plan.seed,
                    "Status": status,
                    "Message": r.message,
                    "Key": r.plan.key,
                }
            )
        table = pd.DataFrame(rows)
        tail = ["Seed", "Status", "Message", "Key"]  # after every setting (noise ones too)
        return table[[c for c in table.columns if c not in tail] + tail] if rows else table


def kind_of(plan: PlannedRun) -> str:
    """The Run page's name of a run's role (:data:`KINDS`; an unknown role as it is)."""
    return KINDS.get(plan.role, plan.role)


def study_status(study, store: RunStore | None) -> StudyStatus:
    """The study's planned runs with their state in ``store`` (None: no store yet), and how
    many other stored runs are current (confirmation, search points) or stale.

    A robust study's runs follow the design's: the noise array, the seed pairs and the
    Monte Carlo (see the module)."""
    base = baseline_run(study)
    base_rec = store.get(base.key) if store is not None else None
    note = ""
    try:
        planned = [base, *plan_runs(study, base_rec)]
    except DamperlabError as exc:  # compensation needs the baseline first
        planned, note = [base], str(exc)
    keys = frozenset(store.keys()) if store is not None else frozenset()
    if study.robust is not None:
        planned += _robust_plans(study, store, keys - {p.key for p in planned})
    recs = store.get_many(r.key for r in planned if r.key) if store is not None else {}
    runs = []
    for p in planned:
        rec = recs.get(p.key) if p.key else None
        if rec is None:
            runs.append(RunStatus(p, MISSING, "" if p.key else LATER))
        else:
            runs.append(RunStatus(p, rec.status, rec.message))
    others = keys - {p.key for p in planned}
    extra = []
    if others:
        for key, rec in store.get_many(others).items():
            try:
                settings = rec.settings(study.factors)
                plans = (
                    confirm_run(study, settings, base_rec),
                    point_run(study, settings, base_rec),
                )
            except (KeyError, TypeError, ValueError, DamperlabError):
                continue
            match = next((p for p in plans if p.key == key), None)
            if match is not None:
                extra.append(RunStatus(match, rec.status, rec.message))
    current = len(extra)
    return StudyStatus(tuple(runs), current, len(others) - current, note, keys, tuple(extra))


# ----------------------------------------------------------------------------- robust
#: the last few studies' fixed robust plans (the Run page polls the status every second,
#: the Study page asks it on every rerun): ``content key -> (plans, noise samples)``
_ROBUST_CACHE: dict[tuple, tuple[list[PlannedRun], Any]] = {}


def _content_key(study) -> tuple:
    """What the fixed robust plans depend on: the study's text, its parameter sets and
    noise distribution (a parameter or calibration file read when it was parsed)."""
    import hashlib
    import json

    sets = json.dumps([study.base_params.flat(), study.baseline_params.flat()], default=str)
    return (study.text, study.source, hashlib.sha256(sets.encode()).hexdigest(),
            repr(study.robust))  # fmt: skip


def _fixed_robust_plans(study) -> tuple[list[PlannedRun], Any]:
    """The robust runs the study alone decides: the noise array, the baseline under each
    noise sample, the baseline's seed pairs; and the noise samples (coded)."""
    key = _content_key(study)
    hit = _ROBUST_CACHE.get(key)
    if hit is not None:
        return hit
    from engine.study.robust_planning import (
        monte_carlo_runs,
        noise_samples,
        plan_robust_runs,
        seed_pair_runs,
    )

    rb = study.robust
    plans = plan_robust_runs(study)
    z = noise_samples(study) if rb.samples > 0 else None
    if rb.seed_pairs >= 2:  # the baseline's half does not depend on the nominal optimum
        plans += seed_pair_runs(study, baseline_run(study).settings)[: rb.seed_pairs]
    if z is not None:
        plans += monte_carlo_runs(study, "baseline", None, z)
    if len(_ROBUST_CACHE) >= 4:
        _ROBUST_CACHE.pop(next(iter(_ROBUST_CACHE)))
    _ROBUST_CACHE[key] = (plans, z)
    return plans, z


def _robust_plans(study, store: RunStore | None, others: frozenset[str]) -> list[PlannedRun]:
    """A robust study's planned runs after the design's (see the module): the fixed ones,
    then the nominal optimum's seed pairs and Monte Carlo and the robust optimum's Monte
    Carlo, each either recognised among ``others`` (stored keys outside the plan) or a
    placeholder without a key."""
    from engine.study.robust_planning import MC_SEED_OFFSET, monte_carlo_runs, seed_pair_runs

    rb = study.robust
    fixed, z = _fixed_robust_plans(study)
    others = others - {p.key for p in fixed}
    n_pairs = rb.seed_pairs if rb.seed_pairs >= 2 else 0
    n_mc = 0 if z is None else len(z)
    seed0 = study.simulation.seed
    # stored runs at the Monte Carlo's or the seed pairs' seeds, grouped by setting
    groups: dict[tuple[float, ...], set[str]] = {}
    if others and store is not None and (n_mc or n_pairs):
        for key, rec in store.get_many(others).items():
            seed = int((rec.inputs.get("params") or {}).get("excitation.seed", -1))
            if (
                seed0 + MC_SEED_OFFSET <= seed < seed0 + MC_SEED_OFFSET + n_mc
                or seed0 < seed <= seed0 + n_pairs
            ):
                try:
                    at = tuple(rec.settings(study.factors).values())
                except (KeyError, TypeError, ValueError):
                    continue
                groups.setdefault(at, set()).add(key)
    groups_keys = set().union(*groups.values()) if groups else set()
    # the nominal optimum: the setting with seed pairs (without seed pairs, the Monte
    # Carlo alone cannot tell the two optima apart: both are called "optimum")
    slots: dict[str, tuple[list[PlannedRun], list[PlannedRun]]] = {}
    for at, got in groups.items():
        settings = dict(zip(study.factor_names, at, strict=True))
        try:
            pairs = seed_pair_runs(study, settings)[n_pairs:] if n_pairs else []
            mc = monte_carlo_runs(study, "nominal", settings, z) if n_mc else []
        except DamperlabError:
            continue
        if "nominal" not in slots and got & {p.key for p in pairs}:
            slots["nominal"] = (pairs, mc)
        elif "robust" not in slots and got & {p.key for p in mc}:
            slots["robust"] = ([], _relabel(mc, "robust" if n_pairs else "optimum"))
        elif not n_pairs and "nominal" not in slots and got & {p.key for p in mc}:
            slots["nominal"] = ([], _relabel(mc, "optimum"))
    nom = slots.get("nominal")
    if "robust" not in slots and nom and nom[1] and all(p.key in groups_keys for p in nom[1]):
        # every Monte-Carlo run of the nominal optimum stored and none elsewhere: the
        # robust optimum is the same setting (its runs are these); while a job still works
        # on them this counts them early, which the next run of the study corrects
        slots["robust"] = ([], _relabel(nom[1], "robust (= nominal)"))
    pairs_seeds = [seed0 + i for i in range(1, n_pairs + 1)]
    nominal = slots.get("nominal") or (
        _later("pair", "nominal seed", pairs_seeds),
        _later("montecarlo", "nominal", _mc_seeds(seed0, n_mc)),
    )
    robust = slots.get("robust") or ([], _later("montecarlo", "robust", _mc_seeds(seed0, n_mc)))
    return [*fixed, *nominal[0], *nominal[1], *robust[1]]


def _mc_seeds(seed0: int, n: int) -> list[int]:
    from engine.study.robust_planning import MC_SEED_OFFSET

    return [seed0 + MC_SEED_OFFSET + i for i in range(n)]


def _relabel(plans: list[PlannedRun], label: str) -> list[PlannedRun]:
    """Monte-Carlo runs of one setting labelled ``label i``."""
    import dataclasses

    return [dataclasses.replace(p, label=f"{label} {p.row.get('Sample', '')}") for p in plans]


def _later(role: str, label: str, seeds: list[int]) -> list[PlannedRun]:
    """Placeholders of runs whose setting the analysis has not chosen yet (no key)."""
    return [
        PlannedRun(role, f"{label} {s if role == 'pair' else i + 1}", {}, s, "", {}, {})
        for i, s in enumerate(seeds)
    ]
