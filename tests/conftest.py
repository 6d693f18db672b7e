"""Shared fixtures of the analytic-check tests (docs/physics/index.md, checks the plant passes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ceps_ctrl.model import Model
from plant.ceps import ceps_model, load_params
from plant.parameters import CepsParams


@pytest.fixture(scope="session")
def default_params() -> CepsParams:
    """The shipped default parameter set."""
    return load_params()


@pytest.fixture(scope="session")
def torque_model() -> Model:
    """The plant with a torque-driven steering wheel."""
    return ceps_model("torque")


@pytest.fixture(scope="session")
def angle_model() -> Model:
    """The plant with the steering wheel held by the stiff rig."""
    return ceps_model("angle")


OperatingPoint = tuple[np.ndarray, np.ndarray]


def _random_operating_points(model: Model, p: CepsParams, n: int, seed: int) -> list[OperatingPoint]:
    """Random plant states and inputs across the operating range (meshes in contact).

    Positions follow the kinematic chain (worm ratio, 1:1 Cardan pair, rack gain) with
    small random deflections, so every spring and flank is loaded as in service;
    speeds, bristle states (within their presliding range), current and integrator
    are random.
    """
    rng = np.random.default_rng(seed)
    w, rp = p.worm, p.rack_pinion
    G = rp.r_p * math.cos(rp.helix_p) / math.cos(rp.helix_r)
    fr = {c.state: c.params(p) for c in model.mechanism.contacts}
    out = []
    for _ in range(n):
        th = rng.uniform(-3.0, 3.0)
        om = rng.uniform(-5.0, 5.0)
        x: dict[str, float] = {
            "theta_sw": th + rng.uniform(-0.03, 0.03),
            "theta_ww": th,
            "theta_u1": th - rng.uniform(-2e-3, 2e-3),
            "theta_u2": th - rng.uniform(-4e-3, 4e-3),
            "theta_p": th - rng.uniform(-5e-3, 5e-3),
            "omega_sw": om + rng.uniform(-1, 1),
            "omega_ww": om,
            "omega_u1": om + rng.uniform(-0.2, 0.2),
            "omega_u2": om + rng.uniform(-0.2, 0.2),
            "omega_p": om + rng.uniform(-0.2, 0.2),
        }
        x["theta_wg"] = w.n_w * th + rng.uniform(-2e-3, 2e-3)
        x["theta_m"] = x["theta_wg"] + rng.uniform(-5e-3, 5e-3)
        x["omega_wg"] = w.n_w * om + rng.uniform(-2, 2)
        x["omega_m"] = x["omega_wg"] + rng.uniform(-2, 2)
        x["x_r"] = G * x["theta_p"] + rng.uniform(-1e-6, 1e-6)
        x["v_r"] = G * x["omega_p"] + rng.uniform(-1e-3, 1e-3)
        x["i_m"] = rng.uniform(-40.0, 40.0)
        x["u_I"] = rng.uniform(-5.0, 5.0)
        for name, f in fr.items():
            x[name] = rng.uniform(-0.8, 0.8) * f.mu_ba / f.sigma0
        u = {"T_drv": rng.uniform(-5, 5), "F_ld": rng.uniform(-3000, 3000),
             "i_tgt": rng.uniform(-60, 60), "v_veh": rng.uniform(0, 30)}
        out.append((model.vector("state", x), model.vector("input", u)))
    return out


@pytest.fixture(scope="session")
def operating_points(torque_model: Model, default_params: CepsParams) -> list[OperatingPoint]:
    """Five random (state, input) pairs of the torque-driven plant with the default set."""
    return _random_operating_points(torque_model, default_params, 5, seed=2024)


@pytest.fixture(scope="session", autouse=True)
def studies_return_what_they_declare():
    """Every run of a registered study in any test checks its metrics against its ``metric_names``:
    each metric it returns is declared, each declared name (not a pattern) is returned. A sweep
    checks its metric names against these declarations before its first point, so they must hold."""
    import functools
    import sys

    from studies.study import declared_metrics, registry, undeclared

    restore = []  # (study, its run, its module or None)
    for study in registry().values():
        if study.metric_names is None:
            continue

        def checked(ctx, _study=study, _run=study.run):
            res = _run(ctx)
            extra, missing = undeclared(declared_metrics(_study, ctx.scenario), res.metrics)
            assert not extra and not missing, (
                f"study {_study.name}: metrics returned but not declared {extra}; declared but not "
                f"returned {missing}"
            )
            return res

        original = study.run
        wrapped = functools.wraps(original)(checked)
        object.__setattr__(study, "run", wrapped)
        mod = sys.modules[original.__module__]
        direct = getattr(mod, "run", None) is original  # tests also call the module's run directly
        if direct:
            mod.run = wrapped
        restore.append((study, original, mod if direct else None))
    yield
    for study, original, mod in restore:
        object.__setattr__(study, "run", original)
        if mod is not None:
            mod.run = original
