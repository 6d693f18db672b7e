"""The standard assist torque map with torque-signal phase lead and motor-speed damping.

Per ECU sample (period ``T_s``)::

    T_l[k]   = b0 T_tb_s[k] + b1 T_tb_s[k-1] - a1 T_l[k-1]     lead (Tustin of (1 + s/w_z)/(1 + s/w_p))
    T_a      = sign(T_l) B(|T_l|, v_veh_s)                     boost curve, odd-symmetric [N m]
    w_raw    = (theta_m_s[k] - theta_m_s[k-1]) / T_s           motor speed by difference [rad/s]
    w_f[k]   = w_f[k-1] + l (w_raw - w_f[k-1]),  l = 1 - exp(-2 pi f_lp T_s)
    T_c      = sat(T_a - K_d w_f / n_w, -T_max, T_max)          column assist command [N m]
    i_cmd    = T_c / (n_w k_t)                                  [A]
    i_tgt[k] = i_tgt[k-1] + sat(i_cmd - i_tgt[k-1], +-di_max T_s)  within the current-rate limit [A]

``B`` is the boost table: monotone cubic (:func:`ceps_ctrl.interp.pchip`) in torque,
linear in vehicle speed. ``n_w`` and ``k_t`` are the ECU's calibration values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from ceps_ctrl import ops
from ceps_ctrl import params as param_sets
from ceps_ctrl.interp import linear_weights, pchip
from ceps_ctrl.model import DiscreteModel, Signal, Vars
from ceps_ctrl.params import array_param, param
from ceps_ctrl.smooth import sat
from controllers.base import COMMAND, SENSOR_CHANNELS, AssistLaw, LawSpec


@dataclass(frozen=True)
class BoostTable:
    T_tb: tuple = array_param(
        "N*m",
        "torque breakpoints (first 0, increasing)",
        ge=0,
        typical=(0.0, 15.0),
        ndim=1,
    )
    v_veh: tuple = array_param(
        "m/s",
        "vehicle-speed breakpoints (increasing)",
        ge=0,
        typical=(0.0, 70.0),
        ndim=1,
    )
    T_assist: tuple = array_param(
        "N*m",
        "column assist, one row per speed",
        ge=0,
        typical=(0.0, 100.0),
        ndim=2,
    )

    def validate(self) -> list[str]:
        out = []
        if any(b <= a for a, b in zip(self.T_tb, self.T_tb[1:], strict=False)):
            out.append("T_tb: breakpoints must increase strictly")
        if self.T_tb[0] != 0.0:
            out.append("T_tb: the first breakpoint must be 0 (the map is odd-symmetric)")
        if any(b <= a for a, b in zip(self.v_veh, self.v_veh[1:], strict=False)):
            out.append("v_veh: breakpoints must increase strictly")
        shape = param_sets.array_shape(self.T_assist)
        if shape != (len(self.v_veh), len(self.T_tb)):
            out.append(
                f"T_assist: shape {shape} must be (len(v_veh), len(T_tb)) = "
                f"({len(self.v_veh)}, {len(self.T_tb)})"
            )
        else:
            for i, row in enumerate(self.T_assist):
                if row[0] != 0.0:
                    out.append(f"T_assist[{i}]: must start at 0 (no assist at zero torque)")
                if any(b < a for a, b in zip(row, row[1:], strict=False)):
                    out.append(f"T_assist[{i}]: must not decrease with torque")
        return out


@dataclass(frozen=True)
class Lead:
    f_z: float = param("Hz", "lead zero frequency", gt=0, typical=(1.0, 200.0))
    f_p: float = param("Hz", "lead pole frequency", gt=0, typical=(1.0, 500.0))

    def validate(self) -> list[str]:
        return [] if self.f_p >= self.f_z else ["f_p: the pole must lie at or above the zero (lead)"]


@dataclass(frozen=True)
class Damping:
    K_d: float = param("N*m*s/rad", "motor-speed damping, at the column", ge=0, typical=(0.0, 20.0))
    f_lp: float = param("Hz", "motor-speed filter cut-off", gt=0, typical=(1.0, 500.0))


@dataclass(frozen=True)
class StandardMapParams:
    sample_rate: float = param("Hz", "ECU sample rate", gt=0, typical=(200.0, 1e4))
    T_max: float = param("N*m", "column assist limit", gt=0, typical=(5.0, 100.0))
    n_w: float = param("1", "calibrated worm ratio", gt=0, typical=(10.0, 30.0))
    k_t: float = param("N*m/A", "calibrated motor torque constant", gt=0, typical=(0.01, 0.2))
    di_max: float = param(
        "A/s", "current-rate limit of the current target the power stage follows", gt=0, typical=(1e2, 1e7)
    )
    boost: BoostTable
    lead: Lead
    damping: Damping

    def validate(self) -> list[str]:
        nyq = 0.5 * self.sample_rate
        out = []
        if self.lead.f_p >= nyq:
            out.append(f"lead.f_p: {self.lead.f_p:g} Hz must lie below the Nyquist frequency {nyq:g} Hz")
        if self.damping.f_lp >= nyq:
            out.append(f"damping.f_lp: {self.damping.f_lp:g} Hz must lie below Nyquist {nyq:g} Hz")
        return out


STATES = (
    Signal("T_prev", "N*m", "previous torque sample"),
    Signal("T_lead", "N*m", "previous lead-filter output"),
    Signal("theta_m_prev", "rad", "previous motor angle sample"),
    Signal("omega_f", "rad/s", "filtered motor speed"),
)
# the rate limit's memory: the last current target sent (every law ends with :func:`slewed`)
SLEW = (Signal("i_sent", "A", "last current target sent to the power stage"),)
INPUTS = tuple(s for s in SENSOR_CHANNELS if s.name in ("T_tb_s", "theta_m_s", "v_veh_s"))
OUTPUTS = (COMMAND, Signal("T_assist", "N*m", "column assist command"))


def boost(T: Any, v: Any, b: BoostTable) -> Any:
    """Boost curve ``sign(T) B(|T|, v)`` [N m] (module docstring)."""
    w = linear_weights(b.v_veh, v)
    row = [sum(w[i] * b.T_assist[i][j] for i in range(len(w))) for j in range(len(b.T_tb))]
    mag = pchip(b.T_tb, row, ops.if_else(T >= 0, T, -T))
    return ops.if_else(T >= 0, mag, -mag)


def lead_coefficients(lead: Lead, Ts: Any) -> tuple[Any, Any, Any]:
    """Tustin coefficients ``(b0, b1, a1)`` of ``(1 + s/w_z) / (1 + s/w_p)``."""
    wz, wp = 2 * math.pi * lead.f_z, 2 * math.pi * lead.f_p
    c = 2.0 / Ts
    den = 1.0 + c / wp
    return (1.0 + c / wz) / den, (1.0 - c / wz) / den, (1.0 - c / wp) / den


@dataclass(frozen=True)
class MapTerms:
    """The map's pieces in one ECU step, for laws that build on it (units in the fields)."""

    T_lead: Any  # lead-filtered torque-sensor signal [N m]
    T_boost: Any  # boost of it, sign(T_l) B(|T_l|, v) [N m]
    omega_m: Any  # filtered motor speed [rad/s]
    T_damp: Any  # motor-speed damping at the column, -K_d omega_m / n_w [N m]
    nxt: dict[str, Any]  # the map's next state


