"""What the command line calls each kind of parameter file, for messages about a file of the wrong kind.

:func:`register` names the parameter classes the commands read (the plant set, the
``simulate`` scenario, each law's parameters, the design options, the NMPC tuning, the
identification settings, the operating point of ``linearize``), so that a plant set given
as a scenario is refused in one line saying it looks like a plant parameter set
(:func:`ceps_ctrl.params.register_kind`).
"""

from __future__ import annotations

from ceps_ctrl import params as param_sets


def register() -> None:
    """Register every file kind the commands read (idempotent)."""
    from controllers import design, registry
    from plant.parameters import CepsParams
    from studies.identify.settings import IdentifySettings
    from studies.linear.command import LinearizeScenario
    from studies.scenario import Scenario

    param_sets.register_kind(CepsParams, "plant parameter set")
    param_sets.register_kind(Scenario, "simulate scenario")
    for name in registry.names():
        spec = registry.get(name)
        param_sets.register_kind(spec.param_cls, f"parameter file of the '{name}' law")
        if spec.tuning is not None:
            param_sets.register_kind(spec.tuning.cls, f"tuning file of the '{name}' law (--tuning)")
    param_sets.register_kind(design.DesignOptions, "design options file (--options)")
    param_sets.register_kind(IdentifySettings, "identify settings file (--settings)")
    param_sets.register_kind(LinearizeScenario, "linearize operating-point file (--op)")
