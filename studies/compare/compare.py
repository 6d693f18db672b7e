"""``compare``: the assist laws side by side on the full plant, against the map and a frictionless ideal.

Every law is designed for the parameter set (:func:`controllers.design.design`: its gains
from the design model, its margins at the design points) and then run, like the
standard map on the **frictionless plant** (every friction force x ``frictionless_scale``,
:func:`plant.friction.frictionless`), through:

* the Lissajous test at ``lissajous.frequencies`` (:mod:`studies.standard.lissajous`);
* the inverse-input test at ``inverse.frequencies`` (:mod:`studies.standard.inverse_input`);
* a hands-off return and a ramp and hold through centre (:mod:`studies.compare.tests`);
* the on-centre weave on the vehicle (:mod:`studies.vehicle.weave`), when ``weave = "yes"``.

The sensors carry the scenario's nominal ECU noise and quantisation (``[sensors]``; the
default parameter set's sensors are ideal), for the design and for every run.

The table has one row per law. The friction-caused torque hysteresis is the law's
torque hysteresis at zero angle minus the frictionless reference's, and the part removed
is ``1 - (H_law - H_ref) / (H_map - H_ref)`` at the table's Lissajous frequency. The RMS
loop distance is the RMS over the period of the wheel-angle difference to the reference
at equal driver torque (both loops are driven by the same sine). Road feel is the
inverse-input gain at ``inverse.f_feel``. RMS current and battery energy are taken over
the last Lissajous period at ``lissajous.f_table``.

**Robustness** (``robust = "yes"``, ``ceps-ctrl compare --robust``): each law, designed
for the nominal set, on plants whose friction (``mu_c``, ``mu_ba``) is off by the
``robust.friction`` factors, and with every sensor's noise and quantisation times
``robust.noise``. Per case: stable (every run finite and inside the physical envelope),
limit cycle (a sustained oscillation in the hands-off return or the hold), and the share
of the nominal hysteresis benefit that remains (the same removal measure, against the map
on the same perturbed plant).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl import params as P
from ceps_ctrl.errors import CepsError, SimulationError
from ceps_ctrl.params import array_param, choice, int_param, names, param
from controllers import design as D
from controllers.base import AssistLaw
from plant.friction import frictionless, scale_friction
from studies.compare import tests as T
from studies.runner import simulate
from studies.scenario import Integration
from studies.standard import inverse_input as II
from studies.standard import lissajous as LJ
from studies.standard._rigsim import run_cases
from studies.study import Metric, Study, StudyContext, StudyResult

REFERENCE = "frictionless"


@dataclass(frozen=True)
class SensorNoise:
    """Nominal ECU sensor noise (1 sigma) and quantisation steps."""

    T_tb_noise: float = param("N*m", "torque-sensor noise", ge=0, typical=(0.0, 0.5))
    T_tb_quant: float = param("N*m", "torque-sensor quantisation", ge=0, typical=(0.0, 0.5))
    i_m_noise: float = param("A", "current-sensor noise", ge=0, typical=(0.0, 2.0))
    i_m_quant: float = param("A", "current-sensor quantisation", ge=0, typical=(0.0, 1.0))
    theta_m_quant: float = param("rad", "motor-angle quantisation", ge=0, typical=(0.0, 0.1))
    theta_sw_quant: float = param("rad", "steering-angle quantisation", ge=0, typical=(0.0, 0.05))


@dataclass(frozen=True)
class LissajousTest:
    frequencies: tuple = array_param("Hz", "sine frequencies", gt=0)
    f_table: float = param("Hz", "the frequency the table reports (one of the frequencies)", gt=0)
    torque_amplitude: float = param("N*m", "steering-wheel torque amplitude", gt=0)
    settle: float = param("s", "time before the analysed periods", ge=0)
    periods: int = int_param("periods after settling (the last is analysed)", ge=2)
    load: T.BenchLoad

    def validate(self) -> list[str]:
        if not any(abs(f - self.f_table) < 1e-9 for f in self.frequencies):
            return [f"f_table: {self.f_table:g} Hz must be one of the frequencies"]
        return []


@dataclass(frozen=True)
class InverseTest:
    frequencies: tuple = array_param("Hz", "rack-force frequencies", gt=0)
    f_feel: float = param("Hz", "the road-feel frequency of the table (one of the frequencies)", gt=0)
    force_offset: float = param("N", "rack force offset")
    force_amplitude: float = param("N", "rack force amplitude", gt=0)
    vehicle_speed: float = param("m/s", "vehicle speed the map sees", ge=0)
    settle: float = param("s", "time before the analysed periods", ge=0)
    periods: int = int_param("analysed periods", ge=1)

    def validate(self) -> list[str]:
        if not any(abs(f - self.f_feel) < 1e-9 for f in self.frequencies):
            return [f"f_feel: {self.f_feel:g} Hz must be one of the frequencies"]
        return []


@dataclass(frozen=True)
class Robustness:
    friction: tuple = array_param("1", "factors on mu_c and mu_ba of every contact", gt=0)
    noise: float = param("1", "factor on every sensor's noise and quantisation", gt=0)


@dataclass(frozen=True)
class CompareScenario:
    laws: tuple = names("assist laws compared (the map is always among them)", tuple(D.LAWS))
    frictionless_scale: float = param("1", "every friction force of the reference times this", gt=0, lt=1)
    observer_tol: float = param(
        "1", "friction estimates agree within this times T_c (observer convergence)", gt=0, lt=1
    )
    weave: str = choice("run the on-centre weave on the vehicle", ("yes", "no"))
    robust: str = choice("run the robustness sweep", ("yes", "no"))
    sensors: SensorNoise
    lissajous: LissajousTest
    inverse: InverseTest
    hands_off: T.HandsOff
    ramp_hold: T.RampHold
    hold_load: T.BenchLoad
    limit_cycle: T.LimitCycle
    robustness: Robustness
    integration: Integration


def with_noise(p: Any, s: SensorNoise, k: float = 1.0) -> Any:
    """``p`` with the sensors' noise and quantisation set to ``k`` times ``s``."""
    return P.replace(p, **{
        "sensors.T_tb.noise_std": k * s.T_tb_noise, "sensors.T_tb.quant": k * s.T_tb_quant,
        "sensors.i_m.noise_std": k * s.i_m_noise, "sensors.i_m.quant": k * s.i_m_quant,
        "sensors.theta_m.quant": k * s.theta_m_quant, "sensors.theta_sw.quant": k * s.theta_sw_quant,
    })  # fmt: skip


