"""Plant tolerances of the comparison's Monte Carlo: a TOML of distributions, and the plants drawn from it.

The file (``studies/scenarios/tolerances.toml`` by default) has four tables:

* ``[contacts]``: ``mu_c``, ``mu_ba``, ``sigma0`` (any field of :class:`ceps_ctrl.lugre.LuGre`),
  each drawn independently for every LuGre contact of the plant (:func:`plant.ceps.contacts`);
  ``mu_ba`` is kept at least ``mu_c`` (a draw below it is raised to it: no Stribeck drop);
* ``[parameters]``: dotted plant parameters (``"motor.R_m"``), each its own distribution, or
  ``{ same_factor_as = "motor.k_t" }`` for one physical constant written twice;
* ``[sensors.<channel>]``: ``gain`` and ``offset`` of a sensor channel as the ECU reads it
  (:class:`controllers.ecu_effects.ChannelError`);
* ``[ecu]``: ``compute_delay_probability``, the chance of one more ECU sample of compute delay.

A distribution is ``{ factor = [lo, hi] }`` (nominal times ``U(lo, hi)``), ``{ add = [lo, hi] }``
(nominal plus ``U(lo, hi)``, units allowed as in parameter files), ``{ factor_normal = [mean,
std] }`` or ``{ add_normal = [mean, std] }``. Plant ``k`` of a draw with seed ``s`` uses the random
stream ``numpy.random.default_rng([s, k])``: every plant is reproducible by itself, whatever
order the plants run in.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import ParameterError
from ceps_ctrl.lugre import LuGre
from ceps_ctrl.units import UnitProblem, to_si
from controllers import ecu_effects
from controllers.base import SENSOR_CHANNELS

KINDS = ("factor", "add", "factor_normal", "add_normal")


@dataclass(frozen=True)
class Draw:
    """One distribution: ``kind`` (:data:`KINDS`) and its two numbers (bounds or mean and std, SI)."""

    kind: str
    a: float
    b: float

    def sample(self, rng: np.random.Generator, nominal: float) -> float:
        """A value of the parameter whose nominal value is ``nominal``."""
        if self.kind == "factor":
            return nominal * rng.uniform(self.a, self.b)
        if self.kind == "add":
            return nominal + rng.uniform(self.a, self.b)
        if self.kind == "factor_normal":
            return nominal * rng.normal(self.a, self.b)
        return nominal + rng.normal(self.a, self.b)


@dataclass(frozen=True)
class Tolerances:
    """The distributions of a tolerances file (module docstring)."""

    contacts: tuple[tuple[str, Draw], ...]
    parameters: tuple[tuple[str, Draw | str], ...]  # a str: the parameter whose factor it shares
    sensors: tuple[tuple[str, str, Draw], ...]  # (channel, "gain" | "offset", draw)
    compute_delay_probability: float
    source: str


@dataclass(frozen=True)
class Plant:
    """One drawn plant: its parameter set, the ECU's sensor errors and compute delay [samples]."""

    params: Any
    errors: ecu_effects.SensorErrors
    delay: int


def default_path() -> Path:
    from importlib import resources

    return Path(str(resources.files("studies") / "scenarios" / "tolerances.toml"))


def _draw(raw: Any, unit: str, where: str, problems: list[str]) -> Draw | None:
    if not isinstance(raw, dict) or len(raw) != 1 or next(iter(raw)) not in KINDS:
        problems.append(
            f"{where}: expected one of {{ {' | '.join(f'{k} = [a, b]' for k in KINDS)} }}, got {raw!r}"
        )
        return None
    kind, vals = next(iter(raw.items()))
    if not isinstance(vals, list) or len(vals) != 2:
        problems.append(f"{where}.{kind}: expected two values [a, b], got {vals!r}")
        return None
    try:
        u = "1" if kind.startswith("factor") else unit
        a, b = (to_si(v, u) for v in vals)
    except UnitProblem as exc:
        problems.append(f"{where}.{kind}: {exc}")
        return None
    if kind in ("factor", "add") and not a <= b:
        problems.append(f"{where}.{kind}: the bounds must satisfy a <= b, got [{a:g}, {b:g}]")
    if kind == "factor" and a < 0:
        problems.append(f"{where}.factor: a factor must not be negative, got {a:g}")
    if kind.endswith("_normal") and b < 0:
        problems.append(f"{where}.{kind}: the standard deviation must not be negative, got {b:g}")
    return Draw(kind, a, b)


