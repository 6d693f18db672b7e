"""Evaluators for sweeps: run studies at a point and return their metrics.

:class:`StudyEvaluator` is what ``ceps-ctrl sweep`` uses: at each point it sets the
plant parameters and scenario values the point names, runs every study of the spec
(no figures are kept) and returns each numeric metric as ``"<study>.<metric>"`` in
the metric's unit (as in the study's ``metrics.json``). It is a frozen dataclass of
plain values, so it pickles to worker processes and Dask workers; the plant set is
loaded once per process.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import CepsError
from studies.sweep.spec import thawed


def file_digest(path: str | None) -> str:
    """SHA-256 of a parameter file's bytes ("" for the shipped set)."""
    if path is None:
        return ""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise CepsError(f"{path}: cannot read the parameter file ({exc.strerror})") from None


@lru_cache(maxsize=4)
def base_plant(path: str | None, digest: str) -> Any:
    """The plant set of ``path`` (None: shipped), loaded once per process (``digest`` keys the cache)."""
    import warnings

    from plant.ceps import load_params

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # reported once by the command, not per point
        return load_params(path)


def split_point(
    point: dict[str, Any], scenario_keys: tuple[str, ...]
) -> tuple[dict[str, float], dict[str, Any]]:
    """``(plant overrides, scenario overrides)`` of a point; scenario keys are ``<study>.<key>``."""
    plant = {k: float(v) for k, v in point.items() if k not in scenario_keys}
    scen = {k: v for k, v in point.items() if k in scenario_keys}
    return plant, scen


@dataclass(frozen=True)
class StudyEvaluator:
    """Run ``studies`` at a point (module docstring).

    Attributes:
        studies: study names (the registry's).
        scenario_keys: point keys that are scenario values (``<study>.<key>``); every other
            key is a dotted plant parameter.
        fixed: ``(<study>.<key>, value)`` scenario values set at every point.
        metrics: keep only these ``<study>.<metric>`` (None: all numeric metrics).
        params: plant parameter file (None: the shipped set); ``params_digest`` its SHA-256.
    """

    studies: tuple[str, ...]
    scenario_keys: tuple[str, ...] = ()
    fixed: tuple[tuple[str, Any], ...] = ()
    metrics: tuple[str, ...] | None = None
    params: str | None = None
    params_digest: str = ""

    def _scenario(self, study: str, scen: dict[str, Any]) -> Any:
        from studies.study import registry

        over = {k.split(".", 1)[1]: thawed(v) for k, v in self.fixed if k.split(".", 1)[0] == study}
        over.update({k.split(".", 1)[1]: v for k, v in scen.items() if k.split(".", 1)[0] == study})
        return registry()[study].scenario(over)

    def __call__(self, point: dict[str, Any]) -> dict[str, float]:
        import matplotlib.pyplot as plt

        from studies.study import StudyContext, registry

        reg = registry()
        plant_over, scen = split_point(point, self.scenario_keys)
        plant = base_plant(self.params, self.params_digest)
        if plant_over:
            plant = param_sets.replace(plant, **plant_over)
        out: dict[str, float] = {}
        for s in self.studies:
            res = reg[s].run(
                StudyContext(plant=plant, scenario=self._scenario(s, scen), jobs=1, progress=False)
            )
            for fig in res.figures.values():
                plt.close(fig)
            for name, m in res.metrics.items():
                if isinstance(m.value, (int, float)) and not isinstance(m.value, bool):
                    out[f"{s}.{name}"] = float(m.value)
        if self.metrics is None:
            return out
        missing = [m for m in self.metrics if m not in out]
        if missing:
            raise CepsError(f"metrics {', '.join(missing)} not produced; available: {', '.join(sorted(out))}")
        return {m: out[m] for m in self.metrics}

    def names(self) -> list[str]:
        """The results of a point: ``metrics``, else every metric the studies declare (patterns included;
        one entry per undeclared study)."""
        if self.metrics is not None:
            return list(self.metrics)
        from studies.study import declared_metrics, registry

        reg = registry()
        out: list[str] = []
        for s in self.studies:
            declared = declared_metrics(reg[s], self._scenario(s, {}))
            out += [f"{s}.{m}" for m in declared] if declared is not None else [f"{s}.*"]
        return out

    def prepare(self) -> None:
        """Build (once per machine) and load the closed loops the studies' scenarios use."""
        from controllers import standard_map
        from studies.runner import closed_loop_for
        from studies.scenario import Integration

        plant = base_plant(self.params, self.params_digest)
        law = standard_map.law()
        for s in self.studies:
            integ = getattr(self._scenario(s, {}), "integration", None)
            if isinstance(integ, Integration):
                for port in ("torque", "angle"):
                    closed_loop_for(plant, law, port, integ.options())
