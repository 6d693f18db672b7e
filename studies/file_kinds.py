"""What the command line calls each kind of parameter file, for messages about a file of the wrong kind.

:func:`register` names the parameter classes the commands read (the plant set, the
``simulate`` scenario, each law's parameters, the design options, the NMPC tuning, the
identification settings, the operating point of ``linearize``), so that a plant set given
as a scenario is refused in one line saying it looks like a plant parameter set
(:func:`ceps_ctrl.params.register_kind`).
"""

from __future__ import annotations

from ceps_ctrl import params as P


def register() -> None:
    """Register every file kind the commands read (idempotent)."""
    from controllers import design, registry
    from plant.parameters import CepsParams
    from studies.identify.settings import IdentifySettings
    from studies.linear.command import LinearizeScenario
    from studies.scenario import Scenario

    P.register_kind(CepsParams, "plant parameter set")
    P.register_kind(Scenario, "simulate scenario")
    for name in registry.names():
        spec = registry.get(name)
        P.register_kind(spec.param_cls, f"parameter file of the '{name}' law")
        if spec.tuning is not None:
            P.register_kind(spec.tuning.cls, f"tuning file of the '{name}' law (--tuning)")
    P.register_kind(design.DesignOptions, "design options file (--options)")
    P.register_kind(IdentifySettings, "identify settings file (--settings)")
    P.register_kind(LinearizeScenario, "linearize operating-point file (--op)")
