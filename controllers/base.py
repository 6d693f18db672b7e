"""The assist-law interface: a controller sees sensor samples only and returns the current target.

Every assist law is a :class:`ceps_ctrl.model.DiscreteModel` whose inputs are
named sensor channels (a subset of :data:`SENSOR_CHANNELS`) and whose single
output is ``i_tgt`` [A], the motor current target. It never reads plant states.
"""

from __future__ import annotations

from ceps_ctrl.model import Signal

SENSOR_CHANNELS = (
    Signal("T_tb_s", "N*m", "torque sensor (torsion-bar torque)"),
    Signal("i_m_s", "A", "motor current sensor"),
    Signal("theta_m_s", "rad", "motor angle sensor"),
    Signal("theta_sw_s", "rad", "steering angle sensor"),
    Signal("v_veh_s", "m/s", "vehicle speed"),
)

COMMAND = Signal("i_tgt", "A", "motor current target")
