"""Lumped friction torque of the unloaded power column vs motor speed (paper Fig. 6).

Rig :func:`plant.rigs.column_drag_rig`: motor speed ``omega_m`` imposed, worm and worm
wheel free, no load. In steady state the dynamometer torque is the lumped friction
``T_fric = T_ml + T_f,m`` [N m] (mean over the last ``fraction`` of each run).

A LuGre steady-state curve in torque form is fitted to it
(:func:`ceps_ctrl.lugre.fit_steady_state`, relative residuals):

    T_ss(omega) = T_c + (T_s - T_c) exp(-(omega / omega_s)^2) + b omega     [N m]

Hand reference (:func:`lumped_steady_state`, derived from the parameter set alone):
unloaded, the wheel follows at ``r_ww omega_ww = r_wg omega tan(gamma)``, so the mesh
slips at ``v_s = r_wg omega / cos(gamma)``; both flanks carry the preload,
``N_1 + N_2 = 2 k_c h0``; the wheel's force balance gives ``N_n = F tan(gamma)`` and the
worm torque ``r_wg F / cos(gamma)`` with ``F = mu_ss(v_s) 2 k_c h0``. Hence

    T_mesh = 2 k_c h0 r_wg / cos(gamma) mu_ss(r_wg omega / cos(gamma)),
    T_c ~ mu_c 2 k_c h0 r_wg / cos(gamma),   omega_s ~ v_sb cos(gamma) / r_wg,

plus the bearings: motor ``r_bm mu P_bm``, worm ``r_bwg mu (P_bwg + R_a)`` with
``R_a = sqrt(F_sep^2 + N_eps^2)``, ``F_sep = 2 k_c h0 sin(beta)``, and the wheel bearing
reflected by the ratio, ``r_bww mu (P_bww + R_b) / n_w`` with
``R_b = sqrt((F / cos gamma)^2 + F_sep^2 + N_eps^2)``. ``mu_ss`` is the model's own
steady state with its smooth ``|v|``: ``g(v) v / |v|_s + sigma2 v`` (:func:`ceps_ctrl.lugre.steady_state`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl import lugre
from ceps_ctrl.params import int_param, param
from plant import rigs
from plant.ceps import contacts, state_scales
from plant.lumped_column import ColumnFriction, curve, lossy_gear
from studies.standard._gear_efficiency import SteadyRun
from studies.standard._rigsim import RigIntegration, run_cases, simulate_rig, steady_mean
from studies.study import Metric, Study, StudyContext, StudyResult, Table


@dataclass(frozen=True)
class ColumnFrictionScenario:
    speed_min: float = param("rad/s", "lowest imposed motor speed", gt=0)
    speed_max: float = param("rad/s", "highest imposed motor speed", gt=0)
    speeds: int = int_param("number of log-spaced speeds", ge=4)
    steady: SteadyRun
    integration: RigIntegration


@dataclass(frozen=True)
class DragCase:
    plant: Any
    omega_m: float
    run: SteadyRun
    tol: RigIntegration


def run_case(case: DragCase) -> float:
    """Mean lumped friction torque [N m] at one imposed motor speed ``omega_m`` [rad/s]."""
    model = rigs.column_drag_rig()
    w = case.plant.worm
    scales = state_scales(case.plant, model)
    t = np.linspace(0.0, case.run.duration, int(case.run.samples))
    x0 = {"omega_wg": case.omega_m, "omega_ww": case.omega_m / w.n_w}
    r = simulate_rig(model, case.plant, t, {"omega_m": case.omega_m}, x0, scales, case.tol)
    return steady_mean(r, "T_fric", case.run.fraction)


# the contacts of the unloaded power column (keys of the mechanism's contact table, plant.ceps)
COLUMN_CONTACTS = ("wm", "bm", "bwg", "bww")


def lumped_steady_state(plant: Any, omega: np.ndarray, breakaway: bool = False) -> dict[str, np.ndarray]:
    """Hand-built lumped friction at the motor shaft (module docstring) [N m], by contact key of the
    mechanism's contact table (:data:`COLUMN_CONTACTS`) and ``total``.

    Each contact's friction coefficient is the model's steady state at its slip speed
    (:func:`ceps_ctrl.lugre.steady_state` with the smooth ``|v|``) or, ``breakaway=True``, its
    breakaway coefficient ``mu_ba`` (the limit ``v_sb >> |v| >> v_eps``).
    """
    w, b, nm = plant.worm, plant.bearings, plant.numerics
    table = {c.key: c for c in contacts()}
    om = np.asarray(omega, float)
    cg = np.cos(w.gamma)

    def mu(key: str, v: np.ndarray) -> np.ndarray:
        f = table[key].params(plant)
        return np.full_like(v, f.mu_ba) if breakaway else lugre.steady_state(v, f, nm.v_eps)

    N_m = 2.0 * w.mesh.k_c * w.h0
    F = N_m * mu("wm", w.r_wg * om / cg)
    F_sep = N_m * np.sin(w.mesh.beta)
    R_a = np.sqrt(F_sep**2 + nm.N_eps**2)
    R_b = np.sqrt((F / cg) ** 2 + F_sep**2 + nm.N_eps**2)
    bm, bwg, bww = b.motor, b.worm, b.worm_wheel
    out = {
        "wm": w.r_wg * F / cg,
        "bm": bm.r_b * bm.preload * mu("bm", bm.r_b * om),
        "bwg": bwg.r_b * (bwg.preload + R_a) * mu("bwg", bwg.r_b * om),
        "bww": bww.r_b * (bww.preload + R_b) * mu("bww", bww.r_b * om / w.n_w) / w.n_w,
    }
    assert set(out) == set(COLUMN_CONTACTS)
    out["total"] = sum(out.values())
    return out


def lumped_breakaway(plant: Any) -> float:
    """Breakaway of the unloaded column at the motor shaft, every contact at ``mu_ba`` [N m]
    (:func:`lumped_steady_state` with ``breakaway=True``)."""
    return float(lumped_steady_state(plant, np.array([1.0]), breakaway=True)["total"][0])


def mesh_targets(plant: Any) -> dict[str, float]:
    """Mesh-only hand targets: ``T_c = mu_c 2 k_c h0 r_wg / cos(gamma)`` [N m],
    ``T_s`` likewise with ``mu_ba``, ``omega_s = v_sb cos(gamma) / r_wg`` [rad/s]."""
    w = plant.worm
    f = w.mesh.friction
    lever = 2.0 * w.mesh.k_c * w.h0 * w.r_wg / np.cos(w.gamma)
    return {"T_c": f.mu_c * lever, "T_s": f.mu_ba * lever, "omega_s": f.v_sb * np.cos(w.gamma) / w.r_wg}


def fit_lumped(omega: np.ndarray, T: np.ndarray, plant: Any) -> ColumnFriction:
    """The torque-form LuGre steady state fitted to ``T`` [N m] over ``omega`` [rad/s]
    (:func:`ceps_ctrl.lugre.fit_steady_state`), as a :class:`plant.lumped_column.ColumnFriction`
    with the plant's worm as its lossy gear (no load here, so the gear adds nothing)."""
    T_c, T_s, w_s, b = lugre.fit_steady_state(omega, T)
    return ColumnFriction(T_c=T_c, T_s=T_s, omega_s=w_s, b=b, gear=lossy_gear(plant))


