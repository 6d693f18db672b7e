"""LuGre friction from a friction rig (format ``friction``): the static curve, then the presliding part.

Coefficient samples ``mu_k = F_k / N_k`` [1] (coefficient form, ``F = mu |N|``, :mod:`ceps_ctrl.lugre`).

1. **Static curve** from constant-speed plateaus in both directions. A plateau is a run
   of samples whose slip stays within ``plateau_tolerance`` (relative) of its first value
   for at least ``plateau_min_duration``, faster than ``rest_speed``; its level is the mean
   of ``mu`` over the trailing ``plateau_fraction``. The model's steady state (its smooth
   ``|v|``, tolerance ``numerics.v_eps``)

       mu_ss(v) = g(v) v / |v|_s + sigma2 v,   g(v) = mu_c + (mu_ba - mu_c) exp(-(v / v_sb)^2)

   is fitted to the plateau levels (ipopt, :mod:`studies.identify.fitting`), starting from
   the torque-form fit of the column-friction study
   (:func:`ceps_ctrl.lugre.fit_steady_state`, same curve, on ``|v|, |mu|``).
2. **Presliding part** ``sigma0``, ``sigma1`` with the static values fixed: an NLP in CasADi
   (ipopt, exact Hessian) over the simulated contact on the whole record. With the slip
   held over each sample interval (as the rig simulator holds its inputs), the bristle
   ODE ``p' = v - a p``, ``a = sigma0 |v|_s / g(v)``, is linear, and its exact update is

       p_k+1 = p_k exp(-a dt) + v (1 - exp(-a dt)) / a,
       mu_k  = sigma0 p_k + sigma1 exp(-(v/v_d)^2) (v - a p_k) + sigma2 v,

   so the fitted model is the plant's contact itself, sampled without discretisation
   error (real data: sample well below the bristle time constant ``g / (sigma0 |v|)``).
   Each record's initial bristle deflection is a nuisance unknown ``z0 = p0 sigma0 / mu_ba``
   in ``[-1, 1]``. The decay velocity ``v_d`` of the bristle damping is fitted with them.

   The record fit is trusted only when it describes the data to their noise: its residual
   RMS must stay within ``max_residual_ratio`` of the measurement noise, estimated from the
   scatter of ``mu`` inside the plateaus' averaging windows (pooled standard deviation).
   Otherwise (the slip was not held between samples, the rig has dynamics the contact
   alone does not have) the static values of step 1 are reported and the presliding values
   as unidentifiable by these data.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from ceps_ctrl import lugre
from ceps_ctrl.lugre import LuGre
from ceps_ctrl.params import int_param, param
from studies.identify.data import DataError, Record
from studies.identify.fitting import Estimate, Fit, FitSettings, Unknown, fit

STATIC = ("mu_c", "mu_ba", "v_sb", "sigma2")
PRESLIDING = ("sigma0", "sigma1", "v_d")
UNITS = {"mu_c": "1", "mu_ba": "1", "v_sb": "m/s", "sigma2": "s/m", "sigma0": "1/m", "sigma1": "s/m",
         "v_d": "m/s"}  # fmt: skip
HINTS = {
    "mu_c": "plateaus well above the Stribeck speed",
    "mu_ba": "plateaus below and near the Stribeck speed",
    "v_sb": "plateaus below, near and above the Stribeck speed",
    "sigma2": "plateaus at high speed (the viscous term)",
    "sigma0": "speed steps or reversals sampled faster than the bristle time constant g/(sigma0 |v|)",
    "sigma1": "speed steps sampled finely (the jump sigma1 dv at each step)",
    "v_d": "speed steps to levels below and above the decay velocity v_d",
}


@dataclass(frozen=True)
class FrictionSettings:
    """Plateau detection of the static curve (settings table ``[friction]``)."""

    plateau_tolerance: float = param("1", "relative slip band of a constant-speed plateau", gt=0, lt=1)
    plateau_min_duration: float = param("s", "shortest plateau", gt=0)
    plateau_fraction: float = param("1", "trailing fraction of a plateau that is averaged", gt=0, le=1)
    rest_speed: float = param("m/s", "slower than this is rest, not a plateau", gt=0)
    min_plateaus: int = int_param("plateaus needed (both directions together)", ge=5)
    max_residual_ratio: float = param(
        "1", "the record fit is rejected when its residual RMS exceeds the plateau noise by this factor", gt=1
    )


@dataclass
class Plateau:
    """A constant-speed plateau: mean slip [m/s], mean coefficient [1], samples averaged, record index,
    start and end [s], standard deviation of ``mu`` in the averaging window [1]."""

    v: float
    mu: float
    n: int
    record: int
    t0: float
    t1: float
    std: float


def plateau_noise(plateaus: list[Plateau]) -> float:
    """Pooled standard deviation of ``mu`` inside the plateaus' averaging windows [1]."""
    dof = sum(p.n - 1 for p in plateaus)
    return float(np.sqrt(sum((p.n - 1) * p.std**2 for p in plateaus) / dof)) if dof > 0 else float("nan")


