"""The study file (TOML): what to vary, how to plan it, what to measure, what to optimize.

A study is read and checked completely before anything runs: TOML syntax, every field's
type and allowed values, every parameter path, low < high, and every design point, the
corners of the search region, the baseline and the start sets A and B made into a
parameter set with :meth:`engine.params.Params.with_values` (so an invalid valve such as
Q1 >= Q2 is refused here, not in a worker). Each problem raises
:class:`engine.errors.StudyError` naming the file, the field and the reason.

The layout is documented with a commented example in ``docs/studies.md`` and in the
shipped ``studies/piston_intake_valve.toml``.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from engine.errors import DamperlabError, StudyError
from engine.factors import SCALES, Coding, Factor
from engine.params import Params, default_params, inactive_paths, parameter_spec

#: numeric metrics of :func:`engine.simulate.simulate` usable as ``kind = "metric"``
METRICS = (
    "vibration_db",
    "peak_hz",
    "band_rms",
    "mass_error",
    "min_pressure_bar.rebound",
    "min_pressure_bar.compression",
    "min_pressure_bar.reserve",
    "max_pressure_bar.rebound",
    "max_pressure_bar.compression",
    "max_pressure_bar.reserve",
    "min_gas_volume_cm3",
    "tracking_rms_mm",
    "velocity_peak_m_s",
    "acc_rms",
)
METRIC_UNITS = {
    "vibration_db": "dB",
    "peak_hz": "Hz",
    "band_rms": "m/s^2",
    "mass_error": "-",
    "min_gas_volume_cm3": "cm^3",
    "tracking_rms_mm": "mm",
    "velocity_peak_m_s": "m/s",
    "acc_rms": "m/s^2",
}
RESPONSE_KINDS = ("vibration", "peak_hz", "band_rms", "force", "metric")
DIRECTIONS = ("compression", "rebound")
HOLD_MODES = ("constraint", "compensate", "none")
#: most parameters a run re-tunes to hold the force curve ([[goals.compensate.parameters]])
MAX_COMPENSATING = 4
#: the curve compensation's budget: most force evaluations (one dyno test of every held
#: velocity each) per compensating parameter, over the first start and every restart
#: (100: the first start's 25 and up to three restarts of 25 each, per parameter)
COMPENSATION_EVALUATIONS_PER_PARAMETER = 100
#: most constant-offset confirmation rounds (``analysis.corrections``)
MAX_CORRECTION_ROUNDS = 3
#: how a held force is kept within tolerance on its fitted surface: the fit itself, or its
#: whole confidence interval (at analysis.confidence), which leaves room for the fit's error
MARGIN_MODES = ("fit", "confidence")
SEED_MODES = ("common", "replicates")
DESIGN_TYPES = ("ccd", "bbd", "factorial", "plackett-burman", "dsd")
#: design types that are always screening designs (a factorial is one when it is chosen by
#: ``resolution`` or ``runs``; see :attr:`DesignSpec.screening`)
SCREENING_TYPES = ("plackett-burman", "dsd")
REGIONS = ("box", "cube", "sphere")
#: the two solvers of :func:`engine.simulate.simulate`
SOLVERS = ("fast", "reference")
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
_RESPONSE_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_.]*")
_RESERVED = {"StdOrder", "RunOrder", "PtType", "Blocks", "Seed", "Replicate", "Status", "Key"}


# ----------------------------------------------------------------------------- pieces


#: a study's factor is the engine's one factor type, with its parameter ``path`` set
FactorSpec = Factor


@dataclass(frozen=True)
class ResponseSpec:
    """One response of every run.

    ``kind``: ``vibration`` (peak PSD level in ``band``, dB re 1 (m/s^2)^2/Hz),
    ``peak_hz`` (its frequency), ``band_rms`` (m/s^2 in ``band``), ``force`` (dyno damping
    force magnitude at ``velocity`` m/s in ``direction``, gas force removed, N) or
    ``metric`` (a scalar of the simulation's metrics, ``metric`` names it).
    """

    name: str
    kind: str
    band: tuple[float, float] | None = None
    velocity: float | None = None
    direction: str | None = None
    metric: str | None = None

    @property
    def unit(self) -> str:
        """Unit of the response values."""
        if self.kind == "vibration":
            return "dB"
        if self.kind == "peak_hz":
            return "Hz"
        if self.kind == "band_rms":
            return "m/s^2"
        if self.kind == "force":
            return "N"
        metric = self.metric or ""
        return METRIC_UNITS.get(metric, "bar" if "pressure" in metric else "")

    def describe(self) -> str:
        """One line for tables."""
        if self.kind in ("vibration", "peak_hz", "band_rms") and self.band:
            what = {
                "vibration": "peak PSD level",
                "peak_hz": "peak frequency",
                "band_rms": "band RMS",
            }[self.kind]
            return f"{what} {self.band[0]:g}–{self.band[1]:g} Hz"
        if self.kind == "force":
            return f"{self.direction} force at {self.velocity:g} m/s (gas force removed)"
        return f"metric {self.metric}"

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        d: dict[str, Any] = {"name": self.name, "kind": self.kind, "unit": self.unit}
        if self.band:
            d["band"] = list(self.band)
        if self.kind == "force":
            d["velocity"], d["direction"] = self.velocity, self.direction
        if self.metric:
            d["metric"] = self.metric
        return d


@dataclass(frozen=True)
class DesignSpec:
    """Options of the design generator (``damperlab design``)."""

    type: str = "ccd"
    alpha: str | float | None = None
    center: int | tuple[int, int] | None = None
    blocks: int = 1
    levels: str = "cube"
    fraction: str | int = "full"
    replicates: int = 1
    seed: int | None = 1
    randomize: bool = True
    resolution: int | None = None
    runs: int | None = None
    fold: str | None = None
    fake_factors: int = 0

    @property
    def screening(self) -> bool:
        """A screening design: Plackett-Burman, definitive screening, or a two-level
        factorial chosen by ``resolution`` or ``runs`` (analysed by
        :mod:`engine.study.screening`, no goal needed)."""
        return self.type in SCREENING_TYPES or (
            self.type == "factorial" and (self.resolution is not None or self.runs is not None)
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class SimulationSpec:
    """How each run is simulated.

    ``seeds = "common"``: every run uses ``seed`` (paired comparisons, smooth surfaces, no
    pure error); ``scatter_seeds`` extra runs at the centre with seeds ``seed + 1`` ...
    measure the seed-to-seed scatter and stay out of the fit. ``seeds = "replicates"``:
    replicate r of the design runs with seed ``seed + r - 1`` and is a block of the fit.
    """

    duration: float = 10.0
    seed: int = 1
    seeds: str = "common"
    scatter_seeds: int = 5
    solver: str = "fast"
    wall_limit_s: float | None = 120.0
    dyno_amplitude_m: float = 0.025
    params_file: str | None = None
    overrides: tuple[tuple[str, Any], ...] = ()
    evaluator: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        d = dict(self.__dict__)
        d["overrides"] = dict(self.overrides)
        return d


@dataclass(frozen=True)
class AnalysisSpec:
    """Fit options: model, backward elimination, confidence, optimizer region;
    ``corrections``: most constant-offset confirmation rounds (0, the default: none; a
    follow-up design, ``damperlab follow-up``, is the way to a confirmed optimum)."""

    model: str | tuple[str, ...] = "quadratic"
    reduce: bool = False
    alpha_to_remove: float = 0.10
    confidence: float = 95.0
    region: str = "box"
    corrections: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        d = dict(self.__dict__)
        if isinstance(self.model, tuple):
            d["model"] = list(self.model)
        return d


#: models of a screening study's factorial analysis (engine.rsm.factorial)
SCREENING_MODELS = ("linear", "interactions", "full")
#: designs of the response-surface study a screening study writes for its active factors
RSM_DESIGNS = ("ccd", "bbd")


@dataclass(frozen=True)
class ScreeningSpec:
    """The ``[screening]`` table of a screening study.

    ``model``: the factorial model of a two-level (factorial, Plackett-Burman) design
    (``full``: every term the design can estimate); a DSD is always analysed main
    effects first (Jones and Nachtsheim 2017). ``significance``: alpha of Lenth's
    margin of error and of the tests. ``rsm_responses``: the responses whose active
    factors make the response-surface study (empty: every response); ``rsm_design``:
    that study's design. ``force_tolerance``: a factor moves a force when its main
    effect exceeds this fraction of the force (the tolerance a held force keeps).
    ``rsm_exclude``: factors kept out of the response-surface study (held at their
    centre), e.g. uncertain constants that are no design parameter.
    """

    model: str = "full"
    significance: float = 0.05
    rsm_responses: tuple[str, ...] = ()
    rsm_design: str = "ccd"
    force_tolerance: float = 0.05
    rsm_exclude: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "model": self.model,
            "significance": self.significance,
            "rsm_responses": list(self.rsm_responses),
            "rsm_design": self.rsm_design,
            "force_tolerance": self.force_tolerance,
            "rsm_exclude": list(self.rsm_exclude),
        }


@dataclass(frozen=True)
class CompensatingParameter:
    """One parameter a run re-tunes (``path``) and its bounds ``low``-``high`` (its units)."""

    path: str
    low: float
    high: float

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {"path": self.path, "low": self.low, "high": self.high}


@dataclass(frozen=True)
class CompensationSpec:
    """Re-tune ``parameters`` (1 to :data:`MAX_COMPENSATING`) per run so the dyno forces at
    ``points`` equal the baseline's.

    Two forms of ``[goals.compensate]``:

    * one point (``parameter``, ``low``, ``high``, ``velocity``, ``direction``): the force
      at (``velocity`` m/s, ``direction``) by a 1-D root find (``brentq``);
    * the curve (``[[goals.compensate.parameters]]`` with ``path``, ``low``, ``high``):
      every held force (each velocity and direction of ``goals.held``) by bounded least
      squares on the relative force errors (``scipy.optimize.least_squares``).

    ``points``: ``(velocity [m/s], direction)`` pairs whose forces the runs hold; ``curve``
    True for the second form (even with one parameter).
    """

    parameters: tuple[CompensatingParameter, ...]
    points: tuple[tuple[float, str], ...]
    curve: bool = False
    xtol: float | None = None

    @property
    def parameter(self) -> str:
        """The first compensating parameter's path (the only one of the one-point form)."""
        return self.parameters[0].path

    @property
    def low(self) -> float:
        """Lower bound of the first compensating parameter."""
        return self.parameters[0].low

    @property
    def high(self) -> float:
        """Upper bound of the first compensating parameter."""
        return self.parameters[0].high

    @property
    def velocity(self) -> float:
        """Velocity [m/s] of the first held point (the reference point of the one-point form)."""
        return self.points[0][0]

    @property
    def direction(self) -> str:
        """Direction of the first held point."""
        return self.points[0][1]

    @property
    def paths(self) -> list[str]:
        """The compensating parameters' paths, in order."""
        return [p.path for p in self.parameters]

    @property
    def tolerance_abs(self) -> float:
        """Root-find tolerance on the parameter (one-point form; default 1e-4 of the bracket)."""
        return self.xtol if self.xtol else 1e-4 * (self.high - self.low)

    def holds(self, velocity: float, direction: str) -> bool:
        """True when the runs' re-tuning holds the force at (``velocity``, ``direction``)."""
        return any(abs(v - velocity) < 1e-12 and d == direction for v, d in self.points)

    def describe(self) -> str:
        """One line for the report: what is re-tuned, how, to hold which forces."""
        pars = ", ".join(f"{p.path} [{p.low:g}, {p.high:g}]" for p in self.parameters)
        pts = ", ".join(f"{d} {v:g} m/s" for v, d in self.points)
        how = (
            "bounded least squares on the relative force errors"
            if self.curve
            else "brentq on the dyno test"
        )
        return f"{pars} re-tuned per run ({how}) so the forces at {pts} equal the baseline's"

    def to_dict(self) -> dict[str, Any]:
        """JSON form (part of every compensated run's key)."""
        if not self.curve:
            return {
                "parameter": self.parameter,
                "low": self.low,
                "high": self.high,
                "velocity": self.velocity,
                "direction": self.direction,
                "xtol": self.tolerance_abs,
            }
        return {
            "method": "least_squares",
            "max_evaluations": COMPENSATION_EVALUATIONS_PER_PARAMETER * len(self.parameters),
            "parameters": [p.to_dict() for p in self.parameters],
            "points": [{"velocity": v, "direction": d} for v, d in self.points],
        }


@dataclass(frozen=True)
class DesirabilityGoal:
    """A MiniTab response-optimizer goal for a response besides the minimized one."""

    response: str
    goal: str
    lower: float
    target: float | None
    upper: float
    weight: float = 1.0
    importance: float = 1.0

    def to_goal(self):  # -> engine.rsm.Goal
        """The :class:`engine.rsm.Goal`."""
        from engine.rsm import Goal

        return Goal(
            self.response,
            self.goal,
            self.lower,
            self.target,
            self.upper,
            self.weight,
            self.importance,
        )


@dataclass(frozen=True)
class GoalsSpec:
    """Minimize one response while the held force responses stay within ``tolerance`` of
    the baseline's (``hold``: ``constraint`` on the fitted surfaces, ``compensate`` by
    re-tuning a parameter per run, or ``none``). The baseline is ``baseline`` (``defaults``:
    the study's parameter set, or a parameter TOML) with ``baseline_values``
    (``(path, value)`` pairs) changed."""

    minimize: str
    hold: str = "constraint"
    tolerance: float = 0.05
    held: tuple[str, ...] = ()
    baseline: str = "defaults"
    compensate: CompensationSpec | None = None
    desirability: tuple[DesirabilityGoal, ...] = ()
    margin: str = "confidence"
    baseline_values: tuple[tuple[str, Any], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "minimize": self.minimize,
            "hold": self.hold,
            "tolerance": self.tolerance,
            "margin": self.margin,
            "held": list(self.held),
            "baseline": self.baseline,
            "baseline_values": dict(self.baseline_values),
            "compensate": self.compensate.to_dict() if self.compensate else None,
            "desirability": [g.__dict__ for g in self.desirability],
        }


@dataclass(frozen=True)
class Study:
    """A validated study. Build with :func:`load_study` or :func:`parse_study`."""

    name: str
    description: str
    source: str
    text: str
    factors: tuple[FactorSpec, ...]
    design: DesignSpec
    responses: tuple[ResponseSpec, ...]
    simulation: SimulationSpec
    analysis: AnalysisSpec
    goals: GoalsSpec
    starts: dict[str, dict[str, float]]
    base_params: Params
    baseline_params: Params
    screening: ScreeningSpec | None = None
    _design: Any = field(default=None, repr=False, compare=False)
    noise: tuple[NoiseSpec, ...] = ()
    robust: RobustSpec | None = None

    # ---- derived -------------------------------------------------------------------

    @property
    def is_screening(self) -> bool:
        """The design is a screening design (:attr:`DesignSpec.screening`)."""
        return self.design.screening

    @property
    def has_goal(self) -> bool:
        """The study names a response to minimize (a screening study may not)."""
        return bool(self.goals.minimize)

    @property
    def factor_names(self) -> list[str]:
        """Factor short names in order."""
        return [f.name for f in self.factors]

    def response(self, name: str) -> ResponseSpec:
        """The response called ``name``."""
        for r in self.responses:
            if r.name == name:
                return r
        raise StudyError(f"{self.source}: no response {name!r}")

    @property
    def force_responses(self) -> list[ResponseSpec]:
        """The dyno force responses."""
        return [r for r in self.responses if r.kind == "force"]

    @property
    def dyno_velocities(self) -> tuple[float, ...]:
        """Sorted distinct dyno velocities the responses need [m/s]."""
        return tuple(sorted({float(r.velocity) for r in self.force_responses}))  # type: ignore[arg-type]

    def build_design(self):  # -> engine.doe.Design
        """The design (engine.doe) of the factors with the study's options."""
        if self._design is not None:
            return self._design
        return make_design(self.factors, self.design)

    def params_at(self, settings: Mapping[str, float]) -> Params:
        """The base parameter set with factor values ``{name: value}`` applied (validated)."""
        by_name = {f.name: f.path for f in self.factors}
        return self.base_params.with_values({by_name[k]: float(v) for k, v in settings.items()})

    def coded_levels(self) -> dict[str, tuple[float, float]]:
        """Cube levels (coded -1/+1) per factor name."""
        return self.build_design().cube_levels()

    def coding(self) -> Coding:
        """The coding of the design's runs: cube levels and each factor's scale."""
        return self.build_design().coding()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description of the whole study."""
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "factors": [f.to_dict() for f in self.factors],
            "design": self.design.to_dict(),
            "responses": [r.to_dict() for r in self.responses],
            "simulation": self.simulation.to_dict(),
            "analysis": self.analysis.to_dict(),
            "goals": self.goals.to_dict(),
            "starts": self.starts,
            **(
                {"noise": [n.to_dict() for n in self.noise], "robust": self.robust.to_dict()}
                if self.robust is not None
                else {}
            ),
            "screening": None if self.screening is None else self.screening.to_dict(),
        }

    def resolved(self) -> dict[str, Any]:
        """Everything needed to rebuild this study without its folder (``study.json``)."""
        return {
            "source": self.source,
            "text": self.text,
            "base_params": self.base_params.to_dict(),
            "baseline_params": self.baseline_params.to_dict(),
            **({"noise_distribution": self.robust.distribution_dict()} if self.robust else {}),
        }

    @property
    def digest(self) -> str:
        """sha256 of the study text (identifies an edit)."""
        return hashlib.sha256(self.text.encode()).hexdigest()


def make_design(factors: tuple[FactorSpec, ...], d: DesignSpec):  # -> Design
    """Call the engine.doe generator for the options (InputError on a bad option)."""
    from engine.doe import (
        box_behnken,
        central_composite,
        definitive_screening,
        factorial,
        plackett_burman,
    )

    fs = list(factors)
    if d.type == "ccd":
        return central_composite(
            fs,
            alpha=d.alpha,
            center=d.center,
            blocks=d.blocks,
            levels=d.levels,
            fraction=str(d.fraction),
            replicates=d.replicates,
            seed=d.seed,
            randomize=d.randomize,
        )
    if d.type == "bbd":
        return box_behnken(
            fs,
            center=d.center,
            blocks=d.blocks,
            replicates=d.replicates,
            seed=d.seed,
            randomize=d.randomize,
        )
    if d.type == "plackett-burman":
        return plackett_burman(
            fs,
            runs=d.runs,
            center=d.center or 0,
            replicates=d.replicates,
            seed=d.seed,
            randomize=d.randomize,
        )
    if d.type == "dsd":
        return definitive_screening(
            fs,
            center=d.center or 0,
            fake_factors=d.fake_factors,
            replicates=d.replicates,
            seed=d.seed,
            randomize=d.randomize,
        )
    return factorial(
        fs,
        fraction=d.fraction,
        resolution=d.resolution,
        runs=d.runs,
        fold=d.fold,
        center=d.center or 0,
        blocks=d.blocks,
        replicates=d.replicates,
        seed=d.seed,
        randomize=d.randomize,
    )


# ----------------------------------------------------------------------------- reading


class _Reader:
    """Typed access to a TOML table with errors naming file and field."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, where: str, reason: str) -> StudyError:
        return StudyError(f"{self.source}: {where}: {reason}")

    def table(self, data: Mapping[str, Any], key: str, where: str, *, required: bool = False):
        if key not in data:
            if required:
                raise self.fail(_join(where, key), "missing (a table is required)")
            return {}
        value = data[key]
        if not isinstance(value, Mapping):
            raise self.fail(_join(where, key), f"expected a table, got {_kind(value)}")
        return value

    def keys(self, data: Mapping[str, Any], allowed: tuple[str, ...], where: str) -> None:
        for key in data:
            if key not in allowed:
                near = difflib.get_close_matches(key, allowed, n=1)
                hint = f"; did you mean {near[0]!r}?" if near else ""
                raise self.fail(
                    _join(where, key), f"unknown field (allowed: {', '.join(allowed)}){hint}"
                )

    def number(
        self,
        data,
        key,
        where,
        default=None,
        *,
        required=False,
        low=None,
        high=None,
        integer=False,
        strict_low=False,
    ):
        if key not in data:
            if required:
                raise self.fail(_join(where, key), "missing (a number is required)")
            return default
        v = data[key]
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(_join(where, key), f"expected a number, got {_kind(v)} {v!r}")
        if integer and float(v) != int(v):
            raise self.fail(_join(where, key), f"expected an integer, got {v!r}")
        if not math.isfinite(v):
            raise self.fail(_join(where, key), f"must be finite, got {v!r}")
        if low is not None and (v <= low if strict_low else v < low):
            rel = ">" if strict_low else ">="
            raise self.fail(_join(where, key), f"must be {rel} {low:g}, got {v!r}")
        if high is not None and v > high:
            raise self.fail(_join(where, key), f"must be <= {high:g}, got {v!r}")
        return int(v) if integer else float(v)

    def string(self, data, key, where, default=None, *, required=False, choices=None):
        if key not in data:
            if required:
                raise self.fail(_join(where, key), "missing (a string is required)")
            return default
        v = data[key]
        if not isinstance(v, str):
            raise self.fail(_join(where, key), f"expected a string, got {_kind(v)} {v!r}")
        if choices and v not in choices:
            raise self.fail(_join(where, key), f"expected one of {', '.join(choices)}, got {v!r}")
        return v

    def boolean(self, data, key, where, default):
        if key not in data:
            return default
        v = data[key]
        if not isinstance(v, bool):
            raise self.fail(_join(where, key), f"expected true or false, got {v!r}")
        return v

    def band(self, data, key, where, default):
        if key not in data:
            return default
        v = data[key]
        if (
            not isinstance(v, list)
            or len(v) != 2
            or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
        ):
            raise self.fail(_join(where, key), f"expected [low, high] in Hz, got {v!r}")
        lo, hi = float(v[0]), float(v[1])
        if not (0 <= lo < hi):
            raise self.fail(_join(where, key), f"need 0 <= low < high Hz, got {v!r}")
        return (lo, hi)


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _kind(v: Any) -> str:
    return {dict: "a table", list: "an array", str: "a string", bool: "a boolean"}.get(
        type(v), type(v).__name__
    )


def load_study(path: str | Path) -> Study:
    """Read and validate a study file (TOML); StudyError naming file, field and reason."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyError(f"study file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyError(f"{path}: cannot read the study file: {exc}") from None
    return parse_study(text, source=str(path), base_dir=path.parent)


def load_resolved(data: Mapping[str, Any]) -> Study:
    """Rebuild a study from :meth:`Study.resolved` (the copy in an output folder)."""
    return parse_study(
        data["text"],
        source=data.get("source", "study.json"),
        base_dir=None,
        base_params=Params.from_dict(data["base_params"]),
        baseline_params=Params.from_dict(data["baseline_params"]),
        noise_distribution=data.get("noise_distribution"),
    )


def default_study_path() -> Path:
    """The packaged copy of the paper's study (``engine/data/piston_intake_valve.toml``)."""
    from importlib.resources import as_file, files

    res = files("engine").joinpath("data", "piston_intake_valve.toml")
    with as_file(res) as p:
        return Path(p)


def parse_study(
    text: str,
    *,
    source: str = "<study>",
    base_dir: Path | None = None,
    base_params: Params | None = None,
    baseline_params: Params | None = None,
    noise_distribution: Mapping[str, Any] | None = None,
) -> Study:
    """Validate the TOML text of a study (see :func:`load_study`).

    ``base_dir`` resolves relative parameter-file paths; ``base_params``,
    ``baseline_params`` and ``noise_distribution`` (:meth:`RobustSpec.distribution_dict`)
    replace the files (a study rebuilt from its output folder).
    """
    r = _Reader(source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{source}: not valid TOML: {exc}") from None
    r.keys(
        data,
        (
            "name",
            "description",
            "factors",
            "design",
            "responses",
            "simulation",
            "analysis",
            "goals",
            "search",
            "noise",
            "robust",
            "screening",
        ),
        "",
    )
    name = r.string(data, "name", "", required=True)
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
        raise r.fail("name", f"use letters, digits, '_', '-', '.' (a folder name), got {name!r}")
    description = r.string(data, "description", "", "")

    sim = _simulation(r, r.table(data, "simulation", ""))
    base = base_params if base_params is not None else _base_params(r, sim, base_dir)
    factors = _factors(r, data)
    for i, f in enumerate(factors):
        _refuse_unused(r, f"factors[{i}].path", f.path, base)
    design = _design(r, r.table(data, "design", ""), len(factors))
    responses = _responses(r, data, base)
    analysis = _analysis(r, r.table(data, "analysis", ""))
    if design.screening and "goals" not in data:
        goals = GoalsSpec(minimize="", hold="none")  # a screening study needs no goal
    else:
        goals = _goals(r, r.table(data, "goals", "", required=True), responses)
    screening = None
    if design.screening:
        screening = _screening(
            r, r.table(data, "screening", ""), responses, [f.name for f in factors]
        )
    elif "screening" in data:
        raise r.fail(
            "screening",
            f"only a screening design (plackett-burman, dsd, or a factorial with "
            f"resolution or runs) has a [screening] table; design.type = {design.type!r}",
        )
    if baseline_params is None:
        baseline_params = _baseline(r, goals, sim, base, base_dir)
    try:
        doe = make_design(factors, design)
    except DamperlabError as exc:
        raise r.fail("design", str(exc)) from None
    if sim.seeds == "replicates" and design.replicates < 2:
        raise r.fail(
            "simulation.seeds",
            "'replicates' needs design.replicates >= 2 (one seed per replicate, the "
            "replicates as blocks)",
        )
    if design.type == "factorial" and analysis.model == "quadratic" and goals.minimize:
        raise r.fail(
            "analysis.model",
            "a two-level factorial cannot estimate squares: use 'interactions' or 'linear'",
        )
    starts = _starts(r, r.table(data, "search", ""), factors)
    study = Study(
        name=name,
        description=description,
        source=source,
        text=text,
        factors=factors,
        design=design,
        responses=responses,
        simulation=sim,
        analysis=analysis,
        goals=goals,
        starts=starts,
        base_params=base,
        baseline_params=baseline_params,
        screening=screening,
        _design=doe,
    )
    _check_points(r, study, doe)
    if "noise" in data or "robust" in data:
        noise, robust = _robust(r, data, study, base_dir, noise_distribution)
        study = dataclasses.replace(study, noise=noise, robust=robust)
    return study


def _simulation(r: _Reader, t: Mapping[str, Any]) -> SimulationSpec:
    w = "simulation"
    r.keys(
        t,
        (
            "duration",
            "seed",
            "seeds",
            "scatter_seeds",
            "solver",
            "wall_limit_s",
            "dyno_amplitude",
            "params",
            "overrides",
            "excitation",
            "analysis",
            "evaluator",
        ),
        w,
    )
    overrides: dict[str, Any] = {}
    for section in ("excitation", "analysis"):
        sub = r.table(t, section, w)
        for key, value in sub.items():
            overrides[f"{section}.{key}"] = value
    for key, value in r.table(t, "overrides", w).items():
        if isinstance(value, Mapping):
            raise r.fail(
                f"{w}.overrides.{key}",
                'write the full dotted path in quotes, e.g. "fluid.chi" = 2e-5',
            )
        overrides[key] = value
    for key, value in overrides.items():
        where = (
            f"{w}.{key}"
            if key.split(".")[0] in ("excitation", "analysis")
            else (f'{w}.overrides."{key}"')
        )
        try:
            spec = parameter_spec(key)
            spec.coerce(value)
        except DamperlabError as exc:
            raise r.fail(where, str(exc)) from None
        if key in ("excitation.duration", "excitation.seed"):
            raise r.fail(where, "set simulation.duration / simulation.seed instead")
    wall = r.number(t, "wall_limit_s", w, 120.0, low=0, strict_low=True)
    return SimulationSpec(
        duration=r.number(t, "duration", w, 10.0, low=0.05, high=600.0),
        seed=r.number(t, "seed", w, 1, low=0, high=2**31 - 1000, integer=True),
        seeds=r.string(t, "seeds", w, "common", choices=SEED_MODES),
        scatter_seeds=r.number(t, "scatter_seeds", w, 5, low=0, high=100, integer=True),
        solver=r.string(t, "solver", w, "fast", choices=SOLVERS),
        wall_limit_s=wall,
        dyno_amplitude_m=r.number(t, "dyno_amplitude", w, 0.025, low=1e-4, high=0.2),
        params_file=r.string(t, "params", w, None),
        overrides=tuple(overrides.items()),
        evaluator=_evaluator(r, t, w),
    )


def load_evaluator(name: str):
    """The function ``"package.module:function"`` names (``simulation.evaluator``).

    It replaces the simulation of a run: ``fn(params: dict[path, value], dyno: list[m/s])
    -> {"metrics": {...}, "dyno": [{"velocity", "rebound_N", "compression_N"}, ...]}``
    (responses of kind ``metric`` and ``force`` read these). For tests of the study
    machinery and surrogate models; StudyError when it cannot be imported.
    """
    import importlib

    module, _, attr = str(name).partition(":")
    if not module or not attr:
        raise StudyError(f"expected 'package.module:function', got {name!r}")
    try:
        fn = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise StudyError(f"cannot import {name!r}: {exc}") from None
    if not callable(fn):
        raise StudyError(f"{name!r} is not a function")
    return fn


def _evaluator(r: _Reader, t: Mapping[str, Any], w: str) -> str:
    """``simulation.evaluator``: ``"package.module:function"``, importable (or "")."""
    name = r.string(t, "evaluator", w, "")
    if not name:
        return ""
    try:
        load_evaluator(name)
    except DamperlabError as exc:
        raise r.fail(f"{w}.evaluator", str(exc)) from None
    return name


def _base_params(r: _Reader, sim: SimulationSpec, base_dir: Path | None) -> Params:
    params = default_params()
    if sim.params_file:
        path = Path(sim.params_file)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        try:
            params = Params.from_toml(path)
        except DamperlabError as exc:
            raise r.fail("simulation.params", str(exc)) from None
    values = dict(sim.overrides)
    values["excitation.duration"] = sim.duration
    values["excitation.seed"] = sim.seed
    try:
        return params.with_values(values)
    except DamperlabError as exc:
        raise r.fail("simulation", f"the overrides make an invalid parameter set: {exc}") from None


def _factors(r: _Reader, data: Mapping[str, Any]) -> tuple[FactorSpec, ...]:
    raw = data.get("factors")
    if raw is None:
        raise r.fail("factors", "missing: give at least two [[factors]] tables")
    if not isinstance(raw, list) or not all(isinstance(x, Mapping) for x in raw):
        raise r.fail("factors", "expected an array of tables ([[factors]])")
    if len(raw) < 2:
        raise r.fail(
            "factors", f"a response-surface study needs at least 2 factors, got {len(raw)}"
        )
    out: list[FactorSpec] = []
    for i, t in enumerate(raw):
        w = f"factors[{i}]"
        r.keys(t, ("path", "name", "low", "high", "unit", "scale"), w)
        path = r.string(t, "path", w, required=True)
        try:
            spec = parameter_spec(path)
        except DamperlabError as exc:
            raise r.fail(f"{w}.path", str(exc)) from None
        if spec.type is str:
            raise r.fail(f"{w}.path", f"{path} is not numeric ({spec.allowed()}): it cannot vary")
        name = r.string(t, "name", w, path.rsplit(".", 1)[1])
        if not _NAME.fullmatch(name) or name in _RESERVED:
            raise r.fail(
                f"{w}.name",
                f"use a short identifier like Q1 (letters, digits, _), "
                f"not a reserved column name; got {name!r}",
            )
        low, high = _parameter_range(r, t, w, spec)
        unit = r.string(t, "unit", w, spec.unit)
        if unit != spec.unit:
            raise r.fail(f"{w}.unit", f"{path} is in {spec.unit!r}, got {unit!r}")
        scale = r.string(t, "scale", w, "linear", choices=SCALES)
        if scale == "log" and not low > 0:
            raise r.fail(f"{w}.low", f'must be > 0 for scale = "log", got {low:g}')
        if any(f.path == path for f in out):
            raise r.fail(f"{w}.path", f"{path} is already a factor")
        if any(f.name == name for f in out):
            raise r.fail(f"{w}.name", f"{name!r} names two factors; give each a unique name")
        out.append(Factor(name, low, high, unit, scale, path))
    return tuple(out)


def _refuse_unused(r: _Reader, where: str, path: str, base: Params) -> None:
    """A factor, noise factor or compensating parameter that the study's model does not
    read (:func:`engine.params.inactive_paths`) would vary nothing: refused, naming the
    option."""
    reason = inactive_paths(base).get(path)
    if reason is not None:
        raise r.fail(where, f"{path} is not used by this study's model: {reason}")


def _design(r: _Reader, t: Mapping[str, Any], k: int) -> DesignSpec:
    w = "design"
    r.keys(
        t,
        (
            "type",
            "alpha",
            "center",
            "blocks",
            "levels",
            "fraction",
            "replicates",
            "seed",
            "randomize",
            "resolution",
            "runs",
            "fold",
            "fake_factors",
        ),
        w,
    )
    typ = r.string(t, "type", w, "ccd", choices=DESIGN_TYPES)
    alpha = t.get("alpha")
    if alpha is not None and (isinstance(alpha, bool) or not isinstance(alpha, str | int | float)):
        raise r.fail(
            f"{w}.alpha", f"expected rotatable, orthogonal, face or a number, got {alpha!r}"
        )
    center = t.get("center")
    if center is not None:
        if isinstance(center, list):
            if len(center) != 2 or not all(isinstance(c, int) and c >= 0 for c in center):
                raise r.fail(f"{w}.center", f"expected N or [cube, axial], got {center!r}")
            center = (int(center[0]), int(center[1]))
        elif isinstance(center, bool) or not isinstance(center, int) or center < 0:
            raise r.fail(
                f"{w}.center", f"expected an integer >= 0 or [cube, axial], got {center!r}"
            )
    if typ != "ccd":
        for key in ("alpha", "levels"):
            if key in t:
                raise r.fail(f"{w}.{key}", f"only a central composite design (ccd) has {key}")
    only = {
        "resolution": ("factorial",),
        "fold": ("factorial",),
        "runs": ("factorial", "plackett-burman"),
        "fake_factors": ("dsd",),
        "fraction": ("ccd", "factorial"),
        "blocks": ("ccd", "bbd", "factorial"),
    }
    for key, types in only.items():
        if key in t and typ not in types:
            raise r.fail(f"{w}.{key}", f"not used by type = {typ!r} (only {', '.join(types)})")
    resolution = r.number(t, "resolution", w, None, low=3, high=5, integer=True)
    runs = r.number(t, "runs", w, None, low=4, integer=True)
    fold = r.string(t, "fold", w, None)
    fraction = t.get("fraction", "full")
    if not isinstance(fraction, str | int) or isinstance(fraction, bool):
        raise r.fail(f"{w}.fraction", f"expected full, half, ... got {fraction!r}")
    seed = t.get("seed", 1)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise r.fail(f"{w}.seed", f"expected an integer >= 0, got {seed!r}")
    return DesignSpec(
        type=typ,
        alpha=alpha,
        center=center,
        blocks=r.number(t, "blocks", w, 1, low=1, integer=True),
        levels=r.string(t, "levels", w, "cube", choices=("cube", "axial")),
        fraction=fraction,
        replicates=r.number(t, "replicates", w, 1, low=1, high=50, integer=True),
        seed=seed,
        randomize=r.boolean(t, "randomize", w, True),
        resolution=resolution,
        runs=runs,
        fold=fold,
        fake_factors=r.number(t, "fake_factors", w, 0, low=0, high=10, integer=True),
    )


def _responses(r: _Reader, data: Mapping[str, Any], base: Params) -> tuple[ResponseSpec, ...]:
    raw = data.get("responses")
    if raw is None:
        raise r.fail("responses", "missing: give at least one [[responses]] table")
    if not isinstance(raw, list) or not raw or not all(isinstance(x, Mapping) for x in raw):
        raise r.fail("responses", "expected a non-empty array of tables ([[responses]])")
    f_max = base.analysis.f_max
    default_band = (base.analysis.band_lo, base.analysis.band_hi)
    out: list[ResponseSpec] = []
    for i, t in enumerate(raw):
        w = f"responses[{i}]"
        r.keys(t, ("name", "kind", "band", "velocity", "direction", "metric"), w)
        kind = r.string(t, "kind", w, required=True, choices=RESPONSE_KINDS)
        band = velocity = direction = metric = None
        if kind in ("vibration", "peak_hz", "band_rms"):
            band = r.band(t, "band", w, default_band)
            if band[1] > f_max:
                raise r.fail(f"{w}.band", f"must end at or below analysis.f_max = {f_max:g} Hz")
            default_name = {"vibration": "vibration", "peak_hz": "peak_hz", "band_rms": "band_rms"}[
                kind
            ]
        elif kind == "force":
            velocity = r.number(t, "velocity", w, required=True, low=0, high=5.0, strict_low=True)
            direction = r.string(t, "direction", w, "compression", choices=DIRECTIONS)
            default_name = f"F{direction[0]}_{velocity:g}"
        else:
            metric = r.string(t, "metric", w, required=True)
            if metric not in METRICS:
                near = difflib.get_close_matches(metric, METRICS, n=1)
                hint = f"; did you mean {near[0]!r}?" if near else ""
                raise r.fail(
                    f"{w}.metric", f"unknown metric {metric!r} (known: {', '.join(METRICS)}){hint}"
                )
            default_name = metric.replace(".", "_")
        for key in ("band", "velocity", "direction", "metric"):
            allowed = {
                "band": kind in ("vibration", "peak_hz", "band_rms"),
                "velocity": kind == "force",
                "direction": kind == "force",
                "metric": kind == "metric",
            }[key]
            if key in t and not allowed:
                raise r.fail(f"{w}.{key}", f"not used by kind = {kind!r}")
        name = r.string(t, "name", w, default_name)
        if not _RESPONSE_NAME.fullmatch(name) or name in _RESERVED:
            raise r.fail(f"{w}.name", f"use letters, digits, '_', '.', got {name!r}")
        if any(o.name == name for o in out):
            raise r.fail(f"{w}.name", f"{name!r} names two responses")
        out.append(ResponseSpec(name, kind, band, velocity, direction, metric))
    return tuple(out)


def _analysis(r: _Reader, t: Mapping[str, Any]) -> AnalysisSpec:
    from engine.rsm import MODELS

    w = "analysis"
    r.keys(t, ("model", "reduce", "alpha_to_remove", "confidence", "region", "corrections"), w)
    model = t.get("model", "quadratic")
    if isinstance(model, list):
        if not model or not all(isinstance(m, str) for m in model):
            raise r.fail(f"{w}.model", "expected a model name or a list of term names")
        model = tuple(model)
    elif not isinstance(model, str) or model not in MODELS:
        raise r.fail(
            f"{w}.model", f"expected one of {', '.join(MODELS)} or a list of terms, got {model!r}"
        )
    return AnalysisSpec(
        model=model,
        reduce=r.boolean(t, "reduce", w, False),
        alpha_to_remove=r.number(t, "alpha_to_remove", w, 0.10, low=0, high=0.999, strict_low=True),
        confidence=r.number(t, "confidence", w, 95.0, low=0, high=99.999, strict_low=True),
        region=r.string(t, "region", w, "box", choices=REGIONS),
        corrections=_count(r, t, "corrections", w, 0, MAX_CORRECTION_ROUNDS),
    )


def _screening(
    r: _Reader,
    t: Mapping[str, Any],
    responses: tuple[ResponseSpec, ...],
    factor_names: list[str],
) -> ScreeningSpec:
    w = "screening"
    r.keys(
        t,
        ("model", "significance", "rsm_responses", "rsm_design", "force_tolerance", "rsm_exclude"),
        w,
    )
    excl = t.get("rsm_exclude", [])
    if not isinstance(excl, list) or not all(isinstance(x, str) for x in excl):
        raise r.fail(f"{w}.rsm_exclude", "expected a list of factor names")
    for x in excl:
        if x not in factor_names:
            raise r.fail(
                f"{w}.rsm_exclude", f"unknown factor {x!r} (factors: {', '.join(factor_names)})"
            )
    names = [x.name for x in responses]
    raw = t.get("rsm_responses", [])
    if not isinstance(raw, list) or not all(isinstance(x, str) for x in raw):
        raise r.fail(f"{w}.rsm_responses", "expected a list of response names")
    for x in raw:
        if x not in names:
            raise r.fail(
                f"{w}.rsm_responses", f"unknown response {x!r} (responses: {', '.join(names)})"
            )
    return ScreeningSpec(
        model=r.string(t, "model", w, "full", choices=SCREENING_MODELS),
        significance=r.number(t, "significance", w, 0.05, low=0, high=0.5, strict_low=True),
        rsm_responses=tuple(raw),
        rsm_exclude=tuple(excl),
        rsm_design=r.string(t, "rsm_design", w, "ccd", choices=RSM_DESIGNS),
        force_tolerance=r.number(t, "force_tolerance", w, 0.05, low=0, high=0.9, strict_low=True),
    )


def _count(r: _Reader, t: Mapping[str, Any], key: str, w: str, default: int, high: int) -> int:
    """An integer ``key`` of table ``t`` in [0, high]."""
    v = t.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= high:
        raise r.fail(f"{w}.{key}", f"expected an integer from 0 to {high}, got {v!r}")
    return int(v)


def _parameter_range(r: _Reader, t: Mapping[str, Any], w: str, spec) -> tuple[float, float]:
    """``low`` and ``high`` of table ``t`` (at ``w``): required, ordered, each a valid value
    of the parameter ``spec``."""
    low = r.number(t, "low", w, required=True)
    high = r.number(t, "high", w, required=True)
    if not low < high:
        raise r.fail(w, f"low must be < high, got low = {low:g}, high = {high:g}")
    for which, v in (("low", low), ("high", high)):
        try:
            spec.coerce(v)
        except DamperlabError as exc:
            raise r.fail(f"{w}.{which}", str(exc)) from None
    return low, high


def _goals(r: _Reader, t: Mapping[str, Any], responses: tuple[ResponseSpec, ...]) -> GoalsSpec:
    w = "goals"
    r.keys(
        t,
        (
            "minimize",
            "hold",
            "tolerance",
            "margin",
            "held",
            "baseline",
            "baseline_values",
            "compensate",
            "desirability",
        ),
        w,
    )
    names = [x.name for x in responses]
    minimize = r.string(t, "minimize", w, required=True)
    if minimize not in names:
        raise r.fail(
            f"{w}.minimize", f"unknown response {minimize!r} (responses: {', '.join(names)})"
        )
    hold = r.string(t, "hold", w, "constraint", choices=HOLD_MODES)
    tol = r.number(t, "tolerance", w, 0.05, low=0, high=0.9, strict_low=True)
    margin = r.string(t, "margin", w, "confidence", choices=MARGIN_MODES)
    forces = [x.name for x in responses if x.kind == "force"]
    held_raw = t.get("held")
    if held_raw is None:
        held = tuple(forces)
    else:
        if not isinstance(held_raw, list) or not all(isinstance(h, str) for h in held_raw):
            raise r.fail(f"{w}.held", "expected a list of force response names")
        for h in held_raw:
            if h not in forces:
                raise r.fail(
                    f"{w}.held",
                    f"{h!r} is not a force response (force responses: "
                    f"{', '.join(forces) or 'none'})",
                )
        held = tuple(held_raw)
    if hold != "none" and not held:
        raise r.fail(
            f"{w}.hold",
            f"hold = {hold!r} needs at least one force response "
            "([[responses]] kind = 'force'); or set hold = 'none'",
        )
    baseline = r.string(t, "baseline", w, "defaults")
    held_specs = [x for x in responses if x.name in held]
    comp = _compensate(r, t, held_specs) if "compensate" in t else None
    if hold == "compensate" and comp is None:
        raise r.fail(
            f"{w}.compensate",
            "hold = 'compensate' needs a [goals.compensate] table "
            "(parameter, low, high; velocity, direction of the reference point; or "
            "[[goals.compensate.parameters]] with path, low, high)",
        )
    des: list[DesirabilityGoal] = []
    raw = t.get("desirability", [])
    if not isinstance(raw, list) or not all(isinstance(x, Mapping) for x in raw):
        raise r.fail(f"{w}.desirability", "expected an array of tables ([[goals.desirability]])")
    for i, g in enumerate(raw):
        gw = f"{w}.desirability[{i}]"
        r.keys(g, ("response", "goal", "lower", "target", "upper", "weight", "importance"), gw)
        resp = r.string(g, "response", gw, required=True)
        if resp not in names:
            raise r.fail(f"{gw}.response", f"unknown response {resp!r}")
        if resp == minimize:
            raise r.fail(f"{gw}.response", f"{resp!r} is already goals.minimize")
        goal = DesirabilityGoal(
            response=resp,
            goal=r.string(g, "goal", gw, required=True, choices=("minimize", "target", "maximize")),
            lower=r.number(g, "lower", gw, required=True),
            target=r.number(g, "target", gw, None),
            upper=r.number(g, "upper", gw, required=True),
            weight=r.number(g, "weight", gw, 1.0),
            importance=r.number(g, "importance", gw, 1.0),
        )
        try:
            goal.to_goal()
        except DamperlabError as exc:
            raise r.fail(gw, str(exc)) from None
        des.append(goal)
    bv = tuple(sorted(r.table(t, "baseline_values", w).items()))
    return GoalsSpec(minimize, hold, tol, held, baseline, comp, tuple(des), margin, bv)


def _compensate(r: _Reader, t: Mapping[str, Any], held: list) -> CompensationSpec:
    """``[goals.compensate]``: the one-point form, or the curve form (``parameters``) whose
    held points are those of the ``held`` force responses."""
    c = r.table(t, "compensate", "goals")
    cw = "goals.compensate"
    if "parameters" not in c:
        r.keys(c, ("parameter", "low", "high", "velocity", "direction", "xtol"), cw)
        par = r.string(c, "parameter", cw, required=True)
        try:
            spec = parameter_spec(par)
        except DamperlabError as exc:
            raise r.fail(f"{cw}.parameter", str(exc)) from None
        lo, hi = _parameter_range(r, c, cw, spec)
        velocity = r.number(c, "velocity", cw, 0.3, low=0, high=5.0, strict_low=True)
        direction = r.string(c, "direction", cw, "compression", choices=DIRECTIONS)
        return CompensationSpec(
            parameters=(CompensatingParameter(par, lo, hi),),
            points=((velocity, direction),),
            xtol=r.number(c, "xtol", cw, None, low=0, strict_low=True),
        )
    r.keys(c, ("parameters",), cw)
    raw = c["parameters"]
    if not isinstance(raw, list) or not all(isinstance(x, Mapping) for x in raw):
        raise r.fail(
            f"{cw}.parameters", "expected an array of tables ([[goals.compensate.parameters]])"
        )
    if not 1 <= len(raw) <= MAX_COMPENSATING:
        raise r.fail(
            f"{cw}.parameters",
            f"expected 1 to {MAX_COMPENSATING} compensating parameters, got {len(raw)}",
        )
    pars: list[CompensatingParameter] = []
    for i, x in enumerate(raw):
        pw = f"{cw}.parameters[{i}]"
        r.keys(x, ("path", "low", "high"), pw)
        path = r.string(x, "path", pw, required=True)
        try:
            spec = parameter_spec(path)
        except DamperlabError as exc:
            raise r.fail(f"{pw}.path", str(exc)) from None
        if path in [p.path for p in pars]:
            raise r.fail(f"{pw}.path", f"{path} is already a compensating parameter")
        lo, hi = _parameter_range(r, x, pw, spec)
        pars.append(CompensatingParameter(path, lo, hi))
    points = tuple(dict.fromkeys((float(h.velocity), h.direction) for h in held))
    return CompensationSpec(parameters=tuple(pars), points=points, curve=True)


def _baseline(
    r: _Reader, goals: GoalsSpec, sim: SimulationSpec, base: Params, base_dir: Path | None
) -> Params:
    label = goals.baseline
    if label in ("defaults", ""):
        params = base
    else:
        path = Path(label)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        try:
            params = Params.from_toml(path)
            params = params.with_values(
                {
                    **dict(sim.overrides),
                    "excitation.duration": sim.duration,
                    "excitation.seed": sim.seed,
                }
            )
        except DamperlabError as exc:
            raise r.fail("goals.baseline", f"{exc} (give 'defaults' or a parameter TOML)") from None
    if goals.baseline_values:
        try:
            params = params.with_values(dict(goals.baseline_values))
        except DamperlabError as exc:
            raise r.fail("goals.baseline_values", str(exc)) from None
    return params


def _starts(
    r: _Reader, t: Mapping[str, Any], factors: tuple[FactorSpec, ...]
) -> dict[str, dict[str, float]]:
    r.keys(t, ("A", "B"), "search")
    names = [f.name for f in factors]
    out: dict[str, dict[str, float]] = {}
    for label, frac in (("A", 0.25), ("B", 0.75)):
        given = r.table(t, label, "search")
        for key in given:
            if key not in names:
                raise r.fail(f"search.{label}.{key}", f"not a factor (factors: {', '.join(names)})")
        point = {}
        for f in factors:
            default = (
                float(f.uncode(2.0 * frac - 1.0)) if f.is_log else f.low + frac * (f.high - f.low)
            )
            v = r.number(given, f.name, f"search.{label}", default)
            if not f.low <= v <= f.high:
                raise r.fail(
                    f"search.{label}.{f.name}",
                    f"= {v:g} lies outside the factor range {f.low:g}–{f.high:g}",
                )
            point[f.name] = v
        out[label] = point
    return out


def _check_points(r: _Reader, study: Study, doe) -> None:
    """Every design point, every corner of the factor box (of a study that searches it),
    the starts: valid parameter sets."""
    names = study.factor_names
    for _, row in doe.table.iterrows():
        settings = {n: float(row[n]) for n in names}
        try:
            study.params_at(settings)
        except DamperlabError as exc:
            pt = ", ".join(f"{n} = {v:.4g}" for n, v in settings.items())
            raise r.fail(
                "factors",
                f"design run {int(row['RunOrder'])} ({pt}) is not a valid parameter set: {exc}",
            ) from None
    lows = [f.low for f in study.factors]
    highs = [f.high for f in study.factors]
    low_box = dict(
        zip(
            names,
            [min(lo, float(doe.table[n].min())) for n, lo in zip(names, lows, strict=True)],
            strict=True,
        )
    )
    high_box = dict(
        zip(
            names,
            [max(hi, float(doe.table[n].max())) for n, hi in zip(names, highs, strict=True)],
            strict=True,
        )
    )
    # a screening study without a goal searches no region: its design points suffice (and
    # 2^15 corners of a 15-factor screening would take most of a minute)
    corners = (
        itertools.product(*[(low_box[n], high_box[n]) for n in names])
        if study.has_goal or not study.is_screening
        else ()
    )
    for corner in corners:
        settings = dict(zip(names, corner, strict=True))
        try:
            study.params_at(settings)
        except DamperlabError as exc:
            pt = ", ".join(f"{n} = {v:.4g}" for n, v in settings.items())
            raise r.fail(
                "factors",
                f"the corner ({pt}) of the search region is not a valid parameter set: {exc}",
            ) from None
    for label, point in study.starts.items():
        try:
            study.params_at(point)
        except DamperlabError as exc:
            raise r.fail(f"search.{label}", f"not a valid parameter set: {exc}") from None
    comp = study.goals.compensate
    if comp is not None and study.goals.hold == "compensate":
        factor_paths = [f.path for f in study.factors]
        for i, p in enumerate(comp.parameters):
            where = f"goals.compensate.parameters[{i}]" if comp.curve else "goals.compensate"
            key = "path" if comp.curve else "parameter"
            _refuse_unused(r, f"{where}.{key}", p.path, study.base_params)
            for which in ("low", "high"):
                try:
                    study.base_params.with_values({p.path: getattr(p, which)})
                except DamperlabError as exc:
                    raise r.fail(f"{where}.{which}", str(exc)) from None
            if p.path in factor_paths:
                raise r.fail(f"{where}.{key}", f"{p.path} is a factor")
        if len(comp.parameters) > 1:  # every corner of the compensation box is a valve
            for corner in itertools.product(*[(p.low, p.high) for p in comp.parameters]):
                values = dict(zip(comp.paths, corner, strict=True))
                try:
                    study.base_params.with_values(values)
                except DamperlabError as exc:
                    pt = ", ".join(f"{k} = {v:g}" for k, v in values.items())
                    raise r.fail(
                        "goals.compensate.parameters",
                        f"the corner ({pt}) of the compensation bounds is not a valid "
                        f"parameter set: {exc}",
                    ) from None


# ----------------------------------------------------------------------------- robust design
# The [[noise]] tables and the [robust] table (issue 16): noise factors, the combined or
# crossed array, the robust optimum's criterion and its Monte-Carlo confirmation.

#: distributions of a noise factor (coded units): normal N(0, sd^2), uniform on its range
#: (coded U(-1, 1), sd 1/sqrt(3)), lognormal (normal on the log scale)
NOISE_DISTRIBUTIONS = ("normal", "uniform", "lognormal")
#: the robust design's arrays: control and noise in one design, or control x noise
ARRAYS = ("combined", "crossed")
#: the robust optimum's criterion: maximize P(gain > threshold), or minimize mean + k sd
ROBUST_OBJECTIVES = ("probability", "mean_sd")
#: the noise part of the response model: main effects (and control x noise), plus the
#: noise x noise interactions, plus the noise squares
NOISE_TERMS = ("linear", "interactions", "quadratic")
#: Monte-Carlo noise samples are drawn truncated at this many sd from the mean (coded);
#: the study file is refused when a value that far out is not a valid parameter
NOISE_TRUNCATION = 3.0


@dataclass(frozen=True)
class NoiseSpec:
    """A noise factor: the parameter it sets, its coding (``factor``: low/high coded -1/+1
    on its scale) and its distribution in coded units (``sd``; ``source`` the
    calibration file it came from, whose covariance is then in :class:`RobustSpec`)."""

    factor: Factor
    sd: float
    distribution: str = "normal"
    source: str | None = None

    @property
    def name(self) -> str:
        """Column name."""
        return self.factor.name

    @property
    def path(self) -> str:
        """Parameter path."""
        return self.factor.path

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {**self.factor.to_dict(), "sd": self.sd, "distribution": self.distribution,
                "from": self.source}  # fmt: skip


@dataclass(frozen=True)
class RobustSpec:
    """The ``[robust]`` table with the noise factors' joint distribution (coded).

    ``array``: ``combined`` (``design``: one design over control and noise factors) or
    ``crossed`` (the study's ``[design]`` crossed with the two-level ``noise_fraction``
    factorial of the noise factors). ``objective``: ``probability`` (maximize
    P(gain > ``threshold_db``)) or ``mean_sd`` (minimize mean + ``k`` sd of the
    minimized response); every held force within its tolerance of the baseline's force
    under the same noise with probability >= ``force_probability``. ``samples``: the
    Monte-Carlo confirmation's noise samples (0: none), drawn with ``sample_seed``.
    ``noise_terms``: the response model's noise part (:data:`NOISE_TERMS`);
    ``seed_pairs``: seeds at which the baseline and the nominal optimum are run at the
    noise's mean to measure the seed-to-seed scatter of a paired difference.
    """

    names: tuple[str, ...]
    mean: tuple[float, ...]
    cov: tuple[tuple[float, ...], ...]
    array: str = "combined"
    design: DesignSpec = field(default_factory=DesignSpec)
    noise_fraction: str | int = "full"
    objective: str = "probability"
    k: float = 2.0
    threshold_db: float = 1.5
    force_probability: float = 0.9
    samples: int = 30
    sample_seed: int = 1
    noise_terms: str = "linear"
    seed_pairs: int = 5

    def distribution(self):  # -> engine.rsm.robust.NoiseDistribution
        """The noise factors' mean and covariance, coded."""
        import numpy as np

        from engine.rsm.robust import NoiseDistribution

        return NoiseDistribution(self.names, np.array(self.mean), np.array(self.cov))

    def distribution_dict(self) -> dict[str, Any]:
        """``names``, ``mean``, ``cov`` (coded): what ``study.json`` keeps of a calibration."""
        return {"names": list(self.names), "mean": list(self.mean),
                "cov": [list(r) for r in self.cov]}  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        d = {k: v for k, v in self.__dict__.items() if k not in ("names", "mean", "cov")}
        d["design"] = self.design.to_dict()
        return {**d, **self.distribution_dict()}


def robust_design(study: Study):  # -> engine.doe.Design
    """The robust study's design over control then noise factors (cube-coded factors).

    Combined: :func:`make_design` of every factor with ``robust.design``'s options.
    Crossed: each run of the study's design at each run of the noise factorial (run
    order: control run order, then the noise factorial's standard order).
    """
    import numpy as np
    import pandas as pd

    from engine.doe import factorial
    from engine.doe.table import Design

    rb = study.robust
    if rb is None:
        raise StudyError(f"{study.source}: not a robust study (no [[noise]])")
    nf = tuple(n.factor for n in study.noise)
    if rb.array == "combined":
        return make_design(study.factors + nf, rb.design)
    ctrl = study.build_design()
    noise = factorial(list(nf), fraction=rb.noise_fraction, randomize=False)
    cf = ctrl.cube_factors()
    names = [f.name for f in cf] + [f.name for f in nf]
    rows, coded = [], []
    for i, (_, c) in enumerate(ctrl.table.iterrows()):
        for j, (_, z) in enumerate(noise.table.iterrows()):
            row = {"StdOrder": 0, "RunOrder": len(rows) + 1, "PtType": int(c["PtType"]),
                   "Blocks": 1}  # fmt: skip
            row.update({f.name: float(c[f.name]) for f in cf})
            row.update({f.name: float(z[f.name]) for f in nf})
            row["StdOrder"] = (int(c["StdOrder"]) - 1) * noise.n_runs + int(z["StdOrder"])
            rows.append(row)
            coded.append(np.concatenate([ctrl.coded[i], noise.coded[j]]))
    table = pd.DataFrame(rows, columns=["StdOrder", "RunOrder", "PtType", "Blocks", *names])
    return Design(
        "crossed", cf + nf, table, np.array(coded), None, 1, 1,
        info={"control": ctrl.kind, "noise": noise.info.get("fraction"),
              "control_runs": ctrl.n_runs, "noise_runs": noise.n_runs},
    )  # fmt: skip


def _noise_entry(r: _Reader, t: Mapping[str, Any], w: str, study: Study, base_dir):
    """One ``[[noise]]`` table -> (NoiseSpec, calibration path or None)."""
    r.keys(t, ("path", "name", "low", "high", "unit", "scale", "sd", "distribution", "from"), w)
    path = r.string(t, "path", w, required=True)
    try:
        spec = parameter_spec(path)
    except DamperlabError as exc:
        raise r.fail(f"{w}.path", str(exc)) from None
    if spec.type is str:
        raise r.fail(f"{w}.path", f"{path} is not numeric ({spec.allowed()}): it cannot vary")
    if any(f.path == path for f in study.factors):
        raise r.fail(f"{w}.path", f"{path} is a control factor; it cannot also be noise")
    _refuse_unused(r, f"{w}.path", path, study.base_params)
    name = r.string(t, "name", w, path.rsplit(".", 1)[1])
    if not _NAME.fullmatch(name) or name in _RESERVED:
        raise r.fail(f"{w}.name", f"use a short identifier (letters, digits, _), got {name!r}")
    if name in study.factor_names:
        raise r.fail(f"{w}.name", f"{name!r} is a control factor's name")
    low, high = _parameter_range(r, t, w, spec)
    unit = r.string(t, "unit", w, spec.unit)
    if unit != spec.unit:
        raise r.fail(f"{w}.unit", f"{path} is in {spec.unit!r}, got {unit!r}")
    source = r.string(t, "from", w, None)
    if source is not None:
        for key in ("sd", "distribution"):
            if key in t:
                raise r.fail(f"{w}.{key}", f"the calibration file ({source}) gives the spread")
    dist = r.string(t, "distribution", w, "normal", choices=NOISE_DISTRIBUTIONS)
    scale = r.string(t, "scale", w, "log" if dist == "lognormal" else "linear", choices=SCALES)
    if dist == "lognormal" and scale != "log":
        raise r.fail(f"{w}.scale", 'a lognormal noise factor is coded on scale = "log"')
    if scale == "log" and not low > 0:
        raise r.fail(f"{w}.low", f'must be > 0 for scale = "log", got {low:g}')
    if dist == "uniform" and "sd" in t:
        raise r.fail(f"{w}.sd", "a uniform noise factor spans its range (coded sd 1/sqrt(3))")
    sd = r.number(t, "sd", w, 1.0, low=0, strict_low=True)
    if dist == "uniform":
        sd = 1 / math.sqrt(3)
    if source is not None:
        p = Path(source)
        if not p.is_absolute():
            p = (base_dir or Path.cwd()) / p
        source = str(p)
    return NoiseSpec(Factor(name, low, high, unit, scale, path), sd, dist, source)


def _robust(r: _Reader, data, study: Study, base_dir, stored) -> tuple:
    """``[[noise]]`` and ``[robust]`` -> (noise specs, RobustSpec); refusals name the field.

    ``stored``: the coded distribution kept in ``study.json`` (a rebuilt study does not
    read its calibration file again)."""
    import numpy as np

    raw = data.get("noise")
    if raw is None:
        raise r.fail("robust", "a robust study needs [[noise]] tables")
    if not isinstance(raw, list) or not raw or not all(isinstance(x, Mapping) for x in raw):
        raise r.fail("noise", "expected an array of tables ([[noise]])")
    noise: list[NoiseSpec] = []
    for i, t in enumerate(raw):
        n = _noise_entry(r, t, f"noise[{i}]", study, base_dir)
        if any(m.path == n.path for m in noise):
            raise r.fail(f"noise[{i}].path", f"{n.path} is already a noise factor")
        if any(m.name == n.name for m in noise):
            raise r.fail(f"noise[{i}].name", f"{n.name!r} names two noise factors")
        noise.append(n)
    if study.goals.hold == "compensate":
        raise r.fail("goals.hold", "a robust study holds the forces as constraints, not "
                     "'compensate'")  # fmt: skip
    names = tuple(n.name for n in noise)
    mean = np.zeros(len(noise))
    cov = np.diag([n.sd**2 for n in noise])
    if stored is not None:
        mean, cov = np.asarray(stored["mean"], float), np.asarray(stored["cov"], float)
    else:
        from engine.calibrate import calibration_noise

        for src in dict.fromkeys(n.source for n in noise if n.source):
            idx = [i for i, n in enumerate(noise) if n.source == src]
            ranges = {noise[i].path: (noise[i].factor.low, noise[i].factor.high,
                                      noise[i].factor.scale) for i in idx}  # fmt: skip
            where = f"noise[{idx[0]}].from"
            if not Path(src).is_file():
                raise r.fail(where, f"calibration file not found: {src}")
            try:
                d = calibration_noise(Path(src), ranges)
            except DamperlabError as exc:
                raise r.fail(where, f"{src}: {exc}") from None
            mean[idx] = d.mean
            cov[np.ix_(idx, idx)] = d.cov
    noise = [dataclasses.replace(n, sd=float(np.sqrt(cov[i, i]))) if n.source else n
             for i, n in enumerate(noise)]  # fmt: skip
    for i, n in enumerate(noise):
        # (1 - 1e-9): the draws stay strictly inside; a bound exactly 3 sd out is valid
        half = (1.0 if n.distribution == "uniform" else NOISE_TRUNCATION * n.sd) * (1 - 1e-9)
        for z in (mean[i] - half, mean[i] + half):
            v = float(n.factor.uncode(z))
            try:
                study.base_params.with_values({n.path: v})
            except DamperlabError as exc:
                raise r.fail(f"noise[{i}]", f"{n.path} = {v:.4g} (coded {z:+.2f}, within the "
                             f"{NOISE_TRUNCATION:g} sd the Monte Carlo draws) is not a valid "
                             f"parameter set: {exc}") from None  # fmt: skip
    rb = _robust_table(r, r.table(data, "robust", ""), len(study.factors) + len(noise))
    rb = dataclasses.replace(rb, names=names, mean=tuple(map(float, mean)),
                             cov=tuple(tuple(map(float, c)) for c in cov))  # fmt: skip
    if rb.noise_terms == "quadratic" and (rb.array == "crossed" or rb.design.type == "factorial"):
        raise r.fail("robust.noise_terms", "noise squares need three levels of each noise "
                     "factor: a combined ccd or bbd")  # fmt: skip
    out = (tuple(noise), rb)
    probe = dataclasses.replace(study, noise=out[0], robust=rb)
    try:
        doe = robust_design(probe)
    except DamperlabError as exc:
        raise r.fail("robust.design", str(exc)) from None
    for _, row in doe.table.iterrows():
        values = {n.path: float(row[n.name]) for n in noise}
        try:
            study.params_at({f.name: float(row[f.name]) for f in study.factors}).with_values(values)
        except DamperlabError as exc:
            raise r.fail("robust", f"robust design run {int(row['RunOrder'])} is not a valid "
                         f"parameter set: {exc}") from None  # fmt: skip
    return out


def _robust_table(r: _Reader, t: Mapping[str, Any], k: int) -> RobustSpec:
    w = "robust"
    r.keys(t, ("array", "design", "noise_fraction", "objective", "k", "threshold",
               "force_probability", "samples", "sample_seed", "noise_terms",
               "seed_pairs"), w)  # fmt: skip
    array = r.string(t, "array", w, "combined", choices=ARRAYS)
    sub = dict(r.table(t, "design", w))
    if array == "crossed" and sub:
        raise r.fail(f"{w}.design", "a crossed array uses [design] for the control factors "
                     "and noise_fraction for the noise")  # fmt: skip
    sub.setdefault("type", "ccd")
    if sub["type"] == "ccd":
        sub.setdefault("alpha", "face")
        sub.setdefault("center", 1)
    try:
        design = _design(r, sub, k)
    except StudyError as exc:
        raise StudyError(str(exc).replace(": design.", ": robust.design.")) from None
    frac = t.get("noise_fraction", "full")
    if array == "combined" and "noise_fraction" in t:
        raise r.fail(f"{w}.noise_fraction", "only a crossed array has a noise design")
    if not isinstance(frac, str | int) or isinstance(frac, bool):
        raise r.fail(f"{w}.noise_fraction", f"expected full, half, ... got {frac!r}")
    return RobustSpec(
        names=(),
        mean=(),
        cov=(),
        array=array,
        design=design,
        noise_fraction=frac,
        objective=r.string(t, "objective", w, "probability", choices=ROBUST_OBJECTIVES),
        k=r.number(t, "k", w, 2.0, low=0),
        threshold_db=r.number(t, "threshold", w, 1.5),
        force_probability=r.number(t, "force_probability", w, 0.9, low=0.5, high=0.9999),
        samples=r.number(t, "samples", w, 30, low=0, high=10000, integer=True),
        sample_seed=r.number(t, "sample_seed", w, 1, low=0, high=2**31 - 1, integer=True),
        noise_terms=r.string(t, "noise_terms", w, "linear", choices=NOISE_TERMS),
        seed_pairs=r.number(t, "seed_pairs", w, 5, low=0, high=100, integer=True),
    )
