"""The compiled-library cache: every library carries its SHA-256, is checked before it is loaded,
and is rebuilt when damaged; an unusable cache location is one clear error before compiling."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from ceps_ctrl import codegen
from ceps_ctrl.errors import CepsError

FROM_ENV = "(from CEPS_CTRL_CACHE)"


def _fn() -> ca.Function:
    x = ca.SX.sym("x", 2)
    return ca.Function("cache_probe", [x], [ca.cos(x) * ca.sumsqr(x)])


def _check_values(g: ca.Function) -> None:
    """The loaded library computes cos(x) |x|^2, by hand at two points."""
    for x in ([0.3, -1.2], [2.0, 0.5]):
        r2 = x[0] ** 2 + x[1] ** 2
        assert np.allclose(np.array(g(x)).ravel(), np.cos(x) * r2, rtol=1e-14, atol=0)


def _digest_in_name(path: Path) -> str:
    return path.name.split(".")[-2]


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("CEPS_CTRL_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_published_library_is_named_by_its_sha256(cache):
    so = codegen.compiled_path(_fn(), verbose=False)
    assert so.parent == cache
    assert _digest_in_name(so) == hashlib.sha256(so.read_bytes()).hexdigest()
    assert [p.name for p in cache.iterdir()] == [so.name]  # no temporaries left


@pytest.mark.parametrize("damage", ["truncate", "flip", "empty"])
def test_damaged_library_is_reported_and_rebuilt(cache, capsys, damage):
    """Never loaded in this process before it is damaged (a mapped file cut short would fault here)."""
    so = codegen.compiled_path(_fn(), verbose=False)
    data = so.read_bytes()
    if damage == "truncate":
        so.write_bytes(data[: len(data) // 2])
    elif damage == "flip":
        mid = len(data) // 2
        so.write_bytes(data[:mid] + bytes(b ^ 0xFF for b in data[mid : mid + 64]) + data[mid + 64 :])
    else:
        so.write_bytes(b"")
    capsys.readouterr()
    g = codegen.compiled(_fn(), verbose=False)
    err = capsys.readouterr().err.splitlines()
    assert err == [f"warning: cached library {so} failed its checksum; rebuilding"]
    _check_values(g)
    libs = list(cache.glob("*.so"))
    assert len(libs) == 1 and _digest_in_name(libs[0]) == hashlib.sha256(libs[0].read_bytes()).hexdigest()


def test_a_folder_where_the_library_belongs_is_named(cache):
    """A folder under the library's cache name (a user's copy gone wrong) cannot be replaced by the
    build: the error names it instead of a rebuild that would fail on it."""
    so = codegen.compiled_path(_fn(), verbose=False)
    so.unlink()
    so.mkdir()
    with pytest.raises(CepsError, match=f"{so} is a folder where a library belongs"):
        codegen.compiled_path(_fn(), verbose=False)


def test_intact_library_is_reused_without_compiling(cache, monkeypatch):
    so = codegen.compiled_path(_fn(), verbose=False)
    stamp = so.stat().st_mtime_ns

    def no_compiler(*a, **k):
        raise AssertionError("compiled again although the cached library is intact")

    monkeypatch.setattr(codegen.subprocess, "run", no_compiler)
    assert codegen.compiled_path(_fn(), verbose=False) == so and so.stat().st_mtime_ns == stamp


def _no_compile(monkeypatch) -> None:
    def fail(*a, **k):
        raise AssertionError("the compiler ran although the cache is unusable")

    monkeypatch.setattr(codegen.subprocess, "run", fail)


def test_cache_location_that_is_a_file(tmp_path, monkeypatch):
    blocker = tmp_path / "cachefile"
    blocker.write_text("x")
    monkeypatch.setenv("CEPS_CTRL_CACHE", str(blocker))
    _no_compile(monkeypatch)
    with pytest.raises(CepsError) as err:
        codegen.compiled(_fn(), verbose=False)
    assert str(err.value) == f"the compiled-library cache {blocker} {FROM_ENV} is a file, not a folder"
    monkeypatch.setenv("CEPS_CTRL_CACHE", str(blocker / "sub"))
    with pytest.raises(CepsError) as err:
        codegen.compiled(_fn(), verbose=False)
    sub = blocker / "sub"
    assert str(err.value).startswith(f"cannot create the compiled-library cache {sub} {FROM_ENV}: ")


def test_cache_location_that_takes_no_files(monkeypatch):
    ro = Path("/sys")
    try:
        fd, probe = tempfile.mkstemp(dir=ro)
    except OSError:
        pass
    else:
        os.close(fd)
        os.unlink(probe)
        pytest.skip("/sys takes files here")
    monkeypatch.setenv("CEPS_CTRL_CACHE", str(ro))
    _no_compile(monkeypatch)
    with pytest.raises(CepsError) as err:
        codegen.compiled(_fn(), verbose=False)
    assert str(err.value).startswith(f"cannot write the compiled-library cache {ro} (from CEPS_CTRL_CACHE): ")
    assert str(err.value).endswith("set CEPS_CTRL_CACHE to a writable folder")


def test_cli_reports_an_unusable_cache_as_one_error(tmp_path, capsys, monkeypatch):
    """From the command line: one ``error:`` line, exit status 2 (a fresh process: nothing loaded yet)."""
    blocker = tmp_path / "cachefile"
    blocker.write_text("x")
    scen = Path("studies/scenarios/sine_steer.toml").read_text()
    (tmp_path / "s.toml").write_text(scen.replace('duration = "10 s"', 'duration = "0.01 s"'))
    env = dict(os.environ, CEPS_CTRL_CACHE=str(blocker))
    cmd = ["simulate", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]
    proc = subprocess.run(
        [sys.executable, "-m", "studies.cli", *cmd],
        capture_output=True,
        text=True,
        env=env,
        cwd=Path(__file__).parents[1],
    )
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert lines == [f"error: the compiled-library cache {blocker} {FROM_ENV} is a file, not a folder"]


_BUILD = """
import sys
import casadi as ca
from ceps_ctrl import codegen
x = ca.SX.sym("x", 2)
fn = ca.Function("cache_race", [x], [ca.sin(x) * 3])
g = codegen.compiled(fn, verbose=False)
print(float(g([0.5, 1.0])[1]))
"""


def test_concurrent_builders_each_publish_a_whole_library(cache):
    """Two processes build the same library at once into an empty cache: both load a valid one."""
    cache.mkdir()
    env = dict(os.environ, CEPS_CTRL_CACHE=str(cache))
    root = Path(__file__).parents[1]
    procs = [
        subprocess.Popen([sys.executable, "-c", _BUILD], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env=env, cwd=root)  # fmt: skip
        for _ in range(2)
    ]
    outs = [p.communicate() for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    assert all(float(o) == pytest.approx(3 * np.sin(1.0), rel=1e-15) for o, _ in outs)
    libs = list(cache.glob("cache_race_*.so"))
    assert 1 <= len(libs) <= 2
    for so in libs:
        assert _digest_in_name(so) == hashlib.sha256(so.read_bytes()).hexdigest()
    assert not [p for p in cache.iterdir() if p.suffix != ".so"]  # no temporaries
