"""C99 source of a discrete model's step, with an ``init``/``step`` API for an ECU project.

A :class:`ceps_ctrl.model.DiscreteModel` ``xc[k+1], y[k] = F(xc[k], u[k], pc)`` (its CasADi
Function ``F``) is written as four files in one folder (``NAME`` the C prefix)::

    NAME.h                 the API: inputs, outputs and states by name, unit and sample time
    NAME.c                 the API's implementation (hand-written template, static memory)
    NAME_casadi.c, .h      CasADi's generated code of F (not edited)
    NAME_casadi_single.c   single precision only: includes NAME_casadi.c with float libm

The API is ``NAME_init()`` once, then ``NAME_step(&in, &out)`` every ``NAME_TS`` seconds:
``in`` holds the input samples, ``out`` receives the outputs of that sample, and the state
advances ``xc <- xc_next``. All memory is static (CasADi's work arrays are sized by the
generated header's ``*_SZ_*`` constants); there is no ``malloc`` and no recursion.

**Parameters**: ``baked`` substitutes the parameter vector into ``F`` before generation
(CasADi folds the constants: the smallest code), ``struct`` keeps it an input, filled from
one documented struct ``NAME_params`` (``NAME_params_design`` holds the design's values).

**Precision**: ``double``, or ``single`` throughout. CasADi's ``casadi_real = float`` alone
still calls the double functions (``sin``, ``exp``, ``tanh``) and writes unsuffixed (double)
constants, which an FPU without double precision (Cortex-M4F) runs in software. The single
build therefore compiles ``NAME_casadi_single.c``, a translation unit that includes
``<math.h>``, maps each libm function the generated code calls to its ``float`` variant
(``#define sin(x) sinf(x)``) and then includes the generated file unchanged, with GCC's
``-fsingle-precision-constant`` (:data:`SINGLE_FLAGS`) so that its constants are float too.
:func:`double_symbols` lists the double-precision libm functions an object still references
(``nm -u``); for the single build that list is empty.

Flags: CasADi's generated code compiles with ``-std=c99 -Wall -Werror -pedantic``
(:data:`GENERATED_FLAGS`; it has unused parameters, so not ``-Wextra``); the hand-written
``NAME.c`` also with ``-Wextra -Wconversion`` (:data:`WRAPPER_FLAGS`).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.codegen import SOLVER_LIBRARIES
from ceps_ctrl.errors import CepsError
from ceps_ctrl.model import DiscreteModel, Signal

PRECISIONS = ("double", "single")
PARAMETER_MODES = ("baked", "struct")

GENERATED_FLAGS = ("-std=c99", "-Wall", "-Werror", "-pedantic")
WRAPPER_FLAGS = GENERATED_FLAGS + ("-Wextra", "-Wconversion")
# unsuffixed constants are float; -Wdouble-promotion turns any remaining float -> double
# promotion (which would run in software on a single-precision FPU) into an error
SINGLE_FLAGS = ("-fsingle-precision-constant", "-Wdouble-promotion")

# C99 <math.h> functions of one or two real arguments that CasADi's generated code may call;
# each has a float variant NAMEf
LIBM = (
    "acos", "acosh", "asin", "asinh", "atan", "atan2", "atanh", "cbrt", "ceil", "copysign", "cos",
    "cosh", "erf", "erfc", "exp", "exp2", "expm1", "fabs", "fdim", "floor", "fmax", "fmin", "fmod",
    "hypot", "log", "log10", "log1p", "log2", "pow", "remainder", "round", "sin", "sinh", "sqrt",
    "tan", "tanh", "trunc",
)  # fmt: skip
_CALL = re.compile(r"\b(" + "|".join(LIBM) + r")(f?)\s*\(")
_COMMENT = re.compile(r"/\*.*?\*/|//[^\n]*", re.S)
_IDENT = re.compile(r"[^0-9A-Za-z_]+")


def c_identifier(name: str) -> str:
    """A signal or parameter name as a C identifier: every run of other characters becomes ``_``
    (``boost.T_assist[0][1]`` -> ``boost_T_assist_0_1``)."""
    s = _IDENT.sub("_", name).strip("_")
    return s if s and not s[0].isdigit() else f"_{s}"


@dataclass(frozen=True)
class CLaw:
    """An exported step: the files (name -> text) and what the header documents.

    Attributes:
        name: the C prefix of every symbol.
        precision: ``double`` or ``single``; parameters: ``baked`` or ``struct``.
        files: file name -> C text (``write`` puts them in a folder).
        sources: the files to compile, in this precision (the generated one through its
            single-precision unit when ``single``).
        libm: the libm functions the step calls (their float variants when ``single``).
        solver_headers: headers of external QP solver libraries the generated code includes.
        Ts: sample time [s]; inputs, outputs, states: the signals in C order.
    """

    name: str
    precision: str
    parameters: str
    files: dict[str, str]
    sources: tuple[str, ...]
    libm: tuple[str, ...]
    solver_headers: tuple[str, ...]
    Ts: float
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    states: tuple[Signal, ...]
    param_names: tuple[str, ...] = field(default=())

    @property
    def real(self) -> str:
        return "float" if self.precision == "single" else "double"

    def write(self, folder: str | Path) -> list[Path]:
        """Write the files into ``folder`` (created); returns their paths."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        for fname, text in self.files.items():
            path = out / fname
            path.write_text(text)
            paths.append(path)
        return paths

    def flags(self, source: str) -> tuple[str, ...]:
        """The warning and precision flags ``source`` is built with (module docstring)."""
        base = WRAPPER_FLAGS if source == f"{self.name}.c" else GENERATED_FLAGS
        return base + (SINGLE_FLAGS if self.precision == "single" else ())


