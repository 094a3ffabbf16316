"""Figures of runs (matplotlib, Agg backend: no display needed)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

LABELS = {"zdot": r"$\dot z$", "p": "$p$", "theta": r"$\theta(1,\tau)$",
          "theta_center": r"$\theta(0,\tau)$", "z": "$z$", "friction": "friction",
          "stuck": "stuck"}


def plot_run(time, values: dict, path, title: str = "", names=("zdot", "p", "theta")) -> Path:
    """One panel per output against tau."""
    names = [n for n in names if n in values] or list(values)[:3]
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.2 * len(names) + 0.6), sharex=True)
    axes = [axes] if len(names) == 1 else axes
    for ax, n in zip(axes, names):
        ax.plot(time, values[n], lw=1.2)
        ax.set_ylabel(LABELS.get(n, n))
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(r"$\tau$")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
