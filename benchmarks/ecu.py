"""The ECU check (``make ecu``): every designed law in single precision on an emulated Cortex-M4F.

For each law of ``benchmarks/ecu.toml`` (designed for the shipped set with the comparison's
nominal sensors, :func:`studies.export.designed_law`):

1. the three recorded sequences (hands-off, Lissajous, weave; :mod:`studies.sequences`) from the
   law's own closed loop;
2. the single-precision export cross-compiled (:mod:`ceps_ctrl.ecu`): flash, RAM, the static
   stack depth of its frames; each sequence run on QEMU's mps2-an386 (instructions per step by
   SysTick under ``-icount``, the painted stack), its outputs matched against the host's
   single-precision build of the same files;
3. the single-precision build in the closed loop on the full plant (:mod:`studies.external_loop`,
   ideal sensors): the share of the friction-caused hysteresis removed against the double
   build's, a limit cycle after the hands-off release, the largest current-target difference.

The NMPC is exported with a self-contained QP solver (``[mpc_tuning]``) and measured at each
horizon of ``horizons`` in turn until one meets ``budget.mpc_instructions``. Its QP's iteration
cap bounds its worst step: the cost of one QP iteration is the difference of the worst steps of
builds capped at ``iteration_caps`` (a capped step stops there), and the bound at the tuning's
cap is the worst measured step plus ``(cap - 1)`` iterations (the worst step did at least one).

Prints a table per law and the last line
``RESULT ecu_max_instr_nonnmpc=<n> ecu_nmpc_instr_n20=<n> ecu_max_flash_kb=<kb>`` (the largest
over the laws but the NMPC; the worst step of the sequences; the NMPC at the first horizon).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ceps_ctrl import ecu, export_c, export_host
from ceps_ctrl import params as param_sets
from ceps_ctrl.params import array_param, choice, int_param, names, param
from ceps_ctrl.rti import SOLVERS
from plant.ceps import load_params
from studies import external_loop, sequences
from studies.compare import compare
from studies.export import designed_law, law_names

SETTINGS = Path(__file__).with_name("ecu.toml")


@dataclass(frozen=True)
class Budget:
    instructions: float = param("1", "instructions per step, every law but the NMPC", gt=0)
    flash_kib: float = param("1", "KiB of flash, every law but the NMPC", gt=0)
    mpc_instructions: float = param("1", "instructions per step of the NMPC", gt=0)


@dataclass(frozen=True)
class Match:
    tolerance: float = param("1", "ECU against host single precision, relative", gt=0, lt=1)


@dataclass(frozen=True)
class MPCTuning:
    solver: str = choice("QP solver of the exported NMPC", SOLVERS)


@dataclass(frozen=True)
class Settings:
    laws: tuple = names("laws checked", tuple(law_names()))
    mpc: str = choice("the law measured per horizon", tuple(law_names()))
    horizons: tuple = array_param("1", "horizons tried in order", gt=0)
    mpc_steps: int = int_param("ECU samples of each sequence the NMPC runs", ge=10)
    iteration_caps: tuple = array_param("1", "two QP iteration caps of the per-iteration cost", gt=0)
    budget: Budget
    match: Match
    mpc_tuning: MPCTuning


def _rel(Y: np.ndarray, R: np.ndarray) -> float:
    scale = np.maximum(np.max(np.abs(R), axis=0), 1.0)
    return float(np.max(np.abs(Y - R) / scale))


def on_core(law: Any, name: str, seqs: dict[str, Any], folder: Path, steps: int | None) -> dict[str, Any]:
    """Footprint, stack, instructions and the match of one law's single export on the emulated core."""
    cname = export_c.c_identifier(name)  # a kind such as lugre-ff is no C identifier
    c = export_c.export_law(law.model, law.params, law.xc0(), cname, "single", title=f"{name} (ECU check)")
    t0 = time.perf_counter()
    build = ecu.compile_law(c, folder / "arm")
    t_build = time.perf_counter() - t0
    fp = ecu.footprint(c, build)
    static, outside = ecu.stack_depth(c, build)
    host = export_host.build(c, folder / "host")
    worst, median, stack, diff, failed = 0.0, [], 0, 0.0, 0
    for seq in sequences.NAMES:
        U = np.float32(sequences.inputs(seqs[seq], law.model.input_names)[:steps]).astype(float)
        r = ecu.run(c, build, U, timeout=3600)
        ok = r.status == 0
        failed += int((~ok).sum())
        worst = max(worst, float(r.instructions.max()))
        median.append(float(np.median(r.instructions)))
        stack = max(stack, r.stack)
        # compared up to the first step that failed on either side (a failed QP stops the step)
        Yh = export_host.replay(host, c, U, partial=True)
        n_ok = min(len(Yh), int(np.argmin(ok)) if not ok.all() else len(U))
        if n_ok:
            diff = max(diff, _rel(r.y[:n_ok], Yh[:n_ok]))
    return {
        "flash": fp["flash"], "ram": fp["ram"], "stack_static": static, "stack_measured": stack,
        "outside": outside, "instr_worst": worst, "instr_median": float(np.median(median)), "match": diff,
        "failed_steps": failed, "build_s": t_build, "libm": ", ".join(c.libm), "export": c,
    }  # fmt: skip


