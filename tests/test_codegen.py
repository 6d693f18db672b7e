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
