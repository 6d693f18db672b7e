"""Rack-and-pinion efficiency vs rack load in both power-flow directions (paper Fig. 10).

Rig :func:`plant.rigs.rack_rig`: pinion speed imposed, constant force ``F_r`` on the
free rack. Forward (pinion drives, ``F_r < 0`` against the travel)
``eta_fwd = -F_r v_r / (T_p omega_p)``; backward (rack drives, ``F_r > 0``)
``eta_back = -T_p omega_p / (F_r v_r)`` [1] (:mod:`studies.standard._gear_efficiency`).

Beside them two closed forms (A = pinion, B = rack, ``s = cos(alpha)``, ``c = sin(alpha)``,
positive slip, one flank loaded with normal force ``N`` [N]):

* mesh alone at constant ``mu = mu_ss(v_s)`` (:func:`plant.components.mesh.efficiency_closed_form`);
* mesh plus the rack guide (yoke), whose normal load is the preload ``P_y`` plus the mesh's
  separating force ``N sin(beta)`` (DESIGN.md section 3), at ``mu_y = mu_ss,y(v_r)``,
  plus the pinion bearing ``T_f,p = r_bp mu_bp (P_bp + R_a)``. Rack balance

      forward:  N (cos(beta) s_b + mu c_b - mu_y sin(beta)) = |F_r| + mu_y P_y
      backward: N (cos(beta) s_b - mu c_b + mu_y sin(beta)) = F_r - mu_y P_y

  and ``eta_fwd = |F_r| v_r / ((r_p N (cos(beta) s_a + mu c_a) + T_f,p) omega_p)``,
  ``eta_back = (r_p N (cos(beta) s_a - mu c_a) - T_f,p) omega_p / (F_r v_r)`` with
  ``v_r / omega_p = r_p s_a / s_b``. With ``mu_y = 0`` and no bearing it is the mesh form.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl import lugre
from ceps_ctrl.params import array_param, param
from plant.components.mesh import crossed_helical_geometry
from studies.standard._gear_efficiency import EffCase, SteadyRun, closed_form, kinematic_ratio, run_case
from studies.standard._rigsim import RigIntegration, run_cases
from studies.study import Metric, Study, StudyContext, StudyResult, Table


@dataclass(frozen=True)
class RackEfficiencyScenario:
    pinion_speed: float = param("rad/s", "imposed pinion speed", gt=0)
    loads: tuple = array_param("N", "rack load forces", gt=0)
    compare_above: float = param("N", "loads compared with the closed forms start here", ge=0)
    steady: SteadyRun
    integration: RigIntegration


def closed_form_with_guide(plant: Any, F: float, omega_p: float, v_s: float) -> tuple[float, float]:
    """``(eta_fwd, eta_back)`` [1] of mesh + guide + pinion bearing at load ``|F|`` [N] (module docstring)."""
    rp, y, bp = plant.rack_pinion, plant.yoke, plant.bearings.pinion
    geo = crossed_helical_geometry(rp.helix_p, rp.helix_r)
    s_a, c_a, s_b, c_b = (float(v) for v in (geo.s_a, geo.c_a, geo.s_b, geo.c_b))
    cb, sb = np.cos(rp.mesh.beta), np.sin(rp.mesh.beta)
    mu = float(lugre.steady_state(v_s, rp.mesh.friction))
    v_r = kinematic_ratio("rack", plant) * omega_p
    mu_y = float(lugre.steady_state(v_r, y.friction))
    mu_b = float(lugre.steady_state(bp.r_b * omega_p, bp.friction))

    def bearing(N: float, Nn: float) -> float:
        perp = -Nn * c_a + mu * N * s_a
        return bp.r_b * mu_b * (bp.preload + np.hypot(perp, N * sb))

    N_f = (F + mu_y * y.preload) / (cb * s_b + mu * c_b - mu_y * sb)
    eta_f = F * v_r / ((rp.r_p * N_f * (cb * s_a + mu * c_a) + bearing(N_f, N_f * cb)) * omega_p)
    N_b = (F - mu_y * y.preload) / (cb * s_b - mu * c_b + mu_y * sb)
    eta_b = (rp.r_p * N_b * (cb * s_a - mu * c_a) - bearing(N_b, -N_b * cb)) * omega_p / (F * v_r)
    return float(eta_f), float(eta_b)


def sweep(plant: Any, sc: RackEfficiencyScenario, jobs: int = 1, show: bool = True) -> dict[str, np.ndarray]:
    """Both directions over ``sc.loads`` [N]: efficiencies [1] and closed forms."""
    loads = np.asarray(sc.loads, float)
    cases = [
        EffCase(plant, "rack", sc.pinion_speed, sgn * F, sc.steady, sc.integration)
        for sgn in (-1.0, 1.0)
        for F in loads
    ]
    res = run_cases(run_case, cases, jobs, "rack-efficiency", show)
    n = len(loads)
    fwd, back = res[:n], res[n:]
    rp = plant.rack_pinion
    geo = crossed_helical_geometry(rp.helix_p, rp.helix_r)
    cf = [closed_form(geo, rp.mesh, r["v_s"]) for r in res]
    cg = [closed_form_with_guide(plant, F, sc.pinion_speed, r["v_s"]) for F, r in zip(np.tile(loads, 2), res,
                                                                                       strict=True)]
    return {
        "load": loads,
        "eta_fwd": np.array([r["eta"] for r in fwd]),
        "eta_fwd_mesh": np.array([c[0] for c in cf[:n]]),
        "eta_fwd_guide": np.array([c[0] for c in cg[:n]]),
        "eta_back": np.array([r["eta"] for r in back]),
        "eta_back_mesh": np.array([c[1] for c in cf[n:]]),
        "eta_back_guide": np.array([c[1] for c in cg[n:]]),
        "driver_fwd": np.array([float(r["P_dyn"] > 0) for r in fwd]),
        "driver_back": np.array([float(r["P_ext"] > 0) for r in back]),
    }


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc = ctx.scenario
    d = sweep(ctx.plant, sc, ctx.jobs, ctx.progress)
    kN = d["load"] * 1e-3
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(kN, d["eta_fwd"], "o-", label="forward (pinion drives), model")
    ax.plot(kN, d["eta_back"], "s-", label="backward (rack drives), model")
    ax.plot(kN, d["eta_fwd_mesh"], "k--", lw=1, label="forward, constant-mu mesh closed form")
    ax.plot(kN, d["eta_back_mesh"], "k:", lw=1, label="backward, constant-mu mesh closed form")
    ax.plot(kN, d["eta_fwd_guide"], "C0--", lw=1, label="forward, closed form with guide and bearing")
    ax.plot(kN, d["eta_back_guide"], "C1:", lw=1, label="backward, closed form with guide and bearing")
    ax.set_xlabel("rack load |F_r| [kN]")
    ax.set_ylabel("efficiency [1]")
    ax.set_title(f"Rack and pinion efficiency, pinion at {sc.pinion_speed * 60 / (2 * np.pi):.3g} rpm")
    ax.set_ylim(0, 1)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    hi = d["load"] >= sc.compare_above
    metrics = {
        "eta_fwd_max_load": Metric(float(d["eta_fwd"][-1]), "1", "forward efficiency at the largest load"),
        "eta_back_max_load": Metric(float(d["eta_back"][-1]), "1", "backward efficiency at the largest load"),
    }
    for k in ("fwd", "back"):
        for ref in ("mesh", "guide"):
            dev = np.abs(d[f"eta_{k}"] / d[f"eta_{k}_{ref}"] - 1)[hi]
            metrics[f"max_rel_dev_{k}_{ref}"] = Metric(
                float(dev.max()) if dev.size else float("nan"), "1",
                f"largest |eta/eta_cf - 1| ({k}, {ref} closed form) at loads >= compare_above",
            )
    units = {k: ("N" if k == "load" else "1") for k in d}
    return StudyResult(figures={"efficiency": fig}, tables={"efficiency": Table(d, units)}, metrics=metrics)


STUDY = Study(
    name="rack-efficiency",
    title="Rack and pinion efficiency vs load, both power-flow directions",
    scenario_cls=RackEfficiencyScenario,
    scenario_file="rack-efficiency.toml",
    run=run,
)
