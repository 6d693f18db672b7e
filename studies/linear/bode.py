"""Bode studies of the linearised plant: direct input (driver torque), inverse input (rack force, wheel held).

* ``bode-direct``: torque port, ``T_sw -> theta_sw`` and ``T_sw -> x_r`` (the driver
  torque input ``T_drv`` is ``T_sw``), standard map in the loop (ZOH closed loop at
  the ECU rate) and open (assist off), in the scenario's friction regime.
* ``bode-inverse``: angle port (wheel held by the rig), ``F_ld -> T_sw`` at rest
  (presliding), closed loop with the standard map.

Frequencies are in Hz; magnitudes in the signals' SI units per input unit.
The reduced models of :mod:`plant.reduced` are not compared here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ceps_ctrl.linearize import select
from ceps_ctrl.params import array_param
from controllers.standard_map import load_params as load_map
from studies.linear.common import OperatingPointSpec, assist_loop, operating_point, plant_linear, plant_params
from studies.study import Metric, Study, StudyContext, StudyResult, Table


@dataclass(frozen=True)
class BodeScenario:
    f: tuple = array_param("Hz", "analysis frequencies", gt=0)
    op: OperatingPointSpec


def _response(sys, out: str, inp: str, f: np.ndarray) -> np.ndarray:
    s = select(sys, out, inp)
    arg = np.exp(2j * np.pi * f * s.dt) if s.isdtime() else 2j * np.pi * f
    return np.array([complex(s(a)) for a in arg])


def _bode(ctx: StudyContext, pairs: list[tuple[str, str]], title: str) -> StudyResult:
    import matplotlib.pyplot as plt

    sc: BodeScenario = ctx.scenario
    ctrl = load_map()
    f = np.asarray(sc.f, float)
    op = operating_point(ctx.plant, sc.op, ctrl)
    pp = plant_params(ctx.plant, sc.op)
    closed = assist_loop(pp, ctrl, op, sc.op.driver_port, n_settle=sc.op.n_settle).closed
    G = plant_linear(pp, op, sc.op.driver_port)
    res = StudyResult()
    fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    cols, units = {"f": f}, {"f": "Hz"}
    for out, inp in pairs:
        for label, sys in (("closed", closed), ("open", G)):
            H = _response(sys, out, inp, f)
            key = f"{out}_{inp}_{label}"
            cols[f"{key}_mag"], cols[f"{key}_phase"] = np.abs(H), np.degrees(np.unwrap(np.angle(H)))
            units[f"{key}_mag"], units[f"{key}_phase"] = "SI", "deg"
            ax[0].loglog(f, np.abs(H), label=key)
            ax[1].semilogx(f, cols[f"{key}_phase"], label=key)
            res.metrics[f"{key}_dc_mag"] = Metric(float(np.abs(H[0])), "SI", f"|H| at {f[0]:g} Hz")
            i_pk = int(np.argmax(np.abs(H)))
            res.metrics[f"{key}_peak_f"] = Metric(float(f[i_pk]), "Hz", "frequency of the largest |H|")
    ax[0].set_ylabel("magnitude")
    ax[1].set_ylabel("phase [deg]")
    ax[1].set_xlabel("f [Hz]")
    ax[0].legend(fontsize=7)
    ax[0].set_title(title)
    res.figures["bode"] = fig
    res.tables["bode"] = Table(cols, units)
    res.notes.append(f"friction regime at the operating point: {op.regime}")
    res.notes.append("closed: ZOH plant at the ECU rate with the discrete standard map; open: assist off")
    return res


def run_direct(ctx: StudyContext) -> StudyResult:
    return _bode(ctx, [("theta_sw", "T_drv"), ("x_r", "T_drv")], "direct input: T_sw -> theta_sw, x_r")


def run_inverse(ctx: StudyContext) -> StudyResult:
    if ctx.scenario.op.driver_port != "angle":
        from ceps_ctrl.errors import CepsError

        raise CepsError("bode-inverse: op.driver_port must be 'angle' (wheel held)")
    return _bode(ctx, [("T_sw", "F_ld")], "inverse input: F_ld -> T_sw, wheel held")


STUDY_DIRECT = Study(
    "bode-direct",
    "Bode of the direct input (T_sw -> theta_sw, x_r)",
    BodeScenario,
    "bode-direct.toml",
    run_direct,
)
STUDY_INVERSE = Study(
    "bode-inverse",
    "Bode of the inverse input (F_ld -> T_sw, wheel held)",
    BodeScenario,
    "bode-inverse.toml",
    run_inverse,
)
STUDY = STUDY_DIRECT
