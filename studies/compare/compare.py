"""``compare``: the assist laws side by side on the full plant, against the map and a frictionless ideal.

Every law is designed for the parameter set by its spec's design procedure
(:func:`controllers.registry.design`: its gains from the design models and the design bench,
``controllers/params/design.toml`` and the law's own tuning file; nothing of this scenario
reaches a design). Laws the user brings (``compare --law NAME:KIND=FILE``: a law of a known kind
with the user's own parameter file) run beside them undesigned. Every law, the standard map and
the map on the **frictionless plant** (every friction force x ``frictionless_scale``,
:func:`plant.friction.frictionless`; the reference) run through the bench tests of
:mod:`studies.compare.bench`:

* the Lissajous test on the grid of amplitudes and frequencies (unsettled loops lengthened, then
  reported unsettled and not scored);
* the quasi-static steering characteristic;
* the inverse-input test over ``inverse.frequencies``;
* a hands-off return and a ramp and hold through centre on the bench;
* hands-off releases on the single-track vehicle from a steady turn and after a torque pulse, at
  each speed of ``vehicle.speeds``;
* with the driver's arms on the wheel: a hold, and (``weave = "yes"``) the on-centre weave;
* the on-centre weave without arms (``weave = "yes"``);
* the observer-convergence replay, for laws whose spec declares one.

The sensors carry the scenario's nominal ECU noise and quantisation (``[sensors]``; the default
parameter set's sensors are ideal), for the design and for every run.

The measures (:mod:`studies.compare.score`) and the table (:mod:`studies.compare.table`):
the share of friction removed per grid point, its median and worst; the loop distance; the
characteristic deviation; the hands-off damping over speed; limit cycles and chatter on the
torque, the current and the angle (:func:`studies.compare.bench.chatter_of`, against the
reference's same test); the margins of the design; each law's counters and estimates. The Monte
Carlo over plants the laws were not designed on (``compare --monte-carlo N``) is
:mod:`studies.compare.monte_carlo`; the robustness cases (``robust = "yes"``)
:mod:`studies.compare.robustness`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from ceps_ctrl import params as param_sets
from controllers import design as bench_design
from controllers import registry, standard_map
from controllers.base import AssistLaw
from plant.friction import frictionless
from studies.compare import bench
from studies.compare.bench import TestResult
from studies.compare.scenario import FAULT_KINDS, CompareScenario, inverse_scenario, with_noise
from studies.standard._rigsim import run_cases
from studies.study import Metric, Study, StudyContext, StudyResult

REFERENCE = "frictionless"
TESTS = (
    "lissajous",
    "characteristic",
    "inverse",
    "hands_off",
    "ramp_hold",
    "vehicle",
    "arm_hold",
    "arm_weave",
    "weave",
    "observer",
    "faults",
)
WEAVE_TESTS = ("arm_weave", "weave")


@dataclass(frozen=True)
class Case:
    """One bench test of one row (picklable: parameter sets and the law's values only).

    ``test`` is one of :data:`TESTS`; ``row`` the law's row name or the reference; ``point`` the
    test's point: ``(amplitude [N m], frequency [Hz])`` of a Lissajous or observer run,
    ``(frequency,)`` of an inverse-input run, ``(speed [m/s], "turn" | "pulse")`` of a vehicle
    release, ``()`` otherwise.
    """

    test: str
    row: str
    plant: Any
    law: AssistLaw
    sc: CompareScenario
    point: tuple = ()

    def run(self) -> TestResult:
        """Run the case (:mod:`studies.compare.bench`); a failing simulation is a failed result."""
        sc, L, law, p = self.sc, self.sc.lissajous, self.law, self.plant
        g = bench.guarded
        if self.test == "lissajous":
            A, f = self.point
            timed = (A, f) == (L.old_amplitude, L.old_frequency) and self.row != REFERENCE
            return g(
                bench.lissajous,
                p,
                law,
                A,
                f,
                L.settle,
                L.periods,
                L.load,
                sc.integration,
                timed,
                sc.closure_max,
                sc.extra_periods,
            )
        if self.test == "observer":
            A, f = self.point
            return g(
                bench.observer_convergence,
                p,
                law,
                A,
                f,
                L.settle,
                L.periods,
                L.load,
                sc.integration,
                sc.observer_tol,
            )
        if self.test == "characteristic":
            return g(bench.characteristic, p, law, sc.characteristic, L.load, sc.integration)
        if self.test == "inverse":
            (f,) = self.point
            return g(bench.inverse_input, p, law, f, inverse_scenario(sc, f))
        if self.test == "hands_off":
            return g(
                bench.hands_off,
                p,
                law,
                sc.hands_off,
                L.load,
                sc.limit_cycle,
                sc.integration,
                f"hands-off {self.row}",
                sc.chatter,
            )
        if self.test == "ramp_hold":
            return g(
                bench.ramp_hold,
                p,
                law,
                sc.ramp_hold,
                sc.hold_load,
                sc.limit_cycle,
                sc.integration,
                f"ramp-hold {self.row}",
                sc.chatter,
            )
        if self.test == "vehicle":
            speed, kind = self.point
            return g(bench.vehicle_release, p, law, speed, kind, sc.vehicle, sc.limit_cycle, sc.integration)
        if self.test == "arm_hold":
            return g(bench.arm_hold, p, law, sc.arm, sc.hold_load, sc.limit_cycle, sc.integration, sc.chatter)
        if self.test == "arm_weave":
            return g(bench.arm_weave, p, law, sc.arm)
        if self.test == "weave":
            return g(bench.weave, p, law)
        if self.test == "faults":
            (kind,) = self.point
            # the power stage's current-rate limit, as the shipped map declares it
            di_max = standard_map.load_params().di_max
            return g(bench.fault_run, p, law, sc.faults, kind, L.load, sc.integration, di_max)
        raise ValueError(f"unknown test {self.test!r}; known: {TESTS}")


def run_case(c: Case) -> TestResult:
    """:meth:`Case.run` (a module-level function for worker processes)."""
    return c.run()


Results = dict[tuple[str, str], list[tuple[Case, TestResult]]]


def group(cases: list[Case], results: list[Any]) -> Results:
    """The results by (row, test), each with its case."""
    g: Results = {}
    for c, r in zip(cases, results, strict=True):
        g.setdefault((c.row, c.test), []).append((c, r))
    return g


def result_at(g: Results, row: str, test: str, point: tuple | None = None) -> TestResult | None:
    """Row ``row``'s successful result of ``test`` (at ``point`` when given); None when failed or not run."""
    for c, r in g.get((row, test), []):
        if point is None or _same(c.point, point):
            return r if r.ok else None
    return None


def _same(a: tuple, b: tuple) -> bool:
    if len(a) != len(b):
        return False
    return all(abs(x - y) < 1e-9 if isinstance(x, float) else x == y for x, y in zip(a, b, strict=True))


def torque_width(r: TestResult) -> float:
    """Torque width at zero angle [N m] of a Lissajous result (:data:`studies.loops.METRICS`, signed): the
    first comparison's width."""
    return float(r.metrics["torque_width_at_zero_angle"])


def friction_width(r: TestResult) -> float:
    """The width the share removed is taken of: the loop's mean torque width [N m] (its area over its angle
    span, :data:`studies.loops.METRICS`, signed). Unlike the width at zero angle it is not decided at
    the one crossing where the wheel overshoots the centre under a stiff rack spring (the loops of the
    map and of the frictionless plant cross themselves there at several grid points)."""
    return float(r.metrics["mean_torque_width"])


# ------------------------------------------------------------------------------------- study
def designs(
    p: Any, laws: tuple[str, ...], bench_opts: bench_design.DesignOptions, progress: bool
) -> dict[str, bench_design.Design]:
    """Each law designed for ``p`` on the design bench, in order; the map first."""
    from ceps_ctrl.progress import bar

    order = ["map"] + [n for n in laws if n != "map"]
    out = {}
    with bar(len(order), "compare: design", "laws", progress) as pb:
        for n in order:
            out[n] = registry.design(n, p, bench_opts)
            pb.update(1)
    return out


def user_design(p: Any, law: AssistLaw, bench_opts: bench_design.DesignOptions) -> bench_design.Design:
    """A law the user brought with its own parameters: not designed here; its margins at the bench's
    design points (NaN where they cannot be taken) and what it was tuned on."""
    from ceps_ctrl.errors import CepsError

    try:
        margins = bench_design.checked(p, law, bench_opts.points)
        margins = bench_design.with_all_margins(p, law, bench_opts.points, margins)
    except (CepsError, RuntimeError, ValueError) as exc:
        nan = float("nan")
        margins = {
            "points": [],
            "pm_min_deg": nan,
            "gm_min_db": nan,
            "all_stable": False,
            "pass": False,
            "required": {},
            "error": str(exc),
        }
    report = {
        "law": law.kind,
        "gains": {},
        "margins": margins,
        "tuned_on": "the user's parameter file (compare --law), not designed here",
    }
    return bench_design.Design(law, law.params, report)


def cases_of(rows: dict[str, tuple[Any, AssistLaw]], sc: CompareScenario) -> list[Case]:
    """Every test of every row (module docstring)."""
    out = []
    L = sc.lissajous
    for row, (plant, law) in rows.items():
        out += [Case("lissajous", row, plant, law, sc, pt) for pt in L.points()]
        out.append(Case("characteristic", row, plant, law, sc))
        out += [Case("inverse", row, plant, law, sc, (float(f),)) for f in sc.inverse.frequencies]
        out += [Case(t, row, plant, law, sc) for t in ("hands_off", "ramp_hold", "arm_hold")]
        out += [
            Case("vehicle", row, plant, law, sc, (float(v), kind))
            for v in sc.vehicle.speeds
            for kind in ("turn", "pulse")
        ]
        if sc.weave == "yes":
            out += [Case(t, row, plant, law, sc) for t in WEAVE_TESTS]
        if row != REFERENCE:
            out += [Case("faults", row, plant, law, sc, (kind,)) for kind in (None, *FAULT_KINDS)]
        if law.spec.convergence is not None and row != REFERENCE:
            out.append(Case("observer", row, plant, law, sc, (L.old_amplitude, L.old_frequency)))
    return out


def run(ctx: StudyContext) -> StudyResult:
    from studies.compare import monte_carlo, report, robustness, table

    t0 = time.perf_counter()
    sc: CompareScenario = ctx.scenario
    options = ctx.options or {}
    p = with_noise(ctx.plant, sc.sensors)
    bench_opts = bench_design.load_options()
    des = designs(p, sc.laws, bench_opts, ctx.progress)
    for law in options.get("laws", ()):
        des[law.name] = user_design(p, law, bench_opts)
    rows: dict[str, tuple[Any, AssistLaw]] = {n: (p, d.law) for n, d in des.items()}
    rows[REFERENCE] = (frictionless(p, sc.frictionless_scale), des["map"].law)
    cases = cases_of(rows, sc)
    g = group(cases, run_cases(run_case, cases, ctx.jobs, "compare: runs", ctx.progress))
    full = table.summarise(g, des, sc)
    mc = None
    if options.get("monte_carlo"):
        mc = monte_carlo.run(p, des, sc, options["monte_carlo"], ctx.jobs, ctx.progress)
        table.add_monte_carlo(full, mc)
    res = StudyResult()
    report.figures(res, g, sc, list(rows), full)
    if mc is not None:
        report.monte_carlo_figure(res, mc, sc)
    robust, safer = None, []
    if sc.robust == "yes":
        L = sc.lissajous
        old = (L.old_amplitude, L.old_frequency)
        nominal = {row: result_at(g, row, "lissajous", old) for row in rows}  # the nominal runs, not repeated
        nominal_H = {row: friction_width(r) if r is not None else float("nan") for row, r in nominal.items()}
        robust, safer = robustness.robustness(p, des, sc, bench_opts, ctx.jobs, ctx.progress, nominal_H)
        report.robust_figure(res, robust, sc)
        for row in safer:
            if row["law_params"] is not None:
                res.texts[f"{row['law']}-safer.toml"] = param_sets.dump_toml(
                    row["law_params"],
                    f"law {row['law']}: safer tuning (kappa {row['kappa_safer']:.3g}) that holds in the "
                    f"robustness cases {', '.join(row['failed'])} (ceps-ctrl compare --robust)",
                )
    report.tables(res, full, robust, safer, des, sc, mc)
    for name, d in des.items():
        res.texts[f"{name}.toml"] = param_sets.dump_toml(
            d.params, f"law {name} ({d.law.kind}), {d.report.get('tuned_on', 'designed on the design bench')}"
        )
    res.extra = {
        "designs": {n: d.report for n, d in des.items()},
        "table": full,
        "monte_carlo": None if mc is None else mc.report(),
        "robustness": robust,
        "safer_tunings": [{k: v for k, v in r.items() if k != "law_params"} for r in safer],
        "wall_time_s": time.perf_counter() - t0,
    }
    _headline(res, full)
    res.notes += report.notes(full, robust, sc, safer, mc)
    return res


def _headline(res: StudyResult, rows: list[dict[str, Any]]) -> None:
    for row in rows:
        n = row["law"]
        if n == REFERENCE:
            continue
        for key, unit, what in (
            ("removed_median", "1", "share of the map's friction-caused torque width removed, grid median"),
            ("removed_worst", "1", "share removed, worst settled grid point"),
            (
                "characteristic_deviation",
                "1",
                "RMS deviation of the steering characteristic from the frictionless map's",
            ),
        ):
            if key in row:
                res.metrics[f"{n}_{key}"] = Metric(float(row[key]), unit, f"{n}: {what}")
        res.metrics[f"{n}_limit_cycle"] = Metric(float(row["limit_cycle"]), "1", f"{n}: 1 = a limit cycle")


STUDY = Study(
    name="compare",
    title="Assist laws compared on the full plant against the map and the frictionless ideal",
    scenario_cls=CompareScenario,
    scenario_file="compare.toml",
    run=run,
    in_all=False,
)
