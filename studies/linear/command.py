"""``ceps-ctrl linearize --op FILE --out DIR``: the plant and assist loop linearised at an operating point.

Writes to ``DIR``: ``plant.npz`` / ``plant.json`` (continuous A, B, C, D with state,
input and output names), ``closed_loop.npz`` / ``closed_loop.json`` (ZOH plant at
the ECU rate with the discrete standard map, when the operating point has the
controller in the loop), ``eigenvalues.json`` (each eigenvalue with natural
frequency [Hz] and damping ratio) and ``operating_point.json``.
"""

from __future__ import annotations

import argparse
import io
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ceps_ctrl import params as param_sets
from ceps_ctrl.linearize import as_dict, modes
from ceps_ctrl.params import param
from ceps_ctrl.results import check_output_dir, json_text, write_files
from studies.linear.common import OperatingPointSpec, assist_loop, operating_point, plant_linear, plant_params


@dataclass(frozen=True)
class LinearizeScenario:
    f_drift: float = param("Hz", "closed-loop modes slower than this are angle drift, not judged", ge=0)
    op: OperatingPointSpec


def add_command(sub: argparse._SubParsersAction) -> None:
    cmd = sub.add_parser("linearize", help="linearise plant and assist loop at an operating point")
    cmd.add_argument("--op", help="operating-point TOML (table [op]; default: shipped linearize.toml)")
    cmd.add_argument("--out", required=True, help="output folder")
    cmd.add_argument("--params", help="plant parameter file (default: shipped)")
    cmd.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override op.KEY")
    cmd.set_defaults(func=cmd_linearize)


def _npz(sys) -> bytes:
    """The state-space matrices and signal names of ``sys`` as the bytes of an ``.npz`` file."""
    d = as_dict(sys)
    buf = io.BytesIO()
    np.savez(
        buf,
        A=np.asarray(sys.A),
        B=np.asarray(sys.B),
        C=np.asarray(sys.C),
        D=np.asarray(sys.D),
        states=np.array(d["states"]),
        inputs=np.array(d["inputs"]),
        outputs=np.array(d["outputs"]),
        dt=d["dt"],
    )
    return buf.getvalue()


def _system_files(name: str, sys) -> dict[str, str | bytes]:
    return {f"{name}.npz": _npz(sys), f"{name}.json": json_text(as_dict(sys))}


def _modes_json(sys) -> list[dict]:
    return [{"re": md.lam.real, "im": md.lam.imag, "f_n_Hz": md.f_n, "zeta": md.zeta} for md in modes(sys)]


def written_names(closed_loop: bool) -> list[str]:
    """The files ``linearize`` writes into ``--out`` (``closed_loop.*`` with the law in the loop)."""
    names = ["plant.npz", "plant.json"] + (["closed_loop.npz", "closed_loop.json"] if closed_loop else [])
    return names + ["eigenvalues.json", "operating_point.json", "README.txt"]


def cmd_linearize(args: argparse.Namespace) -> int:
    from controllers import standard_map
    from plant.ceps import load_params
    from studies.study import parse_overrides, set_dotted

    src = Path(args.op) if args.op else Path(str(resources.files("studies") / "scenarios" / "linearize.toml"))
    tree = param_sets.read_toml(src)
    for key, value in parse_overrides(args.set).items():
        set_dotted(tree, key, value, "linearize")
    sc = param_sets.load(LinearizeScenario, tree, str(src))
    plant = load_params(args.params)
    law = standard_map.law()
    out = Path(args.out)
    spec = sc.op
    check_output_dir(out, "--out", files=written_names(spec.controller == "law"))
    op = operating_point(plant, spec, law)
    pp = plant_params(plant, spec)
    G = plant_linear(pp, op, spec.driver_port)
    files = _system_files("plant", G)
    eig = {"plant": _modes_json(G)}
    info = {
        "x": op.x,
        "u": op.u,
        "xc": op.xc,
        "controller_outputs": op.c,
        "friction_regime": op.regime,
        "residual": op.residual,
        "iterations": op.iterations,
        "scenario": param_sets.describe(sc),
    }
    if spec.controller == "law":
        al = assist_loop(pp, law, op, spec.driver_port, n_settle=spec.n_settle, f_drift=sc.f_drift)
        files.update(_system_files("closed_loop", al.closed))
        eig["closed_loop"] = _modes_json(al.closed)
        lp = al.loop
        info["assist_loop"] = {
            "gm": lp.gm,
            "gm_db": lp.gm_db,
            "pm_deg": lp.pm,
            "sm": lp.sm,
            "f_pm_Hz": lp.w_pm / (2 * np.pi),
            "stable": lp.stable,
        }
    files["eigenvalues.json"] = json_text(eig)
    files["operating_point.json"] = json_text(info)
    files["README.txt"] = f"linearised at the operating point of {src}\n"
    assert sorted(files) == sorted(written_names(spec.controller == "law"))  # checked up front by these names
    # all or nothing: a full disk leaves the folder as it was
    write_files({out / name: content for name, content in files.items()})
    print(
        f"wrote {out}/plant.npz, plant.json, eigenvalues.json, operating_point.json"
        + (", closed_loop.npz/json" if spec.controller == "law" else "")
    )
    return 0