def first_order_gain(f_c: Any, Ts: Any) -> Any:
    """``l = 1 - exp(-2 pi f_c Ts)`` [1] of the sampled low-pass ``y[k] = y[k-1] + l (u[k] - y[k-1])``."""
    return 1.0 - ops.exp(-2 * math.pi * f_c * Ts)


def map_terms(xc: Vars, m: Vars, p: StandardMapParams) -> MapTerms:
    """Lead, boost, motor speed and damping of one ECU step (module docstring)."""
    Ts = 1.0 / p.sample_rate
    b0, b1, a1 = lead_coefficients(p.lead, Ts)
    T_l = b0 * m.T_tb_s + b1 * xc.T_prev - a1 * xc.T_lead
    w_raw = (m.theta_m_s - xc.theta_m_prev) / Ts
    w_f = xc.omega_f + first_order_gain(p.damping.f_lp, Ts) * (w_raw - xc.omega_f)
    nxt = {"T_prev": m.T_tb_s, "T_lead": T_l, "theta_m_prev": m.theta_m_s, "omega_f": w_f}
    return MapTerms(T_l, boost(T_l, m.v_veh_s, p.boost), w_f, -p.damping.K_d * w_f / p.n_w, nxt)


def command(T_column: Any, p: StandardMapParams) -> dict[str, Any]:
    """``T_c = sat(T_column, +-T_max)`` [N m] and the current target ``i_tgt = T_c / (n_w k_t)`` [A]."""
    T_c = sat(T_column, -p.T_max, p.T_max)
    return {"i_tgt": T_c / (p.n_w * p.k_t), "T_assist": T_c}


