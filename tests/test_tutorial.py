"""The tutorial (``docs/tutorial.md``) works as written: its commands run and write what it says.

The page's convention: every fenced ```` ```bash ```` block holds commands a user types, run in
order from the root of a clone; ```` ```console ```` blocks show output or alternatives and are
not run. Here each command runs verbatim (through bash, the virtual environment's ``ceps-ctrl``
and ``python`` first on ``PATH``) in a temporary folder that holds a copy of every repository file
the commands name, and must exit 0. The files the page says are written are then read back and
checked against what the page says they hold, and against definitions that do not depend on the
run (the map removes none of its own friction; the reference row is the frictionless plant).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "tutorial.md"
OUT = Path("out/tutorial")
ROW = "my_lugre"  # the row name the page gives the designed law (--law my_lugre:lugre=...)

_FENCE = re.compile(r"^```(\S*)[^\n]*\n(.*?)^```\s*$", re.M | re.S)


def commands(markdown: str) -> list[str]:
    """The commands of every ```` ```bash ```` block of ``markdown``, in order: a line ending in
    ``\\`` continues on the next, blank lines and ``#`` comments are skipped."""
    out = []
    for lang, body in _FENCE.findall(markdown):
        if lang != "bash":
            continue
        pending = ""
        for line in body.splitlines():
            if line.rstrip().endswith("\\"):
                pending += line.rstrip()[:-1].rstrip() + " "
                continue
            line = (pending + line.strip()).strip()
            pending = ""
            if line and not line.startswith("#"):
                out.append(line)
    return out


def test_the_command_reader_takes_bash_blocks_only_and_joins_continued_lines() -> None:
    text = "\n".join([
        "Text.", "", "```bash", "# a comment", "mkdir -p a", "", "cmd --x 1 \\", "    --y 2", "```",
        "```console", "$ not run", "```", "```python", "print(1)", "```", "```bash", "echo 'b'", "```",
    ])  # fmt: skip
    assert commands(text) == ["mkdir -p a", "cmd --x 1 --y 2", "echo 'b'"]


def test_the_tutorial_walks_copy_check_design_compare() -> None:
    cmds = commands(PAGE.read_text(encoding="utf-8"))
    tools = [shlex.split(c)[0] for c in cmds]
    order = [c.split()[1] for c in cmds if c.startswith("ceps-ctrl")]
    assert "cp" in tools and "sed" in tools
    assert order.index("params") < order.index("design") < order.index("compare")
    assert any(c.startswith("ceps-ctrl design lugre ") for c in cmds)


def repository_files(cmds: list[str]) -> list[str]:
    """The repository files the commands name (words that are paths of files under the root)."""
    words = {w for c in cmds for w in shlex.split(c)}
    return sorted(w for w in words if not w.startswith("-") and "/" in w and (ROOT / w).is_file())


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[subprocess.CompletedProcess]]:
    """Every command of the page run in order in a fresh folder; the folder and the results."""
    cmds = commands(PAGE.read_text(encoding="utf-8"))
    work = tmp_path_factory.mktemp("tutorial")
    for name in repository_files(cmds):
        (work / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / name, work / name)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    results = []
    for cmd in cmds:
        done = subprocess.run(
            ["bash", "-o", "pipefail", "-c", cmd], cwd=work, env=env, capture_output=True, text=True
        )
        results.append(done)
        if done.returncode != 0:
            break
    return work, results


def _output_of(results: list[subprocess.CompletedProcess], start: str) -> str:
    return next(r.stdout for r in results if r.args[-1].startswith(start))


def test_every_command_exits_0(run) -> None:
    _, results = run
    assert len(results) == len(commands(PAGE.read_text(encoding="utf-8")))
    failed = [(r.args[-1], r.returncode, r.stderr[-2000:]) for r in results if r.returncode != 0]
    assert failed == []


def test_the_copy_differs_from_the_shipped_set_in_the_yoke_preload_only(run) -> None:
    from plant.ceps import load_params

    work, _ = run
    shipped, mine = load_params(), load_params(work / OUT / "steering.toml")
    assert shipped.yoke.preload == pytest.approx(800.0) and mine.yoke.preload == pytest.approx(1200.0)  # [N]
    back = dataclasses.replace(mine.yoke, preload=shipped.yoke.preload)
    assert dataclasses.replace(mine, yoke=back) == shipped
    assert (work / OUT / "steering.toml.bak").read_text() == (ROOT / "plant/params/default.toml").read_text()


def test_check_and_show_print_what_the_page_says(run) -> None:
    _, results = run
    page = PAGE.read_text(encoding="utf-8")
    checked = _output_of(results, "ceps-ctrl params check").strip()
    shown = _output_of(results, "ceps-ctrl params show").strip()
    assert checked.startswith(f"{OUT}/steering.toml: ok") and f"`{checked}`" in page
    assert shown.startswith("yoke.preload = 1200.0 N") and f"`{shown}`" in page


def test_the_design_writes_a_loadable_lugre_law_and_its_report(run) -> None:
    from controllers import registry

    work, _ = run
    folder = work / OUT / "lugre"
    law = registry.load("lugre", folder / "lugre.toml")
    assert law.spec.name == "lugre" and law.name == "lugre"
    kappa = law.spec.kappa(law.params)
    assert 0.0 < kappa <= 1.5  # a share of the friction compensated, within its declared bounds
    report = json.loads((folder / "lugre-design.json").read_text())
    assert report["law"] == "lugre" and {"gains", "margins"} <= set(report)
    assert report["gains"]["kappa"]["value"] == pytest.approx(kappa)
    assert report["margins"]["pass"] is True  # the design exited 0: it met the required margins
    md = (folder / "lugre-design.md").read_text()
    assert md.startswith("# Design of law `lugre`") and "steering.toml" in md


def test_the_comparison_writes_the_table_and_the_summary(run) -> None:
    work, results = run
    folder = work / OUT / "compare"
    for name in ("compare.md", "compare.csv", "compare_table.json", "summary.json", "lissajous.png",
                 "characteristic.png", "vehicle_release.png", "map.toml", f"{ROW}.toml"):
        assert (folder / name).is_file(), name
    rows = {line.split("|")[1].strip(): line for line in (folder / "compare.md").read_text().splitlines()
            if line.startswith("| ") and not line.startswith("| law ")}
    assert list(rows)[:3] == ["map", ROW, "frictionless"]  # the scorecard's three rows
    # the frictionless reference removes all of the friction, at the median and the worst point
    assert [c.strip() for c in rows["frictionless"].split("|")[2:4]] == ["100", "100"]

    summary = json.loads((folder / "summary.json").read_text())
    assert set(summary["laws"]) == {"map", ROW}  # the reference is not a law
    mine, base = summary["laws"][ROW], summary["laws"]["map"]
    assert mine["kind"] == "lugre" and base["kind"] == "map"
    assert isinstance(mine["removed_median"], float) and -1.0 <= mine["removed_median"] <= 2.0
    assert base["removed_median"] == 0.0  # 1 - |H_map - H_ref| / (H_map - H_ref) = 0 by definition
    assert set(mine) - {"kind"} <= set(summary["units"])
    printed = _output_of(results, "python -c")
    assert float(printed) == pytest.approx(mine["removed_median"])
    assert math.isfinite(mine["pm_min_deg"])
