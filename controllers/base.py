"""The assist-law interface: a controller sees sensor samples only and returns the current target.

Every assist law is a :class:`ceps_ctrl.model.DiscreteModel` whose inputs are named sensor
channels (a subset of :data:`SENSOR_CHANNELS`) and whose outputs include ``i_tgt`` [A], the
motor current target. It never reads plant states.

Each kind of law is declared once, by a :class:`LawSpec`: its name, parameter class, how its
discrete model is built, its design procedure and tuning file, the sensors it reads, and what it
reports besides the current (its :class:`Counter` outputs, such as fallbacks to the map, and its
:class:`Estimate` outputs, such as a rack-force estimate, with the plant signal each estimates).
The registry (:mod:`controllers.registry`), ``design``, ``compare``, ``sweep`` and the export read
the spec; nothing dispatches on a law's name or on its signal names.

An :class:`AssistLaw` is one law of a kind with its parameter set: the one object the runner,
the linear analysis and the comparison take, so a law's parameters travel with every run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.model import DiscreteModel, Signal

SENSOR_CHANNELS = (
    Signal("T_tb_s", "N*m", "torque sensor (torsion-bar torque)"),
    Signal("i_m_s", "A", "motor current sensor"),
    Signal("theta_m_s", "rad", "motor angle sensor"),
    Signal("theta_sw_s", "rad", "steering angle sensor"),
    Signal("v_veh_s", "m/s", "vehicle speed"),
)

COMMAND = Signal("i_tgt", "A", "motor current target")

REDUCTIONS = ("max", "sum")


@dataclass(frozen=True)
class Counter:
    """A count the law outputs, reported per run and summed over a comparison's runs.

    Attributes:
        name: the law's output signal.
        unit: its unit (``"1"`` for a count of samples or events).
        meaning: what it counts, for tables.
        per_run: how a run's samples reduce to its count: ``"max"`` for a cumulative counter
            (its largest value), ``"sum"`` for a per-sample flag.
    """

    name: str
    unit: str
    meaning: str
    per_run: str = "max"

    def __post_init__(self) -> None:
        if self.per_run not in REDUCTIONS:
            raise ValueError(
                f"counter {self.name}: per_run must be one of {REDUCTIONS}, got {self.per_run!r}"
            )

    def of(self, samples: np.ndarray) -> float:
        """The run's count from the output's samples (0 for an empty run)."""
        s = np.asarray(samples, float)
        if not s.size:
            return 0.0
        return float(np.max(s) if self.per_run == "max" else np.sum(s))


@dataclass(frozen=True)
class Estimate:
    """An estimate the law outputs and the plant output it estimates (compared in the runs).

    Attributes:
        name: the law's output signal.
        truth: the plant's output signal it estimates (same unit).
        unit: the unit of both.
        meaning: what is estimated, for tables.
    """

    name: str
    truth: str
    unit: str
    meaning: str


@dataclass(frozen=True)
class Convergence:
    """How to check that an observer forgets a wrong initial state.

    The law's recorded sensor samples are replayed from ``wrong_initial(params)`` (state name ->
    value) and from its own initial state; the estimate ``output`` of both must agree within
    ``tolerance(params)`` [unit of the output].
    """

    wrong_initial: Callable[[Any], dict[str, float]]
    output: str
    tolerance: Callable[[Any], float]


@dataclass(frozen=True)
class Tuning:
    """A law's own design tuning: its parameter class and the shipped TOML file."""

    cls: type
    default_path: Callable[[], Path]

    def load(self, path: str | Path | None = None) -> Any:
        """The tuning in ``path`` (the shipped file when None); every bad key named."""
        return param_sets.load_toml(self.cls, path or self.default_path())


