"""The extended Kalman filter (ceps_ctrl.ekf) against a linear Kalman filter and on the plant's model.

* on a linear model (a mass on a spring and damper pushed by a known force and an unknown
  constant force, its position measured) the EKF is a linear Kalman filter: its gain and
  covariance equal a hand recursion of the discrete filter of the same discretisation (the
  Rosenbrock-Euler step is ``Phi = (I - Ts A)^-1`` on a linear model) to 1e-9, and converge to
  the steady-state filter of :func:`control.dlqe`;
* on the plant's estimation model (the EKF law's configuration: stiff LuGre bristle states,
  the rack force as a random walk) the covariance stays symmetric positive definite;
* the clip of a bounded state moves the estimate onto its bound and leaves the covariance
  as the unclipped filter computes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import control as ct
import numpy as np

from ceps_ctrl.ekf import ExtendedKalman
from ceps_ctrl.model import Model, Signal
from ceps_ctrl.params import param

TS = 1e-3  # sample period [s]
MASS, SPRING, DAMPER = 2.0, 400.0, 8.0  # [kg], [N/m], [N s/m]
R_POS = 1e-6  # position noise variance [m^2]
Q = np.array([1e-8, 1e-2, 1e-1])  # intensities of pos [m^2/s], vel [m^2/s^3], d [N^2/s]


@dataclass(frozen=True)
class MassParams:
    m: float = param("kg", "mass", gt=0)
    k: float = param("N/m", "spring stiffness", ge=0)
    c: float = param("N*s/m", "damping", ge=0)


def _mass_model() -> Model:
    """``pos' = vel``, ``vel' = (F + d - k pos - c vel) / m``; outputs ``pos``, ``vel``."""

    def eqs(x, u, p):
        acc = (u.F + u.d - p.k * x.pos - p.c * x.vel) / p.m
        return {"pos": x.vel, "vel": acc}, {"pos_out": x.pos, "vel_out": x.vel}

    return Model(
        "mass_spring",
        [Signal("pos", "m", "position"), Signal("vel", "m/s", "velocity")],
        [Signal("F", "N", "known force"), Signal("d", "N", "unknown force")],
        [Signal("pos_out", "m", "position"), Signal("vel_out", "m/s", "velocity")],
        MassParams,
        eqs,
    )


MODEL = _mass_model()
PV = MODEL.pvec(MassParams(m=MASS, k=SPRING, c=DAMPER))


def _linear_matrices() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B_F, H)`` of the augmented state ``[pos, vel, d]`` (``d' = 0``), written by hand."""
    A = np.array([[0.0, 1.0, 0.0], [-SPRING / MASS, -DAMPER / MASS, 1.0 / MASS], [0.0, 0.0, 0.0]])
    return A, np.array([0.0, 1.0 / MASS, 0.0]), np.array([[1.0, 0.0, 0.0]])


def _pack(P: np.ndarray) -> np.ndarray:
    return P[np.triu_indices(P.shape[0])]


def _unpack(Pu: np.ndarray, n: int) -> np.ndarray:
    P = np.zeros((n, n))
    P[np.triu_indices(n)] = Pu
    return P + np.triu(P, 1).T


