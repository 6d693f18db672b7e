"""Identification recovers known parameters from synthetic records of the project's own rigs.

Each record is a simulation of a rig of :mod:`plant.rigs` (CVODES) with white noise added
(:mod:`studies.identify.synthetic`); the truth is the parameter set that generated it, the
fit starts from another set. Tolerances: 5 % for the static LuGre values and
the motor, 20 % for sigma0 / sigma1; and the reported interval covers the truth.
"""

from __future__ import annotations

import numpy as np
import pytest

from ceps_ctrl import params as param_sets
from studies.identify import column as column_id
from studies.identify import friction as friction_id
from studies.identify import motor as motor_id
from studies.identify import settings as SET
from studies.identify import synthetic
from studies.standard._rigsim import RigIntegration

SIM = RigIntegration(rtol=1e-8, atol=1e-10)
LUGRE = ("mu_c", "mu_ba", "v_sb", "sigma0", "sigma1", "v_d", "sigma2")


@pytest.fixture(scope="module")
def settings() -> SET.IdentifySettings:
    return SET.load()


def _check(est, truth: float, rel: float) -> None:
    assert est.status == "identified", (est.name, est.reason)
    assert est.value == pytest.approx(truth, rel=rel), est.name
    lo, hi = est.ci
    assert lo <= truth <= hi, f"{est.name}: truth {truth:g} outside the interval {lo:g} .. {hi:g}"


# --- friction: one contact at imposed slip (the motor bearing on the motor rig) -------------------


@pytest.fixture(scope="module")
def bearing_case(default_params):
    """Truth: the worm mesh's LuGre values put on the motor bearing; start: the shipped bearing values."""
    mesh = default_params.worm.mesh.friction
    truth = param_sets.replace(
        default_params, **{f"bearings.motor.friction.{k}": getattr(mesh, k) for k in LUGRE}
    )
    speeds = [5e-4, 1e-3, 2e-3, 4e-3, 7e-3, 12e-3, 25e-3, 0.1, 0.3, 1.0]
    steps = [1e-3, -1e-3, 2e-3, 0.0, -0.5e-3, 3e-3, 0.0, 10e-3, -5e-3, 20e-3]
    recs = synthetic.friction_records(
        truth, speeds, 0.06, 1e-3, steps, 0.015, 5e-5, synthetic.Noise({"F": 0.01}, 1), SIM
    )
    return truth.bearings.motor.friction, default_params.bearings.motor.friction, recs


def test_friction_recovers_lugre_from_plateaus_and_steps(bearing_case, default_params, settings) -> None:
    truth, start, recs = bearing_case
    assert start.mu_c != pytest.approx(truth.mu_c, rel=0.5)  # the fit really starts elsewhere
    v_eps = default_params.numerics.v_eps
    res = friction_id.identify(recs, "bearings.motor.friction", start, v_eps, settings.friction,
                     settings.fit)  # fmt: skip
    assert res.rejected is None
    est = {e.name: e for e in res.estimates()}
    for k in friction_id.STATIC:
        _check(est[k], getattr(truth, k), 0.05)
    for k in ("sigma0", "sigma1"):
        _check(est[k], getattr(truth, k), 0.20)
    # the residual is the added noise (1 % of F = 0.01 N on N = 20 N), not model error
    assert res.presliding.rms == pytest.approx(0.01 / 20.0, rel=0.1)


def test_friction_too_little_excitation_is_reported_unidentifiable(bearing_case, default_params, settings):
    """Plateaus only far above the Stribeck speed (5 mm/s): breakaway and Stribeck speed are not numbers."""
    truth, start, _ = bearing_case
    plant = param_sets.replace(
        default_params, **{f"bearings.motor.friction.{k}": getattr(truth, k) for k in LUGRE}
    )
    fast = [0.05, 0.08, 0.12, 0.2, 0.3, 0.5, 0.8, 1.0]
    recs = synthetic.friction_records(
        plant, fast, 0.05, 1e-3, [0.0, 0.0], 0.01, 1e-3, synthetic.Noise({"F": 0.01}, 2), SIM
    )[:1]
    res = friction_id.identify(
        recs, "c", start, default_params.numerics.v_eps, settings.friction, settings.fit
    )
    est = {e.name: e for e in res.estimates()}
    assert est["mu_c"].status == "identified"
    assert est["mu_c"].value == pytest.approx(truth.mu_c, rel=0.05)
    for k in ("mu_ba", "v_sb"):
        assert est[k].status == "unidentifiable" and est[k].value is None and est[k].se is None
        assert "Stribeck" in est[k].reason


