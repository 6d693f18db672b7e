"""The compiled closed loop as an FMI 2.0 co-simulation FMU (binary for linux64 and C sources).

The FMU is built from the project's own generated C, the same functions the closed-loop
simulator compiles (:class:`ceps_ctrl.closed_loop.ClosedLoop`): the discrete part (sensors and
law at a sample instant), one Rosenbrock step of the plant with its error estimate, and the
plant's outputs, driven by ``fmu_driver.c`` (its docstring: sample instants every ``Ts``, the
step control of ``cl_driver.c`` between them). Two of them are rewritten for speed without
changing a result: the step with its repeated and purely parametric terms evaluated once
(:func:`split_step`), the discrete part without the plant outputs it would compute a second time
(:func:`without_outputs`). Without a law, the discrete part is the sensors alone
(:func:`sensor_loop`) and the motor current target is an input of the FMU.

``modelDescription.xml`` declares, each with its name, unit and description:

* inputs: the plant's exogenous inputs (driver torque or wheel angle, rack force, vehicle
  speed; the current target without a law), held over a communication step;
* outputs: the plant's outputs, the sensor samples (channel names) and the law's outputs
  (``ctrl.<name>``);
* parameters, tunable start values: every plant parameter (dotted name), every law parameter
  (``law.<name>``), and ``integrator.rtol`` (relative tolerance, absolute ``rtol * scale``).

The sensors carry no noise in the FMU (``w = 0``; quantisation and rates as in the set): a
co-simulation step is reproducible. The plant starts at rest at ``t = 0``.
"""

from __future__ import annotations

import hashlib
import io
import warnings
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import casadi as ca
import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.closed_loop import Channel, ClosedLoop, SimOptions
from ceps_ctrl.codegen import compiled_with_driver, solver_libraries
from ceps_ctrl.errors import CepsError
from ceps_ctrl.integrators import tableau
from ceps_ctrl.model import DiscreteModel, Model, Signal

_DRIVER = Path(__file__).with_name("fmu_driver.c")
GENERATION_TOOL = "ceps-ctrl"


def sensor_loop(plant: Model, channels: Sequence[Channel], options: SimOptions) -> ClosedLoop:
    """The closed loop of ``plant`` whose discrete part is the sensors alone: a stateless model that
    reads every channel and outputs nothing the plant takes, so the motor current target stays an
    exogenous input. Its sample time is that of the fastest channel [s]."""
    Ts = 1.0 / max(c.rate for c in channels)
    sigs = tuple(
        Signal(c.name, plant.unit("output", c.source), f"sensor sample of {c.source}") for c in channels
    )

    def update(xc: Any, m: Any, p: Any) -> tuple[dict, dict]:
        return {}, {}

    echo = DiscreteModel("sensors", (), sigs, (), _NoParams, update, Ts)
    return ClosedLoop(plant, echo, list(channels), options)


@dataclass(frozen=True)
class _NoParams:
    """The sensor loop's (empty) parameter set."""


def split_step(step: ca.Function) -> tuple[ca.Function, ca.Function]:
    """The Rosenbrock step ``(x, u, p, h) -> (x_next, err)`` as ``pp = par(p)`` and
    ``(x, u, p, pp, h) -> (x_next, err)``: the terms that depend on the parameters alone
    (the trigonometry of the column's joint angles, ratios of masses and stiffnesses), which
    every stage of every step would otherwise evaluate again, computed once per parameter set.

    Both are built from ``step``'s own expression: each repeated subexpression is merged first
    (``casadi.cse``: the Jacobian shares terms with ``f``, each stage repeats those of the
    parameters), then the purely parametric ones are cut out (``casadi.extract_parametric``).
    Merging identical operations on identical operands and evaluating them earlier changes no
    result: the outputs are ``step``'s bit for bit.
    """
    args = step.sx_in()
    ip = step.name_in().index("p")
    expr, pp_syms, pp_vals = ca.extract_parametric(ca.cse(step.call(args)), args[ip])
    pp = ca.veccat(*pp_syms) if pp_syms else ca.SX(0, 1)
    vals = ca.veccat(*pp_vals) if pp_vals else ca.SX(0, 1)
    par = ca.Function(f"{step.name()}_par", [args[ip]], [vals], ["p"], ["pp"])
    names = step.name_in()
    fast = ca.Function(step.name(), [*args[: ip + 1], pp, *args[ip + 1 :]], expr,
                       [*names[: ip + 1], "pp", *names[ip + 1 :]], step.name_out())  # fmt: skip
    return par, fast


