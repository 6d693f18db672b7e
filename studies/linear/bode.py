"""``bode-direct``: Bode of the linearised plant's direct input (driver torque, torque port).

Steering-wheel angle and rack travel per driver torque, ``theta_sw / T_sw`` [rad/(N m)]
and ``x_r / T_sw`` [m/(N m)] (the driver torque input ``T_drv`` is ``T_sw``), with the
rack on the spring ``rack_load`` [N/m] (a free rack is only a mass line; the spring is
the test's load, as in the Lissajous test), in the scenario's friction regime
(:func:`studies.linear._rack_load.loaded_point`; in sliding the wheel turns steadily
through the centre). Two loops:

* ``closed``: the standard map in the loop, plant ZOH-discretised at the ECU rate with
  the discrete law (as the simulator runs it);
* ``open``: assist off, the continuous plant (the current loop holds ``i_m = 0``).

Frequencies are log-spaced, ``f_points`` from ``f_min`` to ``f_max`` [Hz], dense
enough to resolve the wheel-on-torsion-bar antiresonance (5-10 Hz); phases are
unwrapped along the grid. A linearisation with an unstable eigenvalue (closed:
``|z| > 1`` by :func:`ceps_ctrl.linearize.loop_analysis`; open: ``Re(lambda) > 0``
beyond the conserved modes) has no frequency response: it is reported unstable and
not drawn as a curve; its metrics are NaN.

Hand values (quasi-static, every torque reaching the rack): ``x_r / T_sw = 1 / (k_ld G)``
open and ``(1 + K_a) / (k_ld G)`` closed, with ``G`` the rack travel per pinion radian
and ``K_a`` the map's slope at the operating torque; reported at ``f_min``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np

from ceps_ctrl.linearize import drop_conserved
from ceps_ctrl.params import int_param, param
from ceps_ctrl.units import format_si
from studies.linear._rack_load import loaded_point
from studies.linear.common import (
    OperatingPointSpec,
    assist_loop,
    attach_figure,
    plant_linear,
    regime_text,
    response,
)
from studies.study import Metric, Study, StudyContext, StudyResult

# output -> (physical name, SI unit per N m, plot scale, plot unit)
OUTPUTS = {
    "theta_sw": ("steering-wheel angle", "rad/(N*m)", 180.0 / np.pi, "deg/(N m)"),
    "x_r": ("rack travel", "m/(N*m)", 1e3, "mm/(N m)"),
}
LOOPS = {"closed": "assist law in the loop (ZOH, ECU rate)", "open": "assist off"}


@dataclass(frozen=True)
class BodeScenario:
    f_min: float = param("Hz", "lowest analysis frequency", gt=0)
    f_max: float = param("Hz", "highest analysis frequency", gt=0)
    f_points: int = int_param("log-spaced analysis frequencies", ge=2)
    rack_load: float = param("N/m", "rack spring load", ge=0)
    op: OperatingPointSpec

    def validate(self) -> list[str]:
        if self.f_max <= self.f_min:
            return [f"f_max: {self.f_max:g} Hz must be above f_min ({self.f_min:g} Hz)"]
        return []


def frequencies(sc: Any) -> np.ndarray:
    """The log-spaced analysis grid [Hz] of a scenario with ``f_min``, ``f_max``, ``f_points``."""
    return np.geomspace(sc.f_min, sc.f_max, sc.f_points)


def least_stable(G: ct.StateSpace) -> complex:
    """The eigenvalue [1/s] with the largest real part of ``G`` (discrete: ``ln(z) / dt``), conserved
    modes left out (continuous models: :func:`ceps_ctrl.linearize.drop_conserved`)."""
    if G.isdtime():
        z = np.linalg.eigvals(np.asarray(G.A)).astype(complex)
        lam = np.log(z[np.abs(z) > 0]) / G.dt
    else:
        lam = np.linalg.eigvals(np.asarray(drop_conserved(G).A)).astype(complex)
    return complex(lam[np.argmax(lam.real)]) if lam.size else complex(-np.inf)


def first_dip(f: np.ndarray, mag: np.ndarray) -> float:
    """Frequency [Hz] of the first local minimum of ``mag`` on the grid ``f`` (NaN: none, or not finite)."""
    if not np.all(np.isfinite(mag)):
        return float("nan")
    dips = [k for k in range(1, len(f) - 1) if mag[k] < mag[k - 1] and mag[k] < mag[k + 1]]
    return float(f[dips[0]]) if dips else float("nan")


def describe_mode(lam: complex) -> str:
    """``"f Hz, zeta z"`` of an eigenvalue [1/s]."""
    return f"{abs(lam.imag) / (2 * np.pi):.3g} Hz, zeta {-lam.real / abs(lam):.2g}"


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc: BodeScenario = ctx.scenario
    f = frequencies(sc)
    pt = loaded_point(ctx.plant, sc.op, sc.rack_load, ctx.law)
    pp, op = pt.plant, pt.op
    al = assist_loop(pp, ctx.law, op, sc.op.driver_port, n_settle=sc.op.n_settle)
    G = plant_linear(pp, op, sc.op.driver_port)
    lam_open = least_stable(G)
    lam_closed = least_stable(al.closed)
    loops = {"closed": (al.closed, bool(al.loop.stable)), "open": (G, lam_open.real < 0.0)}
    res = StudyResult()
    res.metrics["closed_stable"] = Metric(float(al.loop.stable), "1", "1 = closed loop stable (all |z| < 1)")
    res.metrics["closed_rho"] = Metric(float(al.loop.rho), "1", "largest closed-loop |z|")
    res.metrics["open_stable"] = Metric(float(lam_open.real < 0.0), "1", "1 = assist-off plant stable")
    res.metrics["open_max_real"] = Metric(lam_open.real, "1/s", "largest Re(lambda) of the assist-off plant")
    least = {"closed": lam_closed, "open": lam_open}
    res.metrics["spring_force_at_point"] = Metric(
        pt.spring_force, "N", "rack-spring force k x_r at the point (rest: static load; sliding: residual)"
    )
    fig, ax = plt.subplots(2, len(OUTPUTS), figsize=(11, 6.5), sharex=True)
    cols, units = {"f": f}, {"f": "Hz"}
    for j, (out, (name, unit, scale, plot_unit)) in enumerate(OUTPUTS.items()):
        for i, (label, (sys, ok)) in enumerate(loops.items()):
            key = f"{out}_T_drv_{label}"
            H = response(sys, out, "T_drv", f) if ok else np.full(f.shape, np.nan + 0j)
            mag, phase = np.abs(H), np.degrees(np.unwrap(np.angle(H)))
            cols[f"{key}_mag"], cols[f"{key}_phase"] = mag, phase
            units[f"{key}_mag"], units[f"{key}_phase"] = unit, "deg"
            if ok:
                ax[0, j].loglog(f, mag * scale, color=f"C{i}", label=LOOPS[label])
                ax[1, j].semilogx(f, phase, color=f"C{i}", label=LOOPS[label])
                i_pk = int(np.argmax(mag))
                peak_f, peak_mag, low = float(f[i_pk]), float(mag[i_pk]), float(mag[0])
            else:
                why = f"{LOOPS[label]}: UNSTABLE ({describe_mode(least[label])}), not drawn"
                ax[0, j].plot([], [], color=f"C{i}", ls=":", label=why)
                ax[0, j].text(0.5, 0.08 + 0.08 * i, f"{LOOPS[label]}: linearisation UNSTABLE, no frequency "
                              "response", transform=ax[0, j].transAxes, ha="center", color="C3", fontsize=8)
                peak_f = peak_mag = low = float("nan")
            res.metrics[f"{key}_low_f_mag"] = Metric(low, unit, f"{name}/driver torque, {f[0]:g} Hz, {label}")
            res.metrics[f"{key}_peak_f"] = Metric(peak_f, "Hz", f"frequency of the largest |H|, {label}")
            res.metrics[f"{key}_peak_mag"] = Metric(peak_mag, unit, f"largest |H|, {label}")
        ax[0, j].set_ylabel(f"|{name} / driver torque| [{plot_unit}]")
        ax[1, j].set_ylabel("phase (unwrapped) [deg]")
        ax[1, j].set_xlabel("frequency [Hz]")
        ax[0, j].set_title(f"{name} / driver torque", fontsize=9)
        for a in ax[:, j]:
            a.grid(True, which="both", alpha=0.3)
        ax[0, j].legend(fontsize=7)
    for label in loops:
        res.metrics[f"theta_sw_T_drv_{label}_antiresonance_f"] = Metric(
            first_dip(f, cols[f"theta_sw_T_drv_{label}_mag"]), "Hz",
            f"first antiresonance (local minimum of |theta_sw / T_sw|), {label}; NaN: none or unstable",
        )
    G_r = float(pp.rack_pinion.G)
    if sc.rack_load > 0:
        res.metrics["x_r_T_drv_open_static_hand"] = Metric(
            1.0 / (sc.rack_load * G_r), "m/(N*m)", "quasi-static hand value 1 / (k_ld G), assist off"
        )
    regime = regime_text(sc.op)
    fig.suptitle(
        "Linearised direct input (the conditions of paper Fig. 12): driver torque to steering-wheel angle "
        "and rack travel\n"
        f"assist law '{ctx.law.name}'; rack spring {format_si(sc.rack_load, 'N/m')} (the paper Fig. 12 "
        f"load); {regime}; "
        f"driver torque {sc.op.T_drv:g} N m, "
        f"v = {sc.op.v_veh * 3.6:g} km/h",
        fontsize=10,
    )
    attach_figure(res, "bode", fig, cols, units, op)
    res.notes.append(f"closed: ZOH plant at the ECU rate with the discrete assist law '{ctx.law.name}'; "
                     "open: assist off")
    for label, (_, ok) in loops.items():
        if not ok:
            why = ""
            if label == "open" and sc.op.regime == "sliding":
                why = ("; in steady sliding Coulomb friction adds no damping: the unassisted column on the "
                       "spring is damped only by the shafts' and meshes' dampers, and the load-dependent "
                       "friction can outweigh them")
            res.notes.append(f"{label}: the linearisation is UNSTABLE (least stable mode "
                             f"{describe_mode(least[label])}); no frequency response is drawn{why}")
    return res


# headline metrics of the index page (keys or fnmatch patterns, studies.index)
HEADLINE = ("closed_stable", "open_stable", "x_r_T_drv_closed_low_f_mag", "theta_sw_T_drv_closed_peak_f",
            "theta_sw_T_drv_closed_peak_mag", "theta_sw_T_drv_open_antiresonance_f")

def metric_names(sc: BodeScenario) -> list[str]:
    """The metrics :func:`run` returns under ``sc`` (the hand value with a rack spring only)."""
    out = ["closed_stable", "closed_rho", "open_stable", "open_max_real", "spring_force_at_point"]
    per = ("low_f_mag", "peak_f", "peak_mag")
    out += [f"{o}_T_drv_{loop}_{k}" for o in OUTPUTS for loop in LOOPS for k in per]
    out += [f"theta_sw_T_drv_{loop}_antiresonance_f" for loop in LOOPS]
    return out + (["x_r_T_drv_open_static_hand"] if sc.rack_load > 0 else [])


STUDY = Study(
    "bode-direct",
    "Bode of the direct input (driver torque to wheel angle and rack travel, rack on a spring)",
    BodeScenario,
    "bode-direct.toml",
    run,
    metric_names=metric_names,
)