def in_loop(
    law: Any, name: str, fmu: external_loop.PlantFMU, refs: dict[str, float], folder: Path
) -> dict[str, Any]:
    """Double and single build in the closed loop: removed shares, limit cycle, current difference."""
    out = {}
    for prec in ("double", "single"):
        c = export_c.export_law(law.model, law.params, law.xc0(), export_c.c_identifier(name), prec)
        st = export_host.Stepper(export_host.build(c, folder / f"loop_{prec}"), c)
        out[prec] = external_loop.check(fmu, st, law.model.input_names, law.model.Ts, refs)
    d, s = out["double"], out["single"]
    return {
        "removed_double": d.removed, "removed_single": s.removed, "limit_cycle_single": s.limit_cycle,
        "di_max": float(np.max(np.abs(s.i_tgt - d.i_tgt))), "loop_failures": d.failures + s.failures,
    }  # fmt: skip


def with_tuning(law: Any, **changes: Any) -> Any:
    """``law`` with dotted changes of its parameter set (e.g. the NMPC's horizon)."""
    return dataclasses.replace(law, params=param_sets.replace(law.params, **changes))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laws", help="comma-separated subset of the settings' laws")
    args = ap.parse_args()
    reason = ecu.missing_tools()
    if reason:
        print(f"error: {reason}", file=sys.stderr)
        return 2
    st = param_sets.load_toml(Settings, SETTINGS)
    laws = [n for n in st.laws if not args.laws or n in args.laws.split(",")]
    csc = param_sets.load_toml(compare.CompareScenario, external_loop.COMPARE)
    ideal = load_params()
    plant = compare.with_noise(ideal, csc.sensors)
    tmp = tempfile.TemporaryDirectory(prefix="ceps-ecu-")
    root = Path(tmp.name)
    fmu = external_loop.PlantFMU(ideal)
    refs = external_loop.references(ideal)
    rows: dict[str, dict[str, Any]] = {}
    mpc_rows: list[dict[str, Any]] = []
    t_start = time.perf_counter()
    for name in laws:
        print(f"[{time.perf_counter() - t_start:.0f} s] {name}: design ...", file=sys.stderr, flush=True)
        law = designed_law(name, plant)
        if name == st.mpc:
            seqs = sequences.record(plant, law)  # the designed law's own loop (as the comparison runs it)
            law = with_tuning(law, **{"tuning.qp.solver": st.mpc_tuning.solver})
            chosen = None
            for N in (int(h) for h in st.horizons):
                lawN = with_tuning(law, **{"tuning.horizon.N": N})
                print(
                    f"[{time.perf_counter() - t_start:.0f} s] {name} N = {N} ...", file=sys.stderr, flush=True
                )
                r = on_core(lawN, name, seqs, root / f"{name}{N}", st.mpc_steps)
                r["N"] = N
                mpc_rows.append(r)
                if r["instr_worst"] <= st.budget.mpc_instructions:
                    chosen = (N, lawN, r)
                    break
            if chosen is not None:
                N, lawN, r = chosen
                caps = [int(k) for k in st.iteration_caps]
                worst = []
                for k in caps:
                    capped = with_tuning(lawN, **{"tuning.qp.max_iter": k})
                    worst.append(
                        on_core(capped, name, seqs, root / f"{name}{N}cap{k}", st.mpc_steps)["instr_worst"]
                    )
                per_iter = (worst[1] - worst[0]) / (caps[1] - caps[0])
                cap = law.params.tuning.qp.max_iter
                r["per_iteration"] = per_iter
                r["cap"] = cap
                r["bound_at_cap"] = r["instr_worst"] + (cap - 1) * per_iter
                r.update(in_loop(lawN, name, fmu, refs, root / f"{name}{N}loop"))
            continue
        seqs = sequences.record(plant, law)
        print(f"[{time.perf_counter() - t_start:.0f} s] {name}: on the core ...", file=sys.stderr, flush=True)
        r = on_core(law, name, seqs, root / name, None)
        r.update(in_loop(law, name, fmu, refs, root / f"{name}loop"))
        rows[name] = r
    print_tables(rows, mpc_rows, st)
    non = [r for r in rows.values()]
    max_instr = max((r["instr_worst"] for r in non), default=float("nan"))
    max_flash = max((r["flash"] / 1024 for r in non), default=float("nan"))
    n20 = mpc_rows[0]["instr_worst"] if mpc_rows else float("nan")
    result = (
        f"ecu_max_instr_nonnmpc={max_instr:.0f} ecu_nmpc_instr_n20={n20:.0f} ecu_max_flash_kb={max_flash:.1f}"
    )
    print(f"RESULT {result}")
    return 0