@dataclass
class FrictionResult:
    contact: str
    static: Fit  # the plateau fit (static curve)
    presliding: Fit | None  # the fit over the whole records (all six values), None without transients
    plateaus: list[Plateau]
    fitted: LuGre  # start values where not identified
    notes: list[str]
    curves: dict[str, Any]
    rejected: str | None = None  # why the record fit is not used (None: it is)

    def estimates(self) -> list[Estimate]:
        """The final estimates: the fit over the records, else the plateau fit (presliding unidentifiable)."""
        if self.presliding is not None and self.rejected is None:
            return list(self.presliding.estimates)
        return list(self.static.estimates) + [
            Estimate(
                n, UNITS[n], getattr(self.fitted, n), None, None, None, "unidentifiable", str(self.rejected)
            )
            for n in PRESLIDING
        ]


def coefficient_samples(rec: Record) -> np.ndarray:
    """``mu = F / N`` [1] of a record; refuses a normal load that is not positive."""
    N = rec["N"]
    bad = np.nonzero(~(N > 0))[0]
    if bad.size:
        more = f" and {bad.size - 1} more rows" if bad.size > 1 else ""
        raise DataError(
            f"{rec.source}: normal load N must be > 0 (a contact without load has no coefficient); it is "
            f"{N[bad[0]]:g} N at data row {bad[0] + 1}{more}"
        )
    return rec["F"] / N


def find_plateaus(records: list[Record], s: FrictionSettings) -> list[Plateau]:
    """Constant-speed plateaus of every record (module docstring)."""
    out = []
    for ri, rec in enumerate(records):
        t, v, mu = rec.t, rec["v"], coefficient_samples(rec)
        n, start = len(t), 0
        for k in range(1, n + 1):
            if k < n and abs(v[k] - v[start]) <= s.plateau_tolerance * max(abs(v[start]), s.rest_speed):
                continue
            seg = slice(start, k)
            vm = float(np.mean(v[seg]))
            if t[k - 1] - t[start] >= s.plateau_min_duration and abs(vm) > s.rest_speed:
                m = k - start
                k0 = start + min(m - 1, int(m * (1.0 - s.plateau_fraction)))
                std = float(np.std(mu[k0:k], ddof=1)) if k - k0 > 1 else 0.0
                out.append(Plateau(float(np.mean(v[k0:k])), float(np.mean(mu[k0:k])), k - k0, ri,
                                   float(t[start]), float(t[k - 1]), std))  # fmt: skip
            start = k
    return out


