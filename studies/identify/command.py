"""``ceps-ctrl identify RIG DATA.csv [...] --out DIR``: parameters from rig measurements.

``RIG`` is a format of :mod:`studies.identify.data` (``--describe`` prints it):

* ``friction`` (``--contact PATH``, the LuGre contact the result is for, e.g.
  ``worm.mesh.friction``): the static curve from plateaus, then all of the contact's
  LuGre values over the simulated contact (:mod:`studies.identify.friction`);
* ``motor``: ``motor.R_m``, ``motor.L_m``, ``motor.k_t`` from locked-shaft steps
  (:mod:`studies.identify.motor`);
* ``column-step``: ``torsion_bar.k_tb``, ``torsion_bar.c_tb`` over the simulated column
  step rig (:mod:`studies.identify.column`).

Every value not fitted comes from the start set (``--params``, default the shipped
one). Output: :mod:`studies.identify.report`. Bad data (missing columns, wrong units,
time not increasing, NaN rows, too little excitation) is one ``error:`` line and exit
status 2; a value the data do not determine is reported as unidentifiable, an identified value
outside its plausible range gives the warning ``params check`` gives (a unit in the header that
is not the unit of the numbers), and a run that identified nothing exits with status 1.

Records are streamed (read in blocks of rows, progress on stderr) and fitted whole: nothing is
decimated. A record whose identification would need more memory than is available is refused
before any is read, with the file's size and the estimate (:func:`studies.identify.data.check_memory`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.errors import CepsError
from ceps_ctrl.results import check_output_dir, json_text, write_files
from studies.identify import report as id_report
from studies.identify.data import BLOCK_ROWS, FORMATS, check_memory, read_record
from studies.identify.fitting import Estimate, Fit


def add_command(sub: argparse._SubParsersAction) -> None:
    cmd = sub.add_parser(
        "identify", help="fit parameters to rig measurements (CSV) and write a parameter set"
    )
    cmd.add_argument("rig", choices=sorted(FORMATS), help="rig format of the data")
    cmd.add_argument("data", nargs="*", help="CSV record(s) of the rig")
    cmd.add_argument("--out", help="output folder (params.toml, identification.json, figures)")
    cmd.add_argument("--params", help="parameter set to start from (default: shipped)")
    cmd.add_argument("--contact", help="friction: the LuGre contact of the data, e.g. worm.mesh.friction")
    cmd.add_argument("--settings", help="identification settings TOML (default: shipped settings.toml)")
    cmd.add_argument("--describe", action="store_true", help="print the rig's CSV format and exit")
    cmd.set_defaults(func=cmd_identify)


def written_names(rig: str, n_records: int) -> list[str]:
    """The files ``identify RIG`` writes into ``--out`` for ``n_records`` records (at most these)."""
    stems = (["fit_static"] if rig == "friction" else []) + [f"fit_record{i + 1}" for i in range(n_records)]
    return ["params.toml", "identification.json"] + [f"{s}.{ext}" for s in stems for ext in ("png", "csv")]


def _friction_paths(plant: Any) -> list[str]:
    from plant.ceps import friction_contacts

    return sorted(friction_contacts(plant))


def cmd_identify(args: argparse.Namespace) -> int:
    fmt = FORMATS[args.rig]
    if args.describe:
        print(fmt.describe())
        return 0
    if not args.data:
        raise CepsError(f"identify {args.rig}: no data file; give one or more CSV records (format: "
                        f"ceps-ctrl identify {args.rig} --describe)")  # fmt: skip
    if not args.out:
        raise CepsError("identify: --out is required (the folder for params.toml and the report)")
    import matplotlib

    matplotlib.use("Agg")
    from studies.cli import _plant_params
    from studies.identify import settings as id_settings

    st = id_settings.load(args.settings)
    plant, src = _plant_params(args.params)
    if args.rig == "friction":
        paths = _friction_paths(plant)
        if not args.contact:
            raise CepsError(f"identify friction: --contact is required (the LuGre contact of the data): "
                            f"{', '.join(paths)}")  # fmt: skip
        if args.contact not in paths:
            raise CepsError(f"--contact {args.contact!r}: not a LuGre contact of the parameter set; one of "
                            f"{', '.join(paths)}")  # fmt: skip
    elif args.contact:
        raise CepsError(f"--contact is for the friction rig, not {args.rig}")
    out = Path(args.out)
    check_output_dir(out, "--out", files=written_names(args.rig, len(args.data)))
    for f in args.data:
        check_memory(f, fmt)  # every file before the first is read
    records = [read_record(f, fmt, progress=True) for f in args.data]
    n = sum(len(r.t) for r in records)
    if n > BLOCK_ROWS:  # a long fit: say what is going on (a short one is done before it matters)
        print(f"identify {args.rig}: fitting {n:,} samples of {len(records)} record(s) ...", file=sys.stderr,
              flush=True)  # fmt: skip
    result = RIGS[args.rig](records, plant, st, args.contact)
    estimates: list[Estimate] = result["estimates"]
    overrides = {e.name: e.value for e in estimates if e.report and e.value is not None}
    try:
        fitted = param_sets.replace(plant, **overrides)
    except CepsError as exc:
        raise CepsError(f"the fitted values do not form a valid parameter set: {exc}") from None
    implausible = implausible_estimates(fitted, overrides)
    level = st.fit.confidence
    comments = {e.name: id_report.comment(e, level) for e in estimates if e.report}
    header = (f"Parameter set identified by ceps-ctrl identify {args.rig} from {', '.join(args.data)}\n"
              f"start set: {src}; every value without a comment is the start set's (SI units)")  # fmt: skip
    files: dict[Path, Any] = {
        out / "params.toml": id_report.toml_text(param_sets.to_tree(fitted), comments, header)
    }
    meta = {
        "rig": args.rig, "data": list(args.data), "start_parameter_set": src,
        "settings": param_sets.describe(st), "confidence": level,
        "estimates": {e.name: e.as_dict() for e in estimates},
        "fits": {name: {"residual_rms": f.rms, "residual_unit": unit, "samples": f.n, "dof": f.dof,
                        "solver": f.solver, "solver_status": f.status, **f.extra}
                 for name, (f, unit) in result["fits"].items()},
        "notes": result["notes"], "command": " ".join(sys.argv),
    }  # fmt: skip
    for name, (f, _) in result["fits"].items():
        if not f.converged:
            result["notes"].append(f"fit {name}: the solver stopped short of an optimum ({f.status}); "
                                   "the estimates may not minimise the residual")  # fmt: skip
    meta["notes"] = result["notes"]
    files[out / "identification.json"] = json_text(meta)
    for name, fig in result["figures"].items():
        files[out / f"{name}.png"] = id_report.png_bytes(fig)
    for name, (cols, units) in result["tables"].items():
        files[out / f"{name}.csv"] = id_report.csv_text(cols, units)
    assert set(p.name for p in files) <= set(written_names(args.rig, len(records)))  # checked up front
    write_files(files)
    print(f"identify {args.rig}: {len(records)} record(s), {sum(len(r.t) for r in records)} samples")
    for line in id_report.summary_lines(estimates, level):
        print(line)
    for n in result["notes"]:
        print(f"note: {n}", file=sys.stderr)
    for w in implausible:
        print(f"warning: {w}", file=sys.stderr)
    print(f"wrote {out}/params.toml, identification.json and {len(result['figures'])} figure(s)")
    if not overrides:
        # the written set is the start set: a script must not take it for an identified one
        print(f"error: identify {args.rig}: nothing was identified from the data (every value "
              f"unidentifiable, see {out / 'identification.json'}); the parameter set written is the "
              "start set",
              file=sys.stderr)  # fmt: skip
        return 1
    return 0


def implausible_estimates(fitted: Any, overrides: dict[str, float]) -> list[str]:
    """A warning text for each identified value outside its plausible range, as ``params check`` warns.

    Loading the fitted set with its plausibility check gives the same texts; only the values the data
    gave are kept (the start set's own were warned about when it was loaded). A value off by a power
    of ten usually means a column's unit in the header is not the unit of its numbers.
    """
    import warnings

    from ceps_ctrl.errors import PlausibilityWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        param_sets.load(type(fitted), param_sets.to_tree(fitted), "identified set")
    out = []
    for w in caught:
        if isinstance(w.message, PlausibilityWarning) and w.message.key in overrides:
            out.append(f"{w.message} (identified: check the units in the data's header)")
    return out


def _friction(records: list, plant: Any, st: Any, contact: str) -> dict[str, Any]:
    import matplotlib.pyplot as plt

    from plant.ceps import friction_contacts
    from studies.identify import friction as friction_id

    start = friction_contacts(plant)[contact]
    res = friction_id.identify(records, contact, start, plant.numerics.v_eps, st.friction, st.fit)
    ests = res.estimates()
    for e in ests:
        if e.report:
            e.name = f"{contact}.{e.name}"
    c = res.curves
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for sgn, a in ((1, ax[0]), (-1, ax[1])):
        sel = c["plateau_v"] * sgn > 0
        g = c["grid_v"] * sgn > 0
        a.semilogx(np.abs(c["plateau_v"][sel]), np.abs(c["plateau_mu"][sel]), "o", label="plateaus (data)")
        a.semilogx(np.abs(c["grid_v"][g]), np.abs(c["grid_mu"][g]), "-", label="fitted steady state")
        a.set_xlabel(f"|slip| [m/s], {'positive' if sgn > 0 else 'negative'} direction")
        a.set_ylabel("|mu| [1]")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle(f"{contact}: static curve")
    figs = {"fit_static": fig}
    tables = {"fit_static": ({"v": c["plateau_v"], "mu": c["plateau_mu"]}, {"v": "m/s", "mu": "1"})}
    for i, r in enumerate(c["records"]):
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
        a1.plot(r["t"], r["mu"], ".", ms=2, label="data F/N")
        a1.plot(r["t"], r["mu_model"], "-", lw=1, label="fitted contact")
        a1.set_ylabel("mu [1]")
        a1.legend(fontsize=8)
        a2.plot(r["t"], r["mu"] - r["mu_model"], lw=0.6)
        a2.set_ylabel("residual [1]")
        a2.set_xlabel("t [s]")
        for a in (a1, a2):
            a.grid(True, alpha=0.3)
        fig.suptitle(f"{contact}: record {i + 1} ({records[i].source})")
        figs[f"fit_record{i + 1}"] = fig
        tables[f"fit_record{i + 1}"] = ({k: r[k] for k in ("t", "v", "mu", "mu_model")},
                                        {"t": "s", "v": "m/s", "mu": "1", "mu_model": "1"})  # fmt: skip
    fits: dict[str, tuple[Fit, str]] = {"static_plateaus": (res.static, "1")}
    if res.presliding is not None:
        fits["records"] = (res.presliding, "1")
    return {"estimates": ests, "fits": fits, "figures": figs, "tables": tables, "notes": res.notes}


def _motor(records: list, plant: Any, st: Any, contact: str | None) -> dict[str, Any]:
    import matplotlib.pyplot as plt

    from studies.identify import motor as motor_id

    (w, k), extra, curves = motor_id.identify(records, plant, st.motor, st.fit)
    figs, tables = {}, {}
    for i, r in enumerate(curves["records"]):
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
        a1.plot(r["t"] * 1e3, r["i_m"], ".", ms=2, label="data")
        a1.plot(r["t"] * 1e3, r["i_model"], "-", lw=1, label="fitted winding")
        a1.set_ylabel("i_m [A]")
        a2.plot(r["t"] * 1e3, r["T_shaft"], ".", ms=2, label="data")
        a2.plot(r["t"] * 1e3, r["T_model"], "-", lw=1, label="k_t i_m + T_0")
        a2.set_ylabel("T_shaft [N m]")
        a2.set_xlabel("t [ms]")
        for a in (a1, a2):
            a.grid(True, alpha=0.3)
            a.legend(fontsize=8)
        fig.suptitle(f"motor, shaft locked: record {i + 1}")
        figs[f"fit_record{i + 1}"] = fig
        tables[f"fit_record{i + 1}"] = (r, {"t": "s", "V": "V", "i_m": "A", "i_model": "A", "T_shaft": "N*m",
                                            "T_model": "N*m"})  # fmt: skip
    fits = {"winding": (w, "A"), "torque": (k, "N*m")}
    return {"estimates": w.estimates + k.estimates + extra, "fits": fits,
            "figures": figs, "tables": tables, "notes": []}  # fmt: skip


def _column(records: list, plant: Any, st: Any, contact: str | None) -> dict[str, Any]:
    import matplotlib.pyplot as plt

    from studies.identify import column as column_id

    f, curves = column_id.identify(records, plant, st.column_step, st.fit)
    figs, tables = {}, {}
    for i, r in enumerate(curves["records"]):
        fig, ax = plt.subplots(figsize=(9, 4))
        ax.plot(r["t"], r["T_load"], ".", ms=2, label="data")
        ax.plot(r["t"], r["T_model"], "-", lw=1, label="fitted rig")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("load-spring torque [N m]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"column step: record {i + 1}")
        figs[f"fit_record{i + 1}"] = fig
        tables[f"fit_record{i + 1}"] = (r, {"t": "s", "T_in": "N*m", "T_load": "N*m", "T_model": "N*m"})
    return {"estimates": f.estimates, "fits": {"load_torque": (f, "N*m")}, "figures": figs, "tables": tables,
            "notes": []}  # fmt: skip


RIGS = {"friction": _friction, "motor": _motor, "column-step": _column}
