"""Motor winding and torque constant from locked-shaft steps (format ``motor``).

With the shaft locked there is no back-EMF, so the winding is ``L_m i' = V - R_m i``
(paper eq. 5 at ``omega_m = 0``). The measured voltage is taken as linear between
samples (first-order hold), except across a jump (a change of more than
``voltage_jump`` times the voltage's range in one sample, where a current step
changed the command): the jump is placed at the later sample, so the voltage is held
at the earlier value over that interval. The exact solution over an interval ``h`` is,
with ``lam = R_m / L_m`` and ``e = exp(-lam h)``,

    i_k+1 = e i_k + (V_k phi0 + (V'_k+1 - V_k) phi1) / L_m,
    phi0 = (1 - e) / lam,   phi1 = (h phi0 - (1 - e (1 + lam h)) / lam^2) / h,

with ``V'_k+1 = V_k+1``, or ``V_k`` across a jump,

fitted to the measured current (ipopt, :mod:`studies.identify.fitting`) with each
record's initial current a nuisance unknown. The torque constant is the slope of the
shaft torque against the current, ``T_shaft = k_t i_m + T_0`` (linear least squares,
``T_0`` a sensor offset, not written out). ``k_bemf`` needs a turning shaft: it is not
identified by this rig.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ceps_ctrl.params import param
from studies.identify.data import Record
from studies.identify.fitting import Estimate, Fit, FitSettings, Unknown, fit

HINTS = {
    "motor.R_m": "a current held long enough to settle (several L_m / R_m)",
    "motor.L_m": "current steps sampled faster than the winding time constant L_m / R_m",
    "motor.k_t": "current steps of different sizes (the slope of torque against current)",
}


@dataclass(frozen=True)
class MotorSettings:
    """Voltage model of the winding fit (settings table ``[motor]``)."""

    voltage_jump: float = param(
        "1", "a one-sample change above this fraction of the voltage range is a jump", gt=0, lt=1
    )


def _winding_step() -> ca.Function:
    """One sample interval of the winding (module docstring): ``(i_k, [h, V_k, V'_k+1], [R, L]) -> i_k+1``."""
    i = ca.MX.sym("i")
    d = ca.MX.sym("d", 3)
    w = ca.MX.sym("w", 2)
    h, Vk, Vn = d[0], d[1], d[2]
    R, L = w[0], w[1]
    lam = R / L
    x = lam * h
    e = ca.exp(-x)
    phi0 = -ca.expm1(-x) / lam
    phi1 = (h * phi0 - (1 - e * (1 + x)) / lam**2) / h
    # expanded to SX: the scan then runs each step as a few flops, not through the MX interpreter
    return ca.Function("winding_sample", [i, d, w], [e * i + (Vk * phi0 + (Vn - Vk) * phi1) / L]).expand()


def simulate_current(t: np.ndarray, V: np.ndarray, i0: ca.MX, R: ca.MX, L: ca.MX, jump: float) -> ca.MX:
    """Winding current on the grid ``t`` [s] for the voltage ``V`` [V] (module docstring).

    One CasADi scan (``mapaccum``) over the samples: the expression graph has the size of one
    step whatever the record's length (a per-sample expression made a 400 000-row record take
    minutes and gigabytes to fit).
    """
    n = len(t) - 1
    dV = np.diff(V)
    end = np.where(np.abs(dV) > jump * max(float(np.ptp(V)), 1e-300), V[:-1], V[1:])
    data = ca.DM(np.vstack([np.diff(t), V[:-1], end]))
    if n == 0:
        return ca.vertcat(i0)
    scan = _winding_step().mapaccum("winding_record", n)
    out = scan(i0, data, ca.repmat(ca.vertcat(R, L), 1, n))
    return ca.vertcat(i0, out.T)


def fit_winding(
    records: list[Record], start_R: float, start_L: float, ms: MotorSettings, fs: FitSettings
) -> Fit:
    """``R_m`` [ohm], ``L_m`` [H] from voltage and current (module docstring)."""
    unknowns = [
        Unknown("motor.R_m", "ohm", start_R, start_R, 0.0, np.inf, HINTS["motor.R_m"]),
        Unknown("motor.L_m", "H", start_L, start_L, 1e-300, np.inf, HINTS["motor.L_m"]),
    ]
    for i, r in enumerate(records):
        unknowns.append(
            Unknown(f"i0[{i}]", "A", float(r["i_m"][0]), max(float(np.ptp(r["i_m"])), 1e-3), report=False)
        )

    def res(x: ca.MX) -> ca.MX:
        parts = [
            simulate_current(r.t, r["V"], x[2 + i], x[0], x[1], ms.voltage_jump) - ca.DM(r["i_m"])
            for i, r in enumerate(records)
        ]
        return ca.vertcat(*parts)

    return fit(res, unknowns, fs, "gauss-newton")


def fit_torque_constant(records: list[Record], start_kt: float, fs: FitSettings) -> Fit:
    """``k_t`` [N m/A] (and the offset ``T_0``) from shaft torque against current."""
    i = np.concatenate([r["i_m"] for r in records])
    T = np.concatenate([r["T_shaft"] for r in records])
    span = max(float(np.max(np.abs(T))), 1e-9)
    unknowns = [
        Unknown("motor.k_t", "N*m/A", start_kt, start_kt, -np.inf, np.inf, HINTS["motor.k_t"]),
        Unknown("T_0", "N*m", 0.0, span, report=False),
    ]
    return fit(lambda x: x[0] * ca.DM(i) + x[1] - ca.DM(T), unknowns, fs, "gauss-newton")


def identify(
    records: list[Record], start: object, ms: MotorSettings, fs: FitSettings
) -> tuple[list[Fit], list[Estimate], dict]:
    """Winding and torque-constant fits, the values this rig does not identify, the overlay curves."""
    m = start.motor  # type: ignore[attr-defined]
    w = fit_winding(records, m.R_m, m.L_m, ms, fs)
    k = fit_torque_constant(records, m.k_t, fs)
    extra = [
        Estimate(
            "motor.k_bemf",
            "V*s/rad",
            m.k_bemf,
            None,
            None,
            None,
            "not identified",
            "the locked shaft does not turn; k_bemf needs the back-EMF at speed",
        )
    ]
    R, L = w.value("motor.R_m"), w.value("motor.L_m")
    curves = []
    for i, r in enumerate(records):
        sim = np.array(
            ca.evalf(
                simulate_current(r.t, r["V"], ca.DM(w.value(f"i0[{i}]")), ca.DM(R), ca.DM(L), ms.voltage_jump)
            )
        ).ravel()
        curves.append({"t": r.t, "V": r["V"], "i_m": r["i_m"], "i_model": sim, "T_shaft": r["T_shaft"],
                       "T_model": k.value("motor.k_t") * r["i_m"] + k.value("T_0")})  # fmt: skip
    return [w, k], extra, {"records": curves}
