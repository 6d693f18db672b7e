"""The comparison's scenario (``studies/scenarios/compare.toml``): which laws, which tests, which plants."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ceps_ctrl import params as param_sets
from ceps_ctrl.params import array_param, choice, int_param, names, param
from controllers import registry
from studies.compare.bench import Characteristic, HandsOff, LimitCycle, RampHold, VehicleRelease
from studies.scenario import Integration
from studies.standard.lissajous import BenchLoad


@dataclass(frozen=True)
class SensorNoise:
    """Nominal ECU sensor noise (1 sigma) and quantisation steps."""

    T_tb_noise: float = param("N*m", "torque-sensor noise", ge=0, typical=(0.0, 0.5))
    T_tb_quant: float = param("N*m", "torque-sensor quantisation", ge=0, typical=(0.0, 0.5))
    i_m_noise: float = param("A", "current-sensor noise", ge=0, typical=(0.0, 2.0))
    i_m_quant: float = param("A", "current-sensor quantisation", ge=0, typical=(0.0, 1.0))
    theta_m_quant: float = param("rad", "motor-angle quantisation", ge=0, typical=(0.0, 0.1))
    theta_sw_quant: float = param("rad", "steering-angle quantisation", ge=0, typical=(0.0, 0.05))


@dataclass(frozen=True)
class LissajousGrid:
    """The Lissajous test on a grid of driver-torque amplitudes and frequencies."""

    amplitudes: tuple = array_param("N*m", "driver-torque amplitudes of the grid", gt=0, ndim=1)
    frequencies: tuple = array_param("Hz", "sine frequencies of the grid", gt=0, ndim=1)
    old_amplitude: float = param(
        "N*m", "amplitude of the first comparison's single point (in the grid)", gt=0
    )
    old_frequency: float = param("Hz", "frequency of the first comparison's single point (in the grid)", gt=0)
    settle: float = param("s", "time before the analysed periods", ge=0)
    periods: int = int_param("periods after settling (the last is analysed)", ge=2)
    load: BenchLoad

    def validate(self) -> list[str]:
        out = []
        if not any(abs(a - self.old_amplitude) < 1e-9 for a in self.amplitudes):
            out.append(f"old_amplitude: {self.old_amplitude:g} N*m must be one of the amplitudes")
        if not any(abs(f - self.old_frequency) < 1e-9 for f in self.frequencies):
            out.append(f"old_frequency: {self.old_frequency:g} Hz must be one of the frequencies")
        return out

    def points(self) -> list[tuple[float, float]]:
        """The grid's (amplitude [N m], frequency [Hz]) points, amplitude first."""
        return [(float(a), float(f)) for a in self.amplitudes for f in self.frequencies]


@dataclass(frozen=True)
class InverseTest:
    frequencies: tuple = array_param("Hz", "rack-force frequencies", gt=0)
    f_feel: float = param("Hz", "the road-feel frequency of the table (one of the frequencies)", gt=0)
    force_offset: float = param("N", "rack force offset")
    force_amplitude: float = param("N", "rack force amplitude", gt=0)
    vehicle_speed: float = param("m/s", "vehicle speed the map sees", ge=0)
    settle: float = param("s", "time before the analysed periods", ge=0)
    periods: int = int_param("analysed periods", ge=1)

    def validate(self) -> list[str]:
        if not any(abs(f - self.f_feel) < 1e-9 for f in self.frequencies):
            return [f"f_feel: {self.f_feel:g} Hz must be one of the frequencies"]
        return []


@dataclass(frozen=True)
class Arm:
    """The driver's arms as an impedance on the wheel (scenario file: the values and their sources)."""

    J_arm: float = param("kg*m^2", "arms' inertia at the steering-wheel axis", ge=0, typical=(0.0, 0.3))
    k_arm: float = param("N*m/rad", "arms' rotational stiffness", gt=0, typical=(0.5, 200.0))
    c_arm: float = param("N*m*s/rad", "arms' rotational damping", ge=0, typical=(0.0, 10.0))
    hold_angle: float = param("rad", "commanded angle of the hold", typical=(-0.5, 0.5))
    t_ramp: float = param("s", "rise of the commanded angle to the hold", gt=0)
    hold_duration: float = param("s", "length of the hold", gt=0)
    tail: float = param("s", "analysed end of the hold", gt=0)

    def validate(self) -> list[str]:
        return [] if self.tail < self.hold_duration else ["tail: must be shorter than hold_duration"]


@dataclass(frozen=True)
class Chatter:
    """Chatter and cycles on the torque and the current as well as the angle
    (:func:`ceps_ctrl.oscillation.band_rms`)."""

    f_lo: float = param("Hz", "lowest frequency of the band", gt=0)
    f_hi: float = param("Hz", "highest frequency of the band", gt=0)
    ratio: float = param("1", "band RMS over the frictionless reference's above which a trace chatters", gt=1)
    floor_T_tb: float = param("N*m", "torsion-bar torque band RMS below which nothing chatters", gt=0)
    floor_i_m: float = param("A", "motor-current band RMS below which nothing chatters", gt=0)
    floor_theta: float = param("rad", "steering-wheel angle band RMS below which nothing chatters", gt=0)

    def validate(self) -> list[str]:
        return [] if self.f_lo < self.f_hi else ["f_lo: must lie below f_hi"]


@dataclass(frozen=True)
class Robustness:
    friction: tuple = array_param("1", "factors on mu_c and mu_ba of every contact", gt=0)
    noise: float = param("1", "factor on every sensor's noise and quantisation", gt=0)


