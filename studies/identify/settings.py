"""Settings of the identification (``studies/identify/settings.toml``; ``--settings`` for another file)."""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ceps_ctrl import params as param_sets
from studies.identify.column import ColumnStepSettings
from studies.identify.fitting import FitSettings
from studies.identify.friction import FrictionSettings
from studies.identify.motor import MotorSettings


@dataclass(frozen=True)
class IdentifySettings:
    fit: FitSettings
    friction: FrictionSettings
    motor: MotorSettings
    column_step: ColumnStepSettings


def default_path() -> Path:
    return Path(str(resources.files("studies") / "identify" / "settings.toml"))


def load(path: str | Path | None = None) -> IdentifySettings:
    """The settings of ``path`` (default: the shipped file); every problem names its key."""
    return param_sets.load_toml(IdentifySettings, path or default_path())