# ------------------------------------------------------------------------------------- cases
@dataclass(frozen=True)
class Case:
    """One closed-loop test of one law (picklable: parameter sets and the law's values only)."""

    test: str  # "lissajous", "inverse", "hands_off", "ramp_hold", "weave"
    law: str  # the row it belongs to (a law name or the reference)
    plant: Any
    assist: AssistLaw
    sc: CompareScenario
    f: float = 0.0


def lissajous(plant: Any, law: AssistLaw, sc: CompareScenario, f: float) -> dict[str, Any]:
    """One Lissajous run (:mod:`studies.standard.lissajous`'s test and metrics) with its effort.

    Returns the loop metrics (:func:`studies.standard.lissajous.loop_metrics`), the last
    period's ``T`` [N m], ``theta`` [rad] and ``phase`` [1], the RMS motor current ``i_rms``
    [A] and the battery energy ``energy`` [J] over that period, and ``envelope_inside``.
    """
    L = sc.lissajous
    pp = T.bench_plant(plant, L.load)
    A, w, v = L.torque_amplitude, 2 * math.pi * f, L.load.vehicle_speed
    ts = simulate(
        pp,
        law,
        L.settle + L.periods / f,
        lambda t: {"T_drv": A * np.sin(w * t), "F_ld": 0 * t, "v_veh": v + 0 * t},
        options=sc.integration.options(),
        label=f"compare lissajous {f:g} Hz",
    )
    t, T_sw, th = ts.t, ts["T_sw"], ts["theta_sw"]
    sel = t >= t[-1] - 1.0 / f
    out = {
        "metrics": LJ.loop_metrics(t, T_sw, th, f), "T": T_sw[sel], "theta": th[sel],
        "phase": (t[sel] - t[sel][0]) * f, "i_rms": float(np.sqrt(np.mean(ts["i_m"][sel] ** 2))),
        "energy": float(np.trapezoid(ts["P_bat"][sel], t[sel])),
        "envelope_inside": bool(ts.meta["envelope"]["inside"]),
    }  # fmt: skip
    if "qp_ok" in law.model.output_names and abs(f - L.f_table) < 1e-9:  # --- NMPC (issue 10)
        out.update(solve_times(law, ts))
    if "F_r_hat" in law.model.output_names:  # the rack-force estimate against the true rack force
        F, F_hat = ts["F_load"][sel], ts["ctrl.F_r_hat"][sel]
        out["F_r_error"] = float(np.sqrt(np.mean((F_hat - F) ** 2)) / max(float(np.ptp(F)), 1e-300))
    return out


