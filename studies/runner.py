"""Running the C-EPS closed loop for a scenario: the one place studies build simulations."""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from ceps_ctrl.closed_loop import ClosedLoop, SimOptions
from ceps_ctrl.results import TimeSeries
from controllers.standard_map import StandardMapParams, standard_map
from plant.ceps import ceps_model, state_scales
from plant.parameters import CepsParams
from plant.sensors import channels

Profiles = Callable[[np.ndarray], Mapping[str, np.ndarray]]


_LOOPS: dict[tuple, ClosedLoop] = {}


def closed_loop_for(
    plant: CepsParams, ctrl: StandardMapParams, driver_port: str, options: SimOptions
) -> ClosedLoop:
    """The closed loop for these structures, built once per process (compiled once per machine)."""
    model = standard_map(ctrl)
    chans = channels(plant)
    key = (driver_port, model.structure_hash(), tuple(chans), options)
    if key not in _LOOPS:
        _LOOPS[key] = ClosedLoop(ceps_model(driver_port), model, chans, options)
    return _LOOPS[key]


def simulate(
    plant: CepsParams,
    ctrl: StandardMapParams,
    duration: float,
    profiles: Profiles,
    driver_port: str = "torque",
    options: SimOptions | None = None,
    label: str = "simulation",
    x0: Mapping[str, float] | None = None,
) -> TimeSeries:
    """Simulate the closed loop (plant + sensors + standard map) for ``duration`` [s].

    Args:
        profiles: ``t -> {input: values}`` for the plant's exogenous inputs
            (``T_drv`` or ``theta_ref``/``omega_ref``, ``F_ld``, ``v_veh``).
        x0: initial plant state by name (zeros elsewhere).
    """
    opts = options or SimOptions()
    cl = closed_loop_for(plant, ctrl, driver_port, opts)
    m = cl.plant
    ts = cl.run(
        duration,
        profiles,
        m.pvec(plant),
        cl.controller.pvec(ctrl),
        x0=m.vector("state", x0 or {}),
        x_scale=m.vector("state", state_scales(plant)),
        label=label,
    )
    return ts
