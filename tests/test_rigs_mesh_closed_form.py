"""Constant-mu efficiency of both meshes on the rigs equals the closed forms (docs/physics/mesh.md).

Constant mu: ``mu_c = mu_ba`` and ``sigma2 = 0`` in the mesh LuGre parameters, bearing
and guide friction made negligible (``mu = 1e-4``). The closed forms are
``eta_AB = s_a (cos b s_b + mu c_b) / (s_b (cos b s_a + mu c_a))`` and
``eta_BA = s_b (cos b s_a - mu c_a) / (s_a (cos b s_b - mu c_b))``, written out here
from the geometry, independently of the code under test.
"""

from __future__ import annotations

import math

import pytest

from ceps_ctrl import params as param_sets
from plant.ceps import load_params
from studies.standard._gear_efficiency import EffCase, SteadyRun, run_case
from studies.standard._rigsim import RigIntegration

TINY = 1e-4  # negligible friction, bristle time constant still resolvable
RUN = SteadyRun(duration=0.2, samples=801, fraction=0.5)
TOL = RigIntegration(rtol=1e-7, atol=1e-9)


def _constant_mu(p, mesh: str, mu: float):
    ch = {f"{mesh}.friction.mu_c": mu, f"{mesh}.friction.mu_ba": mu, f"{mesh}.friction.sigma2": 0.0}
    for b in ("motor", "worm", "worm_wheel", "pinion"):
        ch[f"bearings.{b}.friction.mu_c"] = TINY
        ch[f"bearings.{b}.friction.mu_ba"] = TINY
    ch["yoke.friction.mu_c"] = TINY
    ch["yoke.friction.mu_ba"] = TINY
    return param_sets.replace(p, **ch)


def _closed(alpha_a: float, alpha_b: float, beta: float, mu: float) -> tuple[float, float]:
    sa, ca, sb, cb = math.cos(alpha_a), math.sin(alpha_a), math.cos(alpha_b), math.sin(alpha_b)
    cbeta = math.cos(beta)
    return (sa * (cbeta * sb + mu * cb) / (sb * (cbeta * sa + mu * ca)),
            sb * (cbeta * sa - mu * ca) / (sa * (cbeta * sb - mu * cb)))


@pytest.mark.parametrize("mu", [0.05, 0.1])
def test_worm_mesh_constant_mu_matches_closed_forms(mu):
    p = _constant_mu(load_params(), "worm.mesh", mu)
    g, beta = p.worm.gamma, p.worm.mesh.beta
    # the worm's textbook forms, written from the lead angle
    fwd = (math.cos(beta) - mu * math.tan(g)) / (math.cos(beta) + mu / math.tan(g))
    back = (math.cos(beta) - mu / math.tan(g)) / (math.cos(beta) + mu * math.tan(g))
    assert (fwd, back) == pytest.approx(_closed(math.pi / 2 - g, -g, beta, mu), rel=1e-12)
    T_load, om = 20.0, 15 * 2 * math.pi / 60
    f = run_case(EffCase(p, "worm", om, T_load / p.worm.n_w, RUN, TOL))
    b = run_case(EffCase(p, "worm", om, -T_load / p.worm.n_w, RUN, TOL))
    assert f["P_ext"] > 0 > f["P_dyn"]  # the worm drives
    assert b["P_dyn"] > 0 > b["P_ext"]  # the wheel drives
    assert f["eta"] == pytest.approx(fwd, rel=0.01)
    assert b["eta"] == pytest.approx(back, rel=0.01)


@pytest.mark.parametrize("mu", [0.08, 0.15])
def test_rack_pinion_mesh_constant_mu_matches_closed_forms(mu):
    p = _constant_mu(load_params(), "rack_pinion.mesh", mu)
    rp = p.rack_pinion
    fwd, back = _closed(rp.helix_p, -rp.helix_r, rp.mesh.beta, mu)
    F_load, om = 3000.0, 2 * math.pi
    f = run_case(EffCase(p, "rack", om, -F_load, RUN, TOL))  # force opposes travel: pinion drives
    b = run_case(EffCase(p, "rack", om, +F_load, RUN, TOL))  # force along travel: rack drives
    assert f["P_dyn"] > 0 > f["P_ext"]
    assert b["P_ext"] > 0 > b["P_dyn"]
    assert f["eta"] == pytest.approx(fwd, rel=0.01)
    assert b["eta"] == pytest.approx(back, rel=0.01)
