"""Benchmark: the 10 s sine-steer run through the plant FMU (FMPy) against the native run, in one process.

The FMU is the full plant with the standard map in the loop (``ceps-ctrl export fmu --law map``),
simulated by ``fmpy.simulate_fmu`` with a 1 ms communication step (the law's sample time: the
run that equals the native one to 1e-6 rad, tests/test_fmu.py), the driver torque as an input
table. The native run is ``studies.runner.simulate`` on the same scenario. Each is timed as the
best of ``--repeat`` runs after an untimed warm-up (loading the libraries). Also shown, not in the
RESULT line: the FMU stepped from a bare FMPy loop (``FMU2Slave.doStep`` only, what the binary
costs without FMPy's input interpolation and recording), and ``simulate_fmu`` with a 10 ms
communication step (the law still at 1 ms inside, the driver torque held per 10 ms).

Each run is timed in wall time and in this process's CPU time (``time.process_time``): on a
machine shared with other work the wall time counts the waits for a core, the CPU time does not
(it still grows with the contention for caches and cores), so the table gives both and the load
average over the runs.

Last line: ``RESULT fmu_realtime_factor=<simulated s per wall s> fmu_vs_native=<FMU wall / native wall>
fmu_realtime_factor_cpu=<simulated s per CPU s> native_realtime_factor=<simulated s per wall s>
load_avg=<1-minute load average>``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

from ceps_ctrl import params as param_sets
from controllers import standard_map
from plant.ceps import load_params
from studies import scenario as sim_scenario
from studies.export import plant_fmu
from studies.runner import simulate

SCENARIO = "studies/scenarios/sine_steer.toml"


def best(fn, repeat: int) -> tuple[float, float]:
    """The least wall time and the least CPU time of this process [s] over ``repeat`` runs of ``fn``."""
    fn()
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    sc = sim_scenario.load(SCENARIO)
    plant = param_sets.replace(
        load_params(), **{"rack_port.k_ld": sc.rack.k_ld, "rack_port.c_ld": sc.rack.c_ld}
    )
    law = standard_map.law()
    Ts = law.model.Ts
    tmp = tempfile.TemporaryDirectory()
    path = Path(tmp.name) / "ceps_map.fmu"
    path.write_bytes(plant_fmu(plant, law, sc.driver_port, "spring", "ceps_map"))
    t = np.arange(int(round(sc.duration / Ts))) * Ts
    prof = sim_scenario.profiles(sc)(t)
    table = np.zeros(len(t), dtype=[("time", float), ("T_drv", float), ("F_ld", float), ("v_veh", float)])
    table["time"] = t
    for n in ("T_drv", "F_ld", "v_veh"):
        table[n] = prof[n]

    def native() -> None:
        simulate(
            plant, law, sc.duration, sim_scenario.profiles(sc), sc.driver_port, sim_scenario.sim_options(sc)
        )

    def fmu(step: float) -> None:
        simulate_fmu(str(path), stop_time=sc.duration, output_interval=step, input=table, output=["theta_sw"])

    md = read_model_description(str(path))
    unzipped = extract(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}

    def bare() -> None:
        f = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="bare")  # fmt: skip
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        vt = [vr["T_drv"]]
        for k, T in enumerate(table["T_drv"]):
            f.setReal(vt, [float(T)])
            f.doStep(k * Ts, Ts)
        f.freeInstance()

    load_before = os.getloadavg()[0]
    t_native = best(native, args.repeat)
    t_fmu = best(lambda: fmu(Ts), args.repeat)
    t_fmu10 = best(lambda: fmu(10 * Ts), args.repeat)
    t_bare = best(bare, args.repeat)
    load = max(load_before, os.getloadavg()[0])
    rows = [
        ("native (studies.runner.simulate)", t_native),
        ("FMU, fmpy.simulate_fmu, 1 ms step", t_fmu),
        ("FMU, fmpy.simulate_fmu, 10 ms step", t_fmu10),
        ("FMU, bare FMU2Slave.doStep loop, 1 ms", t_bare),
    ]
    head = f"{'wall [s]':>9s} {'x real time':>12s} {'CPU [s]':>9s} {'x real time':>12s}"
    print(f"{'run (10 s sine steer)':42s} {head}")
    for name, (w, c) in rows:
        print(f"{name:42s} {w:9.3f} {sc.duration / w:12.1f} {c:9.3f} {sc.duration / c:12.1f}")
    print(f"FMPy's own share of the 1 ms run (CPU): {100 * (t_fmu[1] - t_bare[1]) / t_fmu[1]:.0f} %")
    print(f"load average (1 min) during the runs: {load:.2f} on {os.cpu_count()} cores")
    print(
        f"RESULT fmu_realtime_factor={sc.duration / t_fmu[0]:.1f} fmu_vs_native={t_fmu[0] / t_native[0]:.2f}"
        f" fmu_realtime_factor_cpu={sc.duration / t_fmu[1]:.1f}"
        f" native_realtime_factor={sc.duration / t_native[0]:.1f}"
        f" load_avg={load:.2f}"
    )


if __name__ == "__main__":
    main()
