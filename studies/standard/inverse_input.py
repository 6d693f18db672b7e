"""Inverse input: wheel held, sine rack force, steering-wheel torque response (paper Fig. 13).

Full plant, angle-driven driver port (``theta_ref = omega_ref = 0``; ``T_sw`` is the rig
reaction torque), standard map in the loop, ``F_ld = F_0 + F_1 sin(2 pi f t)``.
After ``settle`` seconds, the last ``periods`` periods are fitted by least squares
with ``c + a sin(w t) + b cos(w t)`` for both ``F_ld`` and ``T_sw``:

    |G| = |T_1| / |F_1|  [N m / N],   phase = arg(T_1) - arg(F_1)  [deg]

Quasi-static estimate: the rack back-drives the pinion (rack-pinion efficiency
``eta_BA``), the pinion torque ``eta_BA F r_eff`` divides between the torsion bar and the
assist, ``T_tb (1 + K_a)``, with ``K_a`` the local boost-map gradient and
``r_eff = r_p cos(helix_p) / cos(helix_r)`` the rack travel per pinion radian (the
constant-approach lever of the crossed-helical mesh). So ``|G(0)| ~ eta_BA r_eff / (1 + K_a)``.

When the estimate applies: it is the loading branch of a friction loop. With the wheel
held the rack moves only while ``F_ld`` changes; on the loading branch the wheel drives
the worm (``T_tb + B(T_tb) / eta_w,back = T_p``), on the unloading branch the motor drives
(``T_tb + eta_w,fwd B(T_tb) = T_p``), and between them the column sticks. The gap between
the branches grows with the assist torque (load-dependent worm-mesh friction), so the
first harmonic is ``~ s_avg F_1 - band / 2``, below the estimate unless the band is small
against the swing. ``friction_scale`` multiplies ``mu_c`` and ``mu_ba`` of every contact
(1 = the parameter set) to reach that limit; ``K_a`` is only local if the swing stays on
one slope of the boost curve (set by ``force_offset`` and ``force_amplitude``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.params import array_param, int_param, param
from controllers import standard_map
from controllers.base import AssistLaw
from controllers.standard_map import boost
from plant.ceps import contacts as plant_contacts
from plant.components.mesh import crossed_helical_geometry, efficiency_closed_form
from plant.friction import scale_friction
from studies.runner import simulate
from studies.scenario import Integration
from studies.standard._rigsim import run_cases
from studies.study import Metric, Study, StudyContext, StudyResult, Table


@dataclass(frozen=True)
class InverseInputScenario:
    frequencies: tuple = array_param("Hz", "sine frequencies", gt=0)
    force_offset: float = param("N", "rack force offset")
    force_amplitude: float = param("N", "rack force amplitude", gt=0)
    vehicle_speed: float = param("m/s", "vehicle speed seen by the map", ge=0)
    settle: float = param("s", "time before the analysed periods", ge=0)
    periods: int = int_param("analysed periods", ge=1)
    rack_stiffness: float = param("N/m", "rack spring load", ge=0)
    rack_damping: float = param("N*s/m", "rack damping load", ge=0)
    friction_scale: float = param("1", "factor on mu_c and mu_ba of every friction contact", gt=0)
    gradient_step: float = param("N*m", "half width of the central difference giving K_a", gt=0)
    integration: Integration


def study_plant(plant: Any, sc: InverseInputScenario) -> Any:
    """The plant as the scenario runs it: rack port load and friction scale applied."""
    p = param_sets.replace(plant, **{"rack_port.k_ld": sc.rack_stiffness, "rack_port.c_ld": sc.rack_damping})
    return scale_friction(p, sc.friction_scale)


@dataclass(frozen=True)
class InvCase:
    plant: Any
    freq: float
    sc: InverseInputScenario
    law: AssistLaw | None = None  # None: the shipped standard map


def first_harmonic(t: np.ndarray, y: np.ndarray, w: float) -> complex:
    """Least-squares ``a sin(w t) + b cos(w t) + c``: returns ``a + j b`` [unit of y]."""
    A = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    a, b, _ = np.linalg.lstsq(A, y, rcond=None)[0]
    return complex(a, b)


def run_case(case: InvCase) -> dict[str, float]:
    sc = case.sc
    plant = study_plant(case.plant, sc)
    w, v = 2 * np.pi * case.freq, sc.vehicle_speed
    F0, F1 = sc.force_offset, sc.force_amplitude
    ts = simulate(
        plant, case.law or standard_map.law(), sc.settle + sc.periods / case.freq,
        lambda t: {
            "theta_ref": 0 * t, "omega_ref": 0 * t, "F_ld": F0 + F1 * np.sin(w * t), "v_veh": v + 0 * t
        },
        "angle", sc.integration.options(), label=f"inverse input {case.freq:g} Hz",
    )
    sel = ts.t >= ts.t[-1] - sc.periods / case.freq
    tt = ts.t[sel]
    G = first_harmonic(tt, ts["T_sw"][sel], w) / first_harmonic(tt, F0 + F1 * np.sin(w * tt), w)
    T_tb_mean = float(np.mean(ts["T_tb"][sel]))
    meta = {k: ts.meta[k] for k in ("envelope", "counters")}
    # each contact's first harmonics of friction force and slip speed, and its mean normal load: what
    # a describing-function linearisation at this amplitude needs (studies.linear.bode_inverse)
    contacts = {c.key: {"F1": first_harmonic(tt, ts[f"F_f_{c.key}"][sel], w),
                        "V1": first_harmonic(tt, ts[f"v_s_{c.key}"][sel], w),
                        "N": float(np.mean(ts[f"N_{c.key}"][sel]))}
                for c in plant_contacts()}  # fmt: skip
    return {"mag": abs(G), "phase": float(np.degrees(np.angle(G))), "T_tb_mean": T_tb_mean, "meta": meta,
            "contacts": contacts}  # fmt: skip


def static_estimate(
    plant, sc: InverseInputScenario, T_tb_mean: float, law: AssistLaw | None = None
) -> dict[str, float]:
    """``eta_BA r_eff / (1 + K_a)`` [N m / N] for the scenario's plant (friction scaled);
    ``eta_BA`` at ``mu = mu_c`` (sliding), ``K_a`` by a central difference of the boost
    curve of half width ``gradient_step`` [N m] at ``|T_tb_mean|``."""
    rp = study_plant(plant, sc).rack_pinion
    dT = sc.gradient_step
    geo = crossed_helical_geometry(rp.helix_p, rp.helix_r)
    eta_ba = efficiency_closed_form(geo, rp.mesh.beta, rp.mesh.friction.mu_c)[1]
    r_eff = rp.G
    cp = (law or standard_map.law()).params
    B = lambda T: float(boost(T, sc.vehicle_speed, cp.boost))  # noqa: E731
    K_a = (B(abs(T_tb_mean) + dT) - B(abs(T_tb_mean) - dT)) / (2 * dT)
    return {"eta_back": eta_ba, "r_eff": r_eff, "K_a": K_a, "G0": eta_ba * r_eff / (1 + K_a)}


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc = ctx.scenario
    res = run_cases(run_case, [InvCase(ctx.plant, float(f), sc, ctx.law) for f in sc.frequencies], ctx.jobs,
                    "inverse-input", ctx.progress)
    f = np.asarray(sc.frequencies, float)
    mag = np.array([r["mag"] for r in res])
    ph = np.array([r["phase"] for r in res])
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    a1.plot(f, mag * 1e3, "o-")
    a1.set_ylabel("|steering-wheel torque / rack force|\n[N m/kN]")
    a1.set_title(f"Paper Fig. 13: inverse input, steering wheel held, rack force {sc.force_offset:g} N + "
                 f"sine to wheel torque\nassist law '{ctx.law.name}' in the loop, "
                 f"v = {sc.vehicle_speed * 3.6:g} km/h",
                 fontsize=10)
    a2.plot(f, ph, "o-")
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("frequency [Hz]")
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
    est = static_estimate(ctx.plant, sc, res[0]["T_tb_mean"], ctx.law)
    metrics = {
        "magnitude_lowest_f": Metric(float(mag[0]), "N*m/N", f"|T_sw/F_ld| at {f[0]:g} Hz"),
        "phase_lowest_f": Metric(float(ph[0]), "deg", f"phase at {f[0]:g} Hz"),
        "magnitude_static_estimate": Metric(est["G0"], "N*m/N", "eta_back r_eff / (1 + K_a)"),
        "magnitude_ratio": Metric(float(mag[0]) / est["G0"], "1", "lowest-f magnitude / static estimate"),
        "K_a": Metric(est["K_a"], "1", "local boost-map gradient at the mean torsion-bar torque"),
        "magnitude_peak": Metric(float(mag.max()), "N*m/N", "largest magnitude in the band"),
        "frequency_peak": Metric(float(f[np.argmax(mag)]), "Hz", "frequency of the largest magnitude"),
    }
    tab = Table({"f": f, "magnitude": mag, "phase": ph}, {"f": "Hz", "magnitude": "N*m/N", "phase": "deg"})
    return StudyResult(figures={"inverse_input": fig}, tables={"inverse_input": tab}, metrics=metrics)


# headline metrics of the index page (keys or fnmatch patterns, studies.index)
HEADLINE = ("magnitude_lowest_f", "phase_lowest_f", "magnitude_static_estimate", "magnitude_peak",
            "frequency_peak")

def metric_names(sc: InverseInputScenario) -> list[str]:
    """The metrics :func:`run` returns (the same under every scenario)."""
    return ["magnitude_lowest_f", "phase_lowest_f", "magnitude_static_estimate", "magnitude_ratio", "K_a",
            "magnitude_peak", "frequency_peak"]


STUDY = Study(
    name="inverse-input",
    title="Inverse input: rack force to steering-wheel torque, wheel held (paper Fig. 13)",
    scenario_cls=InverseInputScenario,
    scenario_file="inverse-input.toml",
    run=run,
    metric_names=metric_names,
)
