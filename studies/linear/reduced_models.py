"""``reduced-models``: the design models (:func:`plant.ceps.design_model`) against the full linearisation.

The design models are the plant's own bodies and elements with the stiff couplings
made rigid (two- and three-inertia, current loop as its exact lag), so they keep
their LuGre friction and are nonlinear; here both they and the full plant are
linearised exactly (:func:`ceps_ctrl.linearize.linearize`) at the same steady
sliding condition (every contact beyond its Stribeck speed at ``bias_rate``), each
at its own operating point (:func:`plant.operating_points.sliding`). Assist off
(``i_tgt`` an input):

* direct input, torque port, ``f_direct``: ``T_drv -> theta_sw, x_r, T_tb`` and ``i_tgt -> T_tb``;
* inverse input, wheel held by the rig, ``f_inverse``: ``F_ld -> T_sw``.

Per channel and frequency: magnitude error ``|H_red| / |H_full| - 1`` [%] and phase
error ``arg(H_red / H_full)`` [deg]; the goal is 10 % and 10 deg up to ``f_goal_direct`` and
``f_goal_inverse``. Each band is the listed frequencies and ``f_points`` log-spaced ones across
them (the largest error sits at a mode: a sparse grid would miss it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ceps_ctrl.linearize import linearize
from ceps_ctrl.params import array_param, int_param, param
from plant import operating_points
from plant.ceps import DESIGN_GROUPS, ceps_model, design_model
from studies.linear.common import response
from studies.study import Metric, Study, StudyContext, StudyResult, Table

DIRECT = (("theta_sw", "T_drv"), ("x_r", "T_drv"), ("T_tb", "T_drv"), ("T_tb", "i_tgt"))
INVERSE = (("T_sw", "F_ld"),)
LABEL = {
    "theta_sw": "wheel angle", "x_r": "rack travel", "T_tb": "torsion-bar torque", "T_sw": "wheel torque",
    "T_drv": "driver torque", "i_tgt": "current target", "F_ld": "rack force",
}


@dataclass(frozen=True)
class ReducedScenario:
    f_direct: tuple = array_param("Hz", "direct-input band (its ends and any frequency to include)", gt=0)
    f_inverse: tuple = array_param("Hz", "inverse-input band (its ends and any frequency to include)", gt=0)
    f_points: int = int_param("log-spaced frequencies added across each band", ge=0)
    f_goal_direct: float = param("Hz", "the magnitude and phase goal holds up to here (direct)", gt=0)
    f_goal_inverse: float = param("Hz", "the magnitude and phase goal holds up to here (inverse)", gt=0)
    mag_goal: float = param("1", "magnitude error goal (fraction)", gt=0)
    phase_goal: float = param("rad", "phase error goal", gt=0)
    bias_rate: float = param("rad/s", "wheel rate of the sliding point")
    T_drv: float = param("N*m", "driver torque at the direct-input point")
    F_ld: float = param("N", "rack force at the inverse-input point")


def errors(p, kind: str, port: str, rate: float, pairs, f: np.ndarray, **op_inputs: float) -> dict:
    """Per channel ``(H_full, H_red, magnitude error [1], phase error [deg])`` at ``f`` [Hz]."""
    full = ceps_model(port)
    op = operating_points.sliding(p, rate, port, **op_inputs)
    G = linearize(full, op.x_vec(full), op.u_vec(full), full.pvec(p), name="full")
    red = design_model(kind, port, "lag")
    opr = operating_points.sliding(p, rate, port, model=red, **op_inputs)
    Gr = linearize(red, opr.x_vec(red), opr.u_vec(red), red.pvec(p), name=kind)
    out = {}
    for o, i in pairs:
        Hf, Hr = response(G, o, i, f), response(Gr, o, i, f)
        out[(o, i)] = (Hf, Hr, np.abs(Hr) / np.abs(Hf) - 1.0, np.degrees(np.angle(Hr / Hf)))
    return out


def band_grid(listed: tuple, n: int) -> np.ndarray:
    """The listed frequencies [Hz] and ``n`` log-spaced ones from their lowest to their highest, sorted:
    dense enough that the largest error (at a mode) is not between two samples."""
    f = np.asarray(listed, float)
    dense = np.geomspace(f.min(), f.max(), n) if n and f.max() > f.min() else np.array([])
    return np.unique(np.concatenate([f, dense]))


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc: ReducedScenario = ctx.scenario
    p = ctx.plant
    res = StudyResult()
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), sharex="col")
    bands = (
        ("direct", "torque", abs(sc.bias_rate), DIRECT, band_grid(sc.f_direct, sc.f_points), sc.f_goal_direct,
         {"T_drv": sc.T_drv}),
        ("inverse", "angle", -abs(sc.bias_rate), INVERSE, band_grid(sc.f_inverse, sc.f_points),
         sc.f_goal_inverse, {"F_ld": sc.F_ld}),
    )  # fmt: skip
    phase_goal = np.degrees(sc.phase_goal)
    for col, (band, port, rate, pairs, f, f_goal, opi) in enumerate(bands):
        cols, units = {"f": f}, {"f": "Hz"}
        for kind in DESIGN_GROUPS:
            ee = errors(p, kind, port, rate, pairs, f, **opi)
            for (o, i), (_Hf, _Hr, em, ep) in ee.items():
                key = f"{kind}_{o}_{i}"
                cols[f"{key}_mag_err"], units[f"{key}_mag_err"] = 100 * em, "%"
                cols[f"{key}_phase_err"], units[f"{key}_phase_err"] = ep, "deg"
                sel = f <= f_goal
                res.metrics[f"{band}_{key}_mag_err_max"] = Metric(
                    float(100 * np.max(np.abs(em[sel]))), "%", f"max magnitude error up to {f_goal:g} Hz"
                )
                res.metrics[f"{band}_{key}_phase_err_max"] = Metric(
                    float(np.max(np.abs(ep[sel]))), "deg", f"max phase error up to {f_goal:g} Hz"
                )
                res.metrics[f"{band}_{key}_err_worst_f"] = Metric(
                    float(f[sel][np.argmax(np.abs(em[sel]))]), "Hz", f"where the magnitude error is largest "
                    f"up to {f_goal:g} Hz (a lightly damped mode: its small shift is a large error there)",
                )
                style = "-" if kind == "two_inertia" else "--"
                lab = f"{kind.replace('_', '-')}: {LABEL[o]} / {LABEL[i]}"
                ax[0, col].semilogx(f, 100 * em, style, label=lab)
                ax[1, col].semilogx(f, ep, style, label=lab)
        res.tables[band] = Table(cols, units)
        for row, goal, unit in ((0, 100 * sc.mag_goal, "%"), (1, phase_goal, "deg")):
            a = ax[row, col]
            for g in (-goal, goal):
                a.axhline(g, color="k", lw=0.8, ls=":")
            a.axvline(f_goal, color="0.5", lw=0.8)
            a.text(f_goal, goal, f" goal +-{goal:g} {unit} up to {f_goal:g} Hz", fontsize=7, va="bottom")
            a.grid(True, which="both", alpha=0.3)
        ax[0, col].set_title(f"{band} input, {'torque port' if port == 'torque' else 'wheel held'}, "
                             f"sliding at {rate:g} rad/s")
        ax[0, col].set_ylabel("magnitude error |H_red|/|H_full| - 1 [%]")
        ax[1, col].set_ylabel("phase error arg(H_red/H_full) [deg]")
        ax[1, col].set_xlabel("frequency [Hz]")
        ax[0, col].legend(fontsize=6)
    fig.suptitle("Design models (stiff couplings rigid, current loop as lag) vs the full linearised plant\n"
                 f"{sc.f_points} log-spaced frequencies per band, the listed ones included", fontsize=10)
    fig.tight_layout()
    res.figures["reduced_models"] = fig
    mech = design_model("two_inertia").mechanism
    res.metrics["J_column"] = Metric(
        float(mech.reflected_inertia("ww", p)), "kg*m^2", "two-inertia column inertia (all but the wheel)"
    )
    ok = all(
        (m.unit == "%" and m.value <= 100 * sc.mag_goal) or (m.unit == "deg" and m.value <= phase_goal)
        for k, m in res.metrics.items()
        if k.endswith("_err_max")
    )
    res.metrics["goal_met"] = Metric(float(ok), "1", "1 = every channel within the goals")
    return res


def metric_names(sc: ReducedScenario) -> list[str]:
    """The metrics :func:`run` returns (the same under every scenario)."""
    keys = [(b, f"{k}_{o}_{i}") for b, pairs in (("direct", DIRECT), ("inverse", INVERSE))
            for k in DESIGN_GROUPS for o, i in pairs]  # fmt: skip
    return [f"{b}_{key}_{m}" for b, key in keys for m in ("mag_err_max", "phase_err_max", "err_worst_f")] + [
        "J_column", "goal_met"]


STUDY = Study(
    "reduced-models",
    "Design models against the full linearisation (magnitude and phase error)",
    ReducedScenario,
    "reduced-models.toml",
    run,
    metric_names=metric_names,
)