def _gain_function(ek: ExtendedKalman, n_known: int) -> ca.Function:
    """``(xa, Pu, u, y, p, r) -> dxa_c/dy``: the gain the correction applies (exact Jacobian)."""
    xa, Pu = ca.SX.sym("xa", ek.n), ca.SX.sym("Pu", ek.n * (ek.n + 1) // 2)
    u, y = ca.SX.sym("u", n_known), ca.SX.sym("y", len(ek.measured))
    p, r = ca.SX.sym("p", PV.size), ca.SX.sym("r", len(ek.measured))
    xc, _ = ek.correct(xa, Pu, u, y, p, r)
    return ca.Function("gain", [xa, Pu, u, y, p, r], [ca.jacobian(xc, y)])


def _relerr(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_on_a_linear_model_the_ekf_is_the_linear_kalman_filter():
    """Gain, corrected and predicted covariance and estimate at each of 300 samples equal the
    hand recursion of the discrete Kalman filter to 1e-9 relative::

        K = P H' (H P H' + R)^-1,  x = x + K (y - H x),  P = (I - K H) P
        x = Phi x + Ts Phi B_F F,  P = Phi P Phi' + Ts diag(q),   Phi = (I - Ts A)^-1

    (the filter the module docstring describes, written on the matrices of the model by hand;
    the Joseph form the EKF uses equals ``(I - K H) P`` for the optimal gain)."""
    ek = ExtendedKalman(MODEL, ["pos_out"], ["d"], TS)
    gain = _gain_function(ek, 1)
    A, B, H = _linear_matrices()
    Phi = np.linalg.inv(np.eye(3) - TS * A)
    rng = np.random.default_rng(3)
    x_h, P_h = np.zeros(3), np.diag([1e-4, 1e-2, 1.0])
    xa, Pu = x_h.copy(), _pack(P_h)
    worst = 0.0
    for _ in range(300):
        F, y = rng.normal(0.0, 5.0), rng.normal(0.0, 1e-2)
        K_ekf = np.array(gain(xa, Pu, [F], [y], PV, [R_POS])).ravel()
        xa, Pu = (np.array(v).ravel() for v in ek.correct(xa, Pu, [F], [y], PV, [R_POS]))
        S = float((H @ P_h @ H.T)[0, 0]) + R_POS
        K = (P_h @ H.T).ravel() / S
        x_h = x_h + K * (y - float((H @ x_h)[0]))
        P_h = (np.eye(3) - np.outer(K, H)) @ P_h
        worst = max(worst, _relerr(K_ekf, K), _relerr(_unpack(Pu, 3), P_h), _relerr(xa, x_h))
        xa, Pu = (np.array(v).ravel() for v in ek.predict(xa, Pu, [F], PV, Q))
        x_h = Phi @ x_h + TS * Phi @ B * F
        P_h = Phi @ P_h @ Phi.T + TS * np.diag(Q)
        worst = max(worst, _relerr(_unpack(Pu, 3), P_h), _relerr(xa, x_h))
    assert worst <= 1e-9


def test_the_gain_converges_to_the_steady_state_filter_of_dlqe():
    """After 20000 samples (the slowest error mode decays by far more than 1e-9) the predicted
    covariance equals the stabilising solution of the filter Riccati equation and the gain the
    steady-state filter gain, both from :func:`control.dlqe` on ``(Phi, I, H, Ts diag(q), R)``,
    to 1e-9 relative (dlqe's gain ``L = Phi P H' S^-1`` is the predictor's: the correction's is
    ``Phi^-1 L``)."""
    ek = ExtendedKalman(MODEL, ["pos_out"], ["d"], TS)
    gain = _gain_function(ek, 1)
    A, _, H = _linear_matrices()
    Phi = np.linalg.inv(np.eye(3) - TS * A)
    L, P_inf, _ = ct.dlqe(Phi, np.eye(3), H, TS * np.diag(Q), [[R_POS]])
    xs, Ps = ca.SX.sym("xa", 3), ca.SX.sym("Pu", 6)
    xc, Pc = ek.correct(xs, Ps, 0.0, 0.0, PV, R_POS)
    sample = ca.Function("sample", [ca.vertcat(xs, Ps)], [ca.vertcat(*ek.predict(xc, Pc, 0.0, PV, Q))])
    end = np.array(sample.fold(20000)(np.concatenate([np.zeros(3), _pack(np.diag([1e-4, 1e-2, 1.0]))])))
    xa, Pu = end[:3].ravel(), end[3:].ravel()
    assert _relerr(_unpack(Pu, 3), np.asarray(P_inf)) <= 1e-9
    K = np.array(gain(xa, Pu, [0.0], [0.0], PV, [R_POS])).ravel()
    assert _relerr(K, np.linalg.solve(Phi, np.asarray(L)).ravel()) <= 1e-9


def test_covariance_stays_symmetric_positive_definite_on_the_plant_model():
    """The EKF law's filter (plant estimation model, seven stiff LuGre bristle states, the rack
    force a random walk, the law's noise from the design) over 1 s of a 1 Hz steering with noisy
    motor-angle and current samples: at every sample the covariance (stored as its upper
    triangle, so symmetric by construction) is positive definite after the correction (Cholesky
    succeeds) and after the prediction (its correlation matrix, scale-free, has a Cholesky factor,
    a smallest eigenvalue above 0 and no correlation beyond 1)."""
    from controllers import estimator, registry, standard_map
    from plant.ceps import load_params

    p = load_params()
    mp = standard_map.load_params()
    Ts = 1.0 / mp.sample_rate
    ek = estimator.ekf(Ts)
    r, q = estimator.noise_vectors(ek, estimator.design_noise(p, mp, registry.load_tuning("ekf").estimator))
    pv = ek.model.pvec(p)
    P0 = np.diag([1e-2 if n in ("theta_ww", "omega_ww") else (1e6 if n == "F_ld" else 1e-12)
                  for n in ek.state_names])  # fmt: skip
    P0[ek.index("i_m"), ek.index("i_m")] = 1.0
    xa, Pu = np.zeros(ek.n), _pack(P0)
    rng = np.random.default_rng(7)
    n_w = p.worm.n_w
    known = {"T_tb": 0.0, "i_tgt": 0.0, "v_veh": 0.0}
    for k in range(int(1.0 / Ts)):
        t = k * Ts
        theta_ww = 0.3 * np.sin(2 * np.pi * t)
        i_tgt = 10.0 * np.cos(2 * np.pi * t)
        known.update(T_tb=3.0 * np.sin(2 * np.pi * t), i_tgt=i_tgt)
        u = [known[n] for n in ek.known]
        y = [n_w * theta_ww + rng.normal(0.0, 1e-3), i_tgt + rng.normal(0.0, 0.1)]
        xa, Pu = (np.array(v).ravel() for v in ek.correct(xa, Pu, u, y, pv, r))
        np.linalg.cholesky(_unpack(Pu, ek.n))
        xa, Pu = (np.array(v).ravel() for v in ek.predict(xa, Pu, u, pv, q))
        P = _unpack(Pu, ek.n)
        d = np.sqrt(np.diag(P))
        corr = P / np.outer(d, d)  # scale-free: the variances span 1e-18 m^2 to 1e5 N^2
        np.linalg.cholesky(corr)
        assert np.min(np.linalg.eigvalsh(corr)) > 0.0 and np.max(np.abs(corr)) <= 1.0 + 1e-12
    assert np.all(np.isfinite(xa))


def test_clip_moves_the_estimate_onto_its_bound_and_leaves_the_covariance():
    """A position bound of +-1 mm and a measurement of 0.1 m (the linear correction would put the
    position at about 0.1 m): the clipped filter's position is exactly the bound, its velocity and
    force estimates and its covariance equal the unclipped filter's (the clip is a projection of
    the estimate alone: the covariance keeps the linear correction's value, it does not learn that
    the state sits on its bound). Inside the bound the two filters agree exactly."""
    bound = 1e-3
    free = ExtendedKalman(MODEL, ["pos_out"], ["d"], TS)
    clipped = ExtendedKalman(MODEL, ["pos_out"], ["d"], TS, bounds=lambda p: {"pos": (-bound, bound)})
    Pu = _pack(np.diag([1e-2, 1e-2, 1.0]))
    x0 = np.zeros(3)
    for y, outside in ((0.1, True), (1e-4, False)):
        xf, Pf = (np.array(v).ravel() for v in free.correct(x0, Pu, [0.0], [y], PV, [R_POS]))
        xc, Pc = (np.array(v).ravel() for v in clipped.correct(x0, Pu, [0.0], [y], PV, [R_POS]))
        assert (xf[0] > bound) == outside
        assert xc[0] == (bound if outside else xf[0])
        np.testing.assert_array_equal(xc[1:], xf[1:])
        np.testing.assert_array_equal(Pc, Pf)