def load(path: str | Path | None, base: Any) -> Tolerances:
    """The tolerances in ``path`` (the shipped file when None), checked against the plant set ``base``.

    Raises:
        ParameterError: every problem (unknown table, key or parameter, a bad distribution, a unit of the
            wrong kind), one line each, naming the key.
    """
    from plant.parameters import CepsParams
    from studies.sweep.spec import leaf_spec

    source = str(path or default_path())
    tree = param_sets.read_toml(source)
    problems: list[str] = []
    known = {"contacts", "parameters", "sensors", "ecu"}
    problems += [f"{k}: unknown table; allowed: {', '.join(sorted(known))}" for k in tree if k not in known]
    lugre_units = {f.name: param_sets.spec_of(f).unit for f in _fields(LuGre)}
    contacts = []
    for name, raw in (tree.get("contacts") or {}).items():
        if name not in lugre_units:
            problems.append(f"contacts.{name}: not a LuGre parameter; allowed: {', '.join(lugre_units)}")
            continue
        d = _draw(raw, lugre_units[name], f"contacts.{name}", problems)
        if d is not None:
            contacts.append((name, d))
    parameters: list[tuple[str, Draw | str]] = []
    for key, raw in (tree.get("parameters") or {}).items():
        spec = leaf_spec(CepsParams, key)
        if spec is None or spec.kind != "float":
            problems.append(f"parameters.{key}: not a float parameter of the plant set")
            continue
        if isinstance(raw, dict) and set(raw) == {"same_factor_as"}:
            parameters.append((key, str(raw["same_factor_as"])))
            continue
        d = _draw(raw, spec.unit, f"parameters.{key}", problems)
        if d is not None:
            parameters.append((key, d))
    drawn = {k for k, v in parameters if not isinstance(v, str)}
    for key, v in parameters:
        if isinstance(v, str) and v not in drawn:
            problems.append(f"parameters.{key}.same_factor_as: {v!r} is not a drawn parameter of this table")
    units = {s.name: s.unit for s in SENSOR_CHANNELS}
    sensors = []
    for ch, body in (tree.get("sensors") or {}).items():
        if ch not in units:
            problems.append(f"sensors.{ch}: not a sensor channel; allowed: {', '.join(units)}")
            continue
        for field, raw in (body or {}).items():
            if field not in ("gain", "offset"):
                problems.append(f"sensors.{ch}.{field}: unknown; allowed: gain, offset")
                continue
            d = _draw(raw, "1" if field == "gain" else units[ch], f"sensors.{ch}.{field}", problems)
            if d is not None:
                sensors.append((ch, field, d))
    prob = (tree.get("ecu") or {}).get("compute_delay_probability", 0.0)
    extra = [k for k in (tree.get("ecu") or {}) if k != "compute_delay_probability"]
    problems += [f"ecu.{k}: unknown; allowed: compute_delay_probability" for k in extra]
    if isinstance(prob, bool) or not isinstance(prob, (int, float)) or not 0.0 <= prob <= 1.0:
        problems.append(f"ecu.compute_delay_probability: a probability in [0, 1], got {prob!r}")
        prob = 0.0
    if problems:
        raise ParameterError(problems, source)
    return Tolerances(tuple(contacts), tuple(parameters), tuple(sensors), float(prob), source)


def _fields(cls: type) -> list[Any]:
    return [
        f
        for f in dataclasses.fields(cls)
        if param_sets.spec_of(f) is not None and param_sets.spec_of(f).kind == "float"
    ]


def draw(base: Any, tol: Tolerances, seed: int, k: int) -> Plant:
    """Plant ``k`` of the draw with ``seed`` (module docstring)."""
    from plant.ceps import contacts

    rng = np.random.default_rng([int(seed), int(k)])
    changes: dict[str, float] = {}
    for c in contacts():
        f = c.params(base)
        for name, d in tol.contacts:
            changes[f"{c.friction}.{name}"] = d.sample(rng, getattr(f, name))
        mu_c = changes.get(f"{c.friction}.mu_c", f.mu_c)
        if changes.get(f"{c.friction}.mu_ba", f.mu_ba) < mu_c:
            changes[f"{c.friction}.mu_ba"] = mu_c
    factor_of: dict[str, float] = {}
    for key, d in tol.parameters:
        if isinstance(d, str):
            continue
        nominal = _value(base, key)
        changes[key] = d.sample(rng, nominal)
        factor_of[key] = changes[key] / nominal if nominal else 1.0
    for key, d in tol.parameters:
        if isinstance(d, str):
            changes[key] = _value(base, key) * factor_of[d]
    plant = param_sets.replace(base, **changes)
    chans = {s.name: ecu_effects.NO_ERROR for s in SENSOR_CHANNELS}
    for ch, field, d in tol.sensors:
        e = chans[ch]
        nominal = getattr(e, field)
        chans[ch] = dataclasses.replace(e, **{field: d.sample(rng, nominal)})
    delay = int(rng.uniform() < tol.compute_delay_probability)
    return Plant(plant, ecu_effects.errors(**chans), delay)


def _value(obj: Any, dotted: str) -> float:
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return float(obj)


def describe(p: Plant, base: Any) -> dict[str, float]:
    """The drawn plant's deviations from ``base`` as ratios (parameters) and values (sensor errors, delay)."""
    out: dict[str, float] = {}
    for (name, _, a), (_, _, b) in zip(param_sets.leaves(base), param_sets.leaves(p.params), strict=True):
        if isinstance(a, float) and a != b and math.isfinite(a) and a != 0:
            out[name] = b / a
    e = p.errors.T_tb_s
    out.update({"T_tb_s.gain": e.gain, "T_tb_s.offset": e.offset, "compute_delay": float(p.delay)})
    return out