def solve_times(law: AssistLaw, ts: Any) -> dict[str, float]:
    """The law's step replayed in compiled C on the run's sensor samples (:mod:`ceps_ctrl.replay`):
    per-sample time's median, 99th percentile and maximum [s] (NMPC, issue 10)."""
    from ceps_ctrl.replay import replay

    m = law.model
    rp = replay(m.F, law.xc0(), np.vstack([ts[n] for n in m.input_names]).T, law.pc)
    s = rp.stats()
    return {"solve_median": s["median"], "solve_p99": s["p99"], "solve_max": s["max"]}


def observer_convergence(plant: Any, law: AssistLaw, sc: CompareScenario, f: float) -> dict[str, Any]:
    """The LuGre observer started from the wrong presliding limit, on the same sensor samples.

    The Lissajous test at ``f`` runs with the law from its initial state; its recorded sensor
    samples are replayed through the law's function from ``z0 = -T_s / sigma0`` (the bristle
    deflected against the first motion), so both observers see the same measurements. The
    convergence time is the last time their friction estimates differ by more than
    ``observer_tol`` times ``T_c`` [s].
    """
    L = sc.lissajous
    pp = T.bench_plant(plant, L.load)
    A, w = L.torque_amplitude, 2 * math.pi * f
    ts = simulate(
        pp,
        law,
        L.settle + L.periods / f,
        lambda t: {"T_drv": A * np.sin(w * t), "F_ld": 0 * t, "v_veh": L.load.vehicle_speed + 0 * t},
        options=sc.integration.options(),
        label="observer convergence",
    )
    m, fr = law.model, law.params.friction
    xc = law.xc0().copy()
    xc[m.index("state", "z")] = -fr.T_s / law.params.presliding.sigma0
    u = np.vstack([ts[n] for n in m.input_names])
    k_T = m.output_names.index("T_f_hat")
    T_wrong = np.empty(len(ts.t))
    for k in range(len(ts.t)):
        xn, y = m.F(xc, u[:, k], law.pc)
        xc, T_wrong[k] = np.array(xn).ravel(), float(y[k_T])
    d = np.abs(T_wrong - ts["ctrl.T_f_hat"])
    off = np.flatnonzero(d > sc.observer_tol * fr.T_c)
    return {
        "t_conv": float(ts.t[off[-1] + 1] - ts.t[0]) if off.size and off[-1] + 1 < len(d) else 0.0,
        "dT_0": float(d[0]),
        "converged": bool(off.size == 0 or off[-1] < len(d) - 1),
        "envelope_inside": bool(ts.meta["envelope"]["inside"]),
    }


def _inverse_scenario(sc: CompareScenario, f: float) -> Any:
    v = sc.inverse
    return II.InverseInputScenario(
        frequencies=(f,), force_offset=v.force_offset, force_amplitude=v.force_amplitude,
        vehicle_speed=v.vehicle_speed, settle=v.settle, periods=v.periods,
        rack_stiffness=0.0, rack_damping=0.0,
        friction_scale=1.0, gradient_step=0.25, integration=sc.integration,
    )  # fmt: skip


