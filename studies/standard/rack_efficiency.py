"""Rack-and-pinion efficiency vs rack load in both power-flow directions (paper Fig. 10).

Rig :func:`plant.rigs.rack_rig`: pinion speed imposed, constant force ``F_r`` on the
free rack. Forward (pinion drives, ``F_r < 0`` against the travel)
``eta_fwd = -F_r v_r / (T_p omega_p)``; backward (rack drives, ``F_r > 0``)
``eta_back = -T_p omega_p / (F_r v_r)`` [1] (:mod:`studies.standard._gear_efficiency`).

Beside them two closed forms (A = pinion, B = rack, ``n = cos(alpha)``, ``t = sin(alpha)``,
positive slip):

* mesh alone at constant ``mu = mu_ss(v_s)``, one flank loaded
  (:func:`plant.components.mesh.efficiency_closed_form`);
* mesh plus the rack guide (yoke) plus the pinion bearing. The yoke preloads the
  mesh, ``N_pre = P_y / sin(beta)`` for both flanks together, so the flanks carry
  ``N = max(N_pre, |dN|)`` with ``dN = N_1 - N_2``, and the guide carries
  ``N sin(beta)`` (the preload while both flanks touch, the separating force after),
  at ``mu_y = mu_ss,y(v_r)``; the bearing ``T_f,p = r_bp mu_bp (P_bp + R_a)``. Rack balance

      dN cos(beta) n_b + N (mu t_b - mu_y sin(beta)) = -F_r

  (the rack moves along +x both ways; forward ``F_r = -|F_r|``, backward ``F_r > 0``, ``dN < 0``),

  solved in the two-flank (``N = N_pre``) or the one-flank regime (``N = |dN|``),
  whichever is consistent, and ``eta_fwd = |F_r| v_r / (T_p omega_p)``,
  ``eta_back = -T_p omega_p / (F_r v_r)`` with ``T_p = r_p (dN cos(beta) n_a + mu N t_a) + T_f,p``
  and ``v_r / omega_p = r_p n_a / n_b``. With ``mu_y = 0``, no bearing and one flank it is
  the mesh form.

Both directions run over the same rack loads ``|F_r|``. Where the intended driver
supplies no power (small loads against the preload friction: both ports feed the
friction) there is no efficiency; such points are masked (NaN, ``valid_*`` in the
table, markers on the zero line), model and closed form alike, never drawn as negative
efficiencies.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl import lugre
from ceps_ctrl.params import array_param, param
from plant.components.mesh import crossed_helical_geometry
from studies.standard._gear_efficiency import (
    MASKED_NOTE,
    EffCase,
    SteadyRun,
    closed_form,
    end_metrics,
    finish_efficiency_axis,
    kinematic_ratio,
    masked_eta,
    masked_metrics,
    max_rel_dev,
    plot_efficiency,
    run_case,
)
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
    """``(eta_fwd, eta_back)`` [1] of mesh + guide + pinion bearing at load ``|F|`` [N] (module docstring).

    Each contact at its steady-state coefficient: the mesh at its slip ``v_s`` [m/s], the
    guide at the rack speed and the bearing at its rim speed for the pinion speed ``omega_p``.
    """
    rp, y, bp = plant.rack_pinion, plant.yoke, plant.bearings.pinion
    mu = float(lugre.steady_state(v_s, rp.mesh.friction))
    mu_y = float(lugre.steady_state(kinematic_ratio("rack", plant) * omega_p, y.friction))
    mu_b = float(lugre.steady_state(bp.r_b * omega_p, bp.friction))
    return efficiency_with_guide(plant, F, mu, mu_y, mu_b)


def breakaway_efficiency(plant: Any, F: float) -> tuple[float, float]:
    """``(eta_fwd, eta_back)`` [1] at load ``|F|`` [N] with every contact at its breakaway ``mu_ba``.

    The static stick band of the rack stage: a pinion torque ``T_p`` holds a rack force
    between ``eta_fwd T_p / G`` and ``T_p / (G eta_back)``.
    """
    rp, y, bp = plant.rack_pinion, plant.yoke, plant.bearings.pinion
    return efficiency_with_guide(plant, F, rp.mesh.friction.mu_ba, y.friction.mu_ba, bp.friction.mu_ba)


def efficiency_with_guide(plant: Any, F: float, mu: float, mu_y: float, mu_b: float) -> tuple[float, float]:
    """``(eta_fwd, eta_back)`` [1] at load ``|F|`` [N] for the coefficients of mesh, guide, bearing [1]."""
    rp, y, bp = plant.rack_pinion, plant.yoke, plant.bearings.pinion
    geo = crossed_helical_geometry(rp.helix_p, rp.helix_r)
    n_a, t_a, n_b, t_b = (float(v) for v in (geo.n_a, geo.t_a, geo.n_b, geo.t_b))
    cb, sb = np.cos(rp.mesh.beta), np.sin(rp.mesh.beta)
    N_pre = y.preload / sb
    G = kinematic_ratio("rack", plant)  # v_r / omega_p [m/rad]

    def flanks(effort: float, guide: float) -> tuple[float, float]:
        """``(dN, N)`` from ``dN cb n_b + N (mu t_b + guide) = effort`` in the consistent regime."""
        dN = (effort - N_pre * (mu * t_b + guide)) / (cb * n_b)
        if abs(dN) <= N_pre:
            return dN, N_pre
        s = np.sign(effort)
        dN = effort / (cb * n_b + s * (mu * t_b + guide))
        return dN, abs(dN)

    def pinion_torque(dN: float, N: float) -> float:
        Nn = dN * cb
        perp = -Nn * t_a + mu * N * n_a
        T_bearing = bp.r_b * mu_b * (bp.preload + np.hypot(perp, N * sb))
        return rp.r_p * (Nn * n_a + mu * N * t_a) + T_bearing

    dN_f, N_f = flanks(F, -mu_y * sb)
    eta_f = F * G / pinion_torque(dN_f, N_f)
    dN_b, N_b = flanks(-F, -mu_y * sb)
    eta_b = -pinion_torque(dN_b, N_b) / (F * G)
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
    eta_f, ok_f = masked_eta(fwd, "dyn")  # forward: the pinion's dynamometer drives
    eta_b, ok_b = masked_eta(back, "ext")  # backward: the force on the rack drives

    def positive(x: np.ndarray) -> np.ndarray:
        return np.where(x > 0, x, np.nan)  # a closed form <= 0: no power output either

    return {
        "load": loads,
        "eta_fwd": eta_f,
        "eta_fwd_mesh": np.array([c[0] for c in cf[:n]]),
        "eta_fwd_guide": positive(np.array([c[0] for c in cg[:n]])),
        "eta_back": eta_b,
        "eta_back_mesh": np.array([c[1] for c in cf[n:]]),
        "eta_back_guide": positive(np.array([c[1] for c in cg[n:]])),
        "valid_fwd": ok_f.astype(float),
        "valid_back": ok_b.astype(float),
    }


REF_NAMES = {"mesh": "constant-mu mesh closed form", "guide": "closed form with guide and bearing"}
DEV_LINEAR = 0.3  # [%] the deviation axis is linear within +- this, logarithmic beyond


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc = ctx.scenario
    d = sweep(ctx.plant, sc, ctx.jobs, ctx.progress)
    kN = d["load"] * 1e-3
    ok_f, ok_b = d["valid_fwd"] > 0.5, d["valid_back"] > 0.5
    fig, (ax, dev) = plt.subplots(2, 1, figsize=(7.5, 7.5), sharex=True, height_ratios=(3, 2))
    plot_efficiency(ax, kN, d["eta_fwd"], ok_f, kN, d["eta_back"], ok_b,
                    ("forward (pinion drives), model", "backward (rack drives), model"), kN)
    ax.plot(kN, d["eta_fwd_mesh"], "k--", lw=1, label="forward, constant-mu mesh closed form")
    ax.plot(kN, d["eta_back_mesh"], "k:", lw=1, label="backward, constant-mu mesh closed form")
    ax.plot(kN, d["eta_fwd_guide"], "C0--", lw=1, label="forward, closed form with guide and bearing")
    ax.plot(kN, d["eta_back_guide"], "C1:", lw=1, label="backward, closed form with guide and bearing")
    finish_efficiency_axis(ax, f"Paper Fig. 10: rack and pinion efficiency, both power-flow directions, "
                               f"pinion at {sc.pinion_speed * 60 / (2 * np.pi):.3g} rpm")
    # the closed forms lie within a few per cent of the model: their deviation is drawn, not hidden
    for k, color, marker, what in (("fwd", "C0", "o", "forward"), ("back", "C1", "s", "backward")):
        ok = d[f"valid_{k}"] > 0.5
        for ref, ls in (("mesh", "--"), ("guide", "-")):
            rel = 100.0 * (d[f"eta_{k}"] / d[f"eta_{k}_{ref}"] - 1.0)
            dev.plot(kN, np.where(ok, rel, np.nan), ls=ls, marker=marker, ms=4, color=color,
                     label=f"{what}: model / {REF_NAMES[ref]} - 1")
    dev.axhline(0.0, color="k", lw=0.6)
    dev.axvline(sc.compare_above * 1e-3, color="0.4", lw=0.8, ls=":")
    dev.text(sc.compare_above * 1e-3, 0.03, " compare_above: the max_rel_dev_* metrics", fontsize=7,
             va="bottom", transform=dev.get_xaxis_transform())  # fmt: skip
    # symmetric log: the guide-and-bearing form's fractions of a per cent beside the mesh form's tens
    from matplotlib.ticker import FuncFormatter, SymmetricalLogLocator

    dev.set_yscale("symlog", linthresh=DEV_LINEAR)
    dev.yaxis.set_major_locator(SymmetricalLogLocator(base=10, linthresh=DEV_LINEAR, subs=(1.0, 3.0)))
    dev.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    dev.set_ylabel(f"deviation from the closed form [%]\n(log scale; linear within +-{DEV_LINEAR:g} %)")
    dev.set_xlabel("rack load |F_r| [kN]")
    dev.grid(True, alpha=0.3)
    dev.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    hi = d["load"] >= sc.compare_above
    metrics = end_metrics(d)
    for k in ("fwd", "back"):
        for ref in ("mesh", "guide"):
            ok = d[f"valid_{k}"] > 0.5
            metrics[f"max_rel_dev_{k}_{ref}"] = Metric(
                max_rel_dev(d[f"eta_{k}"], d[f"eta_{k}_{ref}"], hi & ok), "1",
                f"largest |eta/eta_cf - 1| ({k}, {ref} closed form) at loads >= compare_above",
            )
    metrics.update(masked_metrics(ok_f, ok_b))
    units = {k: ("N" if k == "load" else "1") for k in d}
    notes = [MASKED_NOTE]
    return StudyResult(figures={"efficiency": fig}, tables={"efficiency": Table(d, units)}, metrics=metrics,
                       notes=notes)


# headline metrics of the index page (keys or fnmatch patterns, studies.index)
HEADLINE = ("eta_fwd_max_load", "eta_back_max_load", "max_rel_dev_*_guide", "masked_*")

def metric_names(sc: RackEfficiencyScenario) -> list[str]:
    """The metrics :func:`run` returns (the same under every scenario)."""
    devs = [f"max_rel_dev_{k}_{ref}" for k in ("fwd", "back") for ref in ("mesh", "guide")]
    return ["eta_fwd_max_load", "eta_back_max_load", *devs, "masked_fwd", "masked_back"]


STUDY = Study(
    name="rack-efficiency",
    title="Rack and pinion efficiency vs load, both power-flow directions (paper Fig. 10)",
    scenario_cls=RackEfficiencyScenario,
    scenario_file="rack-efficiency.toml",
    run=run,
    metric_names=metric_names,
)
