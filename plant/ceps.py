"""The assembled 8-DOF C-EPS plant (paper Fig. 2; ``docs/physics/index.md``) and its design models.

Bodies, top to bottom (:data:`BODIES`): steering wheel (``theta_sw``), motor rotor
(``theta_m``), worm (``theta_wg``), worm wheel with the lower column (``theta_ww``),
Cardan yoke 1 (``theta_u1``), Cardan yoke 2 (``theta_u2``), pinion (``theta_p``), rack
(``x_r``). Rotations are positive in one sense along the drive path (driver steers
left = positive); the rack moves positive when the pinion turns positive.

Elements (:func:`elements`), each written once in :mod:`plant.components`::

    driver        sw            torque port T_sw = T_drv, or the angle rig
    T_tb          sw -- ww      torsion bar k_tb, c_tb (eq. 6)
    motor         m             power stage, k_t i_m (eqs. 4-5)
    motor_bearing m             motor bearing under its preload
    T_ml          m  -- wg      motor-worm coupling
    worm_stage    wg -- ww      worm mesh, worm and wheel bearings (eqs. 7-12)
    T_col         ww -- u1      column shaft
    T_int         u1 -- u2      intermediate shaft with two Cardan joints (eqs. 13-14)
    T_ps          u2 -- p       pinion shaft
    rack_stage    p  -- r       rack mesh, pinion bearing, rack guide
    rack_load     r             F_load = F_ld + k_ld x_r + c_ld v_r (rack_port "spring"), or the
                                single-track vehicle plus F_ld (rack_port "vehicle",
                                :mod:`plant.components.vehicle`, four more states)

so the equations of motion are ``J_i q_i'' = sum of element forces on body i``
(:class:`ceps_ctrl.mechanics.Assembly`). States: 16 mechanical, ``i_m``, ``u_I`` and
one LuGre bristle state per contact (:func:`contacts`).

Design models (:func:`design_model`) are the same bodies and elements with the
stiff couplings made rigid: ``two_inertia`` keeps the steering wheel and one column
body (``theta_ww``: motor, worm, wheel, Cardan pair, pinion and rack move with it),
``three_inertia`` splits the column at the intermediate shaft (the softest coupling,
``theta_ww`` and ``theta_u2``). Their current loop is the exact lag of the tuned PI
loop (``current_loop="lag"``) or the PI loop itself.
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path

from ceps_ctrl import params as param_sets
from ceps_ctrl.lugre import LuGre, warn_if_not_passive
from ceps_ctrl.mechanics import Assembly, Body, Contact, Effort, Element, SpringDamper
from ceps_ctrl.model import Model, Signal
from plant.components.bearing import MOTOR_BEARING
from plant.components.cardan import CardanShaft
from plant.components.gear_stages import RackStage, WormStage
from plant.components.motor import MotorDrive
from plant.components.ports import DRIVER_PORTS, RackLoad, driver_element
from plant.components.vehicle import VehicleLoad
from plant.parameters import CepsParams

__all__ = ["DRIVER_PORTS", "RACK_PORTS", "ceps_model", "design_model", "estimation_model", "load_params"]

# the rack port: the spring/force load of the bench, or the single-track vehicle
RACK_PORTS = ("spring", "vehicle")

BODIES = (
    Body("sw", "steering wheel", lambda p: p.steering_wheel.J_sw),
    Body("m", "motor rotor", lambda p: p.motor.J_m),
    Body("wg", "worm", lambda p: p.worm.J_wg),
    Body("ww", "worm wheel and lower column", lambda p: p.worm.J_ww),
    Body("u1", "Cardan yoke 1 (column side)", lambda p: p.intermediate_shaft.J_u1),
    Body("u2", "Cardan yoke 2 (pinion side)", lambda p: p.intermediate_shaft.J_u2),
    Body("p", "pinion", lambda p: p.rack_pinion.J_p),
    Body("r", "rack", lambda p: p.rack_pinion.m_r, translational=True, scale=lambda p: p.rack_pinion.r_p),
)

DESIGN_GROUPS = {
    "two_inertia": {"ww": ("m", "wg", "u1", "u2", "p", "r")},
    "three_inertia": {"ww": ("m", "wg", "u1"), "u2": ("p", "r")},
}


def _shaft(name: str, doc: str, a: str, b: str, group: str) -> SpringDamper:
    return SpringDamper(
        name=name, doc=doc, a=a, b=b,
        k=lambda p, u: getattr(p, group).k, c=lambda p, u: getattr(p, group).c,
    )  # fmt: skip


def _check_rack_port(rack_port: str) -> None:
    if rack_port not in RACK_PORTS:
        raise ValueError(f"rack_port must be one of {RACK_PORTS}, got {rack_port!r}")


def elements(driver_port: str, current_loop: str = "pi", rack_port: str = "spring") -> tuple[Element, ...]:
    """The plant's elements (module docstring) for a driver port, current-loop form and rack port."""
    _check_rack_port(rack_port)
    torsion_bar = SpringDamper(
        name="T_tb", doc="torsion-bar torque", a="sw", b="ww",
        k=lambda p, u: p.torsion_bar.k_tb, c=lambda p, u: p.torsion_bar.c_tb,
    )  # fmt: skip
    return (
        driver_element(driver_port),
        torsion_bar,
        MotorDrive(current_loop=current_loop),
        MOTOR_BEARING,
        _shaft("T_ml", "motor-worm coupling torque", "m", "wg", "motor_coupling"),
        WormStage(),
        _shaft("T_col", "column shaft torque", "ww", "u1", "column_shaft"),
        CardanShaft(),
        _shaft("T_ps", "pinion shaft torque", "u2", "p", "pinion_shaft"),
        RackStage(),
        RackLoad() if rack_port == "spring" else VehicleLoad(),
    )