def _libm_calls(source: str) -> list[str]:
    """The libm functions ``source`` calls (name with its ``f`` suffix if any), comments ignored."""
    code = _COMMENT.sub("", source)
    return sorted({m.group(1) + m.group(2) for m in _CALL.finditer(code)})


def _literal(v: float, real: str) -> str:
    """``v`` as a C constant of type ``real`` (shortest round-trip decimal)."""
    if not np.isfinite(v):
        raise CepsError(f"the exported value {v} is not finite; C constants must be finite")
    text = repr(float(v))
    if "e" not in text and "." not in text:
        text += ".0"
    return text + ("f" if real == "float" else "")


def _array(values: Sequence[float], real: str, per_line: int = 4) -> str:
    items = [_literal(v, real) for v in values] or [_literal(0.0, real)]
    rows = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    return "{\n  " + ",\n  ".join(rows) + "\n}"


def _signal_lines(sigs: Sequence[Signal], real: str) -> str:
    return "\n".join(f"  {real} {c_identifier(s.name)};  /* [{s.unit}] {s.doc} */" for s in sigs)


def _check_unique(kind: str, names: Sequence[str]) -> None:
    ids = [c_identifier(n) for n in names]
    seen: dict[str, str] = {}
    for n, i in zip(names, ids, strict=True):
        if i in seen:
            raise CepsError(f"{kind} {seen[i]!r} and {n!r} map to the same C name {i!r}")
        seen[i] = n


def _step_function(model: DiscreteModel, pc: np.ndarray, fname: str, baked: bool) -> ca.Function:
    """``F`` with the parameters substituted (``baked``) or kept as the third input."""
    nx, nu = len(model.states), len(model.inputs)
    xc, u = ca.SX.sym("xc", nx), ca.SX.sym("u", nu)
    if baked:
        xn, y = model.F(xc, u, ca.DM(pc))
        return ca.Function(fname, [xc, u], [xn, y], ["xc", "u"], ["xc_next", "y"])
    p = ca.SX.sym("p", len(pc))
    xn, y = model.F(xc, u, p)
    return ca.Function(fname, [xc, u, p], [xn, y], ["xc", "u", "p"], ["xc_next", "y"])


def _generate(fn: ca.Function, stem: str, real: str, folder: Path) -> tuple[str, str, dict[str, ca.Function]]:
    """CasADi's C and header of ``fn`` as ``stem.c`` / ``stem.h`` (texts), with the QP solvers that ``fn``
    calls through their status wrappers (:func:`ceps_ctrl.codegen.with_status`) generated beside it;
    the wrappers (name -> QP Function) are returned for :func:`_status_units`."""
    from ceps_ctrl.codegen import status_wrappers

    gen = ca.CodeGenerator(f"{stem}.c", {"casadi_real": real, "casadi_int": "int", "with_header": True})
    gen.add(fn)
    wrappers = status_wrappers([fn])
    for qp in {qp.name(): qp for qp in wrappers.values()}.values():
        gen.add(qp)
    gen.generate(str(folder) + "/")
    return (folder / f"{stem}.c").read_text(), (folder / f"{stem}.h").read_text(), wrappers