def fit_static(
    plateaus: list[Plateau], start: LuGre, v_eps: float, s: FrictionSettings, fs: FitSettings, source: str
) -> Fit:
    """Fit ``mu_c, mu_ba, v_sb, sigma2`` to the plateau levels (module docstring)."""
    pos = [p for p in plateaus if p.v > 0]
    neg = [p for p in plateaus if p.v < 0]
    if not pos or not neg:
        side = "positive" if not pos else "negative"
        raise DataError(f"{source}: no constant-speed plateau at {side} slip; the static curve needs them "
                        f"in both directions (found {len(plateaus)}: a plateau holds its speed within "
                        f"{s.plateau_tolerance:g} for at least {s.plateau_min_duration:g} s)")  # fmt: skip
    if len(plateaus) < s.min_plateaus:
        raise DataError(f"{source}: {len(plateaus)} constant-speed plateaus; the static curve needs at least "
                        f"{s.min_plateaus} (4 parameters and their errors)")  # fmt: skip
    v = np.array([p.v for p in plateaus])
    mu = np.array([p.mu for p in plateaus])
    c0, s0, v0, b0 = lugre.fit_steady_state(np.abs(v), np.abs(mu))  # starting values
    guess = {"mu_c": c0, "mu_ba": max(s0, c0), "v_sb": v0, "sigma2": max(b0, 0.0)}
    top = float(np.max(np.abs(v)))
    unknowns = [
        Unknown("mu_c", "1", guess["mu_c"], max(abs(guess["mu_c"]), 1e-6), 0.0, np.inf, HINTS["mu_c"]),
        Unknown("mu_ba", "1", guess["mu_ba"], max(abs(guess["mu_ba"]), 1e-6), 0.0, np.inf, HINTS["mu_ba"]),
        Unknown("v_sb", "m/s", guess["v_sb"], max(guess["v_sb"], 1e-9), 1e-12, np.inf, HINTS["v_sb"]),
        Unknown("sigma2", "s/m", guess["sigma2"], max(guess["sigma2"], float(np.max(np.abs(mu))) / top),
                0.0, np.inf, HINTS["sigma2"]),
    ]  # fmt: skip
    vv = ca.DM(v)
    mm = ca.DM(mu)

    def res(x: ca.MX) -> ca.MX:
        f = replace(start, mu_c=x[0], mu_ba=x[1], v_sb=x[2], sigma2=x[3])
        return lugre.steady_state(vv, f, v_eps) - mm

    out = fit(res, unknowns, fs, "ipopt")
    # an unidentifiable value falls back to the start set's, not to the initial guess
    for e in out.estimates:
        if e.value is None:
            e.start = getattr(start, e.name)
    return out


def _step_function(v_eps: float) -> ca.Function:
    """One held-slip sample of the contact (module docstring): ``(p, [v, dt], f) -> (p_next, mu)``."""
    p = ca.MX.sym("p")
    vd = ca.MX.sym("vdt", 2)
    fp = ca.MX.sym("f", 7)  # mu_c, mu_ba, v_sb, sigma0, sigma1, v_d, sigma2
    v, dt = vd[0], vd[1]
    f = LuGre(*[fp[i] for i in range(7)])
    p_next = lugre.relax_exact(p, v, dt, f, v_eps)
    mu = lugre.coefficient(p, v, f, v_eps)
    # expanded to SX: the scan then runs each step as a few flops, not through the MX interpreter
    return ca.Function("lugre_sample", [p, vd, fp], [p_next, mu]).expand()


def simulate_contact(t: np.ndarray, v: np.ndarray, f: Any, p0: Any, v_eps: float) -> Any:
    """Coefficient ``mu_k`` [1] of the contact with the slip ``v`` held over each interval of ``t``."""
    n = len(t)
    dt = np.append(np.diff(t), 0.0)
    step = _step_function(v_eps).mapaccum("lugre_record", n)
    fvec = ca.vertcat(f.mu_c, f.mu_ba, f.v_sb, f.sigma0, f.sigma1, f.v_d, f.sigma2)
    _, mu = step(p0, ca.DM(np.vstack([v, dt])), ca.repmat(fvec, 1, n))
    # mapaccum returns the state after each step; mu_k uses p_k: the first output is p_1.., mu is per step
    return mu


def fit_records(records: list[Record], static: LuGre, v_eps: float, fs: FitSettings) -> Fit:
    """All six LuGre values (and each record's initial deflection) over the simulated contact.

    Starts from the static fit and the start set's ``sigma0``, ``sigma1``; the plateau samples
    hold the static curve, the transients the presliding values, so the errors of all six
    come with their correlations.
    """
    mus = [coefficient_samples(r) for r in records]
    names = (*STATIC, *PRESLIDING)
    top = max(float(np.max(np.abs(r["v"]))) for r in records)
    scale = {"mu_c": static.mu_c, "mu_ba": static.mu_ba, "v_sb": static.v_sb,
             "sigma2": max(static.sigma2, static.mu_c / top), "sigma0": static.sigma0,
             "sigma1": max(static.sigma1, 1e-6), "v_d": static.v_d}  # fmt: skip
    lo = {"v_sb": 1e-12, "v_d": 1e-12}
    unknowns = [
        Unknown(n, UNITS[n], getattr(static, n), scale[n], lo.get(n, 0.0), np.inf, HINTS[n]) for n in names
    ]
    for i in range(len(records)):
        unknowns.append(Unknown(f"z0[{i}]", "1", 0.0, 1.0, -1.0, 1.0, "", report=False))

    def res(x: ca.MX) -> ca.MX:
        f = replace(static, **{n: x[j] for j, n in enumerate(names)})
        parts = []
        for i, (r, mu) in enumerate(zip(records, mus, strict=True)):
            p0 = x[len(names) + i] * f.mu_ba / f.sigma0
            parts.append(simulate_contact(r.t, r["v"], f, p0, v_eps).T - ca.DM(mu))
        return ca.vertcat(*parts)

    return fit(res, unknowns, fs, "ipopt")