def without_outputs(fn: ca.Function, drop: Sequence[str]) -> ca.Function:
    """``fn`` without its outputs ``drop``, and without the work that only they need.

    The closed loop's discrete part returns the plant's outputs at the sample instant
    (``y``, a second evaluation of ``h``); the FMU's outputs are those at the end of each
    communication step, so there they would be computed and overwritten. ``fn``'s graph is
    inlined so that the evaluations the kept outputs do not depend on are left out; the kept
    outputs are ``fn``'s, the same operations.
    """
    args = fn.mx_in() if fn.is_a("MXFunction") else fn.sx_in()
    outs = fn.call(args, True, False)
    keep = [n for n in fn.name_out() if n not in drop]
    return ca.Function(fn.name(), args, [outs[fn.name_out().index(n)] for n in keep], fn.name_in(), keep)


def _c_array(name: str, ctype: str, values: Sequence[Any]) -> str:
    vals = list(values) or [0]
    body = ", ".join(repr(float(v)) if ctype == "double" else str(int(v)) for v in vals)
    return f"static const {ctype} {name}[{len(vals)}] = {{{body}}};"


def _guid(*parts: str) -> str:
    h = hashlib.sha256("\0".join(parts).encode()).hexdigest()
    return f"{{{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}}}"


def _model_header(
    cl: ClosedLoop, names: dict[str, str], guid: str, p: np.ndarray, pc: np.ndarray, xc0: np.ndarray,
    x_scale: np.ndarray, y_out: list[int], exo0: np.ndarray, npp: int,
) -> str:  # fmt: skip
    """``fmu_model.h``: the generated functions' names, sizes, start values and settings."""
    pl, ct, opt = cl.plant, cl.controller, cl.options
    usrc = [cl.exogenous.index(n) if n in cl.exogenous else -1 - cl.commands.index(n) for n in pl.input_names]
    every = cl._sensor_every(ct.Ts)
    lines = [
        "/* fmu_model.h: the model data of this FMU, written by ceps-ctrl (ceps_ctrl/fmu.py). */",
        "#ifndef FMU_MODEL_H", "#define FMU_MODEL_H",
    ]  # fmt: skip
    for macro, fname in names.items():
        lines += [
            f"#ifndef {macro}",
            f"#define {macro} {fname}",
            f"#define {macro}_WORK {fname}_work",
            "#endif",
        ]
    dims = {
        "FMU_NX": pl.nx, "FMU_NU": pl.nu, "FMU_NY": pl.ny, "FMU_NYOUT": len(y_out), "FMU_NXC": len(ct.states),
        "FMU_NCH": len(cl.channels), "FMU_NEXO": len(cl.exogenous), "FMU_NCY": len(ct.outputs),
        "FMU_NP": len(p), "FMU_NPC": len(pc), "FMU_NPP": npp, "FMU_MAX_STEPS": opt.max_steps,
    }  # fmt: skip
    lines += [f"#define {k} {v}" for k, v in dims.items()]
    lines += [
        f"#define FMU_TS {ct.Ts!r}  /* sample time [s] */",
        f"#define FMU_Q {float(tableau(opt.method).embedded_order + 1)!r}  /* error estimate O(h^q) */",
        f"#define FMU_H_MIN {opt.h_min!r}  /* smallest step [s] */",
        f"#define FMU_RTOL0 {opt.rtol!r}  /* relative tolerance (start value) */",
        f'#define FMU_GUID "{guid}"',
        _c_array("FMU_P0", "double", p),
        _c_array("FMU_PC0", "double", pc),
        _c_array("FMU_XC0", "double", xc0),
        _c_array("FMU_EXO0", "double", exo0),
        _c_array("FMU_SCALE", "double", x_scale),
        _c_array("FMU_USRC", "int", usrc),
        _c_array("FMU_EVERY", "long long", every),
        _c_array("FMU_YOUT", "int", y_out),
        "#endif",
    ]
    return "\n".join(lines) + "\n"