def run_case(c: Case) -> dict[str, Any]:
    """Run one case; a failing simulation is reported (``ok = False``), not raised."""
    from studies import runner  # --- NMPC (issue 10): fallbacks counted over the case's runs

    runner.FALLBACKS.clear()
    try:
        if c.test == "lissajous":
            r = lissajous(c.plant, c.assist, c.sc, c.f)
        elif c.test == "observer":
            r = observer_convergence(c.plant, c.assist, c.sc, c.f)
        elif c.test == "inverse":
            r = II.run_case(II.InvCase(c.plant, c.f, _inverse_scenario(c.sc, c.f), c.assist))
        elif c.test == "hands_off":
            r = T.hands_off(
                c.plant,
                c.assist,
                c.sc.hands_off,
                c.sc.lissajous.load,
                c.sc.limit_cycle,
                c.sc.integration,
                f"hands-off {c.law}",
            )
        elif c.test == "ramp_hold":
            r = T.ramp_hold(
                c.plant,
                c.assist,
                c.sc.ramp_hold,
                c.sc.hold_load,
                c.sc.limit_cycle,
                c.sc.integration,
                f"ramp-hold {c.law}",
            )
        else:
            from studies.vehicle import weave as W

            wsc = W.STUDY.scenario({"friction_scales": [1.0]})
            r = W.run_case(W.WeaveCase(c.plant, wsc, c.assist, 1.0))
        r["ok"] = True
        if runner.FALLBACKS:
            r["fallbacks"] = float(sum(runner.FALLBACKS))
        return r
    except (SimulationError, CepsError) as exc:
        return {"ok": False, "error": str(exc)}


# ----------------------------------------------------------------------------------- metrics
def torque_hysteresis(r: dict[str, Any]) -> float:
    """Torque hysteresis at zero angle [N m] of a Lissajous result."""
    return float(r["metrics"]["deadband"])


def angle_hysteresis(r: dict[str, Any]) -> float:
    """Angle hysteresis at zero torque [rad] of a Lissajous result."""
    return float(r["metrics"]["hysteresis"])


def loop_distance(r: dict[str, Any], ref: dict[str, Any]) -> float:
    """RMS wheel-angle difference to the reference loop at equal phase of the driver sine [rad]."""
    ph = np.linspace(0.0, 1.0, 401)[:-1]
    a = np.interp(ph, r["phase"], r["theta"])
    b = np.interp(ph, ref["phase"], ref["theta"])
    return float(np.sqrt(np.mean((a - b) ** 2)))


def removed(H_law: float, H_map: float, H_ref: float) -> float:
    """Share of the map's friction-caused hysteresis removed [1] (module docstring)."""
    fc = H_map - H_ref
    return float("nan") if fc <= 0 else 1.0 - (H_law - H_ref) / fc


# ------------------------------------------------------------------------------------- study
def designs(p: Any, laws: tuple[str, ...], opts: D.DesignOptions, progress: bool) -> dict[str, D.Design]:
    """Each law designed for ``p``, in order; the map first."""
    from ceps_ctrl.progress import bar

    order = ["map"] + [n for n in laws if n != "map"]
    out = {}
    with bar(len(order), "compare: design", "laws", progress) as pb:
        for n in order:
            out[n] = D.design(n, p, opts)
            pb.update(1)
    return out


def _cases(rows: dict[str, tuple[Any, AssistLaw]], sc: CompareScenario, tests: list[str]) -> list[Case]:
    out = []
    for row, (plant, law) in rows.items():
        for test in tests:
            if test == "lissajous":
                out += [Case(test, row, plant, law, sc, float(f)) for f in sc.lissajous.frequencies]
            elif test == "inverse":
                out += [Case(test, row, plant, law, sc, float(f)) for f in sc.inverse.frequencies]
            elif test == "observer":
                if "z" in law.model.state_names and row != REFERENCE:
                    out.append(Case(test, row, plant, law, sc, sc.lissajous.f_table))
            else:
                out.append(Case(test, row, plant, law, sc))
    return out


