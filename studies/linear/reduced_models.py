"""``reduced-models``: 2- and 3-inertia design models (:mod:`plant.reduced`) against the full linearisation.

Open loop (assist off: the full plant's current loop holds ``i_tgt``, the reduced
models take ``T_m = k_t i_tgt``), friction sliding at ``bias_rate`` [rad/s] with the
yoke element lumped as in :func:`plant.reduced.yoke_friction`:

* direct input, torque port, ``f_direct`` (0-5 Hz): ``T_drv -> theta_sw, x_r, T_tb`` and
  ``i_tgt -> T_tb`` (reduced: ``T_m`` scaled by ``k_t``);
* inverse input, wheel held by the rig (:func:`plant.reduced.held_wheel`), ``f_inverse``
  (0-30 Hz): ``F_ld -> T_sw``.

Error per channel: ``e(f) = |H_red(f) / H_full(f) - 1|`` [1] (complex: phase counts);
reported as the largest over the band (``*_err_max``) and per frequency in the CSV.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ceps_ctrl.params import array_param, param
from plant import operating_points as OP
from plant import reduced as R
from studies.linear.common import plant_linear, response
from studies.study import Metric, Study, StudyContext, StudyResult, Table

DIRECT = (("theta_sw", "T_drv", "T_drv"), ("x_r", "T_drv", "T_drv"), ("T_tb", "T_drv", "T_drv"),
          ("T_tb", "i_tgt", "T_m"))


@dataclass(frozen=True)
class ReducedScenario:
    f_direct: tuple = array_param("Hz", "direct-input band", gt=0)
    f_inverse: tuple = array_param("Hz", "inverse-input band", gt=0)
    bias_rate: float = param("rad/s", "wheel rate of the sliding point")
    T_drv: float = param("N*m", "driver torque at the direct-input point")
    F_ld: float = param("N", "rack force at the inverse-input point")


def _errors(full, reds, pairs, f, scale):
    out = {}
    for name, red in reds.items():
        for o, i_full, i_red in pairs:
            Hf = response(full, o, i_full, f)
            Hr = response(red, o, i_red, f) * scale.get(i_full, 1.0)
            out[(name, o, i_full)] = (Hf, Hr, np.abs(Hr / Hf - 1.0))
    return out


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc: ReducedScenario = ctx.scenario
    p = ctx.plant
    res = StudyResult()
    fig, ax = plt.subplots(2, 1, figsize=(7, 7))
    # direct input
    op = OP.sliding(p, sc.bias_rate, "torque", T_drv=sc.T_drv)
    G = plant_linear(p, op, "torque")
    fr = R.yoke_friction(p, "sliding", op.x["v_r"])
    reds = {"two": R.two_inertia(p, fr), "three": R.three_inertia(p, fr)}
    fd = np.asarray(sc.f_direct, float)
    errs = _errors(G, reds, DIRECT, fd, {"i_tgt": p.motor.k_t})
    # inverse input: wheel held by the rig
    opi = OP.sliding(p, -abs(sc.bias_rate), "angle", F_ld=sc.F_ld)
    Gi = plant_linear(p, opi, "angle")
    fri = R.yoke_friction(p, "sliding", opi.x["v_r"])
    rig = p.driver_rig
    held = {k: R.held_wheel(m(p, fri), rig.k_rig, rig.c_rig)
            for k, m in (("two", R.two_inertia), ("three", R.three_inertia))}
    fi = np.asarray(sc.f_inverse, float)
    erri = _errors(Gi, held, (("T_sw", "F_ld", "F_ld"),), fi, {})
    for band, f, ee, a in (("direct", fd, errs, ax[0]), ("inverse", fi, erri, ax[1])):
        cols, units = {"f": f}, {"f": "Hz"}
        for (name, o, i), (Hf, _Hr, e) in ee.items():
            key = f"{name}_{o}_{i}"
            cols[f"{key}_err"], units[f"{key}_err"] = e, "1"
            cols[f"full_{o}_{i}_mag"], units[f"full_{o}_{i}_mag"] = np.abs(Hf), "SI"
            res.metrics[f"{band}_{key}_err_max"] = Metric(
                float(np.max(e)), "1", f"max |H_red/H_full - 1| over {f[0]:g}-{f[-1]:g} Hz"
            )
            a.semilogy(f, np.maximum(e, 1e-6), "-" if name == "two" else "--", label=f"{name}: {o}/{i}")
        res.tables[band] = Table(cols, units)
        a.set_ylabel("|H_red/H_full - 1|")
        a.set_title(f"{band} input (sliding at {sc.bias_rate:g} rad/s)")
        a.legend(fontsize=7)
    ax[1].set_xlabel("f [Hz]")
    fig.tight_layout()
    res.figures["reduced_models"] = fig
    q = R.reflected(p)
    for k, unit in (("J_c", "kg*m^2"), ("J_r", "kg*m^2"), ("k_s", "N*m/rad"), ("r_eff", "m/rad")):
        res.metrics[k] = Metric(q[k], unit, "reflected value (plant.reduced)")
    res.notes.append(f"direct point regime {op.regime}; inverse point regime {opi.regime}")
    return res


STUDY = Study(
    "reduced-models",
    "2- and 3-inertia design models against the full linearisation",
    ReducedScenario,
    "reduced-models.toml",
    run,
)
