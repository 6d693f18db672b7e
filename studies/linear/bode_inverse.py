"""``bode-inverse``: the linearised inverse input (wheel held, ``F_ld -> T_sw``) beside the nonlinear study.

Same operating conditions as the nonlinear ``inverse-input`` study (its scenario
file, :mod:`studies.standard.inverse_input`): angle port with the rig at
``theta_ref = 0``, rack force bias ``F_ld = force_offset`` [N], vehicle speed,
rack spring/damper and friction scale as there, standard map in the loop (plant
ZOH-discretised at the ECU rate with the discrete law, as the simulator runs it).

Two linearisations, both reported (a linear study states the friction regime it linearises in):

* ``rest`` -- presliding: every LuGre contact is the spring ``sigma0 N`` and damper
  ``(sigma1 + sigma2) N`` (bristles centred). Valid while the slip stays inside the
  presliding range ``mu_ba / sigma0`` [m].
* ``sliding`` -- the drive slides steadily at ``bias_rate`` [rad/s] of the wheel (the
  rig turns with ``omega_ref = bias_rate``); its sign chooses the branch: negative =
  the rack moves the way ``F_ld > 0`` pushes it (loading branch, the rack back-drives
  the pinion and the column back-drives the worm). Friction is the Stribeck slope
  plus the load-dependent part ``mu dN`` (an efficiency on the transmitted torque).

The nonlinear run swings the rack by far more than the presliding range while its
velocity reverses twice per period, so neither regime is the truth: the column
sticks between a loading and an unloading branch (a friction loop). Its first
harmonic lies between the presliding (too stiff: the bristle springs ground the
rack) and the one-branch sliding model, with a rate-independent phase lag that no
linearisation at a point gives. A third linearisation takes the amplitude into account:

* ``describing function`` -- at each nonlinear frequency ``f_k``, every contact is
  replaced by the linear element that passes the same first harmonic as it did in the
  nonlinear run at the test amplitude: from the first harmonics of its friction force
  ``F_1`` and slip speed ``V_1``, ``Y = F_1 / V_1 = c_eq - j k_eq / omega`` [N s/m], a
  damper ``c_eq = Re Y`` and a spring ``k_eq = -omega Im Y`` (at most the contact's own
  presliding impedance, at least zero); at rest (bristles centred) a contact is the
  spring ``sigma0 N`` and the damper ``(sigma1 + sigma2) N``, so ``sigma0 = k_eq / N``,
  ``sigma1 = c_eq / N``, ``sigma2 = 0`` with ``N`` the run's mean normal load. The loop
  is then linearised at rest and evaluated at ``f_k`` alone (one linearisation per
  frequency: the equivalent elements depend on the amplitude the run reached there).

Per nonlinear frequency the study reports

    ratio_k = |H_lin(f_k)| / |G_nl(f_k)|  [1],    dphase_k = arg H_lin(f_k) - arg G_nl(f_k)  [deg]

(wrapped to (-180, 180]) for each regime and for the describing function (``df``).

Plot: log-spaced frequencies ``f_points`` from ``f_min`` to ``f_max`` [Hz], magnitude
in N m per kN of rack force, unwrapped phases. A linearisation whose closed loop is
unstable (:func:`ceps_ctrl.linearize.loop_analysis`) has no frequency response: it is
reported (``REGIME_stable = 0``, its magnitudes NaN) and not drawn.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import CepsError
from ceps_ctrl.params import choice, int_param, param
from studies.linear.bode import describe_mode, frequencies, least_stable
from studies.linear.common import OperatingPointSpec, assist_loop, operating_point, response
from studies.standard import inverse_input
from studies.study import Metric, Study, StudyContext, StudyResult, Table

REGIMES = ("rest", "sliding")
REGIME_NAMES = {"rest": "friction presliding (rest)", "sliding": "friction sliding"}


@dataclass(frozen=True)
class BodeInverseScenario:
    f_min: float = param("Hz", "lowest frequency of the linear curves", gt=0)
    f_max: float = param("Hz", "highest frequency of the linear curves", gt=0)
    f_points: int = int_param("log-spaced frequencies of the linear curves", ge=2)
    bias_rate: float = param("rad/s", "wheel rate of the sliding linearisation (sign = branch)")
    n_settle: int = int_param("controller samples unrolled to settle", ge=1, le=100000)
    f_drift: float = param("Hz", "closed-loop modes slower than this are angle drift, not judged", ge=0)
    compare_nonlinear: str = choice("run the nonlinear inverse-input cases and compare", ("yes", "no"))

    def validate(self) -> list[str]:
        if self.f_max <= self.f_min:
            return [f"f_max: {self.f_max:g} Hz must be above f_min ({self.f_min:g} Hz)"]
        return []


def inverse_spec(inv: Any, regime: str, bias_rate: float, n_settle: int) -> OperatingPointSpec:
    """The operating point of the inverse-input scenario ``inv`` in ``regime``."""
    return OperatingPointSpec(
        regime=regime,
        driver_port="angle",
        T_drv=0.0,
        theta_ref=0.0,
        rate=bias_rate,
        F_ld=inv.force_offset,
        v_veh=inv.vehicle_speed,
        k_ld=inv.rack_stiffness,
        controller="law",
        n_settle=n_settle,
    )


def linear_inverse(plant: Any, inv: Any, sc: BodeInverseScenario, regime: str, law: Any):
    """``(closed loop, operating point)`` of the inverse input in ``regime`` (plant as the study runs it)."""
    pp = inverse_input.study_plant(plant, inv)
    spec = inverse_spec(inv, regime, sc.bias_rate, sc.n_settle)
    if regime == "sliding" and sc.bias_rate == 0:
        raise CepsError("bode-inverse: bias_rate must be non-zero for the sliding linearisation")
    op = operating_point(pp, spec, law)
    return assist_loop(pp, law, op, "angle", n_settle=sc.n_settle, f_drift=sc.f_drift), op


def describing_plant(plant: Any, contacts: dict[str, dict[str, Any]], f: float) -> Any:
    """``plant`` with every contact the linear element of its first harmonics at ``f`` [Hz] (module
    docstring): ``sigma0 = k_eq / N``, ``sigma1 = c_eq / N``, ``sigma2 = 0``.

    ``contacts``: per contact key, ``F1`` [N] and ``V1`` [m/s] (complex first harmonics) and ``N``
    [N] (mean normal load) of the nonlinear run. ``Y`` is limited to the contact's presliding
    impedance ``(sigma1 + sigma2) N + sigma0 N / (j omega)`` in magnitude (a contact that hardly
    slipped is its bristles), and ``k_eq``, ``c_eq`` to at least a millionth of their presliding
    values (both must stay positive).
    """
    from plant.ceps import contacts as plant_contacts

    w = 2 * np.pi * f
    changes: dict[str, float] = {}
    for c in plant_contacts():
        lg, fh = c.params(plant), contacts[c.key]
        N = max(abs(fh["N"]), 1e-300)
        Y_pre = (lg.sigma1 + lg.sigma2) * N + lg.sigma0 * N / (1j * w)
        Y = fh["F1"] / fh["V1"] if abs(fh["V1"]) > 0 else Y_pre
        if not np.isfinite(Y) or abs(Y) > abs(Y_pre):
            Y = Y_pre
        k_eq = max(-w * Y.imag, DF_FLOOR * lg.sigma0 * N)
        c_eq = max(Y.real, DF_FLOOR * max(lg.sigma1 + lg.sigma2, 1e-300) * N)
        changes.update({f"{c.friction}.sigma0": k_eq / N, f"{c.friction}.sigma1": c_eq / N,
                        f"{c.friction}.sigma2": 0.0})  # fmt: skip
    return param_sets.replace(plant, **changes)


DF_FLOOR = 1e-6  # least equivalent spring and damper of a contact, relative to its presliding ones


def describing_response(plant: Any, inv: Any, sc: BodeInverseScenario, law: Any, nl: list[dict[str, Any]],
                        jobs: int = 1, show: bool = True) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """``(H_df(f_k), stable_k)`` over the nonlinear frequencies: one describing-function loop each."""
    cases = [DFCase(plant, inv, sc, law, float(f), r["contacts"]) for f, r in zip(inv.frequencies, nl,
                                                                                   strict=True)]  # fmt: skip
    out = inverse_input.run_cases(describing_case, cases, jobs, "bode-inverse describing function", show)
    return np.array([H for H, _ in out]), np.array([ok for _, ok in out])


@dataclass(frozen=True)
class DFCase:
    plant: Any
    inv: Any
    sc: BodeInverseScenario
    law: Any
    f: float
    contacts: dict


def describing_case(case: DFCase) -> tuple[complex, bool]:
    """``H_df(f)`` (NaN where its closed loop is unstable) and its stability, of one frequency."""
    base = inverse_input.study_plant(case.plant, case.inv)
    df = describing_plant(base, case.contacts, case.f)
    spec = inverse_spec(case.inv, "rest", case.sc.bias_rate, case.sc.n_settle)
    op = operating_point(df, spec, case.law)
    al = assist_loop(df, case.law, op, "angle", n_settle=case.sc.n_settle, f_drift=case.sc.f_drift)
    if not al.loop.stable:
        return complex(np.nan, np.nan), False
    return complex(response(al.closed, "T_sw", "F_ld", np.array([case.f]))[0]), True


def wrap_deg(a: np.ndarray) -> np.ndarray:
    """Angle wrapped to (-180, 180] [deg]."""
    return -((-np.asarray(a) + 180.0) % 360.0 - 180.0)


def run(ctx: StudyContext) -> StudyResult:
    import matplotlib.pyplot as plt

    sc: BodeInverseScenario = ctx.scenario
    inv = inverse_input.STUDY.scenario()
    f = frequencies(sc)  # the same log-spaced grid as the direct Bode study
    f_nl = np.asarray(inv.frequencies, float)
    res = StudyResult()
    fig, ax = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    cols, units = {"f": f}, {"f": "Hz"}
    at_nl: dict[str, np.ndarray] = {}
    for i, regime in enumerate(REGIMES):
        al, op = linear_inverse(ctx.plant, inv, sc, regime, ctx.law)
        ok = bool(al.loop.stable)
        label = f"linearised, {REGIME_NAMES[regime]}"
        if ok:
            H = response(al.closed, "T_sw", "F_ld", f)
            at_nl[regime] = response(al.closed, "T_sw", "F_ld", f_nl)
            ax[0].loglog(f, np.abs(H) * 1e3, color=f"C{i}", label=label)
            ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(H))), color=f"C{i}", label=label)
        else:
            H = np.full(f.shape, np.nan + 0j)
            at_nl[regime] = np.full(f_nl.shape, np.nan + 0j)
            ax[0].plot([], [], color=f"C{i}", ls=":",
                       label=f"{label}: UNSTABLE (|z| = {al.loop.rho:.4f}), not drawn")
            res.notes.append(f"{regime}: the closed-loop linearisation is UNSTABLE (least stable mode "
                             f"{describe_mode(least_stable(al.closed))}, |z| = {al.loop.rho:.6f}); "
                             "no frequency response is drawn")
        cols[f"{regime}_mag"], cols[f"{regime}_phase"] = np.abs(H), np.degrees(np.unwrap(np.angle(H)))
        units[f"{regime}_mag"], units[f"{regime}_phase"] = "N*m/N", "deg"
        res.metrics[f"{regime}_mag_lowest_f"] = Metric(
            float(np.abs(H[0])), "N*m/N", f"|T_sw/F_ld| at {f[0]:g} Hz"
        )
        res.metrics[f"{regime}_stable"] = Metric(float(ok), "1", "1 = closed loop stable")
        res.metrics[f"{regime}_T_assist"] = Metric(op.c["T_assist"], "N*m", "column assist at the point")
        res.notes.append(f"{regime}: friction regime per contact {op.regime}")
    if sc.compare_nonlinear == "yes":
        cases = [inverse_input.InvCase(ctx.plant, float(fk), inv, ctx.law) for fk in f_nl]
        nl = inverse_input.run_cases(inverse_input.run_case, cases, ctx.jobs, "inverse-input", ctx.progress)
        G = np.array([r["mag"] * np.exp(1j * np.radians(r["phase"])) for r in nl])
        H_df, df_ok = describing_response(ctx.plant, inv, sc, ctx.law, nl, ctx.jobs, ctx.progress)
        at_nl["df"] = H_df
        res.metrics["df_stable_points"] = Metric(float(np.sum(df_ok)), "1",
                                                 "frequencies whose describing-function loop is stable")
        res.metrics["df_unstable_points"] = Metric(float(np.sum(~df_ok)), "1",
                                                   "frequencies whose describing-function loop is unstable")
        ax[0].loglog(f_nl, np.abs(H_df) * 1e3, "-^", color="C2", ms=4, lw=1.2, label=DF_LABEL)
        ax[1].semilogx(f_nl, np.degrees(np.unwrap(np.angle(H_df))), "-^", color="C2", ms=4, lw=1.2,
                       label=DF_LABEL)  # fmt: skip
        if not np.all(df_ok):
            bad = ", ".join(f"{x:g}" for x in f_nl[~df_ok])
            ax[0].plot([], [], "x", color="k", label=f"describing function unstable at {bad} Hz (not drawn)")
            res.notes.append(f"describing function: the loop is UNSTABLE at {bad} Hz (not drawn)")
        cmp_cols = {"f": f_nl, "nonlinear_mag": np.abs(G), "nonlinear_phase": np.degrees(np.angle(G))}
        cmp_units = {"f": "Hz", "nonlinear_mag": "N*m/N", "nonlinear_phase": "deg"}
        for regime, H in at_nl.items():
            ratio = np.abs(H) / np.abs(G)
            dph = wrap_deg(np.degrees(np.angle(H)) - np.degrees(np.angle(G)))
            cmp_cols.update({f"{regime}_mag": np.abs(H), f"{regime}_ratio": ratio, f"{regime}_dphase": dph})
            cmp_units.update({f"{regime}_mag": "N*m/N", f"{regime}_ratio": "1", f"{regime}_dphase": "deg"})
            at0 = f"at {f_nl[0]:g} Hz"
            if np.all(np.isfinite(ratio)):  # else the linearisation is unstable: no comparison
                worst = int(np.argmax(np.abs(np.log(ratio))))
                worst_ratio, worst_f = float(ratio[worst]), float(f_nl[worst])
                big = float(np.max(np.abs(dph)))
            else:
                worst_ratio = worst_f = big = float("nan")
            res.metrics[f"{regime}_ratio_lowest_f"] = Metric(float(ratio[0]), "1", f"|H_lin|/|G_nl| {at0}")
            res.metrics[f"{regime}_ratio_worst"] = Metric(worst_ratio, "1", "ratio farthest from 1")
            res.metrics[f"{regime}_ratio_worst_f"] = Metric(worst_f, "Hz", "where it is")
            res.metrics[f"{regime}_dphase_max_abs"] = Metric(big, "deg", "largest |dphase|")
            res.metrics[f"{regime}_dphase_lowest_f"] = Metric(float(dph[0]), "deg", f"dphase {at0}")
        res.tables["comparison"] = Table(cmp_cols, cmp_units)
        ax[0].loglog(f_nl, np.abs(G) * 1e3, "ko", ms=4, label="nonlinear simulation (inverse-input study)")
        ax[1].semilogx(f_nl, np.degrees(np.unwrap(np.angle(G))), "ko", ms=4,
                       label="nonlinear simulation (inverse-input study)")
        res.metrics["nonlinear_mag_lowest_f"] = Metric(float(np.abs(G[0])), "N*m/N", f"at {f_nl[0]:g} Hz")
        ph0 = float(np.angle(G[0], deg=True))
        res.metrics["nonlinear_phase_lowest_f"] = Metric(ph0, "deg", f"at {f_nl[0]:g} Hz")
    ax[0].set_ylabel("|steering-wheel torque / rack force|\n[N m/kN]")
    ax[1].set_ylabel("phase (unwrapped) [deg]")
    ax[1].set_xlabel("frequency [Hz]")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    ax[0].legend(fontsize=7)
    ax[0].set_title(
        "Paper Fig. 13: inverse input, steering wheel held, rack force to wheel torque "
        f"(law '{ctx.law.name}')\n"
        f"rack force {inv.force_offset:g} N + sine, v = {inv.vehicle_speed * 3.6:g} km/h; linearised "
        f"(rest: presliding; sliding at {sc.bias_rate:g} rad/s; describing function at the test amplitude) "
        "and nonlinear",
        fontsize=9,
    )
    fig.tight_layout()
    res.figures["bode"] = fig
    res.tables["bode"] = Table(cols, units)
    res.notes.append(
        "neither point linearisation is the nonlinear regime: the rack swing exceeds the presliding range "
        "and reverses each half period (friction loop); the describing-function loop replaces each contact "
        "by the spring and damper that pass its first harmonic at the test amplitude (module docstring)"
    )
    return res


DF_LABEL = "describing function at the test amplitude (each contact's equivalent spring and damper)"


def metric_names(sc: BodeInverseScenario) -> list[str]:
    """The metrics :func:`run` returns under ``sc``."""
    out = [f"{r}_{k}" for r in REGIMES for k in ("mag_lowest_f", "stable", "T_assist")]
    if sc.compare_nonlinear == "yes":
        out += ["df_stable_points", "df_unstable_points", "nonlinear_mag_lowest_f",
                "nonlinear_phase_lowest_f"]  # fmt: skip
        per = ("ratio_lowest_f", "ratio_worst", "ratio_worst_f", "dphase_max_abs", "dphase_lowest_f")
        out += [f"{r}_{k}" for r in (*REGIMES, "df") for k in per]
    return out


# headline metrics of the index page (keys or fnmatch patterns, studies.index)
HEADLINE = ("rest_stable", "sliding_stable", "rest_ratio_lowest_f", "sliding_ratio_lowest_f", "df_ratio_*",
            "nonlinear_mag_lowest_f", "nonlinear_phase_lowest_f")

STUDY = Study(
    "bode-inverse",
    "Bode of the inverse input (rack force to wheel torque, wheel held) against the nonlinear study "
    "(paper Fig. 13)",
    BodeInverseScenario,
    "bode-inverse.toml",
    run,
    metric_names=metric_names,
)