def _status_units(name: str, wrappers: dict[str, ca.Function], real: str) -> dict[str, str]:
    """One C unit per QP status wrapper (``qp_status.c``, shipped as ``NAME_qp_status.c``) in the exported
    code's types: the wrapper returns a failed QP's status as data (the exported step then reports
    it), with no edit of the generated code."""
    from ceps_ctrl.codegen import STATUS_SOURCE

    if not wrappers:
        return {}
    out = {f"{name}_qp_status.c": STATUS_SOURCE.read_text()}
    for w, qp in sorted(wrappers.items()):
        out[f"{w}.c"] = (f"#define QP {qp.name()}\n#define TOL {w}\n#define QP_STATUS_INT int\n"
                         f"#define QP_STATUS_REAL {real}\n#include \"{name}_qp_status.c\"\n")  # fmt: skip
    return out


def export_law(
    model: DiscreteModel,
    params: Any,
    xc0: np.ndarray,
    name: str,
    precision: str = "double",
    parameters: str = "baked",
    title: str = "",
) -> CLaw:
    """The C files of ``model``'s step with parameter set ``params`` from state ``xc0``.

    Args:
        model: the discrete model (named signals, ``Ts`` [s], ``F``).
        params: its parameter object (``model.param_cls``): the values baked in, or those of
            ``NAME_params_design``.
        xc0: the initial state ``NAME_init`` sets (model order).
        name: C prefix of every symbol (a C identifier).
        precision: ``double`` or ``single``; parameters: ``baked`` or ``struct``.
        title: one line for the header's first comment.

    Raises:
        CepsError: an unknown precision or mode, a name that is not a C identifier, a single
            precision build of code that includes a double-precision solver library.
    """
    import tempfile

    if precision not in PRECISIONS:
        raise CepsError(f"precision {precision!r}: allowed {', '.join(PRECISIONS)}")
    if parameters not in PARAMETER_MODES:
        raise CepsError(f"parameters {parameters!r}: allowed {', '.join(PARAMETER_MODES)}")
    if c_identifier(name) != name:
        raise CepsError(f"C name {name!r}: letters, digits and _ only, not starting with a digit")
    real = "float" if precision == "single" else "double"
    pc = model.pvec(params)
    xc0 = np.asarray(xc0, dtype=float).ravel()
    if xc0.size != len(model.states):
        raise CepsError(f"{name}: initial state has {xc0.size} entries, the model {len(model.states)} states")
    for kind, sigs in (("input", model.inputs), ("output", model.outputs), ("state", model.states)):
        _check_unique(kind, [s.name for s in sigs])
    specs = param_sets.float_leaves(type(params), params)
    if parameters == "struct":
        _check_unique("parameter", [n for n, _ in specs])
    fname = f"{name}_F"
    fn = _step_function(model, pc, fname, parameters == "baked")
    with tempfile.TemporaryDirectory() as tmp:
        gen_c, gen_h, wrappers = _generate(fn, f"{name}_casadi", real, Path(tmp))
    solver_headers = tuple(h for h in SOLVER_LIBRARIES if f"#include <{h}>" in gen_c)
    if solver_headers and precision == "single":
        raise CepsError(
            f"{name}: the generated code calls {', '.join(solver_headers)} (a double-precision QP solver "
            "library); a single-precision export needs a self-contained solver (qrqp)"
        )
    calls = _libm_calls(gen_c)
    libm = tuple(sorted({c if c.endswith("f") and c[:-1] in LIBM else (c + "f" if real == "float" else c)
                         for c in calls}))  # fmt: skip
    units = _status_units(name, wrappers, real)
    files = {f"{name}_casadi.c": gen_c, f"{name}_casadi.h": gen_h, **units}
    sources = [f"{name}.c", f"{name}_casadi.c", *(u for u in units if u != f"{name}_qp_status.c")]
    if precision == "single":
        files[f"{name}_casadi_single.c"] = _single_unit(name, [c for c in calls if c in LIBM])
        sources[1] = f"{name}_casadi_single.c"
    law = CLaw(
        name=name, precision=precision, parameters=parameters, files={}, sources=tuple(sources), libm=libm,
        solver_headers=solver_headers, Ts=model.Ts, inputs=model.inputs, outputs=model.outputs,
        states=model.states, param_names=tuple(n for n, _ in specs),
    )  # fmt: skip
    header = _header(law, title, specs, gen_h)
    wrapper = _wrapper(law, xc0, pc, specs)
    files = {f"{name}.h": header, f"{name}.c": wrapper, **files}
    return CLaw(**{**law.__dict__, "files": files})