def print_tables(rows: dict[str, dict[str, Any]], mpc_rows: list[dict[str, Any]], st: Settings) -> None:
    b = st.budget
    print("\nCortex-M4F (QEMU mps2-an386), single precision, -O2; instructions per step, three sequences")
    head = (f"{'law':8s} {'flash B':>8s} {'RAM B':>6s} {'stack B':>12s} {'instr worst':>11s} {'median':>7s} "
            f"{'ECU=host':>9s} {'removed d/s':>13s} {'cycle':>5s} {'|di| A':>8s}  budget")  # fmt: skip
    print(head)

    def line(n: str, r: dict[str, Any], instr_budget: float, flash_budget: float | None) -> None:
        ok = r["instr_worst"] <= instr_budget and (flash_budget is None or r["flash"] <= flash_budget)
        same = r["match"] <= st.match.tolerance
        nan = float("nan")
        rem = f"{100 * r.get('removed_double', nan):.1f}/{100 * r.get('removed_single', nan):.1f}"
        print(
            f"{n:8s} {r['flash']:8d} {r['ram']:6d} {r['stack_static']:5d}/{r['stack_measured']:<6d} "
            f"{r['instr_worst']:11.0f} {r['instr_median']:7.0f} {r['match']:9.1e} {rem:>13s} "
            f"{'yes' if r.get('limit_cycle_single') else 'no':>5s} {r.get('di_max', float('nan')):8.3g}  "
            f"{'met' if ok else 'MISSED'}"
            + ("" if same else f", ECU != host beyond {st.match.tolerance:g}")
            + (f" ({r['failed_steps']} steps failed on the core)" if r["failed_steps"] else "")
            + (f" ({r['loop_failures']} failed steps held in the loop)" if r.get("loop_failures") else "")
        )

    for n, r in rows.items():
        line(n, r, b.instructions, b.flash_kib * 1024)
    for r in mpc_rows:
        line(f"{st.mpc} N={r['N']}", r, b.mpc_instructions, None)
    print("stack: static depth of the law's frames / measured on the core (libm and interrupts included)")
    print("removed d/s: share of the friction-caused hysteresis removed, double / single build, in the loop")
    for r in mpc_rows:
        if "bound_at_cap" in r:
            print(
                f"{st.mpc} N={r['N']}: one QP iteration costs {r['per_iteration']:.0f} instructions; at the "
                f"tuning's cap of {r['cap']} iterations a step takes at most {r['bound_at_cap']:.0f}"
            )
    for n, r in rows.items():
        print(f"{n}: libm {r['libm']}; outside the law's objects: {', '.join(r['outside'])}")


if __name__ == "__main__":
    sys.exit(main())
