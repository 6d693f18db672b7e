"""The standard-test metrics at a point of the plant's parameters, as one sweep evaluator.

:class:`StandardMetrics` returns, for a point ``{dotted plant parameter: value}``
(the shipped set elsewhere), the metrics of the standard tests, each computed with the
standard study's own case function:

* ``lissajous.angle_width_at_zero_torque``, ``lissajous.torque_width_at_zero_angle`` [rad, N m]
  (:data:`studies.loops.METRICS`) - Lissajous at one frequency
  (:func:`studies.standard.lissajous.run_case`, the study's shipped scenario otherwise);
* ``inverse_input.gain`` [N m/N] - ``|T_sw / F_ld|`` at one frequency
  (:func:`studies.standard.inverse_input.run_case`);
* ``worm.eta_fwd``, ``worm.eta_back``, ``rack.eta_fwd``, ``rack.eta_back`` [1] - gear
  efficiencies at one load each (:func:`studies.standard._gear_efficiency.run_case`, the
  efficiency studies' speeds and run settings);
* ``weave.<metric>`` - the on-centre weave metrics (Norman) of ``studies.vehicle.weave`` at the
  parameter set's friction (:func:`studies.vehicle.weave.run_case`, the weave scenario with the
  amplitude search tightened to ``weave_amplitude_tolerance``), when that module exists: the
  code looks for it at run time. The peak lateral acceleration is left out: it is the target of
  the amplitude search, its sensitivity that of the search's tolerance.

It is a frozen dataclass of plain values: it pickles to worker processes and Dask workers.
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass, field
from typing import Any

from ceps_ctrl import params as param_sets
from studies.sweep.evaluators import base_plant

WEAVE_MODULE = "studies.vehicle.weave"
LISSAJOUS = ("angle_width_at_zero_torque", "torque_width_at_zero_angle")  # the Lissajous metrics screened
WEAVE_LEFT_OUT = ("peak_lateral_acceleration",)  # the amplitude search's target (module docstring)


def weave_available() -> bool:
    """Whether the weave study (``studies.vehicle.weave`` with a ``STUDY``) is installed."""
    try:
        if importlib.util.find_spec(WEAVE_MODULE) is None:
            return False
    except ModuleNotFoundError:
        return False
    return getattr(importlib.import_module(WEAVE_MODULE), "STUDY", None) is not None


def fix_constraints(point: dict[str, float], base: Any) -> dict[str, float]:
    """Raise each LuGre ``mu_ba`` below its ``mu_c`` in the point to ``mu_c`` (mu_ba >= mu_c is required)."""
    out = dict(point)
    groups = {k.rsplit(".", 1)[0] for k in point if k.endswith((".mu_c", ".mu_ba"))}
    for g in groups:
        node = base
        for part in g.split("."):
            node = getattr(node, part)
        mu_c = out.get(f"{g}.mu_c", node.mu_c)
        mu_ba = out.get(f"{g}.mu_ba", node.mu_ba)
        if mu_ba < mu_c:
            out[f"{g}.mu_ba"] = mu_c
    return out


@dataclass(frozen=True)
class StandardMetrics:
    """Evaluator of the standard-test metrics (module docstring); frequencies [Hz], loads [N m, N]."""

    lissajous: bool
    inverse_input: bool
    worm_efficiency: bool
    rack_efficiency: bool
    weave: bool
    lissajous_frequency: float
    inverse_input_frequency: float
    worm_load: float
    rack_load: float
    weave_amplitude_tolerance: float = 1e-3
    params: str | None = None
    params_digest: str = ""
    # the set to perturb when given (a study's own set; its values enter the sweep folder's hash)
    base: Any = field(default=None, repr=False, compare=False)

    def names(self) -> list[str]:
        """The metrics this evaluator returns (weave only once its study exists)."""
        out = []
        if self.lissajous:
            out += [f"lissajous.{k}" for k in LISSAJOUS]
        if self.inverse_input:
            out += ["inverse_input.gain"]
        if self.worm_efficiency:
            out += ["worm.eta_fwd", "worm.eta_back"]
        if self.rack_efficiency:
            out += ["rack.eta_fwd", "rack.eta_back"]
        return out

    def plant(self, point: dict[str, Any]) -> Any:
        base = self.base if self.base is not None else base_plant(self.params, self.params_digest)
        return param_sets.replace(base, **fix_constraints(point, base)) if point else base

    def __call__(self, point: dict[str, Any]) -> dict[str, float]:
        from studies.standard import _gear_efficiency as gear_efficiency
        from studies.standard import inverse_input as inverse_input_mod
        from studies.standard import lissajous as lissajous_mod
        from studies.study import registry

        plant = self.plant(point)
        reg = registry()
        out: dict[str, float] = {}
        if self.lissajous:
            f = self.lissajous_frequency
            sc = reg["lissajous"].scenario({"frequencies": [f]})
            m = lissajous_mod.run_case(lissajous_mod.LissCase(plant, f, sc))["metrics"]
            out.update({f"lissajous.{k}": m[k] for k in LISSAJOUS})
        if self.inverse_input:
            f = self.inverse_input_frequency
            sc = reg["inverse-input"].scenario({"frequencies": [f]})
            out["inverse_input.gain"] = inverse_input_mod.run_case(inverse_input_mod.InvCase(plant, f, sc))[
                "mag"
            ]
        for flag, rig, study, load, signs in (
            (self.worm_efficiency, "worm", "worm-efficiency", self.worm_load / plant.worm.n_w, (1.0, -1.0)),
            (self.rack_efficiency, "rack", "rack-efficiency", self.rack_load, (-1.0, 1.0)),
        ):
            if not flag:
                continue
            sc = reg[study].scenario()
            speed = sc.wheel_speed if rig == "worm" else sc.pinion_speed
            for name, sgn in zip(("eta_fwd", "eta_back"), signs, strict=True):
                r = gear_efficiency.run_case(
                    gear_efficiency.EffCase(plant, rig, speed, sgn * load, sc.steady, sc.integration)
                )
                out[f"{rig}.{name}"] = r["eta"]
        if self.weave and weave_available():
            out.update(self._weave(plant))
        return out

    def _weave(self, plant: Any) -> dict[str, float]:
        from controllers import standard_map
        from studies.study import registry

        W = importlib.import_module(WEAVE_MODULE)
        sc = registry()["weave"].scenario(
            {"friction_scales": [1.0], "amplitude_tolerance": self.weave_amplitude_tolerance}
        )
        m = W.run_case(W.WeaveCase(plant, sc, standard_map.law(), 1.0))["metrics"]
        return {f"weave.{k}": float(v) for k, v in m.items() if k not in WEAVE_LEFT_OUT}

    def prepare(self) -> None:
        """Build (once per machine) and load the closed loops of the Lissajous and inverse-input runs."""
        from controllers import standard_map
        from studies.runner import closed_loop_for
        from studies.study import registry

        plant, law, reg = base_plant(self.params, self.params_digest), standard_map.law(), registry()
        if self.lissajous:
            closed_loop_for(plant, law, "torque", reg["lissajous"].scenario().integration.options())
        if self.inverse_input:
            closed_loop_for(plant, law, "angle", reg["inverse-input"].scenario().integration.options())
        if self.weave and weave_available():
            opts = reg["weave"].scenario().integration.options()
            closed_loop_for(plant, law, "angle", opts, rack_port="vehicle")