def _single_unit(name: str, calls: Sequence[str]) -> str:
    args = {c: ", ".join("xy"[: 2 if c in _TWO_ARGS else 1]) for c in calls}
    maps = "\n".join(f"#define {c}({a}) {c}f({a})" for c, a in args.items())
    return f"""/* {name}_casadi_single.c: CasADi's generated {name}_casadi.c in single precision throughout.
 *
 * Compile this file instead of {name}_casadi.c, with -fsingle-precision-constant (GCC) so
 * that the generated code's unsuffixed constants are float. The libm functions the generated
 * code calls are mapped to their float variants here, after <math.h> has declared both; the
 * generated file itself is included unchanged (its own #include <math.h> is then a no-op).
 */
#include <math.h>

{maps}

#include "{name}_casadi.c"
"""


_TWO_ARGS = {"atan2", "copysign", "fdim", "fmax", "fmin", "fmod", "hypot", "pow", "remainder"}


def _header(law: CLaw, title: str, specs: list[tuple[str, Any]], gen_h: str) -> str:
    n, real, up = law.name, law.real, law.name.upper()
    rate = 1.0 / law.Ts
    libm = ", ".join(law.libm) or "none"
    solver = (
        f"\n * The generated code includes {', '.join(law.solver_headers)}: link that QP solver's library."
        "\n *"
        if law.solver_headers
        else ""
    )
    state_enum = ",\n".join(f"  {up}_X_{c_identifier(s.name)} = {i}" for i, s in enumerate(law.states))
    state_doc = "\n".join(f" *   {c_identifier(s.name)} [{s.unit}] {s.doc}" for s in law.states)
    build = " ".join(law.sources)
    single = " -fsingle-precision-constant" if law.precision == "single" else ""
    if law.parameters == "struct":
        fields = "\n".join(
            f"  {real} {c_identifier(nm)};  /* [{s.unit}] {s.doc} ({nm}) */" for nm, s in specs
        )
        params_decl = f"""
/* The parameter set, one field per value (SI units as given). {n}_params_design holds the
 * design's values; pass another set to {n}_init to run with it. */
typedef struct {{
{fields}
}} {n}_params;

extern const {n}_params {n}_params_design;
"""
        init_decl = (
            f"/* Sets the state to its initial value and the parameters to *p (NULL: the design's).\n"
            f" * Call once before the first {n}_step, and again to restart. */\n"
            f"void {n}_init(const {n}_params* p);"
        )
    else:
        params_decl = ""
        init_decl = (
            f"/* Sets the state to its initial value (the design's parameters are compiled in).\n"
            f" * Call once before the first {n}_step, and again to restart. */\n"
            f"void {n}_init(void);"
        )
    return f"""/* {n}.h: {title or n} ({law.precision} precision, parameters {law.parameters}).
 *
 * Call {n}_init() once at start-up, then {n}_step() every {up}_TS = {law.Ts:g} s
 * ({rate:g} Hz) with the newest sample of every input; apply the outputs at once.
 * Inputs, outputs and state are SI values in the units given.
 *
 * Build: compile {build} (C99){single}; no malloc, no recursion, all memory
 * static ({up}_STATIC_BYTES bytes of work and state arrays).
 * libm functions called: {libm}.{solver}
 *
 * State (read with {n}_state(), indices {up}_X_*):
{state_doc}
 */
#ifndef {up}_H
#define {up}_H

#ifdef __cplusplus
extern "C" {{
#endif

#define {up}_TS {_literal(law.Ts, "double")}  /* sample time [s] */
#define {up}_NX {len(law.states)}  /* states */
#define {up}_STATIC_BYTES {_static_bytes(law, gen_h)}

typedef {real} {n}_real;

/* Input samples of one step. */
typedef struct {{
{_signal_lines(law.inputs, real)}
}} {n}_inputs;

/* Outputs of one step. */
typedef struct {{
{_signal_lines(law.outputs, real)}
}} {n}_outputs;

enum {{
{state_enum}
}};
{params_decl}
{init_decl}

/* One step: reads *in, writes *out, advances the state. Returns 0; a nonzero value is an
 * error reported by the generated code (e.g. a QP solver failure), when *out is not
 * written and the state is not advanced. */
int {n}_step(const {n}_inputs* in, {n}_outputs* out);

/* The current state ({up}_NX values, indices {up}_X_*). */
const {real}* {n}_state(void);

#ifdef __cplusplus
}}
#endif

#endif
"""


