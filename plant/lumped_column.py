"""The column path's friction lumped into one element at the column: what the laws compensate.

Everything below the torsion bar (motor bearing, worm mesh and bearings, rack mesh, pinion
bearing, rack guide) is seen from the column as one friction torque ``T_f`` [N m] against the
column speed ``w`` [rad/s] and the assist torque ``T_a`` [N m] the motor transmits through the
worm (motor torque at the column, ``n_w k_t i``). This module holds that element once, for
every law, design procedure and study.

**Static curve** (:class:`ColumnFriction`)::

    T_f(w, T_a) = s (g(w) + L(T_a, w, s)) + b w                       [N m],  s = sign(w)
    g(w)        = T_c + (T_s - T_c) exp(-(w / w_s)^2)                 Stribeck curve (lugre.stribeck)

``g`` is the column's friction with nothing transmitted but its own friction (fitted on the
design model, :func:`fit`); ``L`` is what the worm mesh loses beyond it when it transmits
``T_a``, the lossy gear below.

**The worm as a lossy gear** (:class:`LossyGear`, :func:`gear_loss`; the LossyGear of the
Modelica Standard Library, Pelchen, Schweiger and Otter, "Modeling and simulating the efficiency
of gearboxes and of planetary gearboxes", 2nd International Modelica Conference, 2002). With one
flank carrying the load, a worm mesh of lead angle ``gamma``, normal pressure angle ``beta`` and
friction coefficient ``mu`` transmits with the efficiencies (:func:`worm_efficiencies`)::

    eta_f = (cos beta - mu tan gamma) / (cos beta + mu cot gamma)     worm drives the wheel
    eta_b = (cos beta - mu cot gamma) / (cos beta + mu tan gamma)     wheel drives the worm

so against the motor-side torque ``T_a`` the column loses ``c_f |T_a|`` while the motor drives
(power flows motor -> column, ``T_a w > 0``) and ``c_b |T_a|`` while the column back-drives the
motor (``T_a w < 0``), ``c_f = 1 - eta_f``, ``c_b = 1 / eta_b - 1``. At rest both flanks carry the
preload's normal force ``N_pre = 2 k_c h0``, whose loss ``mu K N_pre`` is part of ``g``; ``K =
n_w r_wg / cos(gamma)`` [m/rad] is the mesh's slip per column speed (and the lever of its friction
at the column). The rigid mesh's loss is exactly ``K mu max(N_pre, N_flank)``, which is
``max(mu K N_pre, c |T_a|)`` (the lift-off torque ``mu K N_pre / c`` is where one flank takes the
whole load), so the load part beyond ``g`` is::

    mu(w) = mu_c + (mu_ba - mu_c) exp(-(K w / v_sb)^2)                the mesh's Stribeck curve at its slip
    d     = s tanh(T_a / eps)                                         smoothed sign of the power T_a w
    c     = (1 + d) / 2 c_f(mu) + (1 - d) / 2 c_b(mu)
    L     = clip(c |T_a| - mu K N_pre)                                [N m]

``clip`` is the smooth ``max(., 0)`` and ``|T_a|`` the smooth ``sqrt(T_a^2 + eps^2)``, both of the
width ``eps`` [N m] (:func:`ceps_ctrl.smooth.pos_s`), and ``s`` the direction the friction opposes,
in [-1, 1]: ``sign(w)`` or a smoothed sign of it in the static curve, the bristle's deflection in
the dynamic element. Every constant comes from the parameter set's worm (:func:`lossy_gear`), none
is fitted. The bearings the mesh force loads add ``n_w r_b mu_b`` per newton against the mesh's
``K mu`` (about 2 % on the default set) and are left out.

**Dynamic element**: the same curve as a LuGre element in torque form (:mod:`ceps_ctrl.lugre` with
``mu_c, mu_ba, v_sb`` replaced by ``T_c, T_s, w_s`` and ``N = 1``) with a presliding spring
``sigma0`` [N m/rad], damper ``sigma1(w) = sigma1 exp(-(w/w_d)^2)`` and bristle state ``z``
[rad] (:class:`Presliding`)::

    z'  = w - sigma0 |w| z / g(w)
    zeta = sigma0 z / g(w)                                            in [-1, 1]
    T_f = sigma0 z + sigma1(w) z' + b w + L(T_a, w, zeta) zeta

The load part rides on the bristle deflection ``zeta``, so in steady sliding (``zeta = sign(w)``)
``T_f`` is exactly the static curve. **Stuck mode**: at rest ``z' = 0`` and the element holds
``T_f = sigma0 z (1 + L / g)`` for any torque within its breakaway bounds; the bristle's deflection
is the direction the column would slip, so it also picks the power flow: a column held against the
motor's torque breaks away at ``g + L_b`` (``c_b``), one pushed along it at ``g + L_f`` (``c_f``), as
the LossyGear's stuck mode holds any torque between its backward- and forward-driving limits. A
law that runs at the ECU rate takes ``z`` exactly over a sample with ``w`` held
(:func:`bristle_step`, :func:`ceps_ctrl.lugre.relax_exact`) and ``z'`` as the sampled difference.

**Measured on the design model** (:func:`sliding_friction`, :func:`fit`, :func:`presliding`): the
two-inertia design model (:func:`plant.ceps.design_model`, the plant's own components with the
stiff couplings rigid) slides steadily with the wheel driven by the rig and the motor carrying the
column's own friction (no rack load, the driver's torque near zero): the friction the column path
opposes, ``T_f = T_sw + T_a``, with the worm mesh on its preload, as the unassisted column's is. The
Stribeck curve is fitted to it (:func:`ceps_ctrl.lugre.fit_steady_state`). (Unassisted, the rigid
design model would book the column's friction as torque the worm transmits, because its mesh
force is taken at the frictionless acceleration (:mod:`ceps_ctrl.mechanics`): with the worm's
friction raised by a quarter that doubles its breakaway, against the full plant's.) The presliding
spring is the contacts' own, ``sigma0 = sum_c sigma0_c N_c (dv_c/dw)^2`` at rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl import lugre, ops
from ceps_ctrl.errors import CepsError
from ceps_ctrl.params import param
from ceps_ctrl.smooth import pos_s
from plant.components.mesh import efficiency_closed_form, worm_geometry


@dataclass(frozen=True)
class LossyGear:
    """The worm mesh as a lossy gear between the motor and the column (module docstring)."""

    gamma: float = param("rad", "lead angle of the worm", gt=0, lt=math.pi / 2, typical=(0.05, 0.6))
    beta: float = param("rad", "normal pressure angle of the mesh", gt=0, lt=math.pi / 2, typical=(0.1, 0.6))
    mu_c: float = param("1", "Coulomb friction coefficient of the mesh", ge=0, typical=(0.0, 0.3))
    mu_ba: float = param("1", "breakaway friction coefficient of the mesh", ge=0, typical=(0.0, 0.4))
    v_sb: float = param("m/s", "Stribeck slip speed of the mesh", gt=0, typical=(1e-4, 0.05))
    lever: float = param(
        "m/rad", "mesh slip per column speed, n_w r_wg / cos(gamma)", gt=0, typical=(0.01, 1.0)
    )
    N_pre: float = param("N", "normal force of both flanks' preload, 2 k_c h0", ge=0, typical=(0.0, 1e3))

    def validate(self) -> list[str]:
        out = []
        if self.mu_ba < self.mu_c:
            out.append(f"mu_ba: {self.mu_ba:g} must be >= mu_c ({self.mu_c:g})")
        lock = math.cos(self.beta) * math.tan(self.gamma)
        if self.mu_ba >= lock:
            out.append(
                f"mu_ba: {self.mu_ba:g} locks the back-drive (eta_b = 0 at mu = cos(beta) tan(gamma) = "
                f"{lock:.4g}); the lossy gear needs a back-drivable worm"
            )
        return out


@dataclass(frozen=True)
class ColumnFriction:
    """Lumped friction of the column path at the column (module docstring)."""

    T_c: float = param("N*m", "Coulomb friction", gt=0, typical=(0.1, 10.0))
    T_s: float = param("N*m", "breakaway friction", gt=0, typical=(0.1, 15.0))
    omega_s: float = param("rad/s", "Stribeck speed", gt=0, typical=(1e-4, 1.0))
    b: float = param("N*m*s/rad", "viscous friction", ge=0, typical=(0.0, 1.0))
    gear: LossyGear

    def validate(self) -> list[str]:
        return [] if self.T_s >= self.T_c else [f"T_s: {self.T_s:g} must be >= T_c ({self.T_c:g})"]


@dataclass(frozen=True)
class Presliding:
    """The lumped element's presliding spring and damper at the column."""

    sigma0: float = param("N*m/rad", "presliding stiffness", gt=0, typical=(1e2, 1e7))
    sigma1: float = param("N*m*s/rad", "presliding damping at rest", ge=0, typical=(0.0, 1e4))
    omega_d: float = param("rad/s", "decay speed of the presliding damping", gt=0, typical=(1e-5, 1.0))


