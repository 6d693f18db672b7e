"""Exported C of every law (ceps_ctrl.export_c), compiled as an ECU project compiles it, against the law.

The reference is the law's own CasADi Function evaluated by CasADi (the Python law), on sensor
sequences recorded from closed-loop runs (hands-off, Lissajous, weave; studies.sequences).
Every build uses the strict flags: the generated code ``-std=c99 -Wall -Werror -pedantic``, the
hand-written API also ``-Wextra -Wconversion`` (a warning fails the build, so the test).
"""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest
from quick_laws import NOISE, nmpc_params, quick_laws

from ceps_ctrl import export_c, export_host
from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import CepsError
from controllers import nmpc
from plant.ceps import load_params
from studies import sequences
from studies.cli import main

LAWS = ("map", "comp", "static", "lugre", "ekf", "nmpc")
OPT = "-O1"  # the tests compile for speed; the ECU check builds with -O2


@pytest.fixture(scope="module")
def plant():
    return param_sets.replace(load_params(), **NOISE)


@pytest.fixture(scope="module")
def laws(plant):
    return quick_laws(plant)


@pytest.fixture(scope="module")
def recorded(plant, laws):
    """The sequences of the map's closed loop: every sensor channel, so every law can read them."""
    return sequences.record(plant, laws["map"])


def _rel_error(Y: np.ndarray, R: np.ndarray) -> float:
    """Largest ``|Y - R|`` of each output over its magnitude ``max_k |R_k|`` on the sequence, at least 1
    in its SI unit (the NMPC's KKT residuals are rounding noise of 1e-19: no relative digits)."""
    scale = np.maximum(np.max(np.abs(R), axis=0), 1.0)
    return float(np.max(np.abs(Y - R) / scale))


@pytest.fixture(scope="module")
def builds(laws, tmp_path_factory):
    """Each law exported in double precision (parameters baked in) and compiled."""
    out = {}
    for name, law in laws.items():
        prefix = export_c.c_identifier(name)  # lugre-ff is no C identifier
        c = export_c.export_law(law.model, law.params, law.xc0(), prefix, "double", "baked", title=name)
        out[name] = (c, export_host.build(c, tmp_path_factory.mktemp(f"c_{name}"), OPT))
    return out


@pytest.mark.parametrize("name", LAWS)
def test_exported_law_matches_the_python_law_to_1e_9(laws, recorded, builds, name):
    """Every output at every sample of the three sequences, each from the law's initial state,
    within 1e-9 of the Python law relative to that output's magnitude over the sequence (at
    least 1 in its SI unit)."""
    law = laws[name]
    c, so = builds[name]
    m = law.model
    for seq in sequences.NAMES:
        U = sequences.inputs(recorded[seq], m.input_names)
        R = export_host.python_replay(m.F, law.xc0(), U, law.pc)
        Y = export_host.replay(so, c, U)
        assert Y.shape == R.shape and len(U) >= 500
        assert _rel_error(Y, R) <= 1e-9, seq


def test_replay_check_sees_a_changed_input(laws, recorded, builds):
    """The comparison can fail: one torque sample changed by one quantisation step (5 mN m) moves
    the map's current target far beyond 1e-9 of its magnitude."""
    law = laws["map"]
    c, so = builds["map"]
    U = sequences.inputs(recorded["lissajous"], law.model.input_names)
    R = export_host.python_replay(law.model.F, law.xc0(), U, law.pc)
    U2 = U.copy()
    U2[200, 0] += NOISE["sensors.T_tb.quant"]
    assert _rel_error(export_host.replay(so, c, U2), R) > 1e-6


@pytest.mark.parametrize("name", LAWS)
def test_static_memory_only(builds, name):
    """No object of the export references an allocator (``nm -u``): all memory is static."""
    c, so = builds[name]
    undefined = set()
    for src in c.sources:
        obj = so.parent / (src.rsplit(".", 1)[0] + ".o")
        proc = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True)
        undefined |= {ln.split()[-1] for ln in proc.stdout.splitlines() if ln.strip()}
    assert not undefined & {"malloc", "calloc", "realloc", "free"}


def test_header_documents_signals_rate_and_libm(builds, laws):
    """The static law's header names each input with its unit, the 1 ms sample time and tanh, the
    smoothed sign of its friction term (tanh(w / w_0), controllers.friction_ff)."""
    c, _ = builds["static"]
    h = c.files["static.h"]
    assert "#define STATIC_TS 0.001" in h
    for s in laws["static"].model.inputs:
        assert f"{s.name};  /* [{s.unit}]" in h
    assert "tanh" in h.split("libm functions called:")[1].splitlines()[0]


@pytest.mark.parametrize("name", ["static", "ekf"])
def test_single_precision_references_no_double_libm(laws, tmp_path, name):
    """The single-precision object calls only float libm functions (``nm -u``), where the double
    build of the same law calls the double ones (so the check can fail)."""
    law = laws[name]
    for prec in ("double", "single"):
        c = export_c.export_law(law.model, law.params, law.xc0(), name, prec)
        so = export_host.build(c, tmp_path / prec, OPT)
        obj = so.parent / (c.sources[1].rsplit(".", 1)[0] + ".o")
        found = export_c.double_symbols(obj)
        if prec == "double":
            assert "exp" in found and "sqrt" in found
        else:
            assert found == [] and "expf" in c.libm


