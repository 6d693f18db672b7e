"""Steady-state gear efficiency on a rig with one port speed-imposed (worm gear, rack and pinion).

One port turns at an imposed speed (an ideal dynamometer, :mod:`plant.rigs`), the
other is a free body loaded by a constant external effort. In steady state the
port powers are ``P_dyn = T_dyn omega_imp`` (supplied by the dynamometer) and
``P_ext = E_ext v_free`` (supplied by the external effort); the one that is
positive drives, and the efficiency is

    eta = -min(P_dyn, P_ext) / max(P_dyn, P_ext)     [1]

Both are means over the last ``fraction`` of the run, which averages out the
decaying mesh oscillation. The efficiency of a power-flow direction exists only where
that direction's driver supplies power and the other port takes it
(:func:`flows_as_intended`); below the preload friction both ports supply power to the
friction and the formula above turns negative: such points are masked, not efficiencies.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl import lugre
from ceps_ctrl.params import int_param, param
from plant import rigs
from plant.ceps import state_scales
from studies.standard._rigsim import RigIntegration, simulate_rig, steady_mean
from studies.study import Metric


@dataclass(frozen=True)
class SteadyRun:
    """How long each steady-state case runs and what part is averaged."""

    duration: float = param("s", "simulated time per case", gt=0)
    samples: int = int_param("output samples per case", ge=10)
    fraction: float = param("1", "trailing fraction of the run that is averaged", gt=0, le=1)


# rig name -> (model factory, imposed-speed input, external-effort input,
#              dynamometer-effort output, free-body speed output, mesh slip output)
RIGS = {
    "worm": (rigs.worm_rig, "omega_ww", "T_wg", "T_ww", "omega_wg", "v_s_wm"),
    "rack": (rigs.rack_rig, "omega_p", "F_r", "T_p", "v_r", "v_s_rp"),
}


@dataclass(frozen=True)
class EffCase:
    """One efficiency case: imposed speed [rad/s], external effort [N m or N]."""

    plant: Any
    rig: str
    omega_imp: float
    effort: float
    run: SteadyRun
    tol: RigIntegration


def kinematic_ratio(rig: str, plant: Any) -> float:
    """Free-body speed per imposed speed at zero mesh deflection [rad/rad or m/rad].

    Worm: ``omega_wg / omega_ww = n_w``. Rack: ``v_r / omega_p = r_p cos(helix_p) / cos(helix_r)``
    (constant approach ``q_a n_a = q_b n_b``).
    """
    if rig == "worm":
        return plant.worm.n_w
    return plant.rack_pinion.G


def run_case(case: EffCase) -> dict[str, float]:
    """Simulate one case; return mean port efforts, speeds, slip speed and efficiency."""
    factory, u_imp, u_eff, y_dyn, y_free, y_slip = RIGS[case.rig]
    model = factory()
    scales = state_scales(case.plant, model)
    t = np.linspace(0.0, case.run.duration, int(case.run.samples))
    free_speed = kinematic_ratio(case.rig, case.plant) * case.omega_imp
    free_state = "omega_wg" if case.rig == "worm" else "v_r"
    r = simulate_rig(
        model, case.plant, t, {u_imp: case.omega_imp, u_eff: case.effort}, {free_state: free_speed},
        scales, case.tol,
    )
    f = case.run.fraction
    T_dyn, v_free = steady_mean(r, y_dyn, f), steady_mean(r, y_free, f)
    P_dyn, P_ext = T_dyn * case.omega_imp, case.effort * v_free
    eta = -min(P_dyn, P_ext) / max(P_dyn, P_ext)
    return {
        "T_dyn": T_dyn, "v_free": v_free, "P_dyn": P_dyn, "P_ext": P_ext, "eta": eta,
        "v_s": steady_mean(r, y_slip, f),
    }


def flows_as_intended(r: dict[str, float], driver: str) -> bool:
    """True when port ``driver`` ("dyn" or "ext") supplies power and the other port takes it."""
    other = "ext" if driver == "dyn" else "dyn"
    return r[f"P_{driver}"] > 0.0 > r[f"P_{other}"]


def masked_eta(res: list[dict[str, float]], driver: str) -> tuple[np.ndarray, np.ndarray]:
    """``(eta, valid)``: efficiencies [1] with NaN where the power does not flow from ``driver``."""
    valid = np.array([flows_as_intended(r, driver) for r in res])
    eta = np.array([r["eta"] for r in res], float)
    return np.where(valid, eta, np.nan), valid


def closed_form(geo: Any, mesh: Any, v_s: float) -> tuple[float, float]:
    """Constant-mu closed forms at ``mu = mu_ss(v_s)`` (mesh docstring) [1]."""
    from plant.components.mesh import efficiency_closed_form

    mu = float(lugre.steady_state(v_s, mesh.friction))
    return efficiency_closed_form(geo, mesh.beta, mu)


def plot_efficiency(
    ax: Any, x_f: np.ndarray, eta_f: np.ndarray, ok_f: np.ndarray, x_b: np.ndarray, eta_b: np.ndarray,
    ok_b: np.ndarray, labels: tuple[str, str], x_masked: np.ndarray,
) -> None:
    """Model efficiencies where the power flows as intended; the masked loads as markers on zero.

    ``x_masked``: where a masked case sits on the x axis (its nominal load).
    """
    ax.plot(np.where(ok_f, x_f, np.nan), eta_f, "o-", color="C0", label=labels[0])
    ax.plot(np.where(ok_b, x_b, np.nan), eta_b, "s-", color="C1", label=labels[1])
    for x, ok, color, mk in ((x_masked, ok_f, "C0", "o"), (x_masked, ok_b, "C1", "s")):
        if np.any(~ok):
            what = "forward" if mk == "o" else "backward"
            ax.plot(np.asarray(x)[~ok], np.zeros(int(np.sum(~ok))), ls="none", marker=mk, mfc="none",
                    color=color, clip_on=False,
                    label=f"{what}: no power output (below the preload friction), masked")


def finish_efficiency_axis(ax: Any, title: str) -> None:
    """Label, limit (``eta`` in [0, 1], loads from 0) and title an efficiency panel; its legend last."""
    ax.set_ylabel("efficiency [1]")
    ax.set_title(title, fontsize=10)
    ax.set_ylim(0, 1)
    ax.set_xlim(left=0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")


def max_rel_dev(eta: np.ndarray, eta_cf: np.ndarray, compared: np.ndarray) -> float:
    """``max |eta / eta_cf - 1|`` [1] of the model against a closed form over the ``compared`` points.

    NaN where no point is compared (every load masked or below the comparison's start).
    """
    dev = np.abs(eta / eta_cf - 1)[compared]
    return float(dev.max()) if dev.size else float("nan")


def end_metrics(d: dict[str, np.ndarray]) -> dict[str, Metric]:
    """Both model efficiencies [1] at the largest load of the sweep ``d`` (``eta_fwd``, ``eta_back``)."""
    return {
        "eta_fwd_max_load": Metric(float(d["eta_fwd"][-1]), "1", "forward efficiency at the largest load"),
        "eta_back_max_load": Metric(float(d["eta_back"][-1]), "1", "backward efficiency at the largest load"),
    }


def masked_metrics(ok_f: np.ndarray, ok_b: np.ndarray) -> dict[str, Metric]:
    """How many loads of each direction had no power output (masked) [1]."""
    return {
        "masked_fwd": Metric(float(np.sum(~ok_f)), "1", "forward loads without power output (masked)"),
        "masked_back": Metric(float(np.sum(~ok_b)), "1", "backward loads without power output (masked)"),
    }


# why an efficiency is missing, the note of both efficiency studies
MASKED_NOTE = "efficiency masked where the intended driver supplies no power (both ports feed the friction)"