def element(f: ColumnFriction, pre: Presliding) -> lugre.LuGre:
    """The lumped element as :class:`ceps_ctrl.lugre.LuGre` in torque form (units of the fields)."""
    return lugre.LuGre(
        mu_c=f.T_c, mu_ba=f.T_s, v_sb=f.omega_s, sigma0=pre.sigma0, sigma1=pre.sigma1, v_d=pre.omega_d,
        sigma2=f.b,
    )  # fmt: skip


def stribeck(w: Any, f: ColumnFriction) -> Any:
    """``g(w) = T_c + (T_s - T_c) exp(-(w/w_s)^2)`` [N m] at the column speed ``w`` [rad/s]."""
    return lugre.stribeck(w, f.T_c, f.T_s, f.omega_s)


# ---------------------------------------------------------------------------------- the lossy gear
def worm_efficiencies(mu: Any, gamma: Any, beta: Any) -> tuple[Any, Any]:
    """``(eta_f, eta_b)`` [1] of a worm mesh with one flank loaded at the friction coefficient ``mu``
    [1], lead angle ``gamma`` and normal pressure angle ``beta`` [rad]::

        eta_f = (cos beta - mu tan gamma) / (cos beta + mu cot gamma)     worm drives the wheel
        eta_b = (cos beta - mu cot gamma) / (cos beta + mu tan gamma)     wheel drives the worm

    the mesh's closed form (:func:`plant.components.mesh.efficiency_closed_form`) with the worm's
    geometry (:func:`plant.components.mesh.worm_geometry`). Floats and CasADi symbols alike.
    """
    return efficiency_closed_form(worm_geometry(gamma), beta, mu)