@dataclass(frozen=True)
class LawSpec:
    """One kind of assist law, declared once (module docstring).

    Attributes:
        name: the kind's name (``map``, ``lugre``, ...), used in tables, files and the CLI.
        title: one line saying what the law does.
        param_cls: the law's parameter class (what ``design`` writes and ``load`` reads).
        build: ``params -> DiscreteModel`` (sensor channels in, ``i_tgt`` [A] out); a module-level
            function, so a law pickles by reference to worker processes.
        design: ``(plant, bench, tuning, base_map) -> controllers.design.Design``: derives the
            parameters from the plant set, the shared design bench
            (:class:`controllers.design.DesignOptions`), the law's own ``tuning`` (None when
            it has none) and the map it builds on (None: the shipped map).
        sensors: the sensor channels it reads (checked before its design runs).
        tuning: its own tuning file, or None.
        initial: ``params -> {state name: value}``, the law's initial state (None: all zero).
        counters: counts it outputs (fallbacks, degradations), reported per run.
        estimates: estimates it outputs, compared with the plant signals they estimate.
        convergence: how an observer's forgetting of a wrong initial state is checked, or None.
        compensation: parameter path of the share of the friction it compensates (``kappa``),
            lowered by the safer tunings; None when it compensates none.
    """

    name: str
    title: str
    param_cls: type
    build: Callable[[Any], DiscreteModel]
    design: Callable[..., Any]
    sensors: tuple[str, ...]
    tuning: Tuning | None = None
    initial: Callable[[Any], dict[str, float]] | None = None
    counters: tuple[Counter, ...] = ()
    estimates: tuple[Estimate, ...] = ()
    convergence: Convergence | None = None
    compensation: str | None = None

    def __post_init__(self) -> None:
        known = [s.name for s in SENSOR_CHANNELS]
        bad = [s for s in self.sensors if s not in known]
        if bad:
            raise ValueError(f"law {self.name}: sensors {bad} are not sensor channels; available: {known}")

    def law(
        self, params: Any, name: str | None = None, build: Callable[[Any], DiscreteModel] | None = None
    ) -> AssistLaw:
        """This kind's law with ``params`` (row name ``name``, default the kind's; ``build`` another
        model of the same law, e.g. the NMPC's unconstrained feedback)."""
        return AssistLaw(name or self.name, build or self.build, params, self)

    def load(self, path: str | Path, name: str | None = None) -> AssistLaw:
        """The law with the parameter set in the TOML file ``path`` (as ``design`` writes it)."""
        return self.law(param_sets.load_toml(self.param_cls, path), name)

    def kappa(self, params: Any) -> float | None:
        """The share of the friction compensated [1], or None when the law has none."""
        if self.compensation is None:
            return None
        node = params
        for part in self.compensation.split("."):
            node = getattr(node, part)
        return float(node)


@lru_cache(maxsize=64)
def _model(build: Callable[[Any], DiscreteModel], params: Any) -> DiscreteModel:
    return build(params)


@dataclass(frozen=True)
class AssistLaw:
    """An assist law ready to run: its kind, how its discrete model is built, and its parameter set.

    The model is built from ``build(params)`` once per process; only the name, the kind (its
    module-level functions), and the parameter values travel when a law is sent to a worker.

    Attributes:
        name: the row name in tables and file names (the kind's name unless the user gave one).
        build: ``params -> DiscreteModel`` (sensor channels in, ``i_tgt`` [A] out).
        params: its parameter object (an instance of the model's ``param_cls``).
        spec: the kind it is (counters, estimates, tuning; :class:`LawSpec`).
    """

    name: str
    build: Callable[[Any], DiscreteModel]
    params: Any
    spec: LawSpec = field(repr=False)

    @property
    def model(self) -> DiscreteModel:
        return _model(self.build, self.params)

    @property
    def kind(self) -> str:
        """The name of the law's kind (its spec)."""
        return self.spec.name

    def xc0(self) -> np.ndarray:
        """The law's initial state vector: the spec's ``initial(params)`` by name, zeros elsewhere."""
        init = self.spec.initial
        return self.model.vector("state", init(self.params) if init else {})

    def __post_init__(self) -> None:
        names = [s.name for s in SENSOR_CHANNELS]
        for n in self.model.input_names:
            if n not in names:
                raise ValueError(f"law {self.name}: input {n!r} is not a sensor channel; available: {names}")
            if n not in self.spec.sensors:
                raise ValueError(
                    f"law {self.name}: input {n!r} is not among its spec's sensors {self.spec.sensors}"
                )
        outs = self.model.output_names
        if COMMAND.name not in outs:
            raise ValueError(f"law {self.name}: its outputs must include {COMMAND.name}")
        declared = [c.name for c in self.spec.counters] + [e.name for e in self.spec.estimates]
        missing = [n for n in declared if n not in outs]
        if missing:
            raise ValueError(f"law {self.name}: its spec declares outputs {missing} the model does not have")

    @property
    def pc(self) -> np.ndarray:
        """The parameter vector in the model's order."""
        return self.model.pvec(self.params)

    def describe(self) -> dict[str, Any]:
        """Name, kind, model and every parameter with unit and meaning (for metadata files)."""
        return {
            "name": self.name,
            "kind": self.kind,
            "model": self.model.name,
            "params": param_sets.describe(self.params),
        }
