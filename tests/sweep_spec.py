"""The sweep specification the sweep tests write: two friction parameters of the worm stage
(``mu_c`` linear, the yoke preload on a log scale) evaluated by the worm-efficiency study."""

from __future__ import annotations

from pathlib import Path

SPEC = """
label = "{label}"
[design]
kind = "{kind}"
{design}
[parameters]
"worm.mesh.friction.mu_c" = {{ range = [0.03, 0.06]{levels} }}
"yoke.preload" = {{ range = ["500 N", "1.1 kN"]{levels}, scale = "log" }}
[evaluate]
studies = ["worm-efficiency"]
metrics = [{metrics}]
{evaluate_set}
[output]
folder = "{out}"
"""


def write_spec(
    tmp_path: Path, label: str, metrics: str, evaluate_set: str = "", kind: str = "lhs",
    design: str = "points = 8\nseed = 3", levels: str = "",
) -> Path:
    """``tmp_path/spec.toml`` of :data:`SPEC`, its output folder ``tmp_path/out``.

    ``metrics``: the quoted metric names, comma-separated; ``evaluate_set``: an
    ``[evaluate.set]`` table or nothing; ``levels``: e.g. ``", levels = 3"`` for a grid.
    """
    path = tmp_path / "spec.toml"
    path.write_text(SPEC.format(label=label, kind=kind, design=design, levels=levels, metrics=metrics,
                                evaluate_set=evaluate_set, out=tmp_path / "out"))
    return path
