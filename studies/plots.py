"""Plot helpers for studies: labelled axes with units, one style."""

from __future__ import annotations

import matplotlib.pyplot as plt

from ceps_ctrl.results import TimeSeries


def time_plot(ts: TimeSeries, names: list[str], title: str = ""):
    """Stacked time plots of ``names``, each axis labelled with its unit."""
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 1.8 * len(names)), sharex=True)
    axes = [axes] if len(names) == 1 else list(axes)
    for ax, n in zip(axes, names, strict=True):
        ax.plot(ts.t, ts[n], lw=1)
        ax.set_ylabel(f"{n} [{ts.units[n]}]")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    return fig