def _unit_definitions(units: set[str]) -> str:
    rows = "".join(f"    <Unit name={quoteattr(u)}/>\n" for u in sorted(units))
    return f"  <UnitDefinitions>\n{rows}  </UnitDefinitions>\n"


def _variable(name: str, vr: int, desc: str, causality: str, variability: str, unit: str, start: Any) -> str:
    start_attr = "" if start is None else f" start={quoteattr(repr(float(start)))}"
    unit_attr = f" unit={quoteattr(unit)}" if unit else ""
    return (
        f'    <ScalarVariable name={quoteattr(name)} valueReference="{vr}" description={quoteattr(desc)}'
        f' causality="{causality}" variability="{variability}">\n'
        f"      <Real{unit_attr}{start_attr}/>\n    </ScalarVariable>\n"
    )


def build(
    cl: ClosedLoop,
    p: np.ndarray,
    p_specs: Sequence[tuple[str, Any]],
    x_scale: np.ndarray,
    identifier: str,
    pc: np.ndarray | None = None,
    pc_specs: Sequence[tuple[str, Any]] = (),
    xc0: np.ndarray | None = None,
    description: str = "",
) -> bytes:
    """The FMU of closed loop ``cl`` (module docstring) as the bytes of its zip file.

    Args:
        cl: the closed loop (plant, sensors, law or :func:`sensor_loop`).
        p, p_specs: the plant's parameter vector and its ``(name, Spec)`` list (model order).
        x_scale: typical magnitude of each plant state (absolute tolerance ``rtol * x_scale``).
        identifier: the FMU's model identifier (a C identifier; the binary's name).
        pc, pc_specs, xc0: the law's parameter vector, its specs and initial state.
    Raises:
        CepsError: an identifier that is not a C identifier, or a failing compilation.
    """
    if not identifier.isidentifier() or not identifier.isascii():
        raise CepsError(f"FMU identifier {identifier!r}: a C identifier (letters, digits, _)")
    pl, ct = cl.plant, cl.controller
    pc = np.zeros(0) if pc is None else np.asarray(pc, float)
    xc0 = np.zeros(len(ct.states)) if xc0 is None else np.asarray(xc0, float)
    p = np.asarray(p, float)
    par, step = split_step(cl.step)
    functions = {
        "FMU_DISC": without_outputs(cl.discrete_part, ("y",)),
        "FMU_PAR": par,
        "FMU_STEP": step,
        "FMU_OUT": pl.h,
    }
    names = {m: f.name() for m, f in functions.items()}
    noisy = [c.name for c in cl.channels if p[pl.param_names.index(c.std_param)] != 0]
    if noisy:
        warnings.warn(
            f"FMU {identifier}: the sensors {', '.join(noisy)} have noise in the parameter set; the FMU's "
            "sensors carry none (its runs are reproducible), quantisation and rates stay",
            stacklevel=2,
        )
    # an output that is an input passed through (v_veh) is declared once, as the input
    y_out = [i for i, n in enumerate(pl.output_names) if n not in pl.input_names]
    exo0 = np.zeros(len(cl.exogenous))
    gen = ca.CodeGenerator(f"{identifier}_casadi.c", {"with_header": False})
    for fn in functions.values():
        gen.add(fn)
    gen_c = gen.dump()
    guid = _guid(gen_c, repr(p.tolist()), repr(pc.tolist()), identifier)
    header = _model_header(
        cl, names, guid, p, pc, xc0, np.asarray(x_scale, float), y_out, exo0, par.size1_out(0)
    )
    driver = _DRIVER.read_text()
    # the binary: the simulator's own compilation of the same functions (cached), with the model
    # data in the driver's unit so that the cache key covers it
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        combined = Path(tmp) / "fmu_driver.c"
        combined.write_text(driver.replace('#include "fmu_model.h"', header))
        so = compiled_with_driver(functions, combined, f"fmu_{identifier}", verbose=False)
        binary = so.read_bytes()
    xml = _model_description(cl, identifier, guid, description, p, p_specs, pc, pc_specs, y_out, exo0)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml)
        z.writestr(f"binaries/linux64/{identifier}.so", binary)
        z.writestr("sources/fmu_driver.c", driver)
        z.writestr("sources/fmu_model.h", header)
        z.writestr(f"sources/{identifier}_casadi.c", gen_c)
        z.writestr("documentation/index.html", _documentation(identifier, description, gen_c))
    return buf.getvalue()


