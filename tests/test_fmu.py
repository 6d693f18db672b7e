"""The plant as an FMI 2.0 co-simulation FMU (ceps_ctrl.fmu), checked with FMPy against the native simulation.

* both FMUs (the map in the loop, and the plant alone with the current target as an input)
  validate (``fmpy.validation.validate_fmu``);
* ``fmpy.simulate_fmu`` on the sine-steer scenario gives the native closed loop's wheel angle
  within 1e-6 rad at every output step (1 ms), with the law and without (the native run's
  current targets fed in);
* a step-by-step co-simulation from FMPy with the rack load computed in Python;
* the binary runs from a C program (no Python).
"""

from __future__ import annotations

import math
import subprocess
import zipfile

import numpy as np
import pytest

from ceps_ctrl import params as param_sets
from controllers import standard_map
from plant.ceps import load_params
from studies import scenario as sim_scenario
from studies.cli import main
from studies.runner import simulate

fmpy = pytest.importorskip("fmpy", reason="FMPy (a dev dependency: pip install -e '.[dev]') is not installed")
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

SINE = "studies/scenarios/sine_steer.toml"


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """Both FMUs written by the CLI from the shipped set (the map from its TOML)."""
    d = tmp_path_factory.mktemp("fmu")
    toml = d / "map.toml"
    toml.write_text(param_sets.dump_toml(standard_map.load_params()))
    with_law, plant_only = d / "ceps_map.fmu", d / "ceps_plant.fmu"
    assert main(["export", "fmu", "--law", "map", "--tuning", str(toml), "--out", str(with_law)]) == 0
    assert main(["export", "fmu", "--out", str(plant_only)]) == 0
    return {"law": with_law, "plant": plant_only}


@pytest.fixture(scope="module")
def native():
    """The sine-steer scenario run natively with the map (as ``ceps-ctrl simulate`` runs it)."""
    sc = sim_scenario.load(SINE)
    p = param_sets.replace(load_params(), **{"rack_port.k_ld": sc.rack.k_ld, "rack_port.c_ld": sc.rack.c_ld})
    ts = simulate(
        p,
        standard_map.law(),
        sc.duration,
        sim_scenario.profiles(sc),
        sc.driver_port,
        sim_scenario.sim_options(sc),
    )
    return sc, ts


def _inputs(ts, prof, names):
    arr = np.zeros(len(ts.t), dtype=[("time", float)] + [(n, float) for n in names])
    arr["time"] = ts.t
    for n in names:
        arr[n] = ts["ctrl.i_tgt"] if n == "i_tgt" else prof[n]
    return arr


@pytest.mark.parametrize("kind", ["law", "plant"])
def test_fmu_validates(fmus, kind):
    assert validate_fmu(str(fmus[kind])) == []


def test_model_description_names_units_and_tunable_parameters(fmus):
    md = fmpy.read_model_description(str(fmus["law"]))
    v = {x.name: x for x in md.modelVariables}
    assert [n for n, x in v.items() if x.causality == "input"] == ["T_drv", "F_ld", "v_veh"]
    assert v["T_drv"].unit == "N*m" and v["F_ld"].unit == "N" and v["theta_sw"].unit == "rad"
    assert v["theta_sw"].causality == "output" and v["theta_sw"].description
    k = v["rack_port.k_ld"]
    assert k.causality == "parameter" and k.variability == "tunable" and k.unit == "N/m"
    assert float(k.start) == load_params().rack_port.k_ld
    assert v["law.damping.K_d"].causality == "parameter"
    plant_inputs = [x.name for x in fmpy.read_model_description(str(fmus["plant"])).modelVariables
                    if x.causality == "input"]  # fmt: skip
    assert plant_inputs == ["T_drv", "i_tgt", "F_ld", "v_veh"]


@pytest.mark.parametrize("kind", ["law", "plant"])
def test_simulate_fmu_matches_the_native_sine_steer_run(fmus, native, kind):
    """Every 1 ms output step of the 10 s run within 1e-6 rad of the native wheel angle; the rack
    spring of the scenario set through the FMU's tunable parameters."""
    sc, ts = native
    Ts = standard_map.law().model.Ts
    prof = sim_scenario.profiles(sc)(ts.t)
    names = ["T_drv", "F_ld", "v_veh"] if kind == "law" else ["T_drv", "i_tgt", "F_ld", "v_veh"]
    res = fmpy.simulate_fmu(
        str(fmus[kind]), stop_time=sc.duration - Ts, output_interval=Ts, input=_inputs(ts, prof, names),
        start_values={"rack_port.k_ld": sc.rack.k_ld, "rack_port.c_ld": sc.rack.c_ld}, output=["theta_sw"],
    )  # fmt: skip
    assert len(res) == len(ts.t)
    assert np.allclose(res["time"], ts.t, rtol=0, atol=1e-9)
    assert np.max(np.abs(ts["theta_sw"])) > 0.5  # the wheel moves (the check is not on a resting plant)
    assert np.max(np.abs(res["theta_sw"] - ts["theta_sw"])) <= 1e-6


