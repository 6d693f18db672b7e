"""Shared pieces of the linear studies: operating points from a scenario, plant and loop linearisations.

The closed loop is always the plant discretised at the ECU period with a
zero-order hold (:func:`ceps_ctrl.linearize.zoh`) interconnected with the discrete
assist law (:func:`ceps_ctrl.linearize.sampled_loop`), the same timing as the
nonlinear simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.linearize import select
from ceps_ctrl.operating_point import OperatingPoint
from ceps_ctrl.params import choice, int_param, param
from controllers.base import AssistLaw
from plant import operating_points
from plant.linear import TORQUE_CHANNEL, AssistLoop, plant_linear
from plant.linear import assist_loop as _assist_loop
from plant.parameters import CepsParams
from studies.study import StudyResult, Table

__all__ = ["TORQUE_CHANNEL", "AssistLoop", "OperatingPointSpec", "assist_loop", "operating_point",
           "attach_figure", "plant_linear", "plant_params", "regime_text", "response"]


@dataclass(frozen=True)
class OperatingPointSpec:
    """An operating point as a scenario table.

    ``regime = "rest"``: equilibrium, friction presliding; ``"sliding"``: the wheel
    turns at ``rate`` and every contact slides (bias rate).
    """

    regime: str = choice("friction regime", ("rest", "sliding"))
    driver_port: str = choice("driver port", ("torque", "angle"))
    T_drv: float = param("N*m", "driver torque (torque port)")
    theta_ref: float = param("rad", "rig angle (angle port, at rest)")
    rate: float = param("rad/s", "steering-wheel rate (sliding)")
    F_ld: float = param("N", "rack force (applied, or initial guess when solved for)")
    v_veh: float = param("m/s", "vehicle speed", ge=0)
    k_ld: float = param("N/m", "rack spring stiffness (rest only)", ge=0)
    controller: str = choice("assist law at the operating point: the study's or none", ("none", "law"))
    n_settle: int = int_param("controller samples unrolled to settle", ge=1, le=100000)


def plant_params(p: CepsParams, spec: OperatingPointSpec) -> CepsParams:
    """The plant parameters with the scenario's rack spring."""
    return param_sets.replace(p, **{"rack_port.k_ld": spec.k_ld})


def operating_point(
    p: CepsParams, spec: OperatingPointSpec, law: AssistLaw | None = None, **over: float
) -> OperatingPoint:
    """Solve the operating point of ``spec`` (``over`` overrides T_drv, rate, v_veh, ...)."""
    vals = {f: getattr(spec, f) for f in ("T_drv", "theta_ref", "rate", "F_ld", "v_veh")}
    vals.update(over)
    loop = None
    if spec.controller == "law":
        if law is None:
            raise ValueError("the operating point needs the assist law in the loop")
        loop = operating_points.controller_loop(law.model, law.pc, spec.n_settle, law.xc0())
    pp = plant_params(p, spec)
    if spec.regime == "rest":
        return operating_points.at_rest(
            pp,
            spec.driver_port,
            T_drv=vals["T_drv"],
            theta_ref=vals["theta_ref"],
            F_ld=vals["F_ld"],
            v_veh=vals["v_veh"],
            controller=loop,
        )
    return operating_points.sliding(
        pp,
        vals["rate"],
        spec.driver_port,
        T_drv=vals["T_drv"],
        F_ld=vals["F_ld"],
        v_veh=vals["v_veh"],
        controller=loop,
    )


def assist_loop(
    p: CepsParams,
    law: AssistLaw,
    op: OperatingPoint,
    driver_port: str,
    gain: float = 1.0,
    n_settle: int = 200,
    f_drift: float = 0.0,
) -> AssistLoop:
    """Linearise plant (ZOH at the ECU rate) and the assist law at ``op`` and close the loop
    (:func:`plant.linear.assist_loop`). ``gain`` multiplies the law's command; 1 is the law itself."""
    return _assist_loop(p, law.model, law.pc, op, driver_port, gain, n_settle, f_drift, law.name, law.xc0())


def response(sys: ct.StateSpace, out: str, inp: str, f: np.ndarray) -> np.ndarray:
    """Complex response ``out / inp`` of ``sys`` at ``f`` [Hz] (:func:`control.frequency_response`)."""
    w = 2 * np.pi * np.asarray(f, float)
    return np.asarray(ct.frequency_response(select(sys, out, inp), w).complex).reshape(-1)


def regime_text(spec: OperatingPointSpec) -> str:
    """The friction regime of ``spec`` in a title: presliding at rest, or sliding at ``rate`` [rad/s]."""
    if spec.regime == "rest":
        return "friction presliding (at rest)"
    return f"friction sliding (steering through centre at {spec.rate:g} rad/s)"


def attach_figure(
    res: StudyResult, name: str, fig: object, cols: dict[str, np.ndarray], units: dict[str, str],
    op: OperatingPoint,
) -> None:
    """Lay out ``fig``; add it, its table ``cols`` [``units``] and the regime reached at ``op`` to ``res``."""
    fig.tight_layout()
    res.figures[name] = fig
    res.tables[name] = Table(cols, units)
    res.notes.append(f"friction regime at the operating point: {op.regime}")