def assembly(
    driver_port: str = "torque", rigid: str = "none", current_loop: str = "pi", rack_port: str = "spring"
) -> Assembly:
    """The plant as an :class:`ceps_ctrl.mechanics.Assembly` (``rigid``: "none" or a design model).

    ``rack_port``: "spring" (bench load, ``v_veh`` seen by the sensors only) or "vehicle"
    (the single-track vehicle, which reads ``v_veh``).
    """
    _check_rack_port(rack_port)
    groups = {} if rigid == "none" else DESIGN_GROUPS[rigid]
    name = "ceps" if rigid == "none" else rigid
    structure = {"driver_port": driver_port, "rigid": rigid, "current_loop": current_loop}
    if rack_port != "spring":  # the spring plant keeps its name and hash (compiled caches)
        structure["rack_port"] = rack_port
    return Assembly(
        name=f"{name}_{driver_port}" + ("" if current_loop == "pi" else f"_{current_loop}")
        + ("" if rack_port == "spring" else f"_{rack_port}"),
        bodies=BODIES,
        elements=elements(driver_port, current_loop, rack_port),
        param_cls=CepsParams,
        groups=groups,
        passthrough=(Signal("v_veh", "m/s", "vehicle speed (seen by the sensors only)"),)
        if rack_port == "spring" else (),
        structure=structure,
    )  # fmt: skip


@cache
def ceps_model(driver_port: str = "torque", rack_port: str = "spring") -> Model:
    """The full C-EPS plant model (cached per structure; values are a separate input).

    ``rack_port``: "spring" (25 states) or "vehicle" (29: the single-track vehicle's four more).
    """
    if driver_port not in DRIVER_PORTS:
        raise ValueError(f"driver_port must be one of {DRIVER_PORTS}, got {driver_port!r}")
    return assembly(driver_port, rack_port=rack_port).model()


@cache
def design_model(
    kind: str = "two_inertia",
    driver_port: str = "torque",
    current_loop: str = "lag",
    rack_port: str = "spring",
) -> Model:
    """A reduced design model (module docstring): ``kind`` "two_inertia" or "three_inertia", on the
    bench's spring or the single-track vehicle (``rack_port``)."""
    if kind not in DESIGN_GROUPS:
        raise ValueError(f"design model must be one of {tuple(DESIGN_GROUPS)}, got {kind!r}")
    return assembly(driver_port, kind, current_loop, rack_port).model()


TORSION_BAR_INPUT = Signal("T_tb", "N*m", "torsion-bar torque on the column (measured by the torque sensor)")


@cache
def estimation_model(current_loop: str = "lag") -> Model:
    """The column below the torsion bar, for observers: the two-inertia design model without the
    steering wheel, driven by the measured torsion-bar torque (input ``T_tb``) instead.

    Bodies and elements are the plant's own (:func:`elements`), minus the driver port and the
    torsion bar, whose torque on the column becomes the input; the stiff couplings are rigid
    as in ``two_inertia``. States ``theta_ww``, ``omega_ww``, ``i_m`` and the bristles.
    """
    el = [e for e in elements("torque", current_loop) if e.name not in ("driver", "T_tb")]
    el.insert(0, Effort(name="T_tb", a="ww", signal=TORSION_BAR_INPUT))
    return Assembly(
        name=f"column_estimation_{current_loop}",
        bodies=[b for b in BODIES if b.key != "sw"],
        elements=el,
        param_cls=CepsParams,
        groups=DESIGN_GROUPS["two_inertia"],
        passthrough=(Signal("v_veh", "m/s", "vehicle speed (seen by the sensors only)"),),
        structure={"rigid": "two_inertia", "current_loop": current_loop, "wheel": "measured torque"},
    ).model()


def contacts() -> tuple[Contact, ...]:
    """Every LuGre contact of the plant, as its elements declare them."""
    return ceps_model("torque").mechanism.contacts


def friction_contacts(p: CepsParams) -> dict[str, LuGre]:
    """Every LuGre contact's parameters by its parameter path."""
    return {c.friction: c.params(p) for c in contacts()}


def state_scales(p: CepsParams, model: Model | None = None) -> dict[str, float]:
    """Typical magnitude of each state of ``model`` (default: the full plant), for error control.

    Angles 1 rad, speeds 1 rad/s, the rack by the pinion radius, the current by its
    limit, the integrator by the battery voltage, each bristle state by its presliding
    range ``mu_ba / sigma0`` (:meth:`ceps_ctrl.mechanics.Mechanism.state_scales`).
    """
    return (model or ceps_model("torque")).mechanism.state_scales(p)


def mechanical_energy(x: dict[str, float], p: CepsParams) -> float:
    """Kinetic plus elastic energy of the mechanism and the coil's magnetic energy [J].

    Summed over the bodies and elements (:meth:`ceps_ctrl.mechanics.Assembly.energy`);
    used by the energy-conservation check (friction and damping off).
    """
    return assembly("torque").energy(x, p)


def default_params_path() -> Path:
    """Path of the shipped default parameter set."""
    return Path(str(resources.files("plant") / "params" / "default.toml"))


def load_params(path: str | Path | None = None) -> CepsParams:
    """Load a C-EPS parameter set (the shipped default when ``path`` is None).

    Warns (UserWarning) for every friction contact that may not be passive.
    """
    p = param_sets.load_toml(CepsParams, path or default_params_path())
    for name, f in friction_contacts(p).items():
        warn_if_not_passive(f, name)
    return p
