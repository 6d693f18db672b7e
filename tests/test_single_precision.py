"""Single-precision exports in the closed loop on the full plant (studies.external_loop).

The compiled law steps sample by sample against the plant FMU (the simulator's own plant). The
loop itself is checked first: a double-precision export in it gives the native closed loop.
Then a float build of a law keeps the comparison's measures of the double build: the share of
the friction-caused torque hysteresis removed within 2 percentage points, no limit cycle after
the hands-off release; the current targets differ, by float rounding only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from quick_laws import quick_laws

from ceps_ctrl import export_c, export_host
from controllers import standard_map
from plant.ceps import load_params
from studies import external_loop
from studies.runner import simulate

pytest.importorskip("fmpy", reason="FMPy (a dev dependency: pip install -e '.[dev]') is not installed")


@pytest.fixture(scope="module")
def plant():
    return load_params()  # ideal sensors: the loop reads the plant's outputs as the sensors


@pytest.fixture(scope="module")
def fmu(plant):
    return external_loop.PlantFMU(plant)


@pytest.fixture(scope="module")
def refs(plant):
    return external_loop.references(plant)


def _stepper(law, name, precision, folder):
    c = export_c.export_law(law.model, law.params, law.xc0(), name, precision)
    return export_host.Stepper(export_host.build(c, folder, "-O1"), c)


def test_double_export_in_the_fmu_loop_is_the_native_closed_loop(plant, fmu, tmp_path):
    """The map's double export stepped against the plant FMU gives the native run's wheel angle
    within 1e-6 rad at every sample (1 s of the comparison's Lissajous sine, 5 MN/m rack)."""
    law = standard_map.law()
    st = _stepper(law, "map", "double", tmp_path)
    k_ld, f, A = 5e6, 1.0, 3.0
    r = fmu.run(st, law.model.input_names, 1.0, lambda t: A * np.sin(2 * math.pi * f * t), 0.0, law.model.Ts,
                k_ld, 0.0, 1e-4)  # fmt: skip
    from ceps_ctrl import params as param_sets
    pp = param_sets.replace(plant, **{"rack_port.k_ld": k_ld, "rack_port.c_ld": 0.0})
    ts = simulate(
        pp, law, 1.0, lambda t: {"T_drv": A * np.sin(2 * math.pi * f * t), "F_ld": 0 * t, "v_veh": 0 * t}
    )
    assert np.max(np.abs(ts["theta_sw"])) > 0.01
    assert np.max(np.abs(r["theta_sw"] - ts["theta_sw"])) <= 1e-6
    assert np.max(np.abs(r["i_tgt"] - ts["ctrl.i_tgt"])) <= 1e-6 * np.max(np.abs(ts["ctrl.i_tgt"]))


@pytest.mark.parametrize("name", ["static", "ekf"])
def test_single_precision_keeps_the_friction_removed_and_no_limit_cycle(plant, fmu, refs, tmp_path, name):
    law = quick_laws(plant)[name]
    m = law.model
    res = {p: external_loop.check(fmu, _stepper(law, name, p, tmp_path / p), m.input_names, m.Ts, refs)
           for p in ("double", "single")}  # fmt: skip
    d, s = res["double"], res["single"]
    assert d.failures == s.failures == 0
    assert math.isfinite(d.removed) and d.removed > 0.1  # the law removes friction (the check has something)
    assert abs(s.removed - d.removed) <= 0.02
    assert not s.limit_cycle and not d.limit_cycle
    di = np.max(np.abs(s.i_tgt - d.i_tgt))
    assert 0 < di <= 0.02 * np.max(np.abs(d.i_tgt))
    print(f"{name}: removed double {d.removed:.4f} single {s.removed:.4f}; max |i_tgt diff| {di:.3g} A")