def loss_coefficients(mu: Any, gear: LossyGear) -> tuple[Any, Any]:
    """``(c_f, c_b) = (1 - eta_f, 1 / eta_b - 1)`` [1]: the column's loss per N m the worm transmits,
    motor driving and column back-driving (:func:`worm_efficiencies`)."""
    eta_f, eta_b = worm_efficiencies(mu, gear.gamma, gear.beta)
    return 1.0 - eta_f, 1.0 / eta_b - 1.0


def mesh_coefficient(w: Any, gear: LossyGear) -> Any:
    """``mu(w) = mu_c + (mu_ba - mu_c) exp(-(K w / v_sb)^2)`` [1]: the mesh's Stribeck curve at its
    slip ``K w`` for the column speed ``w`` [rad/s]."""
    return lugre.stribeck(gear.lever * w, gear.mu_c, gear.mu_ba, gear.v_sb)


def power_flow(T_a: Any, s: Any, eps: Any) -> Any:
    """``d = s tanh(T_a / eps)`` [1]: the smoothed sign of the power ``T_a w`` the worm carries, +1 motor
    -> column, -1 column -> motor, as the product of the column's slip direction ``s`` [1] (a
    smoothed ``sign(w)``, or the bristle's deflection, each smooth on its own speed scale) and the
    torque's sign smoothed over ``eps`` [N m] (None: the exact ``s sign(T_a)``)."""
    return s * (ops.sign(T_a) if eps is None else ops.tanh(T_a / eps))


