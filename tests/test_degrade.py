"""The monitor and the blended fallback (:mod:`controllers.degrade`) against hand calculations."""

from __future__ import annotations

import math
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from controllers import degrade

TS = 1e-3  # s, an ECU sample
FB = degrade.Fallback(r_max=10.0, f_monitor=5.0, T_blend=0.1, i_eps=0.01)
DI_MAX = 2e4  # A/s


def _run(r, i_law, i_map, n):
    xc = SimpleNamespace(**degrade.initial())
    out = []
    for k in range(n):
        nxt, o, i = degrade.step(xc, r(k), 0.0, i_law(k), i_map(k), FB, DI_MAX, TS)
        out.append({**{a: float(b) for a, b in o.items()}, "i_tgt": float(i)})
        xc = SimpleNamespace(**{a: float(b) for a, b in nxt.items()})
    return out


def test_the_monitor_trips_when_the_low_passed_step_crosses_its_bound_and_stays_tripped() -> None:
    """A step of the statistic to R at sample 0: after sample k the low-pass has seen k + 1 samples,
    ``r_f = R (1 - (1 - l)^(k+1))``, so the trip comes at the first k with
    ``(1 - l)^(k+1) < 1 - r_max / R``; it stays after the statistic falls back to 0."""
    R = 40.0
    l_m = 1 - math.exp(-2 * math.pi * FB.f_monitor * TS)
    k_trip = math.ceil(math.log(1 - FB.r_max / R) / math.log(1 - l_m))
    out = _run(lambda k: R if k < 200 else 0.0, lambda k: 5.0, lambda k: 5.0, 600)
    tripped = [o["degraded"] for o in out]
    assert tripped.index(1.0) == k_trip - 1
    assert all(tripped[k_trip - 1 :])
    assert out[-1]["r_monitor"] < FB.r_max


def test_the_blend_takes_its_declared_time_and_keeps_its_steps_within_the_rate_limit() -> None:
    """A 30 A gap is blended away in T_blend / T_s = 100 samples of 0.3 A; a 5000 A gap, for which
    the declared time would ask 50 A per sample, is held to di_max T_s = 20 A per sample and takes
    250 samples."""
    for gap, n_expect in ((30.0, round(FB.T_blend / TS)), (5000.0, math.ceil(5000.0 / (DI_MAX * TS)))):
        out = _run(lambda k: 1e3, lambda k, g=gap: g, lambda k: 0.0, 2000)
        i = np.array([o["i_tgt"] for o in out])
        steps = np.abs(np.diff(i))
        assert steps.max() <= DI_MAX * TS * (1 + 1e-12)
        start = int(np.flatnonzero(i < gap)[0])
        end = int(np.flatnonzero(i <= 1e-9)[0])
        assert end - start == pytest.approx(n_expect, abs=1)


def test_a_failure_the_law_reports_trips_at_once() -> None:
    xc = SimpleNamespace(**degrade.initial())
    nxt, _, i = degrade.step(xc, 0.0, 1.0, 8.0, 2.0, FB, DI_MAX, TS)
    assert float(nxt["trip"]) == 1.0 and float(i) == 8.0  # this sample still the law's
    assert float(nxt["beta"]) == pytest.approx(1 - TS / FB.T_blend)


def test_the_blocks_are_symbolic() -> None:
    """The same functions build the CasADi law step (the laws compile them)."""
    x = ca.SX.sym("x", 3)
    xc = SimpleNamespace(beta=x[0], r_f=x[1], trip=x[2])
    r, il, im = ca.SX.sym("r"), ca.SX.sym("il"), ca.SX.sym("im")
    nxt, _, i = degrade.step(xc, r, 0.0, il, im, FB, DI_MAX, TS)
    f = ca.Function("f", [x, r, il, im], [nxt["beta"], i])
    beta, i_num = f([0.5, 0.0, 1.0], 0.0, 10.0, 0.0)
    assert float(i_num) == pytest.approx(5.0)
    assert float(beta) == pytest.approx(0.5 - TS / FB.T_blend)


def test_the_blocks_take_symbolic_parameters() -> None:
    """A law compiles its Fallback parameters as symbols: the same numbers as with floats."""
    names = ("r_max", "f_monitor", "T_blend", "i_eps")
    syms = [ca.SX.sym(n) for n in names]
    fb = degrade.Fallback(*syms)
    x = ca.SX.sym("x", 3)
    xc = SimpleNamespace(beta=x[0], r_f=x[1], trip=x[2])
    nxt, _, i = degrade.step(xc, 30.0, 0.0, 10.0, 0.0, fb, DI_MAX, TS)
    f = ca.Function("f", [x, *syms], [nxt["r_f"], nxt["trip"], nxt["beta"], i])
    got = [float(v) for v in f([1.0, 9.9, 0.0], FB.r_max, FB.f_monitor, FB.T_blend, FB.i_eps)]
    num_nxt, _, num_i = degrade.step(
        SimpleNamespace(beta=1.0, r_f=9.9, trip=0.0), 30.0, 0.0, 10.0, 0.0, FB, DI_MAX, TS
    )
    want = [float(num_nxt[k]) for k in ("r_f", "trip", "beta")] + [float(num_i)]
    assert got == pytest.approx(want, rel=1e-12)
    assert want[1] == 1.0  # the step crosses r_max: the symbolic trip is a real one