def has_transients(records: list[Record], s: FrictionSettings) -> bool:
    """Whether any record changes its slip by more than the plateau band (steps, reversals, motion)."""
    for r in records:
        v = r["v"]
        if np.any(np.abs(np.diff(v)) > s.plateau_tolerance * np.maximum(np.abs(v[:-1]), s.rest_speed)):
            return True
    return False


def identify(
    records: list[Record], contact: str, start: LuGre, v_eps: float, s: FrictionSettings, fs: FitSettings
) -> FrictionResult:
    """Static curve then presliding part of the contact ``contact`` (module docstring)."""
    notes: list[str] = []
    src = ", ".join(r.source for r in records)
    pl = find_plateaus(records, s)
    st = fit_static(pl, start, v_eps, s, fs, src)
    vals = {n: st.value(n) for n in STATIC}
    if vals["mu_ba"] < vals["mu_c"]:
        notes.append(f"mu_ba {vals['mu_ba']:.4g} came out below mu_c {vals['mu_c']:.4g} (no Stribeck peak in "
                     "the data); the parameter file gets mu_ba = mu_c")  # fmt: skip
        vals["mu_ba"] = vals["mu_c"]
    static = replace(start, **vals)
    pre, rejected = None, None
    if has_transients(records, s):
        pre = fit_records(records, static, v_eps, fs)
        noise = plateau_noise(pl)
        ratio = pre.rms / noise if noise > 0 else np.inf
        if ratio > s.max_residual_ratio:
            rejected = (
                f"the fit over the records leaves a residual RMS {pre.rms:.3g}, {ratio:.3g} times the "
                f"plateau noise {noise:.3g} (allowed {s.max_residual_ratio:g}): the held-slip contact does "
                "not describe the transients (slip not imposed, or sampled too slowly)"
            )
            notes.append(rejected + "; static values from the plateaus, presliding values unidentifiable")
            pre.extra["rejected"] = rejected
    else:
        rejected = "no speed change in the data (the presliding values show only in transients)"
        notes.append(rejected + "; sigma0, sigma1 and v_d are unidentifiable")
    if pre is not None and rejected is None:
        fitted = replace(static, **{n: pre.value(n) for n in (*STATIC, *PRESLIDING)})
    else:
        fitted = static
    z0 = [pre.value(f"z0[{i}]") if pre is not None else 0.0 for i in range(len(records))]
    curves = _curves(records, pl, fitted, v_eps, z0)
    if not lugre.is_passive(fitted):
        notes.append(
            "the fitted contact may not be passive (sigma1(v)|v| > 4 g(v) somewhere); lower v_d or sigma1"
        )
    return FrictionResult(contact, st, pre, pl, fitted, notes, curves, rejected)


def _curves(
    records: list[Record], pl: list[Plateau], f: LuGre, v_eps: float, z0: list[float]
) -> dict[str, Any]:
    """Data and model for the overlay figures and tables."""
    sims = []
    for r, z in zip(records, z0, strict=True):
        mu = coefficient_samples(r)
        p0 = z * f.mu_ba / f.sigma0
        sim = np.array(simulate_contact(r.t, r["v"], f, p0, v_eps)).ravel()
        sims.append({"t": r.t, "v": r["v"], "mu": mu, "mu_model": sim})
    vv = np.array([p.v for p in pl])
    grid = np.concatenate([-np.geomspace(np.abs(vv).max(), np.abs(vv).min(), 200),
                           np.geomspace(np.abs(vv).min(), np.abs(vv).max(), 200)])  # fmt: skip
    curve = np.asarray(lugre.steady_state(np.asarray(grid, float), f, v_eps), float).ravel()
    return {"records": sims, "plateau_v": vv, "plateau_mu": np.array([p.mu for p in pl]), "grid_v": grid,
            "grid_mu": curve}  # fmt: skip