def gear_loss(T_a: Any, w: Any, s: Any, gear: LossyGear, eps: Any) -> Any:
    """``L = clip(c |T_a| - mu K N_pre)`` [N m] with ``c`` the loss coefficient of the power flow's
    direction (module docstring); ``T_a`` [N m] the assist torque transmitted, ``w`` [rad/s] the
    column speed, ``s`` [1] the slip direction, ``eps`` [N m] the smoothing width (None: exact
    ``|T_a|``, clip and sign)."""
    mu = mesh_coefficient(w, gear)
    c_f, c_b = loss_coefficients(mu, gear)
    d = power_flow(T_a, s, eps)
    c = 0.5 * (1.0 + d) * c_f + 0.5 * (1.0 - d) * c_b
    if eps is None:
        return ops.fmax(c * ops.fabs(T_a) - mu * gear.lever * gear.N_pre, 0.0)
    return pos_s(c * ops.sqrt(T_a * T_a + eps * eps) - mu * gear.lever * gear.N_pre, eps)


def transmitted_torque(T_rest: Any, s: Any, w: Any, share: Any, gear: LossyGear, eps: Any) -> Any:
    """The torque ``T_a`` [N m] the worm transmits when the motor applies ``T_rest`` [N m] plus the share
    ``share`` [1] of the load part on the slip direction ``s`` [1], ``T_a = T_rest + share s L(T_a, w,
    s)``: a friction compensation's own torque passes the worm and is lost in it too. On the loaded
    branch ``L = c |T_a| - mu K N_pre``, so::

        T_a = (T_rest - share s mu K N_pre) / (1 - share c d),   d = s tanh(T_rest / eps)

    (``1 - share c d >= 1 - share c_f > 0``); below the lift-off torque this ``T_a`` lies below it too,
    so ``L(T_a) = 0`` there as well (the affine branch keeps the side of the hinge). ``w`` [rad/s]
    the column speed, ``eps`` [N m] the smoothing width of the power flow's sign."""
    mu = mesh_coefficient(w, gear)
    c_f, c_b = loss_coefficients(mu, gear)
    d = power_flow(T_rest, s, eps)
    c = 0.5 * (1.0 + d) * c_f + 0.5 * (1.0 - d) * c_b
    return (T_rest - share * s * mu * gear.lever * gear.N_pre) / (1.0 - share * c * d)


def lossy_gear(p: Any) -> LossyGear:
    """The parameter set's worm mesh as a lossy gear at the column: its lead and pressure angles, its
    friction's Stribeck curve, ``K = n_w r_wg / cos(gamma)`` [m/rad], ``N_pre = 2 k_c h0`` [N]."""
    w = p.worm
    f = w.mesh.friction
    return LossyGear(
        gamma=w.gamma, beta=w.mesh.beta, mu_c=f.mu_c, mu_ba=f.mu_ba, v_sb=f.v_sb,
        lever=w.n_w * w.r_wg / math.cos(w.gamma), N_pre=2.0 * w.mesh.k_c * w.h0,
    )  # fmt: skip


GEAR_FIELDS = ("gamma", "beta", "mu_c", "mu_ba", "v_sb", "lever", "N_pre")


def gear_values(gear: LossyGear) -> list[Any]:
    """The gear's fields in :data:`GEAR_FIELDS` order (for a law that packs them into a vector)."""
    return [getattr(gear, n) for n in GEAR_FIELDS]


def gear_of(values: Any) -> LossyGear:
    """The gear of :func:`gear_values`' vector (entries in :data:`GEAR_FIELDS` order; floats or symbols)."""
    return LossyGear(**{n: values[i] for i, n in enumerate(GEAR_FIELDS)})