def _work_sizes(gen_h: str, fname: str) -> dict[str, int]:
    out = {}
    for k in ("ARG", "RES", "IW", "W"):
        m = re.search(rf"#define {fname}_SZ_{k} (\d+)", gen_h)
        if m is None:
            raise CepsError(f"the generated header lacks {fname}_SZ_{k}")
        out[k] = int(m.group(1))
    return out


def _static_bytes(law: CLaw, gen_h: str) -> int:
    """Bytes of the wrapper's static arrays on a 32-bit target (pointers and ints 4 bytes)."""
    sz = _work_sizes(gen_h, f"{law.name}_F")
    r = 4 if law.precision == "single" else 8
    nx, nu, ny, npar = len(law.states), len(law.inputs), len(law.outputs), len(law.param_names)
    reals = 2 * max(nx, 1) + nu + ny + sz["W"] + 1 + (npar if law.parameters == "struct" else 0)
    return r * reals + 4 * (sz["ARG"] + sz["RES"] + sz["IW"] + 1)


def _wrapper(law: CLaw, xc0: np.ndarray, pc: np.ndarray, specs: list[tuple[str, Any]]) -> str:
    n, real, up, F = law.name, law.real, law.name.upper(), f"{law.name}_F"
    nx = max(len(law.states), 1)
    struct = law.parameters == "struct"
    u_in = "\n".join(f"  u[{i}] = in->{c_identifier(s.name)};" for i, s in enumerate(law.inputs))
    y_out = "\n".join(f"  out->{c_identifier(s.name)} = y[{i}];" for i, s in enumerate(law.outputs))
    if struct:
        copy = "\n".join(f"  pv[{i}] = p->{c_identifier(nm)};" for i, (nm, _) in enumerate(specs))
        design = ",\n".join(
            f"  {_literal(v, real)}  /* {c_identifier(nm)} */" for (nm, _), v in zip(specs, pc, strict=True)
        )
        params_part = f"""
const {n}_params {n}_params_design = {{
{design}
}};

static casadi_real pv[{max(len(specs), 1)}];
"""
        init = f"""void {n}_init(const {n}_params* p) {{
  int i;
  if (p == 0) p = &{n}_params_design;
{copy}
  for (i = 0; i < {up}_NX; ++i) xc[i] = xc0[i];
  mem = {F}_checkout();
}}"""
        arg_p = "  arg[2] = pv;\n"
    else:
        params_part = ""
        init = f"""void {n}_init(void) {{
  int i;
  for (i = 0; i < {up}_NX; ++i) xc[i] = xc0[i];
  mem = {F}_checkout();
}}"""
        arg_p = ""
    return f"""/* {n}.c: the {n}.h API over CasADi's generated {F} (static memory only). */
#include "{n}.h"
#include "{n}_casadi.h"

/* initial state */
static const casadi_real xc0[{nx}] = {_array(xc0, real)};

static casadi_real xc[{nx}], xc_next[{nx}];
static casadi_real u[{max(len(law.inputs), 1)}], y[{max(len(law.outputs), 1)}];
static const casadi_real* arg[{F}_SZ_ARG + 1];
static casadi_real* res[{F}_SZ_RES + 1];
static casadi_int iw[{F}_SZ_IW + 1];
static casadi_real w[{F}_SZ_W + 1];
static int mem;
{params_part}
{init}

int {n}_step(const {n}_inputs* in, {n}_outputs* out) {{
  int i;
{u_in}
  arg[0] = xc;
  arg[1] = u;
{arg_p}  res[0] = xc_next;
  res[1] = y;
  if ({F}(arg, res, iw, w, mem) != 0) return 1;
  for (i = 0; i < {up}_NX; ++i) xc[i] = xc_next[i];
{y_out}
  return 0;
}}

const {real}* {n}_state(void) {{
  return xc;
}}
"""


def double_symbols(obj: str | Path, nm: str = "nm") -> list[str]:
    """The double-precision libm functions (:data:`LIBM`) object ``obj`` references (``nm -u``).

    Raises:
        CepsError: ``nm`` is missing or fails.
    """
    tool = shutil.which(nm)
    if tool is None:
        raise CepsError(f"{nm} not found on PATH (binutils): needed to list an object's symbols")
    proc = subprocess.run([tool, "-u", str(obj)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise CepsError(f"{nm} -u {obj} failed: {proc.stderr.strip()}")
    names = {line.split()[-1] for line in proc.stdout.splitlines() if line.strip()}
    return sorted(n for n in names if n in LIBM)
