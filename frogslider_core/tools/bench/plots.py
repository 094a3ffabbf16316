"""The benchmark's figures: work-precision and cost against tau_end.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .common import fmt, _family


# ------------------------------------------------------------------------------ plots
_STYLE = {"core": ("C0", "o", "-"), "FMU": ("C1", "*", "none"), "MOL Radau": ("C2", "s", "-"),
          "MOL BDF": ("C3", "^", "-"), "MOL LSODA": ("C4", "v", "-"), "Volterra": ("C5", "D", "-")}


def _style(fam):
    for k, v in _STYLE.items():
        if fam.startswith(k):
            c, mk, ls = v
            if "FV" in fam:
                ls = "--"
                mk = mk
            if fam.startswith("core modes"):
                c, mk, ls = "C7", "x", ":"
            if fam.startswith("core h_max"):
                c, mk, ls = "C9", "+", ":"
            if fam.startswith("core lean"):
                c, mk, ls = "C8", "o", "--"
            return c, mk, ls
    return "k", ".", "-"


COARSE = "core, outputs every"
DENSE = "core, dense output"  # outputs every 0.05 that do not cut the steps


def plot_err_vs_tol(R: dict, path: Path) -> None:
    """Error against tol for the core's families: tolerance proportionality at a glance."""
    from ...analysis.plotting import plt
    fig, ax = plt.subplots(figsize=(7, 5.5))
    tols = []
    for fam in dict.fromkeys(r["family"] for r in R["rows"]):
        if not (fam in ("core", "core lean (zdot, p only)", DENSE) or fam.startswith(COARSE)):
            continue
        fr = [r for r in _family(R, fam) if math.isfinite(r.get("err", math.inf))]
        if not fr:
            continue
        c, mk, ls = (("C6", "s", "-.") if fam.startswith(COARSE) else ("C9", "D", "-")
                     if fam == DENSE else _style(fam))
        ax.plot([r["value"] for r in fr], [max(r["err"], 1e-16) for r in fr], color=c,
                marker=mk, ls=ls, label=fam)
        tols += [r["value"] for r in fr]
    if tols:
        lo, hi = min(tols), max(tols)
        ax.plot([lo, hi], [lo, hi], color="0.4", lw=0.8, ls="--", label="err = tol")
    _finish_loglog(fig, ax, R, path, "tol", "max relative error on tau in [1, 20]",
                   "error against tolerance, eps1 = 800 stick-slip scene")


def _finish_loglog(fig, ax, R, path, xlabel, ylabel, title) -> None:
    """The reference's resolution as a line, log axes, labels, legend; save and close."""
    from ...analysis.plotting import plt
    floor = R["reference"]["cross"]["err"]
    if floor and floor > 0:
        ax.axhline(floor, color="0.3", lw=0.8, ls=":", label="reference vs reference_mol")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_work_precision(R: dict, path: Path) -> None:
    from ...analysis.plotting import plt
    fig, ax = plt.subplots(figsize=(9, 6.5))
    for fam in dict.fromkeys(r["family"] for r in R["rows"]):
        fr = [r for r in _family(R, fam) if math.isfinite(r.get("err", math.inf))]
        if not fr or fam.startswith(COARSE):  # fewer outputs: not the same work
            continue
        c, mk, ls = _style(fam)
        ax.plot([r["cpu"] for r in fr], [max(r["err"], 1e-16) for r in fr], color=c, marker=mk,
                ls=ls, label=fam, ms=8 if mk == "*" else 5)
        if fam in ("core", "Volterra (product trapezoid)") or fam.startswith("MOL Radau Cheb"):
            for r in fr:
                ax.annotate(fmt(r["value"], 2), (r["cpu"], max(r["err"], 1e-16)), fontsize=6,
                            xytext=(3, 3), textcoords="offset points", color=c)
    ax.axhline(1e-6, color="0.5", lw=0.8, ls="--")
    _finish_loglog(fig, ax, R, path, "CPU time [s] (median)",
                   "max relative error of zdot, p, theta(1) on tau in [1, 20]",
                   "work-precision, eps1 = 800 stick-slip scene")


def plot_scaling(R: dict, path: Path) -> None:
    from ...analysis.plotting import plt
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    ax = axes[0]
    for fam in dict.fromkeys(r["family"] for r in R["rows"]):
        fr = [r for r in _family(R, fam) if r.get("knob") in ("tol", "rtol")
              and math.isfinite(r.get("err", math.inf))]
        if fr:
            c, mk, ls = _style(fam)
            ax.plot([r["value"] for r in fr], [max(r["err"], 1e-16) for r in fr], color=c,
                    marker=mk, ls=ls, label=fam)
    t = np.logspace(-12, -2, 3)
    ax.plot(t, t, color="0.6", lw=0.8, ls=":", label="err = tol")
    ax.set(xscale="log", yscale="log", xlabel="tol / rtol", ylabel="error",
           title="error against tolerance")
    ax.legend(fontsize=6)
    ax.grid(alpha=0.3, which="both")
    ax = axes[1]
    te = R.get("tau_end") or []
    if te:
        x = [r["tau_end"] for r in te]
        for k, lab in (("core", "core"), ("mol", "Radau Cheb N=24 rtol 1e-8"),
                       ("volterra", "Volterra fixed h")):
            if k in te[0]:
                ax.plot(x, [r[k] for r in te], marker="o", label=lab)
        ax.set(xscale="log", yscale="log", xlabel="tau_end", ylabel="CPU s",
               title="cost against tau_end")
        ax.set_xticks(x, [f"{v:g}" for v in x])
        ax.minorticks_off()
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
    ax = axes[2]
    fr = [r for r in R["rows"] if r["family"].startswith("core modes")]
    if fr:
        ax.plot([r["value"] for r in fr], [r["cpu"] for r in fr], "o-", color="C0", label="CPU s")
        ax.set(xscale="log", yscale="log", xlabel="n_modes", ylabel="CPU s",
               title=f"{fr[0]['family']}")
        ax2 = ax.twinx()
        ax2.plot([r["value"] for r in fr], [max(r["err"], 1e-16) for r in fr], "x:", color="C3",
                 label="error")
        ax2.set_yscale("log")
        ax2.set_ylabel("error", color="C3")
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
