"""The sweep's PNG: one panel per metric. One varied name: lines of the metric against it; two on
a [vary] grid: heat maps; two sampled: scatter coloured by the metric; more: a scatter matrix
(a row per metric, a column per varied name). Error rows are left out (NaN)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.plotting import plt, save_figure


def _log(values) -> bool:
    """A log axis for positive values spanning more than a decade and a half."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return v.size > 1 and v.min() > 0.0 and v.max() / v.min() > 30.0


def plot_sweep(df, design, path) -> Path:
    names, metrics = design.varied, design.metrics
    n_m = len(metrics)
    if len(names) == 1:
        x = names[0]
        fig, axes = plt.subplots(n_m, 1, figsize=(7, 2.3 * n_m + 0.8), sharex=True,
                                 squeeze=False)
        for ax, m in zip(axes[:, 0], metrics):
            ax.plot(df[x], df[m], "o-", ms=3, lw=1.2)
            ax.set_ylabel(m)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel(x)
        axes[-1, 0].set_xscale("log" if _log(df[x]) else "linear")
    elif len(names) == 2:
        x, y = names
        cols = min(n_m, 3)
        rows = -(-n_m // cols)
        fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.8 * rows), squeeze=False)
        for ax, m in zip(axes.flat, metrics):
            if design.grid is not None:  # (x, y) is the grid; y varies fastest
                gx, gy = design.grid[x], design.grid[y]
                z = df[m].to_numpy(dtype=float).reshape(len(gx), len(gy)).T
                im = ax.pcolormesh(np.arange(len(gx)), np.arange(len(gy)), z, shading="nearest")
                ax.set_xticks(range(len(gx)), [f"{v:.4g}" for v in gx],
                              rotation=45 if len(gx) > 6 else 0, fontsize=7)
                ax.set_yticks(range(len(gy)), [f"{v:.4g}" for v in gy], fontsize=7)
            else:
                im = ax.scatter(df[x], df[y], c=df[m], s=18)
                ax.set_xscale("log" if _log(df[x]) else "linear")
                ax.set_yscale("log" if _log(df[y]) else "linear")
            fig.colorbar(im, ax=ax)
            ax.set_title(m, fontsize=9)
            ax.set_xlabel(x)
            ax.set_ylabel(y)
        for ax in list(axes.flat)[n_m:]:
            ax.set_visible(False)
    else:
        fig, axes = plt.subplots(n_m, len(names), figsize=(2.6 * len(names), 2.3 * n_m + 0.6),
                                 squeeze=False, sharex="col", sharey="row")
        for i, m in enumerate(metrics):
            for j, x in enumerate(names):
                ax = axes[i, j]
                ax.plot(df[x], df[m], ".", ms=4)
                ax.set_xscale("log" if _log(df[x]) else "linear")
                ax.grid(alpha=0.3)
                if j == 0:
                    ax.set_ylabel(m, fontsize=8)
                if i == n_m - 1:
                    ax.set_xlabel(x)
    n_err = int((df["error"] != "").sum())
    fig.suptitle(f"{design.name}: {len(df)} points" + (f", {n_err} errors" if n_err else ""),
                 fontsize=10)
    return save_figure(fig, path)