def test_a_parameter_changed_between_steps_takes_effect_in_the_steps_parametric_terms(fmus):
    """The motor's torque constant enters the terms the FMU evaluates once per parameter set
    (ceps_ctrl.fmu.split_step). Set from FMPy between two doSteps (at 0.1 s, the plant still at
    rest, the driver's sine starting then), the run equals the native one with that constant from
    the start to 1e-9 rad, and differs from the shipped constant's run by far more."""
    Ts, t_on, duration, T0, f = standard_map.law().model.Ts, 0.1, 0.6, 3.0, 1.0
    k_t = 1.3 * load_params().motor.k_t
    n = int(round(duration / Ts))

    def torque(t):
        return np.where(t >= t_on - 1e-12, T0 * np.sin(2 * math.pi * f * (t - t_on)), 0.0)

    fmu, vr = _slave(fmus["law"], "retune")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    theta = np.zeros(n)
    T_drv = torque(np.arange(n) * Ts)
    for j in range(n):
        if j == int(round(t_on / Ts)):
            fmu.setReal([vr["motor.k_t"]], [k_t])
        theta[j] = fmu.getReal([vr["theta_sw"]])[0]
        fmu.setReal([vr["T_drv"]], [T_drv[j]])
        fmu.doStep(currentCommunicationPoint=j * Ts, communicationStepSize=Ts)
    fmu.freeInstance()

    def run(p):
        def inputs(t):
            return {"T_drv": torque(t), "F_ld": 0 * t, "v_veh": 0 * t}

        return simulate(p, standard_map.law(), duration, inputs,
                        options=sim_scenario.sim_options(sim_scenario.load(SINE)))  # fmt: skip

    ref = run(param_sets.replace(load_params(), **{"motor.k_t": k_t}))
    shipped = run(load_params())
    assert np.max(np.abs(ref["theta_sw"])) > 0.1
    assert np.max(np.abs(theta - ref["theta_sw"])) <= 1e-9
    assert np.max(np.abs(shipped["theta_sw"] - ref["theta_sw"])) > 1e-3


def _slave(path, name="cosim"):
    md = fmpy.read_model_description(str(path))
    unzipped = fmpy.extract(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)  # fmt: skip
    return fmu, {x.name: x.valueReference for x in md.modelVariables}


def test_step_by_step_cosimulation_with_a_rack_load_computed_in_python(fmus):
    """A vehicle team's master: each 1 ms the rack load ``F = k x_r + c v_r`` is computed in Python
    from the FMU's rack travel and speed and set as its input (the FMU's own spring at 0). The run
    equals the native simulation (the FMU's integration settings) fed the same sequence of forces
    (held per sample) to 1e-9 rad,
    and is near the native run with that spring inside the plant (the force lags by at most one
    sample; within 2 % of the wheel's swing)."""
    k, c, T0, f, duration = 1e6, 1e3, 3.0, 1.0, 1.5
    Ts = standard_map.law().model.Ts
    fmu, vr = _slave(fmus["law"])
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["rack_port.k_ld"], vr["rack_port.c_ld"]], [0.0, 0.0])
    fmu.exitInitializationMode()
    n = int(round(duration / Ts))
    F, theta = np.zeros(n), np.zeros(n)
    T_drv = T0 * np.sin(2 * math.pi * f * (np.arange(n) * Ts))  # the native run's values, bit for bit
    for j in range(n):
        x_r, v_r, theta[j] = fmu.getReal([vr["x_r"], vr["v_r"], vr["theta_sw"]])
        F[j] = k * x_r + c * v_r  # the rack load F_load = F_ld + k_ld x_r + c_ld v_r (plant.ceps)
        fmu.setReal([vr["T_drv"], vr["F_ld"]], [T_drv[j], F[j]])
        fmu.doStep(currentCommunicationPoint=j * Ts, communicationStepSize=Ts)
    fmu.terminate()
    fmu.freeInstance()
    base = load_params()

    def run(p, force):
        def prof(t):
            return {"T_drv": T0 * np.sin(2 * math.pi * f * t), "F_ld": force(t), "v_veh": 0 * t}

        return simulate(
            p, standard_map.law(), duration, prof, options=sim_scenario.sim_options(sim_scenario.load(SINE))
        )

    held = run(param_sets.replace(base, **{"rack_port.k_ld": 0.0, "rack_port.c_ld": 0.0}),
               lambda t: F[np.minimum(np.rint(t / Ts).astype(int), n - 1)])  # fmt: skip
    inside = run(param_sets.replace(base, **{"rack_port.k_ld": k, "rack_port.c_ld": c}), lambda t: 0 * t)
    assert np.max(np.abs(held["theta_sw"] - theta)) <= 1e-9
    swing = float(np.ptp(inside["theta_sw"]))
    assert swing > 0.1
    assert np.max(np.abs(inside["theta_sw"] - theta)) <= 0.02 * swing