@dataclass(frozen=True)
class MonteCarlo:
    """The tests of every Monte Carlo plant (beside the map and its frictionless twin on the same plant)."""

    frequencies: tuple = array_param("Hz", "Lissajous frequencies", gt=0, ndim=1)
    amplitude: float = param("N*m", "Lissajous driver-torque amplitude", gt=0)
    vehicle_speed: float = param("m/s", "speed of the hands-off torque-pulse release on the vehicle", gt=0)


FAULT_KINDS = ("torque_stuck", "torque_offset", "motor_angle_lost", "current_gain")


@dataclass(frozen=True)
class Faults:
    """Sensor faults injected mid-manoeuvre: a sine steer on the Lissajous bench with, from
    ``fault_time``, one of :data:`FAULT_KINDS` (the torque sensor stuck at its last reading, the
    torque sensor offset by ``torque_offset``, the motor angle lost (reading 0), the current
    sensor's gain times ``current_gain``), each beside the same run without a fault
    (:func:`studies.compare.bench.fault_run`)."""

    amplitude: float = param("N*m", "driver-torque amplitude of the sine steer", gt=0)
    frequency: float = param("Hz", "its frequency", gt=0)
    duration: float = param("s", "length of each run", gt=0)
    fault_time: float = param("s", "time the fault starts", gt=0)
    torque_offset: float = param("N*m", "offset of the torque-sensor fault")
    current_gain: float = param("1", "gain of the current-sensor fault", gt=0)

    def validate(self) -> list[str]:
        return [] if self.fault_time < self.duration else ["fault_time: must lie before the end of the run"]

    def errors(self, kind: str) -> Any:
        """The :class:`controllers.ecu_effects.SensorErrors` of the fault ``kind`` (:data:`FAULT_KINDS`)."""
        from controllers import ecu_effects
        t = self.fault_time
        fault = {
            "torque_stuck": ("T_tb_s", {"stuck": 1.0}),
            "torque_offset": ("T_tb_s", {"fault_offset": self.torque_offset}),
            "motor_angle_lost": ("theta_m_s", {"fault_gain": 0.0}),
            "current_gain": ("i_m_s", {"fault_gain": self.current_gain}),
        }
        if kind not in fault:
            raise ValueError(f"unknown fault {kind!r}; known: {', '.join(FAULT_KINDS)}")
        ch, change = fault[kind]
        return ecu_effects.errors(**{ch: dataclasses.replace(ecu_effects.NO_ERROR, fault_time=t, **change)})


@dataclass(frozen=True)
class CompareScenario:
    laws: tuple = names("assist laws compared (the map is always among them)", registry.names)
    frictionless_scale: float = param("1", "every friction force of the reference times this", gt=0, lt=1)
    observer_tol: float = param(
        "1", "an observer from a wrong initial state agrees within this times its spec's scale", gt=0, lt=1
    )
    weave: str = choice("run the on-centre weave on the vehicle", ("yes", "no"))
    robust: str = choice("run the robustness sweep", ("yes", "no"))
    closure_max: float = param(
        "1", "largest period-to-period change of a settled loop, of its peak angle", gt=0
    )
    extra_periods: int = int_param("periods added to an unsettled loop before it is reported unsettled", ge=0)
    sensors: SensorNoise
    lissajous: LissajousGrid
    characteristic: Characteristic
    inverse: InverseTest
    hands_off: HandsOff
    ramp_hold: RampHold
    hold_load: BenchLoad
    vehicle: VehicleRelease
    arm: Arm
    limit_cycle: LimitCycle
    chatter: Chatter
    robustness: Robustness
    monte_carlo: MonteCarlo
    faults: Faults
    integration: Integration


def with_noise(p: Any, s: SensorNoise, k: float = 1.0) -> Any:
    """``p`` with the sensors' noise and quantisation set to ``k`` times ``s``."""
    return param_sets.replace(
        p,
        **{
            "sensors.T_tb.noise_std": k * s.T_tb_noise,
            "sensors.T_tb.quant": k * s.T_tb_quant,
            "sensors.i_m.noise_std": k * s.i_m_noise,
            "sensors.i_m.quant": k * s.i_m_quant,
            "sensors.theta_m.quant": k * s.theta_m_quant,
            "sensors.theta_sw.quant": k * s.theta_sw_quant,
        },
    )


def inverse_scenario(sc: CompareScenario, f: float) -> Any:
    """The inverse-input study's scenario for the comparison's test at ``f`` [Hz] (the wheel held, the rack
    force the only load)."""
    from studies.standard import inverse_input

    v = sc.inverse
    return inverse_input.InverseInputScenario(
        frequencies=(f,),
        force_offset=v.force_offset,
        force_amplitude=v.force_amplitude,
        vehicle_speed=v.vehicle_speed,
        settle=v.settle,
        periods=v.periods,
        rack_stiffness=0.0,
        rack_damping=0.0,
        friction_scale=1.0,
        gradient_step=0.25,
        integration=sc.integration,
    )


def arm_plant(p: Any, arm: Arm) -> Any:
    """``p`` with the driver's arms on the wheel: the angle rig's spring and damper are the arms' between
    the commanded angle and the wheel, and the wheel carries the arms' inertia."""
    return param_sets.replace(
        p,
        **{
            "driver_rig.k_rig": arm.k_arm,
            "driver_rig.c_rig": arm.c_arm,
            "steering_wheel.J_sw": p.steering_wheel.J_sw + arm.J_arm,
        },
    )