def test_mesh_coefficient_from_torque_and_normal_load(default_params, settings) -> None:
    """The worm mesh on the column drag rig (paper Fig. 6): its slip is not held between samples, so the
    record fit is refused (residual far above the noise) and the static values come from the plateaus."""
    w = default_params.worm
    slips = (1e-3, 2e-3, 4e-3, 7e-3, 12e-3, 25e-3, 0.1, 0.4, 0.8, 1.2, 1.6, 2.0)  # [m/s]
    speeds = [v * np.cos(w.gamma) / w.r_wg for v in slips]  # motor speeds [rad/s]
    # plateaus of 0.12 s: the averaged half starts 8 bristle time constants g/(sigma0 v) after the change
    rec = synthetic.mesh_record(default_params, speeds, 0.12, 1e-3, synthetic.Noise({"F": 0.05}, 2), SIM)
    start = default_params.bearings.worm.friction
    v_eps = default_params.numerics.v_eps
    res = friction_id.identify([rec], "worm.mesh.friction", start, v_eps, settings.friction,
                     settings.fit)  # fmt: skip
    assert np.median(rec["N"]) == pytest.approx(2 * w.mesh.k_c * w.h0, rel=1e-3)  # preload on both flanks
    est = {e.name: e for e in res.estimates()}
    for k in friction_id.STATIC:
        _check(est[k], getattr(w.mesh.friction, k), 0.05)
    assert res.rejected is not None
    assert all(est[k].value is None and est[k].status == "unidentifiable" for k in friction_id.PRESLIDING)


# --- motor: locked shaft ------------------------------------------------------------------------


def test_motor_recovers_R_L_kt(default_params, settings) -> None:
    truth = param_sets.replace(default_params, **{"motor.R_m": 0.08, "motor.L_m": 1.3e-4, "motor.k_t": 0.045})
    noise = synthetic.Noise({"i_m": 0.05, "V": 0.002, "T_shaft": 0.005}, 3)
    rec = synthetic.motor_record(truth, [10.0, -10.0, 20.0, 5.0], 0.006, 2e-5, noise, SIM)
    (w, k), extra, _ = motor_id.identify([rec], default_params, settings.motor, settings.fit)
    _check(w.get("motor.R_m"), 0.08, 0.05)
    _check(w.get("motor.L_m"), 1.3e-4, 0.05)
    _check(k.get("motor.k_t"), 0.045, 0.05)
    assert w.rms == pytest.approx(0.05, rel=0.1)  # the current noise
    assert extra[0].name == "motor.k_bemf" and extra[0].value is None


def test_motor_without_a_transient_leaves_L_unidentifiable(default_params, settings) -> None:
    """A record of the settled current only: R from V/i, but nothing shows the inductance."""
    rec = synthetic.motor_record(
        default_params, [10.0], 0.02, 2e-5, synthetic.Noise({"i_m": 0.05, "T_shaft": 0.005}, 4), SIM
    )
    keep = rec.t > 0.03  # 10 ms after the step: ten winding time constants L/R
    rec.t, rec.data = rec.t[keep], {k: v[keep] for k, v in rec.data.items()}
    (w, k), _, _ = motor_id.identify([rec], default_params, settings.motor, settings.fit)
    assert w.get("motor.L_m").status == "unidentifiable" and w.get("motor.L_m").value is None
    R = w.get("motor.R_m")
    assert R.status == "identified" and R.value == pytest.approx(default_params.motor.R_m, rel=0.05)


# --- column: torsion bar from the column-step rig -----------------------------------------------


def test_column_step_recovers_torsion_bar(default_params, settings) -> None:
    """The bench's input shaft (1e-3 kg m^2) rings on the torsion bar near 60 Hz; the start set's
    k_tb is 11 % below the truth (a cycle off within the record: the frequency start estimate)."""
    truth = param_sets.replace(default_params, **{"torsion_bar.k_tb": 160.0, "torsion_bar.c_tb": 0.08})
    noise = synthetic.Noise({"T_load": 0.02}, 5)
    rec = synthetic.column_step_record(truth, 5.0, 2000.0, 0.0, 1e-3, 0.25, 2e-4, noise, SIM)
    fit, _ = column_id.identify([rec], default_params, settings.column_step, settings.fit)
    _check(fit.get("torsion_bar.k_tb"), 160.0, 0.05)
    _check(fit.get("torsion_bar.c_tb"), 0.08, 0.20)
    assert fit.rms == pytest.approx(0.02, rel=0.15)