def test_single_precision_follows_the_double_law(laws, recorded, tmp_path):
    """The float build of the EKF law on the Lissajous sequence stays within 1e-3 of the double
    law's current target (relative to its magnitude): float rounding (6e-8), not a wrong formula."""
    law = laws["ekf"]
    c = export_c.export_law(law.model, law.params, law.xc0(), "ekf", "single")
    so = export_host.build(c, tmp_path, OPT)
    U = sequences.inputs(recorded["lissajous"], law.model.input_names)
    R = export_host.python_replay(law.model.F, law.xc0(), U, law.pc)
    Y = export_host.replay(so, c, U)
    k = law.model.output_names.index("i_tgt")
    assert 1e-9 < _rel_error(Y[:, [k]], R[:, [k]]) <= 1e-3


def test_single_precision_refuses_a_double_qp_library(plant):
    """The NMPC with daqp (a double-precision library) cannot be exported in single precision;
    the message names the solver and the way out."""
    law = nmpc.law(nmpc_params(plant))
    with pytest.raises(CepsError, match="daqp.*qrqp"):
        export_c.export_law(law.model, law.params, law.xc0(), "nmpc", "single")


def test_nmpc_with_qrqp_in_single_precision_calls_float_functions_only(plant, tmp_path):
    law = nmpc.law(nmpc_params(plant, **{"qp.solver": "qrqp"}))
    c = export_c.export_law(law.model, law.params, law.xc0(), "nmpc", "single")
    so = export_host.build(c, tmp_path, "-O0")
    assert export_c.double_symbols(so.parent / "nmpc_casadi_single.o") == []


def test_parameter_struct_runs_the_set_it_is_given(laws, recorded, tmp_path):
    """With ``parameters = struct``, the design's struct gives the law, and a struct with the
    motor-speed damping doubled gives the law with that damping: the fields are in the order
    the step reads them."""
    law = laws["map"]
    m = law.model
    c = export_c.export_law(m, law.params, law.xc0(), "map", "double", "struct")
    assert "double damping_K_d;  /* [N*m*s/rad]" in c.files["map.h"]
    # a second entry point that runs with K_d doubled, through the documented struct
    extra = """
#include "map.h"
int map_replay_kd2(int n, const double* U, double* Y);
int map_replay_kd2(int n, const double* U, double* Y) {
  int k;
  map_params p = map_params_design;
  map_inputs in;
  map_outputs out;
  p.damping_K_d *= 2.0;
  map_init(&p);
  for (k = 0; k < n; ++k) {
    in.T_tb_s = U[3 * k]; in.theta_m_s = U[3 * k + 1]; in.v_veh_s = U[3 * k + 2];
    if (map_step(&in, &out)) return k + 1;
    Y[2 * k] = out.i_tgt; Y[2 * k + 1] = out.T_assist;
  }
  return 0;
}
"""
    c = export_c.CLaw(**{**c.__dict__, "files": {**c.files, "map_kd2.c": extra},
                   "sources": (*c.sources, "map_kd2.c")})  # fmt: skip
    so = export_host.build(c, tmp_path, OPT)
    U = sequences.inputs(recorded["lissajous"], m.input_names)
    assert (
        _rel_error(export_host.replay(so, c, U), export_host.python_replay(m.F, law.xc0(), U, law.pc))
        <= 1e-12
    )
    import ctypes

    lib = ctypes.CDLL(str(so))
    dbl = ctypes.POINTER(ctypes.c_double)
    Y = np.zeros((len(U), 2))
    Uc = np.ascontiguousarray(U)
    assert lib.map_replay_kd2(len(U), Uc.ctypes.data_as(dbl), Y.ctypes.data_as(dbl)) == 0
    kd2 = param_sets.replace(law.params, **{"damping.K_d": 2 * law.params.damping.K_d})
    R2 = export_host.python_replay(m.F, law.xc0(), U, m.pvec(kd2))
    R1 = export_host.python_replay(m.F, law.xc0(), U, law.pc)
    assert _rel_error(Y, R2) <= 1e-12 < _rel_error(R1, R2)


def test_cli_exports_a_law_from_its_toml(laws, tmp_path, capsys):
    """``export c map --tuning map.toml`` writes the four files with the parameters of the TOML
    (a changed boost limit appears in the generated constants)."""
    law = laws["map"]
    changed = param_sets.replace(law.params, T_max=33.25)
    toml = tmp_path / "map.toml"
    toml.write_text(param_sets.dump_toml(changed))
    out = tmp_path / "c"
    assert main(["export", "c", "map", "--tuning", str(toml), "--out", str(out)]) == 0
    # beside them, the folder's record of what ceps-ctrl wrote there (ceps_ctrl.results.OWNERSHIP)
    listed = sorted(p.name for p in out.iterdir())
    assert listed == [".ceps-ctrl-files.json", "map.c", "map.h", "map_casadi.c", "map_casadi.h"]
    consts = {
        abs(float(v))
        for v in re.findall(r"=(-?[0-9.]+(?:e[-+][0-9]+)?);", (out / "map_casadi.c").read_text())
    }
    assert 33.25 in consts  # the shipped map has no 33.25 anywhere
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, says",
    [
        (["export", "c", "lqr", "--out", "X"], "unknown law 'lqr'; known laws: map"),
        (
            ["export", "c", "map", "--precision", "half", "--out", "X"],
            "--precision 'half': allowed double, single",
        ),
        (
            ["export", "c", "map", "--parameters", "ram", "--out", "X"],
            "--parameters 'ram': allowed baked, struct",
        ),
        (["export", "c", "map", "--name", "2map", "--out", "X"], "--name '2map': a C identifier"),
    ],
)
def test_cli_refuses_bad_input_with_one_error_line(argv, says, tmp_path, capsys):
    argv = [a if a != "X" else str(tmp_path / "out") for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and says in err[0]
    assert not (tmp_path / "out").exists()