def _group(cases: list[Case], results: list[dict[str, Any]]) -> dict[tuple[str, str], list[tuple[Case, Any]]]:
    out: dict[tuple[str, str], list[tuple[Case, Any]]] = {}
    for c, r in zip(cases, results, strict=True):
        out.setdefault((c.law, c.test), []).append((c, r))
    return out


def run(ctx: StudyContext) -> StudyResult:
    sc: CompareScenario = ctx.scenario
    t0 = time.perf_counter()
    p = with_noise(ctx.plant, sc.sensors)
    opts = D.load_options()
    des = designs(p, sc.laws, opts, ctx.progress)
    rows: dict[str, tuple[Any, AssistLaw]] = {n: (p, d.law) for n, d in des.items()}
    rows[REFERENCE] = (frictionless(p, sc.frictionless_scale), des["map"].law)
    tests = ["lissajous", "inverse", "hands_off", "ramp_hold", "observer"]
    tests += ["weave"] if sc.weave == "yes" else []
    cases = _cases(rows, sc, tests)
    results = run_cases(run_case, cases, ctx.jobs, "compare: runs", ctx.progress)
    g = _group(cases, results)
    table = summarise(g, des, sc)
    res = StudyResult()
    from studies.compare import report

    report.figures(res, g, sc, list(rows))
    robust, safer = None, []
    if sc.robust == "yes":
        f_t = sc.lissajous.f_table
        done = {row: lissajous_result(g, row, f_t) for row in rows}  # the nominal runs, not repeated
        nominal_H = {row: torque_hysteresis(r) if r is not None else float("nan") for row, r in done.items()}
        robust, safer = robustness(p, des, sc, opts, ctx.jobs, ctx.progress, nominal_H)
        report.robust_figure(res, robust, sc)
        for row in safer:
            if row["law_params"] is not None:
                res.texts[f"{row['law']}-safer.toml"] = P.dump_toml(
                    row["law_params"],
                    f"law {row['law']}: safer tuning (kappa {row['kappa_safer']:.3g}) that holds in the "
                    f"robustness cases {', '.join(row['failed'])} (ceps-ctrl compare --robust)",
                )
    report.tables(res, table, robust, safer)
    for name, d in des.items():
        res.texts[f"{name}.toml"] = P.dump_toml(
            d.params,
            f"law {name}, designed by controllers.design for the compared parameter set (ceps-ctrl compare)",
        )
    res.extra = {
        "designs": {n: d.report for n, d in des.items()},
        "table": table,
        "robustness": robust,
        "safer_tunings": [{k: v for k, v in r.items() if k != "law_params"} for r in safer],
        "wall_time_s": time.perf_counter() - t0,
    }
    _headline(res, table, sc)
    res.notes += report.notes(table, robust, sc, safer)
    return res


def lissajous_result(g: dict, row: str, f: float) -> dict[str, Any] | None:
    """Row ``row``'s Lissajous result at ``f`` [Hz] in the grouped results ``g`` (None: failed, not run)."""
    for c, r in g.get((row, "lissajous"), []):
        if abs(c.f - f) < 1e-9:
            return r if r["ok"] else None
    return None