def slewed(out: dict[str, Any], xc: Vars, p: StandardMapParams) -> tuple[dict[str, Any], dict[str, Any]]:
    """A law's outputs ``out`` with its current target within the power stage's current-rate limit,
    ``i_tgt[k] = i_tgt[k-1] + sat(i_cmd - i_tgt[k-1], -di_max T_s, di_max T_s)`` [A] (and
    ``T_assist = i_tgt n_w k_t`` [N m]), and the next :data:`SLEW` state. Every law's command ends
    here, so that no step of its current exceeds what the power stage can follow (a fault, a
    fallback or a torque-sensor step included); in normal steering the limit is not reached."""
    step = p.di_max / p.sample_rate
    i_tgt = xc.i_sent + sat(out["i_tgt"] - xc.i_sent, -step, step)
    return {**out, "i_tgt": i_tgt, "T_assist": i_tgt * p.n_w * p.k_t}, {"i_sent": i_tgt}


def update(xc: Vars, m: Vars, p: StandardMapParams) -> tuple[dict, dict]:
    """One ECU step of the standard map (module docstring)."""
    t = map_terms(xc, m, p)
    out, sent = slewed(command(t.T_boost + t.T_damp, p), xc, p)
    return {**t.nxt, **sent}, out


def default_params_path() -> Path:
    return Path(str(resources.files("controllers") / "params" / "standard_map.toml"))


def load_params(path: str | Path | None = None) -> StandardMapParams:
    return param_sets.load_toml(StandardMapParams, path or default_params_path())


def map_law_model(
    name: str,
    states: tuple[Signal, ...],
    outputs: tuple[Signal, ...],
    param_cls: type,
    update: Any,
    mp: StandardMapParams,
    params: Any,
) -> DiscreteModel:
    """A law built on the map (its sensors, ECU rate and table structure from ``mp``) as a
    DiscreteModel with the law's own states, outputs, parameter class and update."""
    return DiscreteModel(
        name=name,
        states=states,
        inputs=INPUTS,
        outputs=outputs,
        param_cls=param_cls,
        update=update,
        Ts=1.0 / mp.sample_rate,
        structure={"table": repr(param_sets.array_shape(mp.boost.T_assist))},
        concrete=params,
    )


def standard_map(params: StandardMapParams) -> DiscreteModel:
    """The standard map as a DiscreteModel (structure from ``params``' table shape and rate)."""
    return map_law_model("standard_map", STATES + SLEW, OUTPUTS, StandardMapParams, update, params, params)


def design(p: Any, bench: Any, tuning: None = None, base: StandardMapParams | None = None) -> Any:
    """The standard map as shipped (the baseline; ``base`` replaces it), with its margins at the
    design points of the bench (:class:`controllers.design.DesignOptions`)."""
    from controllers import design as bench_design

    the_law = law(base)
    margins = bench_design.checked(p, the_law, bench.points)
    return bench_design.Design(the_law, the_law.params, {"law": "map", "gains": {}, "margins": margins,
        "tuned_on": "the shipped calibration (controllers/params/standard_map.toml); margins at the "
        "design bench's points"})  # fmt: skip


SPEC = LawSpec(
    name="map",
    title="standard assist map: boost curve, torque-signal lead, motor-speed damping",
    param_cls=StandardMapParams,
    build=standard_map,
    design=design,
    sensors=tuple(s.name for s in INPUTS),
)


def law(params: StandardMapParams | None = None) -> AssistLaw:
    """The standard map as an :class:`controllers.base.AssistLaw` (the shipped set when None)."""
    return SPEC.law(params or load_params())


def no_assist(params: StandardMapParams | None = None) -> AssistLaw:
    """The map with its boost table and motor-speed damping at zero: the unassisted column.

    The motor still holds ``i_tgt = 0`` through its current loop (its inertia and friction
    stay in the loop), so this is the reference "assist off" of the standard tests.
    """
    p = params or load_params()
    zero = tuple(tuple(0.0 for _ in row) for row in p.boost.T_assist)
    return SPEC.law(param_sets.replace(p, **{"boost.T_assist": zero, "damping.K_d": 0.0}), "no_assist")
