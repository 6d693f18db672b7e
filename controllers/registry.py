"""The assist laws by name: one :class:`controllers.base.LawSpec` per kind, and the entry points that
read it (design a law, load a law's TOML).

The built-in kinds are registered here; another kind (a law of the user's own, in its own
module) is added with :func:`register` and is then designed, compared and reported like the
built-in ones. Nothing else in the project names a law kind.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ceps_ctrl.errors import CepsError
from controllers import design as bench_design
from controllers import dob, ekf_law, friction_ff, lugre_ff, lugre_observer, nmpc, production, standard_map
from controllers.base import AssistLaw, LawSpec
from plant.parameters import CepsParams
from plant.sensors import require

_SPECS: dict[str, LawSpec] = {}


def register(spec: LawSpec) -> LawSpec:
    """Add a kind of law (its name must be new); returns it."""
    if spec.name in _SPECS and _SPECS[spec.name] is not spec:
        raise CepsError(f"a law kind {spec.name!r} is registered already")
    _SPECS[spec.name] = spec
    return spec


for _spec in (
    standard_map.SPEC,
    production.SPEC,
    friction_ff.SPEC,
    lugre_observer.SPEC,
    ekf_law.SPEC,
    nmpc.SPEC,
    lugre_ff.SPEC,
    dob.SPEC,
):
    register(_spec)


def names() -> tuple[str, ...]:
    """The registered kinds, in registration order."""
    return tuple(_SPECS)


def get(name: str) -> LawSpec:
    """The spec of kind ``name``.

    Raises:
        CepsError: an unknown name (the known ones listed).
    """
    try:
        return _SPECS[name]
    except KeyError:
        raise CepsError(f"unknown law {name!r}; known laws: {', '.join(_SPECS)}") from None


def load(kind: str, path: str | Path, name: str | None = None) -> AssistLaw:
    """The law of kind ``kind`` with the parameter set in the TOML file ``path`` (as ``design`` writes
    it), under the row name ``name`` (default: the kind's).

    Raises:
        CepsError: an unknown kind (the known ones listed).
        ParameterError: the file does not hold that law's parameters (every problem listed).
    """
    return get(kind).load(path, name)


def load_tuning(kind: str, path: str | Path | None = None) -> Any:
    """The design tuning of kind ``kind`` from ``path`` (its shipped file when None); None for a kind
    without one.

    Raises:
        CepsError: a file given for a kind that takes none.
    """
    spec = get(kind)
    if spec.tuning is None:
        if path is not None:
            raise CepsError(
                f"law {kind} takes no tuning file; its design reads the design bench only (--options)"
            )
        return None
    return spec.tuning.load(path)


def design(
    kind: str,
    p: CepsParams,
    bench: bench_design.DesignOptions | None = None,
    tuning: Any = None,
    base: Any = None,
) -> bench_design.Design:
    """Design a law of kind ``kind`` for plant ``p`` with the design bench (the shipped one when
    None), its tuning (the kind's shipped file when None) and the map it builds on (``base``; the
    shipped map when None). The sensors it reads are checked before the design runs.

    Raises:
        CepsError: an unknown kind, or a tuning given for a kind that takes none.
        SensorError: a sensor the law reads is not fitted in ``p``.
    """
    spec = get(kind)
    require(p, kind, spec.sensors)
    if tuning is None:
        tuning = load_tuning(kind)
    elif spec.tuning is None:
        raise CepsError(f"law {kind} takes no tuning; its design reads the design bench only")
    bench = bench or bench_design.load_options()
    d = spec.design(p, bench, tuning, base)
    require(p, kind, d.law.model.input_names)
    d.report["margins"] = bench_design.with_all_margins(
        p, d.linear_law or d.law, bench.points, d.report["margins"]
    )
    return d
