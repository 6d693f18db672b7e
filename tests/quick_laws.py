"""One law of each kind for the law and export tests, built with the design rules' parts but without
the margin and hunting searches, and the recorded sequences."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from ceps_ctrl import params as param_sets
from controllers import design as bench_design
from controllers import (
    ekf_law,
    estimator,
    friction_ff,
    lugre_ff,
    lugre_observer,
    nmpc,
    production,
    registry,
    standard_map,
)
from plant import lumped_column

# ECU-like sensors: noise and quantisation make every sample differ from the plant's value
NOISE = {
    "sensors.T_tb.noise_std": 0.01, "sensors.T_tb.quant": 0.005,
    "sensors.i_m.noise_std": 0.05, "sensors.i_m.quant": 0.02,
    "sensors.theta_m.quant": 2 * math.pi / 4096, "sensors.theta_sw.quant": math.radians(0.1),
}  # fmt: skip

# the NMPC's horizon in the tests: its generated C grows with N^2 and compiles in seconds at 5
N_TEST = 5


def nmpc_params(plant: Any, **tuning: Any) -> nmpc.NMPCParams:
    """The NMPC's parameters as its design builds them, the tuning changed by ``tuning``."""
    tun = param_sets.replace(nmpc.load_tuning(), **{"horizon.N": N_TEST, **tuning})
    params, _ = nmpc.design_params(plant, bench_design.load_options(), tun)
    return params


def quick_laws(plant: Any) -> dict[str, Any]:
    """Every law for ``plant`` (name -> AssistLaw), the NMPC at horizon ``N_TEST``: the design rules'
    parts (friction fit, presliding, estimator noise) without the margin and hunting searches."""
    bench = bench_design.load_options()
    mp = standard_map.load_params()
    comp = production.compensators(plant, bench.production, 0.25, 0.01)
    ff = bench.friction_fit
    friction, _ = lumped_column.fit(plant, ff.rates, ff.assist, ff.load_rate)
    pre = lumped_column.presliding_at_angle(friction, 1e-3, lumped_column.column_inertia(plant), 1.0)
    noise = estimator.design_noise(plant, mp, registry.load_tuning("ekf").estimator)
    static = friction_ff.StaticCompensation(kappa=0.8, omega_0=0.2)
    lugre = lugre_ff.LuGreCompensation(kappa=0.8, load_eps=0.05)
    tun = registry.load_tuning("lugre")
    # the design's correction, e_max from the hunting check's run as the design takes it
    corr = lugre_observer.correction(
        pre,
        lumped_column.column_inertia(plant),
        comp.inertia.f_acc,
        tun.correction,
        math.inf,
        plant.torsion_bar.k_tb,
        tun.correction.e_factor * lugre_observer.twist_bound(plant, mp),
    )
    unmonitored = lugre_observer.law(
        lugre_observer.ObserverParams(mp, comp, friction, pre, lugre, corr, tun.fallback)
    )
    e_peak = lugre_observer.residual_peak(
        plant, bench, unmonitored, tun.correction.f_steer, tun.correction.steer_periods
    )
    corr = dataclasses.replace(corr, e_max=tun.correction.e_factor * e_peak)
    ekf = ekf_law.EKFCompensation(kappa=0.8)
    md = registry.load_tuning("ekf").monitor
    fb, mon = estimator.fallback(md), estimator.monitor_model(plant, md)
    return {
        "map": standard_map.law(mp),
        "comp": production.law(production.ProductionParams(mp, comp)),
        "static": friction_ff.law(friction_ff.StaticFFParams(mp, comp, friction, static)),
        "lugre": lugre_observer.law(
            lugre_observer.ObserverParams(mp, comp, friction, pre, lugre, corr, tun.fallback)
        ),
        "lugre-ff": lugre_ff.law(lugre_ff.LuGreParams(mp, comp, friction, pre, lugre)),
        "ekf": ekf_law.law(ekf_law.EKFParams(mp, comp, estimator.model_params(plant), noise, ekf, fb, mon)),
        "nmpc": nmpc.law(nmpc_params(plant)),
    }