# ------------------------------------------------------------------------------------ the element
def steady_torque(w: Any, T_a: Any, f: ColumnFriction, eps: Any, sign: Any = None) -> Any:
    """The static curve ``T_f = s (g(w) + L(T_a, w, s)) + b w`` [N m] (module docstring).

    ``sign``: the sign function ``s(w)`` to use (a smoothed sign such as ``tanh(w / w_0)``);
    None for the exact ``sign(w)``. ``eps`` [N m]: the load part's smoothing width.
    """
    s = ops.sign(w) if sign is None else sign
    return s * (stribeck(w, f) + gear_loss(T_a, w, s, f.gear, eps)) + f.b * w


def curve(w: np.ndarray, f: ColumnFriction) -> np.ndarray:
    """Unloaded static curve ``g(w) + b w`` [N m] for ``w > 0`` [rad/s] (the fitted Stribeck curve)."""
    w = np.asarray(w, float)
    return stribeck(w, f) + f.b * w


def deflection(z: Any, w: Any, f: ColumnFriction, pre: Presliding) -> Any:
    """The bristle's normalised deflection ``zeta = sigma0 z / g(w)`` [1] (in [-1, 1]; ``sign(w)`` in
    steady sliding, the direction of the incipient slip when stuck)."""
    return pre.sigma0 * z / stribeck(w, f)


def bristle_torque(z: Any, z_rate: Any, w: Any, f: ColumnFriction, pre: Presliding) -> Any:
    """``sigma0 z + sigma1(w) z' + b w`` [N m]: the element's torque without the load part
    (:func:`ceps_ctrl.lugre.friction` in torque form)."""
    return lugre.friction(z, z_rate, w, element(f, pre))


def torque(z: Any, z_rate: Any, w: Any, T_a: Any, f: ColumnFriction, pre: Presliding, eps: Any) -> Any:
    """``T_f = sigma0 z + sigma1(w) z' + b w + L(T_a, w, zeta) zeta``, ``zeta = sigma0 z / g(w)`` [N m]
    (module docstring).

    ``z`` [rad] the bristle state, ``z_rate`` [rad/s] its rate (continuous or the sampled
    difference), ``w`` [rad/s] the column speed, ``T_a`` [N m] the assist torque, ``eps`` [N m] the
    load part's smoothing width.
    """
    zeta = deflection(z, w, f, pre)
    return bristle_torque(z, z_rate, w, f, pre) + gear_loss(T_a, w, zeta, f.gear, eps) * zeta


def bristle_rate(z: Any, w: Any, f: ColumnFriction, pre: Presliding, w_eps: Any) -> Any:
    """``z' = w - sigma0 |w| z / g(w)`` [rad/s], ``|w|`` smooth of width ``w_eps`` [rad/s]."""
    return lugre.bristle_rate(z, w, element(f, pre), w_eps)


def bristle_step(z: Any, w: Any, Ts: Any, f: ColumnFriction, pre: Presliding) -> Any:
    """``z`` after ``Ts`` [s] with ``w`` [rad/s] held, exactly (:func:`ceps_ctrl.lugre.relax_exact`) [rad]."""
    return lugre.relax_exact(z, w, Ts, element(f, pre))


def quasi_static_bristle(T_f: Any, w: Any, T_a: Any, f: ColumnFriction, pre: Presliding, eps: Any) -> Any:
    """The bristle state ``z`` [rad] whose quasi-static torque ``sigma0 z (1 + L / g) + b w`` is ``T_f``
    [N m], within the presliding range ``+-g(w)/sigma0``; the load part's slip direction is the sign
    of the friction, ``tanh((T_f - b w) / eps)``."""
    gw = stribeck(w, f)
    s = ops.tanh((T_f - f.b * w) / eps)
    z = (T_f - f.b * w) / (pre.sigma0 * (1 + gear_loss(T_a, w, s, f.gear, eps) / gw))
    zmax = gw / pre.sigma0
    return ops.fmin(ops.fmax(z, -zmax), zmax)


