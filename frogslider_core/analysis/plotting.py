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
    return _save(fig, axes, r"$\tau$", title, path)


def _save(fig, axes, xlabel: str, title: str, path) -> Path:
    """Label the shared x axis, title the first panel, write the PNG."""
    axes[-1].set_xlabel(xlabel)
    if title:
        axes[0].set_title(title)
    return save_figure(fig, path)


def save_figure(fig, path) -> Path:
    """The one way a figure is written: tight layout, the folder made, 110 dpi PNG, closed."""
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_si_coupling(result: dict, path, title: str = "") -> Path:
    """An SI run (``{"time": s, "v": m/s, "P": Pa, "T_face": K, optional "stuck"}``, e.g. the
    spring-damper rig of docs/si_coupling.md): velocity in mm/s, contact pressure in MPa and face
    temperature in °C against seconds; stuck intervals shaded."""
    import numpy as np
    t = np.asarray(result["time"], dtype=float)
    panels = [(np.asarray(result["v"]) * 1e3, "v [mm/s]"),
              (np.asarray(result["P"]) * 1e-6, "P [MPa]"),
              (np.asarray(result["T_face"]) - 273.15, "T_face [°C]")]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    stuck = np.asarray(result.get("stuck", np.zeros(t.size)), dtype=bool)
    for ax, (y, label) in zip(axes, panels):
        ax.plot(t, y, lw=1.2)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if stuck.any():
            ax.fill_between(t, 0, 1, where=stuck, transform=ax.get_xaxis_transform(),
                            color="0.85", step="post", label="stuck")
    if stuck.any():
        axes[0].legend(loc="upper right")
    return _save(fig, axes, "t [s]", title, path)