def summarise(g: dict, des: dict[str, D.Design], sc: CompareScenario) -> list[dict[str, Any]]:
    """One row per law (the reference last) with the table's quantities (module docstring)."""
    f_t, f_feel = sc.lissajous.f_table, sc.inverse.f_feel

    def liss(row: str, f: float) -> dict[str, Any] | None:
        return lissajous_result(g, row, f)

    ref_l, map_l = liss(REFERENCE, f_t), liss("map", f_t)
    out = []
    for row in [*des, REFERENCE]:
        L = liss(row, f_t)
        d: dict[str, Any] = {"law": row}
        if L is not None and ref_l is not None and map_l is not None:
            H = torque_hysteresis(L)
            d.update({
                "T_hyst": H, "T_hyst_change": H - torque_hysteresis(map_l),
                "T_hyst_friction": H - torque_hysteresis(ref_l),
                "removed": removed(H, torque_hysteresis(map_l), torque_hysteresis(ref_l)),
                "angle_hyst": angle_hysteresis(L), "loop_distance": loop_distance(L, ref_l),
                "i_rms": L.get("i_rms", float("nan")), "energy": L.get("energy", float("nan")),
                "closure": float(L["metrics"]["closure"]),
            })  # fmt: skip
        for f in sc.lissajous.frequencies:
            Lf, Rf, Mf = liss(row, f), liss(REFERENCE, f), liss("map", f)
            if Lf is not None and Rf is not None and Mf is not None:
                d[f"removed_{f:g}Hz"] = removed(
                    torque_hysteresis(Lf), torque_hysteresis(Mf), torque_hysteresis(Rf)
                )
        if L is not None and "F_r_error" in L:
            d["F_r_error"] = L["F_r_error"]
        # --- NMPC (issue 10): solve time of the compiled step, fallbacks over every test
        if L is not None and "solve_median" in L:
            d.update({k: L[k] for k in ("solve_median", "solve_p99", "solve_max")})
        fb = [r["fallbacks"] for key, lst in g.items() if key[0] == row for _, r in lst if "fallbacks" in r]
        if fb:
            d["fallbacks"] = float(sum(fb))
        obs = [r for _, r in g.get((row, "observer"), []) if r["ok"]]
        if obs:
            d["t_conv"] = obs[0]["t_conv"] if obs[0]["converged"] else float("inf")
        inv = [(c.f, r) for c, r in g.get((row, "inverse"), []) if r["ok"]]
        feel = [r for f, r in inv if abs(f - f_feel) < 1e-9]
        if feel:
            d["feel_gain"] = feel[0]["mag"]
        ho = g.get((row, "hands_off"), [(None, {"ok": False})])[0][1]
        if ho["ok"]:
            d.update(
                {
                    "ho_overshoot": ho["overshoot"],
                    "ho_settling": ho["settling"],
                    "ho_residual": ho["residual"],
                    "ho_offset": ho["offset"],
                    "ho_limit_cycle": ho["limit_cycle"],
                }
            )
        rh = g.get((row, "ramp_hold"), [(None, {"ok": False})])[0][1]
        if rh["ok"]:
            d.update(
                {
                    "deadband": rh["deadband"],
                    "hold_residual": rh["residual"],
                    "hold_reversals": rh["reversals"],
                    "hold_limit_cycle": rh["limit_cycle"],
                }
            )
        wv = g.get((row, "weave"), [])
        if wv and wv[0][1]["ok"]:
            wm = wv[0][1]["metrics"]
            d.update(
                {
                    "weave_" + k: float(wm[k])
                    for k in ("torque_hysteresis", "torque_deadband", "torque_at_0g")
                    if k in wm
                }
            )
        ok_all = all(
            r["ok"] and r.get("envelope_inside", True)
            for key, lst in g.items()
            if key[0] == row
            for _, r in lst
        )
        d["stable_runs"] = ok_all
        d["limit_cycle"] = bool(d.get("ho_limit_cycle", False) or d.get("hold_limit_cycle", False))
        if row in des:
            m = des[row].report["margins"]
            d.update({"pm_min": m["pm_min_deg"], "gm_min": m["gm_min_db"], "margins_pass": m["pass"]})
        out.append(d)
    return out