# ------------------------------------------------------------------- measured on the design model
@dataclass(frozen=True)
class FrictionData:
    """The design model's column friction: speeds [rad/s], friction [N m] and the motor's torque of
    each sample [N m]; the lossy gear's load part at the sampled assists [N m], motor driving and
    column back-driving."""

    omega: np.ndarray
    T_f: np.ndarray
    T_a: np.ndarray
    assist: np.ndarray
    load_forward: np.ndarray
    load_backward: np.ndarray
    load_rate: float

    def report(self) -> dict[str, Any]:
        """The data as plain lists (for the design report)."""
        return {
            "omega": self.omega.tolist(), "T_f": self.T_f.tolist(), "T_a": self.T_a.tolist(),
            "assist": self.assist.tolist(), "gear_load_forward": self.load_forward.tolist(),
            "gear_load_backward": self.load_backward.tolist(), "gear_load_rate": self.load_rate,
        }  # fmt: skip


def sliding_friction(p: Any, w: float, T_a: float) -> float:
    """``T_f = T_sw + T_a`` [N m] of the rigid-column design model sliding at column speed ``w`` [rad/s]
    with the motor's torque ``T_a`` [N m] at the column (current target ``T_a / (n_w k_t)``) and no rack
    load: the driver's torque ``T_sw`` is what the motor leaves of the column's friction.

    Raises:
        ceps_ctrl.operating_point.OperatingPointError: no steady slide at ``w``.
    """
    from plant import operating_points
    from plant.ceps import design_model

    m = design_model("two_inertia", "angle", "lag")
    n = m.mechanism.ratios(p)["m"]
    op = operating_points.sliding(p, w, "angle", model=m, F_ld=0.0, i_tgt=T_a / (n * p.motor.k_t))
    y = m.named("output", np.array(m.h(op.x_vec(m), op.u_vec(m), m.pvec(p))).ravel())
    return float(y["T_sw"]) + n * float(y["T_m"])