MASTER = r"""
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
typedef struct { void (*logger)(void*, const char*, int, const char*, const char*, ...);
  void* (*alloc)(size_t, size_t); void (*release)(void*); void* step_finished; void* env; } cb_t;
static void logger(void* e, const char* n, int s, const char* c, const char* m, ...) {
  va_list ap; (void)e; (void)n; (void)s; (void)c; va_start(ap, m); vfprintf(stderr, m, ap); va_end(ap); }
int main(int argc, char** argv) {
  void* so = dlopen(argv[1], RTLD_NOW);
  void* (*inst)(const char*, int, const char*, const char*, const cb_t*, int, int);
  int (*setup)(void*, int, double, double, int, double), (*enter)(void*), (*exitm)(void*);
  int (*step)(void*, double, double, int), (*setr)(void*, const unsigned*, size_t, const double*);
  int (*getr)(void*, const unsigned*, size_t, double*);
  cb_t cb = {logger, calloc, free, 0, 0};
  unsigned vr_t = (unsigned)atoi(argv[3]), vr_y = (unsigned)atoi(argv[4]);
  int k, n = atoi(argv[5]);
  double Ts = atof(argv[6]), T, y;
  void* c;
  (void)argc;
  if (!so) { fprintf(stderr, "%s\n", dlerror()); return 1; }
  *(void**)&inst = dlsym(so, "fmi2Instantiate"); *(void**)&setup = dlsym(so, "fmi2SetupExperiment");
  *(void**)&enter = dlsym(so, "fmi2EnterInitializationMode");
  *(void**)&exitm = dlsym(so, "fmi2ExitInitializationMode"); *(void**)&step = dlsym(so, "fmi2DoStep");
  *(void**)&setr = dlsym(so, "fmi2SetReal"); *(void**)&getr = dlsym(so, "fmi2GetReal");
  c = inst("c", 1, argv[2], "", &cb, 0, 0);
  if (!c || setup(c, 0, 0.0, 0.0, 0, 0.0) || enter(c) || exitm(c)) return 2;
  for (k = 0; k < n; ++k) {
    T = 3.0 * sin(2.0 * 3.141592653589793 * k * Ts);
    if (setr(c, &vr_t, 1, &T) || step(c, k * Ts, Ts, 1) || getr(c, &vr_y, 1, &y)) return 3;
    printf("%.17g\n", y);
  }
  return 0;
}
"""


def test_fmu_binary_runs_from_c_without_python(fmus, tmp_path):
    """A C master loads the FMU's linux64 binary with dlopen and steps it: the wheel angle equals
    FMPy's step-by-step run of the same binary (the same inputs, 0.3 s) to the last digit, and the
    binary links against no Python library."""
    md = fmpy.read_model_description(str(fmus["law"]))
    ident = md.coSimulation.modelIdentifier
    with zipfile.ZipFile(fmus["law"]) as z:
        z.extract(f"binaries/linux64/{ident}.so", tmp_path)
    so = tmp_path / "binaries" / "linux64" / f"{ident}.so"
    ldd = subprocess.run(["ldd", str(so)], capture_output=True, text=True).stdout
    assert "python" not in ldd.lower()
    (tmp_path / "master.c").write_text(MASTER)
    exe = tmp_path / "master"
    subprocess.run(["gcc", "-O1", str(tmp_path / "master.c"), "-o", str(exe), "-ldl", "-lm"], check=True)
    vr = {x.name: x.valueReference for x in md.modelVariables}
    Ts, n = standard_map.law().model.Ts, 300
    out = subprocess.run(
        [str(exe), str(so), md.guid, str(vr["T_drv"]), str(vr["theta_sw"]), str(n), repr(Ts)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    from_c = np.array([float(v) for v in out])
    fmu, vrs = _slave(fmus["law"], "py")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    from_py = np.zeros(n)
    for k in range(n):
        fmu.setReal([vrs["T_drv"]], [3.0 * math.sin(2 * math.pi * k * Ts)])
        fmu.doStep(currentCommunicationPoint=k * Ts, communicationStepSize=Ts)
        from_py[k] = fmu.getReal([vrs["theta_sw"]])[0]
    fmu.freeInstance()
    assert from_c.shape == (n,) and np.max(np.abs(from_c)) > 0.01
    assert np.array_equal(from_c, from_py)


def test_fmu_refuses_a_wrong_file_name(tmp_path, capsys):
    assert main(["export", "fmu", "--out", str(tmp_path / "plant.zip")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: --out {tmp_path / 'plant.zip'}: an FMU file name ends in .fmu"]


def test_step_time_mismatch_is_an_error_not_a_silent_jump(fmus):
    """doStep at a time the FMU is not at is refused (fmi2Error), not integrated from elsewhere."""
    fmu, _ = _slave(fmus["plant"], "jump")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    with pytest.raises(Exception, match="fmi2DoStep"):
        fmu.doStep(currentCommunicationPoint=0.5, communicationStepSize=1e-3)