def _documentation(identifier: str, description: str, gen_c: str) -> str:
    libs = solver_libraries(gen_c)
    extra = (
        "<p>The generated code includes a QP solver library: compile against its headers and link "
        f"it ({' '.join(a for a in libs if not a.startswith('-I'))}).</p>"
        if libs
        else ""
    )
    return (
        f"<html><body><h1>{identifier}</h1><p>{description}</p>"
        "<p>Written by ceps-ctrl. Build from source: <code>cc -O2 -fPIC -shared sources/fmu_driver.c "
        f"sources/{identifier}_casadi.c -o {identifier}.so -lm</code>.</p>{extra}</body></html>"
    )


def _model_description(
    cl: ClosedLoop, identifier: str, guid: str, description: str, p: np.ndarray,
    p_specs: Sequence[tuple[str, Any]], pc: np.ndarray, pc_specs: Sequence[tuple[str, Any]],
    y_out: list[int], exo0: np.ndarray,
) -> str:  # fmt: skip
    pl, ct = cl.plant, cl.controller
    if len(p_specs) != len(p) or len(pc_specs) != len(pc):
        raise CepsError("FMU: the parameter names do not match the parameter vectors")
    rows: list[str] = []
    units: set[str] = set()
    outputs: list[int] = []

    def add(name: str, desc: str, causality: str, variability: str, unit: str, start: Any) -> None:
        unit = "" if unit in ("", "1") else unit
        if unit:
            units.add(unit)
        rows.append(_variable(name, len(rows), desc, causality, variability, unit, start))
        if causality == "output":
            outputs.append(len(rows))

    for j, n in enumerate(cl.exogenous):
        s = pl.signals("input")[pl.index("input", n)]
        add(n, s.doc, "input", "continuous", s.unit, exo0[j])
    for i in y_out:
        s = pl.outputs[i]
        add(s.name, s.doc, "output", "continuous", s.unit, None)
    for c in cl.channels:
        add(c.name, f"sensor sample of {c.source} (held between samples)", "output", "continuous",
            pl.unit("output", c.source), None)  # fmt: skip
    for s in ct.outputs:
        add(f"ctrl.{s.name}", f"law: {s.doc} (held between samples)", "output", "continuous", s.unit, None)
    for (n, spec), v in zip(p_specs, p, strict=True):
        add(n, spec.doc, "parameter", "tunable", spec.unit, v)
    for (n, spec), v in zip(pc_specs, pc, strict=True):
        add(f"law.{n}", spec.doc, "parameter", "tunable", spec.unit, v)
    add("integrator.rtol", "relative tolerance of the plant's step control (absolute: rtol * state scale)",
        "parameter", "tunable", "1", cl.options.rtol)  # fmt: skip
    unknowns = "".join(f'      <Unknown index="{i}"/>\n' for i in outputs)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(identifier)} guid="{guid}"'
        f' description={quoteattr(description)} generationTool="{GENERATION_TOOL}"'
        ' variableNamingConvention="flat" numberOfEventIndicators="0">\n'
        f'  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="true"'
        ' canNotUseMemoryManagementFunctions="false">\n'
        "    <SourceFiles>\n"
        '      <File name="fmu_driver.c"/>\n'
        f'      <File name="{identifier}_casadi.c"/>\n'
        "    </SourceFiles>\n"
        "  </CoSimulation>\n"
        f"{_unit_definitions(units) if units else ''}"
        f'  <DefaultExperiment startTime="0" stopTime="10" stepSize="{ct.Ts!r}"/>\n'
        "  <ModelVariables>\n"
        f"{''.join(rows)}"
        "  </ModelVariables>\n"
        "  <ModelStructure>\n"
        f"    <Outputs>\n{unknowns}    </Outputs>\n"
        f"    <InitialUnknowns>\n{unknowns}    </InitialUnknowns>\n"
        "  </ModelStructure>\n"
        "</fmiModelDescription>\n"
    )


def parameter_specs(params: Any) -> list[tuple[str, Any]]:
    """``(name, Spec)`` of each float leaf of a parameter object (its vector's order)."""
    return param_sets.float_leaves(type(params), params)
