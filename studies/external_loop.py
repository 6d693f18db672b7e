"""An exported law (compiled C, either precision) closing the loop on the full plant, through the plant FMU.

The plant is the FMU without a law (:func:`studies.export.plant_fmu`: the simulator's own
generated plant, the motor current target an input); per ECU sample ``k`` (period ``Ts``)::

    m_k   = sensor channels of the plant's outputs at x_k     (ideal sensors: the set must have
                                                              no noise and no quantisation)
    i_k   = NAME_step(m_k)                                   the compiled law (ceps_ctrl.export_host);
                                                              i_k-1 held where the step reports failure
    x_k+1 = FMU doStep over [t_k, t_k + Ts) with T_drv(t_k), i_k, v_veh held

which is the native closed loop's order (:mod:`ceps_ctrl.closed_loop`), so a double-precision
export in this loop gives the native run (tests/test_single_precision.py checks it); a
single-precision export shows what float arithmetic does to the loop.

The measures are the comparison's (:mod:`studies.compare.compare`): the Lissajous test at
``lissajous.f_table`` of ``studies/scenarios/compare.toml`` (its torque hysteresis at zero angle;
the share removed against the map and the frictionless map, both run natively with the same
ideal sensors) and the hands-off return (a sustained oscillation after the release is a limit
cycle, :func:`studies.compare.tests.sustained`).
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import CepsError
from plant.sensors import SENSOR_SOURCES

COMPARE = Path(__file__).with_name("scenarios") / "compare.toml"


def _require_ideal(plant: Any) -> None:
    bad = [
        f"sensors.{g}"
        for _, (_, g) in SENSOR_SOURCES.items()
        if getattr(plant.sensors, g).noise_std != 0 or getattr(plant.sensors, g).quant != 0
    ]
    if bad:
        raise CepsError(f"the external loop takes ideal sensors; {', '.join(bad)} have noise or quantisation")


class PlantFMU:
    """The plant FMU (no law) of a parameter set, instantiated with FMPy, for sample-by-sample loops."""

    def __init__(self, plant: Any, driver: str = "torque") -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        from studies.export import plant_fmu

        _require_ideal(plant)
        self._tmp = tempfile.TemporaryDirectory(prefix="ceps-fmu-")
        path = Path(self._tmp.name) / "ceps_plant.fmu"
        path.write_bytes(plant_fmu(plant, None, driver, "spring", "ceps_plant"))
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self._dir = extract(str(path), unzipdir=str(Path(self._tmp.name) / "x"))
        self._cls = FMU2Slave
        self.plant = plant

    def run(
        self,
        stepper: Any,
        input_names: list[str],
        duration: float,
        T_drv: Any,
        v_veh: float,
        Ts: float,
        k_ld: float,
        c_ld: float,
        rtol: float,
    ) -> dict[str, np.ndarray]:
        """The closed loop (module docstring) for ``duration`` [s]: driver torque ``T_drv(t)`` [N m],
        vehicle speed ``v_veh`` [m/s], rack spring ``k_ld`` [N/m] and damper ``c_ld`` [N s/m], the
        plant integrated to the relative tolerance ``rtol``.
        Returns ``t``, ``theta_sw`` [rad], ``omega_sw`` [rad/s], ``T_sw`` [N m] and ``i_tgt`` [A]
        at the samples."""
        ident = self.md.coSimulation.modelIdentifier
        fmu = self._cls(guid=self.md.guid, unzipDirectory=self._dir, modelIdentifier=ident, instanceName="xl")
        vr = self.vr
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([vr["rack_port.k_ld"], vr["rack_port.c_ld"], vr["integrator.rtol"]], [k_ld, c_ld, rtol])
        fmu.exitInitializationMode()
        n = int(math.ceil(duration / Ts - 1e-9))
        t = np.arange(n) * Ts
        T = np.asarray(T_drv(t), dtype=float)
        sources = [SENSOR_SOURCES[c][0] for c in input_names]
        read = [vr[s] for s in sources if s != "v_veh"]
        pos = {s: i for i, s in enumerate(s for s in sources if s != "v_veh")}
        setv = [vr["T_drv"], vr["i_tgt"], vr["F_ld"], vr["v_veh"]]
        i_out = stepper.law.outputs.index(next(s for s in stepper.law.outputs if s.name == "i_tgt"))
        out = {k: np.zeros(n) for k in ("theta_sw", "omega_sw", "i_tgt")}
        stepper.init()
        m = np.zeros(len(sources))
        for k in range(n):
            vals = fmu.getReal(read + [vr["theta_sw"], vr["omega_sw"]])
            for j, s in enumerate(sources):
                m[j] = v_veh if s == "v_veh" else vals[pos[s]]
            out["theta_sw"][k], out["omega_sw"][k] = vals[-2], vals[-1]
            y = stepper.step(m)
            # a step the law reports failed (a QP solve stopped at its cap) keeps the last current
            i = y[i_out] if y is not None else (out["i_tgt"][k - 1] if k else 0.0)
            out["i_tgt"][k] = i
            fmu.setReal(setv, [float(T[k]), float(i), 0.0, v_veh])
            fmu.doStep(currentCommunicationPoint=k * Ts, communicationStepSize=Ts)
        fmu.terminate()
        fmu.freeInstance()
        return {"t": t, "T_sw": T, **out}


@dataclass(frozen=True)
class LoopCheck:
    """A law's loop measures: the mean torque width ``H`` [N m] (:data:`studies.loops.METRICS`), share
    removed [1] (:func:`studies.compare.score.removed`), limit cycle, the Lissajous run's current
    targets [A] and the failed steps."""

    H: float
    removed: float
    limit_cycle: bool
    residual: float
    i_tgt: np.ndarray
    failures: int


def references(plant: Any) -> dict[str, float]:
    """``H_map`` and ``H_ref`` [N m]: the map's and the frictionless map's mean torque width on the
    comparison's Lissajous test at its old point, native runs with the set's (ideal) sensors."""
    from controllers import standard_map
    from plant.friction import frictionless
    from studies.compare import bench
    from studies.compare.scenario import CompareScenario

    sc = param_sets.load_toml(CompareScenario, COMPARE)
    L = sc.lissajous
    law = standard_map.law()

    def H(p: Any) -> float:
        r = bench.lissajous(
            p, law, L.old_amplitude, L.old_frequency, L.settle, L.periods, L.load, sc.integration
        )
        return float(r.metrics["mean_torque_width"])

    return {"H_map": H(plant), "H_ref": H(frictionless(plant, sc.frictionless_scale))}


def check(
    fmu: PlantFMU, stepper: Any, input_names: list[str], Ts: float, refs: dict[str, float]
) -> LoopCheck:
    """The Lissajous test and the hands-off return of the comparison with the compiled law in the loop."""
    from studies.compare import bench, score
    from studies.compare.scenario import CompareScenario
    from studies.standard import lissajous

    sc = param_sets.load_toml(CompareScenario, COMPARE)
    L, ho = sc.lissajous, sc.hands_off
    f, A = L.old_frequency, L.old_amplitude
    r = fmu.run(
        stepper,
        input_names,
        L.settle + L.periods / f,
        lambda t: A * np.sin(2 * math.pi * f * t),
        L.load.vehicle_speed,
        Ts,
        L.load.k_ld,
        L.load.c_ld,
        sc.integration.rtol,
    )
    failures = stepper.failures
    H = float(lissajous.loop_metrics(r["t"], r["T_sw"], r["theta_sw"], f)["mean_torque_width"])

    def hold(t: np.ndarray) -> np.ndarray:
        rise = ho.T_hold * 0.5 * (1.0 - np.cos(np.pi * np.clip(t / ho.t_ramp, 0.0, 1.0)))
        return np.where(t < ho.t_release, rise, 0.0)

    h = fmu.run(
        stepper,
        input_names,
        ho.duration,
        hold,
        L.load.vehicle_speed,
        Ts,
        L.load.k_ld,
        L.load.c_ld,
        sc.integration.rtol,
    )
    failures += stepper.failures
    after = h["t"] >= ho.t_release
    ta = h["t"][after] - ho.t_release
    residual, _, cycle = bench.sustained(
        ta, h["theta_sw"][after], h["omega_sw"][after], float(ta[-1]), ho.tail, sc.limit_cycle
    )
    return LoopCheck(
        H, score.removed(H, refs["H_map"], refs["H_ref"]), bool(cycle), float(residual), r["i_tgt"], failures
    )
