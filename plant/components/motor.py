"""Brushed DC assist motor with the ECU power stage (paper eqs. 4-5, Fig. 3).

Current loop (continuous, inside the plant; the assist law sets its target)::

    i_cmd  = sat(i_tgt, -i_max, i_max)                       current limit [A]
    e      = i_cmd - i_m                                      [A]
    E_ff   = ff_bemf k_bemf omega_m                           back-EMF feedforward [V]
    E_raw  = K_p e + u_I + E_ff,  K_p = L_m omega_c           [V]
    V_max  = eta_drv (V_bat - R_supply |i_m|)                 available voltage [V]
    E_cmd  = sat(E_raw, -V_max, V_max)                        [V]
    u_I'   = K_i e + K_aw (E_cmd - E_raw),  K_i = R_m omega_c  (back-calculation anti-windup)
    L_m i_m' = E_cmd - R_m i_m - k_bemf omega_m               (eq. 5)

The supply current is bounded by ``|i_m|`` at full duty, hence ``V_max``.
Power flow: ``P_m = E_cmd i_m``; the battery delivers ``P_m / eta_drv`` when
motoring and receives ``eta_drv P_m`` when generating (smooth switch), and
``I_bat = P_bat / V_bat``. With the PI tuned by pole-zero cancellation the
unsaturated loop is ``i_m / i_cmd = omega_c / (s + omega_c)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ceps_ctrl.smooth import abs_s, sat, sign_s
from plant.parameters import CurrentController, Motor, PowerStage


@dataclass(frozen=True)
class PowerStageOut:
    i_dot: Any  # [A/s]
    uI_dot: Any  # [V/s]
    E_cmd: Any  # [V]
    V_max: Any  # [V]
    P_bat: Any  # [W]
    I_bat: Any  # [A]


def power_stage(
    i_tgt: Any,
    i_m: Any,
    u_I: Any,
    omega_m: Any,
    m: Motor,
    ps: PowerStage,
    cc: CurrentController,
    i_eps: Any,
    P_eps: Any,
) -> PowerStageOut:
    """Current loop, voltage saturation and motor circuit (module docstring)."""
    i_cmd = sat(i_tgt, -ps.i_max, ps.i_max)
    e = i_cmd - i_m
    E_raw = m.L_m * cc.omega_c * e + u_I + cc.ff_bemf * m.k_bemf * omega_m
    V_max = ps.eta_drv * (ps.V_bat - ps.R_supply * abs_s(i_m, i_eps))
    E_cmd = sat(E_raw, -V_max, V_max)
    uI_dot = m.R_m * cc.omega_c * e + cc.K_aw * (E_cmd - E_raw)
    i_dot = (E_cmd - m.R_m * i_m - m.k_bemf * omega_m) / m.L_m
    P_m = E_cmd * i_m
    a = 0.5 * (1.0 / ps.eta_drv + ps.eta_drv)
    b = 0.5 * (1.0 / ps.eta_drv - ps.eta_drv)
    P_bat = P_m * (a + b * sign_s(P_m, P_eps))
    return PowerStageOut(i_dot, uI_dot, E_cmd, V_max, P_bat, P_bat / ps.V_bat)