def _headline(res: StudyResult, table: list[dict[str, Any]], sc: CompareScenario) -> None:
    f = sc.lissajous.f_table
    for row in table:
        n = row["law"]
        if "removed" in row and n != REFERENCE:
            res.metrics[f"{n}_removed"] = Metric(
                float(row["removed"]),
                "1",
                f"{n}: share of the map's friction-caused torque hysteresis removed at {f:g} Hz",
            )
        if "T_hyst" in row:
            res.metrics[f"{n}_T_hyst"] = Metric(
                float(row["T_hyst"]), "N*m", f"{n}: torque hysteresis at zero angle, {f:g} Hz"
            )
        res.metrics[f"{n}_limit_cycle"] = Metric(float(row["limit_cycle"]), "1", f"{n}: 1 = a limit cycle")
        if "feel_gain" in row:
            res.metrics[f"{n}_feel_gain"] = Metric(
                float(row["feel_gain"]), "N*m/N", f"{n}: inverse-input gain at {sc.inverse.f_feel:g} Hz"
            )


def robustness(
    p: Any, des: dict[str, D.Design], sc: CompareScenario, opts: D.DesignOptions, jobs: int, progress: bool,
    nominal_H: dict[str, float] | None = None,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Each law (designed for ``p``) on the perturbed plants (module docstring), and the safer
    tunings of the laws that fail a case (:func:`safer_tunings`).

    Per case the map and the frictionless reference run on the same perturbed plant, so
    the removal is measured as nominally; ``retained`` is that removal over the nominal one,
    from ``nominal_H``: each row's torque hysteresis [N m] at the table frequency on ``p``
    (the comparison's own runs; NaN where one failed), run here when not given.
    """
    f = sc.lissajous.f_table
    perturbed = {f"friction x{k:g}": scale_friction(p, float(k)) for k in sc.robustness.friction}
    perturbed[f"noise x{sc.robustness.noise:g}"] = with_noise(p, sc.sensors, sc.robustness.noise)
    rows = {"nominal": p, **perturbed}
    cases = []
    for case, pp in (rows if nominal_H is None else perturbed).items():
        cases.append(
            Case(
                "lissajous",
                f"{case}|{REFERENCE}",
                frictionless(pp, sc.frictionless_scale),
                des["map"].law,
                sc,
                f,
            )
        )
        for n, d in des.items():
            tests = ("lissajous",) if case == "nominal" else ("lissajous", "hands_off", "ramp_hold")
            cases += [Case(t, f"{case}|{n}", pp, d.law, sc, f) for t in tests]
    results = sweep_cases(cases, jobs, "compare: robustness", progress)
    g = _group(cases, results)

    def H(key: str) -> float:
        case, row = key.split("|", 1)
        if case == "nominal" and nominal_H is not None:
            return nominal_H[row]
        r = g[(key, "lissajous")][0][1]
        return torque_hysteresis(r) if r["ok"] else float("nan")

    nominal = {n: removed(H(f"nominal|{n}"), H("nominal|map"), H(f"nominal|{REFERENCE}")) for n in des}
    out = []
    for case in perturbed:
        for n in des:
            key = f"{case}|{n}"
            runs = [r for k, lst in g.items() if k[0] == key for _, r in lst]
            stable = all(r["ok"] and r.get("envelope_inside", True) for r in runs)
            lc = any(r.get("limit_cycle", False) for r in runs if r["ok"])
            rem = removed(H(key), H(f"{case}|map"), H(f"{case}|{REFERENCE}"))
            kept = rem / nominal[n] if n != "map" and nominal[n] > 0 else float("nan")
            out.append(
                {
                    "case": case,
                    "law": n,
                    "stable": stable,
                    "limit_cycle": lc,
                    "T_hyst": H(key),
                    "removed": rem,
                    "retained": kept,
                }
            )
    return out, safer_tunings(p, des, out, rows, sc, opts, jobs, progress, nominal, H)


@dataclass(frozen=True)
class CaseEvaluator:
    """Sweep evaluator of comparison cases: the point ``{"case": index}`` runs ``cases[index]``
    (:func:`run_case`) and returns the scalars the robustness table reads."""

    cases: tuple[Case, ...]

    def __call__(self, point: dict[str, Any]) -> dict[str, Any]:
        c = self.cases[int(point["case"])]
        r = run_case(c)
        out: dict[str, Any] = {
            "ok": bool(r["ok"]),
            "envelope_inside": bool(r.get("envelope_inside", True)),
            "limit_cycle": bool(r.get("limit_cycle", False)),
            "case_error": "" if r["ok"] else r["error"],  # "error" is the sweep's own column
        }
        if r["ok"] and c.test == "lissajous":
            out["deadband"] = float(r["metrics"]["deadband"])
        return out

    def fingerprint(self) -> str:
        import hashlib
        import pickle

        return hashlib.sha256(pickle.dumps(self.cases)).hexdigest()


def sweep_cases(cases: list[Case], jobs: int, label: str, progress: bool) -> list[dict[str, Any]]:
    """The cases run through the sweep machinery (:func:`studies.sweep.run_sweep`: local worker
    processes, crash isolation, one progress bar) in a temporary folder; results in case order,
    shaped like :func:`run_case`'s (``metrics.deadband`` for a Lissajous run)."""
    import tempfile

    from studies.sweep import run_sweep

    points = [{"case": i, "test": c.test, "row": c.law} for i, c in enumerate(cases)]
    with tempfile.TemporaryDirectory(prefix="ceps-compare-") as tmp:
        res = run_sweep(
            points, CaseEvaluator(tuple(cases)), tmp, workers=jobs, label=label, progress=progress
        )
    out = []
    for row in res.rows:
        if row["status"] != "ok" or not row.get("ok"):
            out.append({"ok": False, "error": row.get("case_error") or row.get("error", "")})
            continue
        r: dict[str, Any] = {
            "ok": True,
            "envelope_inside": bool(row["envelope_inside"]),
            "limit_cycle": bool(row["limit_cycle"]),
        }
        if row.get("deadband") is not None:
            r["metrics"] = {"deadband": row["deadband"]}
        out.append(r)
    return out


def safer_tunings(
    p: Any,
    des: dict[str, D.Design],
    robust: list[dict[str, Any]],
    plants: dict[str, Any],
    sc: CompareScenario,
    opts: D.DesignOptions,
    jobs: int,
    progress: bool,
    nominal: dict[str, float],
    H: Any,
) -> list[dict[str, Any]]:
    """For each law that is unstable or cycles in a robustness case, the design procedure's safer
    tuning (:func:`controllers.design.safer_tuning`) that holds in every case it failed
    (Lissajous, hands-off and hold finite, in the envelope, without a limit cycle), with the
    removal it keeps on the nominal plant."""
    f = sc.lissajous.f_table
    out = []
    for n in des:
        failed = [r["case"] for r in robust if r["law"] == n and (not r["stable"] or r["limit_cycle"])]
        if not failed:
            continue

        def holds(law: AssistLaw, n: str = n, failed: list[str] = failed) -> bool:
            cases = [
                Case(t, f"{case}|{n}", plants[case], law, sc, f)
                for case in failed
                for t in ("lissajous", "hands_off", "ramp_hold")
            ]
            rs = sweep_cases(cases, jobs, f"compare: safer tuning of {n}", progress)
            return all(
                r["ok"] and r.get("envelope_inside", True) and not r.get("limit_cycle", False) for r in rs
            )

        law, tried = D.safer_tuning(n, des[n], holds, opts)
        row: dict[str, Any] = {
            "law": n, "failed": failed,
            "kappa": getattr(getattr(des[n].params, "compensation", None), "kappa", None),
            "tried": tried, "holds": law is not None, "law_params": None, "removed_nominal": float("nan"),
        }  # fmt: skip
        if law is not None:
            r = run_case(Case("lissajous", f"nominal|{n}|safer", p, law, sc, f))
            H_s = torque_hysteresis(r) if r["ok"] else float("nan")
            row["removed_nominal"] = removed(H_s, H("nominal|map"), H(f"nominal|{REFERENCE}"))
            row["kappa_safer"] = law.params.compensation.kappa
            row["law_params"] = law.params
        out.append(row)
    return out


STUDY = Study(
    name="compare",
    title="Assist laws compared: map, compensators, friction feedforward, LuGre observer, EKF",
    scenario_cls=CompareScenario,
    scenario_file="compare.toml",
    run=run,
    in_all=False,
)
