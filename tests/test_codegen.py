"""C code generation: compiled Functions equal the symbolic ones, and the cache is reused by structure."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ceps_ctrl import codegen


def _fn(name: str, k: float) -> ca.Function:
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p")
    return ca.Function(name, [x, p], [ca.sin(x) * p + k * ca.sumsqr(x)])


def test_compiled_function_matches_symbolic(tmp_path, monkeypatch):
    monkeypatch.setenv("CEPS_CTRL_CACHE", str(tmp_path))
    f = _fn("cg_probe", 2.0)
    g = codegen.compiled(f, verbose=False)
    rng = np.random.default_rng(3)
    for _ in range(5):
        x, p = rng.normal(size=3), rng.normal()
        assert np.allclose(np.array(g(x, p)), np.array(f(x, p)), rtol=1e-14, atol=1e-14)


def test_cache_is_keyed_by_structure(tmp_path, monkeypatch):
    """The same structure compiles once; a changed expression gets a new object."""
    monkeypatch.setenv("CEPS_CTRL_CACHE", str(tmp_path))
    codegen.compiled(_fn("cg_probe", 2.0), verbose=False)
    first = sorted(tmp_path.glob("*.so"))
    stamp = first[0].stat().st_mtime_ns
    codegen.compiled(_fn("cg_probe", 2.0), verbose=False)
    assert sorted(tmp_path.glob("*.so")) == first and first[0].stat().st_mtime_ns == stamp
    codegen.compiled(_fn("cg_probe", 3.0), verbose=False)
    assert len(list(tmp_path.glob("*.so"))) == 2


def _probe_qp(n: int) -> ca.Function:
    h, a = ca.Sparsity.diag(n), ca.Sparsity.dense(1, n)
    opts = {"error_on_fail": False, "print_iter": False, "print_header": False}
    return ca.conic("probe_qp", "qrqp", {"h": h, "a": a}, opts)


def test_two_qps_of_one_name_keep_their_own_status_wrappers():
    """Two QPs of the same name and different size (the NMPC at two horizons in one process): each
    gets its own wrapper, and a library whose code calls one of them is compiled with that one's
    solver (a shared wrapper compiled the larger QP into the smaller law's code, which read past
    its arrays)."""
    small, large = _probe_qp(2), _probe_qp(5)
    w_small, w_large = codegen.with_status(small, verbose=False), codegen.with_status(large, verbose=False)
    assert w_small.name() != w_large.name()
    for w, qp in ((w_small, small), (w_large, large)):
        ins = w.mx_in()
        caller = ca.Function(f"calls_{w.name()}", ins, w(*ins))
        (got,) = codegen.status_wrappers([caller]).values()
        assert got.sparsity_in(0).size1() == qp.sparsity_in(0).size1()
