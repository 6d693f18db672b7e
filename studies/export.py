"""``ceps-ctrl export c LAW`` and ``ceps-ctrl export fmu``: a law as C for an ECU, the plant as an FMU.

``export c LAW [--tuning FILE] [--params FILE] [--precision double|single]
[--parameters baked|struct] [--name NAME] --out DIR`` writes the law's step as C99 source and
header (:mod:`ceps_ctrl.export_c`): the law designed for the plant set (``--params``), or the
parameter set of ``--tuning FILE`` (a law TOML as ``ceps-ctrl design`` writes it).

``export fmu [--law LAW] [--tuning FILE] [--params FILE] [--driver torque|angle]
[--rack spring|vehicle] --out plant.fmu`` writes an FMI 2.0 co-simulation FMU of the plant
(:mod:`ceps_ctrl.fmu`), with the law closing the loop at its sample time when ``--law`` is
given, else with the motor current target as an input.

Inputs are checked first (law name, files), then the output, and only then does a design run.
:func:`designed_law` is the one place a law is obtained by name.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from ceps_ctrl.errors import CepsError
from ceps_ctrl.results import check_output_dir, write_files


def law_names() -> tuple[str, ...]:
    """The names :func:`designed_law` accepts."""
    from controllers import registry

    return registry.names()


def check_law_name(name: str) -> None:
    """Refuse an unknown law name, listing the known ones."""
    if name not in law_names():
        raise CepsError(f"unknown law {name!r}; known laws: {', '.join(law_names())}")


def designed_law(name: str, plant: Any, tuning: str | Path | None = None) -> Any:
    """The assist law ``name`` (an :class:`controllers.base.AssistLaw`): its parameter set from the
    law TOML ``tuning`` when given, else designed for ``plant`` (:func:`controllers.registry.design`).

    Raises:
        CepsError: an unknown name; ParameterError: a TOML that is not that law's.
    """
    from controllers import registry

    check_law_name(name)
    if tuning is not None:
        return registry.load(name, tuning)
    return registry.design(name, plant).law


def add_command(sub: argparse._SubParsersAction) -> None:
    ex = sub.add_parser("export", help="export a law as C for an ECU, or the plant as an FMU")
    kinds = ex.add_subparsers(dest="kind", required=True)

    c = kinds.add_parser("c", help="a law's step as C99 source and header (init/step API)")
    c.add_argument("law", help=f"the law: {', '.join(law_names())}")
    c.add_argument("--out", required=True, help="output folder")
    c.add_argument(
        "--tuning", help="the law's parameter set (LAW.toml from ceps-ctrl design); default: design it"
    )
    c.add_argument("--params", help="plant parameter file the law is designed for (default: shipped)")
    c.add_argument("--precision", default="double", help="double (default) or single (float throughout)")
    c.add_argument(
        "--parameters", default="baked", help="baked (default: values compiled in) or struct (one C struct)"
    )
    c.add_argument("--name", help="C prefix of every symbol (default: the law's name)")
    c.set_defaults(func=cmd_export_c)

    f = kinds.add_parser("fmu", help="the plant as an FMI 2.0 co-simulation FMU (optionally with a law)")
    f.add_argument("--out", required=True, help="the FMU file to write (NAME.fmu)")
    f.add_argument("--law", help=f"a law closing the loop inside the FMU: {', '.join(law_names())}")
    f.add_argument("--tuning", help="the law's parameter set (LAW.toml); default: design it")
    f.add_argument("--params", help="plant parameter file (default: shipped)")
    f.add_argument(
        "--driver", default="torque", help="torque (default: driver torque in) or angle (wheel angle in)"
    )
    f.add_argument(
        "--rack", default="spring", help="spring (default: bench rack load) or vehicle (single track)"
    )
    f.set_defaults(func=cmd_export_fmu)


def _choice(value: str, allowed: tuple[str, ...], option: str) -> str:
    if value not in allowed:
        raise CepsError(f"{option} {value!r}: allowed {', '.join(allowed)}")
    return value


def cmd_export_c(args: argparse.Namespace) -> int:
    from ceps_ctrl import export_c
    from studies.cli import _plant_params

    check_law_name(args.law)
    _choice(args.precision, export_c.PRECISIONS, "--precision")
    _choice(args.parameters, export_c.PARAMETER_MODES, "--parameters")
    name = args.name or export_c.c_identifier(args.law)  # a kind such as lugre-ff is no C identifier
    if export_c.c_identifier(name) != name:
        raise CepsError(f"--name {name!r}: a C identifier (letters, digits, _; not starting with a digit)")
    plant, src = _plant_params(args.params)
    law = designed_law(args.law, plant, args.tuning) if args.tuning else None
    out = Path(args.out)
    check_output_dir(out, "--out")
    t0 = time.perf_counter()
    if law is None:
        print(f"designing {args.law} for {src} ...", file=sys.stderr, flush=True)
        law = designed_law(args.law, plant)
    origin = f"parameters from {args.tuning}" if args.tuning else f"designed for {src}"
    c = export_c.export_law(
        law.model, law.params, law.xc0(), name, args.precision, args.parameters,
        title=f"assist law {args.law} ({law.model.name}), {origin}",
    )  # fmt: skip
    written = write_files({out / fn: text for fn, text in c.files.items()})
    dt = time.perf_counter() - t0
    print(f"exported {args.law} ({args.precision}, parameters {args.parameters}) in {dt:.1f} s")
    print(f"compile: {' '.join(c.sources)}; libm: {', '.join(c.libm) or 'none'}")
    for f in written:
        print(f"wrote {f}")
    return 0


def cmd_export_fmu(args: argparse.Namespace) -> int:
    from studies.cli import _plant_params

    _choice(args.driver, ("torque", "angle"), "--driver")
    _choice(args.rack, ("spring", "vehicle"), "--rack")
    if args.tuning and not args.law:
        raise CepsError("--tuning is a law's parameter set; give the law with --law")
    if args.law:
        check_law_name(args.law)
    out = Path(args.out)
    if out.suffix != ".fmu":
        raise CepsError(f"--out {out}: an FMU file name ends in .fmu")
    plant, src = _plant_params(args.params)
    law = designed_law(args.law, plant, args.tuning) if args.law and args.tuning else None
    check_output_dir(out.parent if str(out.parent) else Path("."), "--out")
    t0 = time.perf_counter()
    if args.law and law is None:
        print(f"designing {args.law} for {src} ...", file=sys.stderr, flush=True)
        law = designed_law(args.law, plant)
    built = plant_fmu(plant, law, args.driver, args.rack, out.stem, src)
    written = write_files({out: built})
    what = f"with law {args.law}" if law is not None else "without a law (i_tgt is an input)"
    print(f"built the plant FMU {what} in {time.perf_counter() - t0:.1f} s")
    print(f"wrote {written[0]}")
    return 0


def plant_fmu(plant: Any, law: Any, driver: str, rack: str, identifier: str, source: str = "") -> bytes:
    """The FMU (zip bytes) of the full plant with ``law`` in the loop (None: ``i_tgt`` an input)."""
    from ceps_ctrl import fmu
    from plant.ceps import ceps_model, state_scales
    from plant.sensors import channels
    from studies.runner import closed_loop_for

    opts = fmu_options()
    if law is not None:
        cl = closed_loop_for(plant, law, driver, opts, rack)
        extra = {"pc": law.pc, "pc_specs": fmu.parameter_specs(law.params), "xc0": law.xc0()}
        what = f"assist law {law.name} in the loop"
    else:
        cl = fmu.sensor_loop(ceps_model(driver, rack), channels(plant), opts)
        extra, what = {}, "motor current target i_tgt as an input"
    m = cl.plant
    return fmu.build(
        cl, m.pvec(plant), fmu.parameter_specs(plant), m.vector("state", state_scales(plant, m)), identifier,
        description=f"C-EPS plant ({driver} port, rack {rack}; {what}), parameters {source or 'shipped'}",
        **extra,
    )  # fmt: skip


def fmu_options() -> Any:
    """The integration settings of the FMU's plant: those of the sine-steer scenario (the benchmark's)."""
    from studies import scenario

    sc = scenario.load(Path(__file__).with_name("scenarios") / "sine_steer.toml")
    return scenario.sim_options(sc)