def motor_driven_samples(p: Any, rates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The column's friction [N m] at each rate [rad/s] with the motor carrying it, and the motor's
    torque [N m] of each sample.

    From the fastest rate down, each rate is solved twice (:func:`sliding_friction`): with the
    motor's torque at the friction of the rate above (at the fastest, at the unassisted friction
    there), then at the friction that gives, so the driver's torque is a small fraction of the
    friction and the worm mesh stays on its preload (module docstring).

    Raises:
        CepsError: a rate without a steady slide.
    """
    from ceps_ctrl.operating_point import OperatingPointError

    T_f, T_a = {}, {}
    carry = None
    for w in sorted((float(x) for x in rates), reverse=True):
        try:
            carry = sliding_friction(p, w, 0.0) if carry is None else carry
            first = sliding_friction(p, w, carry)
            T_a[w] = first
            T_f[w] = carry = sliding_friction(p, w, first)
        except OperatingPointError as exc:
            raise CepsError(
                f"column friction fit: the design model has no steady slide at {w:g} rad/s with the motor "
                f"carrying its friction ({exc})"
            ) from None
    order = [float(x) for x in rates]
    return np.array([T_f[w] for w in order]), np.array([T_a[w] for w in order])


def fit(p: Any, rates: Any, assist: Any, load_rate: float) -> tuple[ColumnFriction, FrictionData]:
    """The lumped column friction of the design model (module docstring).

    ``rates`` [rad/s]: column speeds of the Stribeck curve (:func:`motor_driven_samples`, less the
    lossy gear's load part at each sample's torque, which is zero while the mesh is on its preload);
    the gear is the parameter set's worm (:func:`lossy_gear`). ``assist`` [N m] and ``load_rate``
    [rad/s]: where the report tabulates the gear's load part in both directions.
    """
    w = np.asarray(rates, float)
    gear = lossy_gear(p)
    T_f, T_a = motor_driven_samples(p, w)
    load = [float(gear_loss(float(a), float(x), 1.0, gear, None)) for a, x in zip(T_a, w, strict=True)]
    T_g = T_f - np.array(load)
    T_c, T_s, w_s, b = lugre.fit_steady_state(w, T_g)
    cf = ColumnFriction(T_c=T_c, T_s=max(T_s, T_c), omega_s=w_s, b=b, gear=gear)
    A = np.asarray(assist, float)
    fwd = np.array([float(gear_loss(float(a), load_rate, 1.0, gear, None)) for a in A])
    back = np.array([float(gear_loss(-float(a), load_rate, 1.0, gear, None)) for a in A])
    return cf, FrictionData(w, T_f, T_a, A, fwd, back, float(load_rate))


def passive_decay_speed(f: ColumnFriction, sigma1: float) -> float:
    """The decay speed ``w_d`` [rad/s] of the presliding damping that keeps the element passive with
    a margin of 2: ``max_w sigma1 exp(-(w/w_d)^2) w = sigma1 w_d / sqrt(2 e) <= 2 T_c``, at most
    ``omega_s`` (:func:`ceps_ctrl.lugre.is_passive`'s certificate ``sigma1(w) |w| <= 4 g(w)``)."""
    return min(f.omega_s, 2.0 * f.T_c * math.sqrt(2.0 * math.e) / max(sigma1, 1e-300))


def presliding(p: Any, f: ColumnFriction, zeta: float) -> Presliding:
    """The contacts' presliding spring at the column, its damping for a damping ratio ``zeta`` [1]
    against the column inertia, ``sigma1 = 2 zeta sqrt(sigma0 J_c)``, and the passive decay speed
    (:func:`passive_decay_speed`).

    ``sigma0 = sum_c sigma0_c N_c (dv_c/dw)^2`` [N m/rad] over the design model's contacts at rest,
    normal loads ``N_c`` and slip levers ``dv_c/dw`` from its exact linearisation.
    """
    from ceps_ctrl.linearize import linearize
    from plant import operating_points
    from plant.ceps import design_model

    m = design_model("two_inertia", "torque", "lag")
    op = operating_points.at_rest(p, model=m)
    lin = linearize(m, op.x_vec(m), op.u_vec(m), m.pvec(p))
    C, outs, st = np.asarray(lin.C), list(lin.output_labels), list(lin.state_labels)
    y = m.named("output", np.array(m.h(op.x_vec(m), op.u_vec(m), m.pvec(p))).ravel())
    k = 0.0
    for c in m.mechanism.contacts:
        lever = C[outs.index(f"v_s_{c.key}"), st.index("omega_ww")]  # slip per column speed [m/rad]
        k += c.params(p).sigma0 * float(y[f"N_{c.key}"]) * lever**2
    J_c = float(m.mechanism.reflected_inertia("ww", p))
    sigma1 = 2.0 * zeta * math.sqrt(k * J_c)
    return Presliding(sigma0=k, sigma1=sigma1, omega_d=passive_decay_speed(f, sigma1))


def presliding_at_angle(f: ColumnFriction, theta_pre: float, J_c: float, zeta: float) -> Presliding:
    """A presliding element of the angle ``theta_pre = T_s / sigma0`` [rad] (a softer spring than the
    contacts' for an observer that must not hunt): ``sigma1 = 2 zeta sqrt(sigma0 J_c)`` against the
    column inertia ``J_c`` [kg m^2], the passive decay speed."""
    sigma0 = f.T_s / theta_pre
    sigma1 = 2.0 * zeta * math.sqrt(sigma0 * J_c)
    return Presliding(sigma0=sigma0, sigma1=sigma1, omega_d=passive_decay_speed(f, sigma1))


def column_inertia(p: Any) -> float:
    """The rigid column's inertia at the column [kg m^2] (two-inertia design model, wheel apart)."""
    from plant.ceps import design_model

    return float(design_model("two_inertia").mechanism.reflected_inertia("ww", p))