def sweep(plant: Any, sc: ColumnFrictionScenario, jobs: int = 1, show: bool = True) -> dict[str, np.ndarray]:
    """Lumped friction over the log-spaced speeds: ``omega_m`` [rad/s], ``T_fric`` [N m], hand curve."""
    om = np.geomspace(sc.speed_min, sc.speed_max, sc.speeds)
    cases = [DragCase(plant, float(w), sc.steady, sc.integration) for w in om]
    T = np.array(run_cases(run_case, cases, jobs, "column-friction", show))
    hand = lumped_steady_state(plant, om)
    return {"omega_m": om, "T_fric": T, "T_hand": hand["total"], "T_hand_mesh": hand["wm"]}


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc, plant = ctx.scenario, ctx.plant
    d = sweep(plant, sc, ctx.jobs, ctx.progress)
    fit = fit_lumped(d["omega_m"], d["T_fric"], plant)
    ref = fit_lumped(d["omega_m"], d["T_hand"], plant)
    tgt = mesh_targets(plant)
    d["T_fit"] = curve(d["omega_m"], fit)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.semilogx(d["omega_m"], d["T_fric"] * 1e3, "o", label="model (column_drag_rig)")
    ax.semilogx(d["omega_m"], d["T_fit"] * 1e3, "-", label="LuGre steady-state fit")
    ax.semilogx(d["omega_m"], d["T_hand"] * 1e3, "k:", lw=1, label="hand: mesh + bearings")
    ax.set_xlabel("motor speed omega_m [rad/s]")
    ax.set_ylabel("lumped friction torque at the motor shaft [mN m]")
    ax.set_title("Paper Fig. 6: lumped friction of the unloaded power column vs motor speed, LuGre fit",
                 fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    metrics = {
        "T_c": Metric(fit.T_c, "N*m", "fitted Coulomb torque"),
        "T_s": Metric(fit.T_s, "N*m", "fitted breakaway torque"),
        "omega_s": Metric(fit.omega_s, "rad/s", "fitted Stribeck speed (motor shaft)"),
        "b": Metric(fit.b, "N*m*s/rad", "fitted viscous coefficient"),
        "T_c_hand": Metric(ref.T_c, "N*m", "same fit applied to the hand-built lumped curve"),
        "T_s_hand": Metric(ref.T_s, "N*m", "same fit applied to the hand-built lumped curve"),
        "omega_s_hand": Metric(ref.omega_s, "rad/s", "same fit applied to the hand-built lumped curve"),
        "T_c_mesh": Metric(tgt["T_c"], "N*m", "mesh only: mu_c 2 k_c h0 r_wg / cos(gamma)"),
        "omega_s_mesh": Metric(tgt["omega_s"], "rad/s", "mesh only: v_sb cos(gamma) / r_wg"),
    }
    units = {"omega_m": "rad/s", "T_fric": "N*m", "T_hand": "N*m", "T_hand_mesh": "N*m", "T_fit": "N*m"}
    return StudyResult(figures={"column_friction": fig}, tables={"column_friction": Table(d, units)},
                       metrics=metrics)


# headline metrics of the index page (keys or fnmatch patterns, studies.index)
HEADLINE = ("T_c", "T_s", "omega_s", "T_c_hand", "T_s_hand")

def metric_names(sc: ColumnFrictionScenario) -> list[str]:
    """The metrics :func:`run` returns (the same under every scenario)."""
    return ["T_c", "T_s", "omega_s", "b", "T_c_hand", "T_s_hand", "omega_s_hand", "T_c_mesh", "omega_s_mesh"]


STUDY = Study(
    name="column-friction",
    title="Lumped friction of the unloaded power column vs speed, with LuGre fit (paper Fig. 6)",
    scenario_cls=ColumnFrictionScenario,
    scenario_file="column-friction.toml",
    run=run,
    metric_names=metric_names,
)
