"""The plant and an assist law linearised together: the sampled assist loop and its margins.

The plant is linearised exactly at an operating point (:func:`ceps_ctrl.linearize.linearize`),
discretised with a zero-order hold at the law's period and interconnected with the
linearised discrete law through the sensors (:func:`ceps_ctrl.linearize.sampled_loop`),
the same timing as the simulator. Any :class:`ceps_ctrl.model.DiscreteModel` with
sensor-channel inputs serves as the law.

Margins (:func:`loop_margins`) are taken with the loop broken at each of two points:

* the torque sensor ``T_tb_s`` (a controller input): every other sensor path stays closed,
  so this is the margin of the torque feedback alone;
* the motor current command ``i_tgt`` (the controller's output, the plant's input): every
  sensor path of the law is inside the loop, the margin of the whole law at the actuator.

At each break the classical margins (gain, phase, stability margin;
:func:`ceps_ctrl.linearize.loop_analysis`) and the symmetric disk margin are reported
(:func:`ceps_ctrl.linearize.disk_margin`, the case skew = 0 of :func:`control.disk_margins`):
the largest ``alpha`` such that the loop stays stable for every simultaneous gain and phase
change ``f`` of ``L`` in the disk ``|f - (1 + alpha^2/4)/(1 - alpha^2/4)| <= alpha/(1 - alpha^2/4)``;
its gain and phase readings are where the disk meets the real axis and the unit circle.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import control as ct
import numpy as np

from ceps_ctrl.linearize import (
    LoopAnalysis,
    disk_margin,
    drop_conserved,
    linearize,
    linearize_discrete,
    loop_analysis,
    sampled_loop,
    zoh,
)
from ceps_ctrl.model import DiscreteModel
from ceps_ctrl.operating_point import OperatingPoint, settled_controller
from plant import operating_points
from plant.ceps import ceps_model
from plant.parameters import CepsParams
from plant.sensors import SENSOR_SOURCES

TORQUE_CHANNEL = "T_tb_s"


def plant_linear(p: CepsParams, op: OperatingPoint, driver_port: str) -> ct.StateSpace:
    """Continuous linearisation of the full plant at ``op`` (names kept)."""
    m = ceps_model(driver_port)
    return linearize(m, op.x_vec(m), op.u_vec(m), m.pvec(p), name="plant")


BREAK_POINTS = (TORQUE_CHANNEL, "i_tgt")  # torque sensor (controller input), current command (output)


@dataclass(frozen=True)
class AssistLoop:
    """The linear assist loop at one operating point."""

    closed: ct.StateSpace  # closed loop, inputs: exogenous plant inputs
    opened: ct.StateSpace  # loop opened at the torque sensor
    loop: LoopAnalysis


@dataclass(frozen=True)
class BreakMargins:
    """Margins of the assist loop broken at one point (module docstring).

    Attributes:
        at: where the loop is broken: ``T_tb_s`` (torque sensor) or ``i_tgt`` (current command).
        pm_deg: phase margin [deg], the smallest over the gain crossovers (inf: none).
        gm_db: upward gain margin [dB] (inf: no -180 deg crossing below |L| = 1).
        gm_low_db: downward gain margin [dB] (-inf: none; a conditionally stable loop).
        sm: stability (vector) margin ``min |1 + L|`` [1].
        disk_alpha: symmetric disk margin ``alpha = 1 / max_w |S - 1/2|`` [1], 0 when the
            closed loop is unstable (no perturbation is tolerated).
        disk_gm_db: the gain change the disk allows at zero phase change [dB] (the smaller of
            the upward and downward one).
        disk_pm_deg: the phase change the disk allows at unit gain [deg].
        stable: every closed-loop mode (above the drift frequency) inside the unit circle.
        rho: largest closed-loop eigenvalue magnitude [1].
    """

    at: str
    pm_deg: float
    gm_db: float
    gm_low_db: float
    sm: float
    disk_alpha: float
    disk_gm_db: float
    disk_pm_deg: float
    stable: bool
    rho: float


def _linear_parts(
    p: CepsParams,
    law: DiscreteModel,
    pc: np.ndarray,
    op: OperatingPoint,
    driver_port: str,
    gain: float,
    n_settle: int,
    name: str,
    xc0: np.ndarray | None,
) -> tuple[ct.StateSpace, ct.StateSpace, dict[str, str]]:
    """``(Gc, K, sensors)``: the continuous plant, the discrete law (command times ``gain``) and
    the sensor wiring, linearised at ``op``."""
    m = ceps_model(driver_port)
    Gc = plant_linear(p, op, driver_port)
    y = m.named("output", np.array(m.h(op.x_vec(m), op.u_vec(m), m.pvec(p))).ravel())
    sensors = {n: SENSOR_SOURCES[n][0] for n in law.input_names}
    m0 = np.array([float(y[sensors[n]]) for n in law.input_names])
    if op.xc:
        xc0 = op.xc_vec(law)
    else:  # open-loop point: the controller settled on constant sensor values
        loop = operating_points.controller_loop(law, pc, n_settle, xc0)
        xc0 = np.array(settled_controller(loop, ca.DM(m0), ca.DM.zeros(len(m0)))[0]).ravel()
    K = linearize_discrete(law, xc0, m0, pc, name=name)
    if gain != 1.0:
        K = ct.ss(
            K.A, K.B, gain * np.asarray(K.C), gain * np.asarray(K.D), K.dt,
            states=list(K.state_labels), inputs=list(K.input_labels), outputs=list(K.output_labels),
            name=K.name,
        )  # fmt: skip
    return Gc, K, sensors


def assist_loop(
    p: CepsParams,
    law: DiscreteModel,
    pc: np.ndarray,
    op: OperatingPoint,
    driver_port: str,
    gain: float = 1.0,
    n_settle: int = 200,
    f_drift: float = 0.0,
    name: str = "law",
    xc0: np.ndarray | None = None,
) -> AssistLoop:
    """Linearise plant (ZOH at the law's period) and the law at ``op`` and close the loop.

    Args:
        law, pc: the discrete law and its parameter vector.
        gain: multiplies the law's command (a loop-gain multiplier); 1 is the law itself.
        n_settle: samples the law is unrolled over when ``op`` has no controller state.
        f_drift: closed-loop modes slower than this [Hz] are angle drift, not judged.
        xc0: the law's initial state for that unrolling (None: zeros).
    """
    Gc, K, sensors = _linear_parts(p, law, pc, op, driver_port, gain, n_settle, name, xc0)
    closed = sampled_loop(zoh(Gc, law.Ts), K, sensors, name="assist_closed")
    Gm = zoh(drop_conserved(Gc), law.Ts)  # without the conserved (uncontrollable) modes at 0
    opened = sampled_loop(Gm, K, sensors, open_at=TORQUE_CHANNEL, name="assist_open")
    return AssistLoop(closed, opened, loop_analysis(opened, TORQUE_CHANNEL, f_drift))


def loop_margins(
    p: CepsParams,
    law: DiscreteModel,
    pc: np.ndarray,
    op: OperatingPoint,
    driver_port: str = "torque",
    breaks: tuple[str, ...] = BREAK_POINTS,
    n_settle: int = 200,
    f_drift: float = 0.0,
    name: str = "law",
    xc0: np.ndarray | None = None,
) -> dict[str, BreakMargins]:
    """The margins of the assist loop at ``op`` broken at each point of ``breaks`` (module docstring).

    ``op`` is any operating point of the plant with the law in the loop: at rest or presliding
    (:func:`plant.operating_points.at_rest`, :func:`plant.operating_points.presliding`), where
    each LuGre contact is a presliding spring and damper to ground and the law's friction terms
    act at zero speed, or sliding (:func:`plant.operating_points.sliding`), where each contact is
    the slope of its Stribeck curve. Arguments as :func:`assist_loop`. The conserved modes of the
    plant (a bristle at rest minus the slip it integrates) are dropped before the loop is opened
    (:func:`ceps_ctrl.linearize.drop_conserved`).

    Returns:
        break point -> :class:`BreakMargins`.
    """
    Gc, K, sensors = _linear_parts(p, law, pc, op, driver_port, 1.0, n_settle, name, xc0)
    Gm = zoh(drop_conserved(Gc), law.Ts)
    out = {}
    for at in breaks:
        opened = sampled_loop(Gm, K, sensors, open_at=at, name=f"assist_open_{at}")
        la = loop_analysis(opened, at, f_drift)
        alpha, dgm, dpm = _disk_margin(la)
        out[at] = BreakMargins(
            at, la.pm, la.gm_db, la.gm_low_db, la.sm, alpha, dgm, dpm, bool(la.stable), la.rho
        )
    return out


def _disk_margin(la: LoopAnalysis) -> tuple[float, float, float]:
    """``(alpha, gain [dB], phase [deg])`` of :func:`ceps_ctrl.linearize.disk_margin` (the symmetric
    disk margin of :func:`control.disk_margins`); ``(0, 0, 0)`` for an unstable closed loop (a disk
    margin is the size of the perturbations the loop survives, none when it is unstable already)."""
    if not la.stable:
        return 0.0, 0.0, 0.0
    return disk_margin(la.L)
