"""``frogslider figures``: the paper's Figs. 2 and 3, the stability map and the bifurcation diagram.

    frogslider figures [--out DIR] [--scheduler ADDRESS] [--from-csv]

writes DIR/fig2_stationary.png, fig3_time_histories.png, stability_map.png and bifurcation.png.
The two sweeps (eps~ against m0; the attractor against eps1) run on dask through
``frogslider_core.sweep.engine.run_sweep`` (the machinery of ``frogslider sweep``) and are saved
as DIR/stability_map.csv and DIR/bifurcation.csv; ``--from-csv`` redraws from those files without recomputing them (Figs. 2 and 3 take seconds and are always
recomputed). The defaults keep the whole run to about 1.5 minutes on 2 cores.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from ..model.friction import Stribeck
from .plotting import plt
from ..scene import Scene, simulate
from .stability import critical_eps
from .stationary import stationary_roots
from ..sweep.engine import load_csv, run_sweep, sweep_client
from .attractor import attractor_extrema, stability_rows

GAMMA = 1.87
CASE4 = {"m0": 0.14, "Bi": 5.0, "gamma": GAMMA}
FIG2_CASES = [(0.14, 20.0), (0.1, 20.0), (0.1, 5.0), (0.14, 5.0)]  # paper Fig. 2, curves 1-4
_FIG2_LABEL_V = (70.0, 100.0, 45.0, 60.0)          # where the curve numbers go
FIG3_SCENES = [("paper_eps800", "1: $\\varepsilon_1$ = 800"),
               ("paper_eps586", "2: $\\varepsilon_1$ = 586.5"),
               ("paper_eps400", "3: $\\varepsilon_1$ = 400")]
MAP_BI = (5.0, 20.0)


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def case4_threshold() -> dict:
    """Stationary root and Hopf threshold of case 4 (SPEC §8: 27.80, 2.456, 586.5, 1.291)."""
    r = stationary_roots(CASE4["m0"], CASE4["Bi"], GAMMA)[0]
    c = critical_eps(r["v_st"], r["p_st"], CASE4["Bi"], GAMMA)
    return {"v_st": r["v_st"], "p_st": r["p_st"], "eps_crit": c["eps_crit"], "omega": c["omega"]}


# ------------------------------------------------------------------ Fig. 2
def plot_fig2(path, gamma: float = GAMMA, v_max: float = 250.0) -> Path:
    """Graphical solution of (16): m0/(1 + gamma m0 v/Bi) (solid, per case), F(v) (dashed)."""
    law = Stribeck()
    v = np.linspace(0.0, v_max, 1001)
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    ax.plot(v, law.magnitude(v), "k--", lw=1.6, label="$F(v)$ (Stribeck, SPEC §7)")
    for k, (m0, Bi) in enumerate(FIG2_CASES, start=1):
        rhs = m0 / (1.0 + gamma * m0 * v / Bi)
        roots = stationary_roots(m0, Bi, gamma, law, v_max=v_max)
        found = "; ".join(f"$v_{{st}}$ = {r['v_st']:.4g}, $p_{{st}}$ = {r['p_st']:.4g}"
                          for r in roots) or "no root"
        line, = ax.plot(v, rhs, lw=1.4, label=f"{k}: $m_0$ = {m0:g}, Bi = {Bi:g}: {found}")
        for r in roots:
            ax.plot(r["v_st"], law.magnitude(r["v_st"]), "o", color=line.get_color(), ms=6, mec="k")
        v_lab = _FIG2_LABEL_V[k - 1]
        ax.annotate(str(k), (v_lab, m0 / (1.0 + gamma * m0 * v_lab / Bi)),
                    textcoords="offset points", xytext=(0, 4), fontsize=10,
                    color=line.get_color(), weight="bold")
    ax.set_xlim(0.0, v_max)
    ax.set_xlabel("$v$ (non-dimensional sliding speed)")
    ax.set_ylabel("friction coefficient")
    ax.set_title(f"Eq. (16): $F(v) = m_0/(1+\\gamma m_0 v/\\mathrm{{Bi}})$, $\\gamma$ = {gamma:g}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    return _save(fig, path)


# ------------------------------------------------------------------ Fig. 3
def fig3_data(t_end: float = 20.0) -> list[tuple[str, object]]:
    out = []
    for name, label in FIG3_SCENES:
        scene = Scene.builtin(name)
        scene.t_end = t_end
        out.append((label, simulate(scene)))
    return out


def plot_fig3(path, runs=None) -> Path:
    """zdot(tau) (a) and the friction force (b) for eps1 = 800, 586.5, 400 (paper Fig. 3)."""
    runs = fig3_data() if runs is None else runs
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6.4), sharex=True)
    for label, res in runs:
        a1.plot(res.time, res.values["zdot"], lw=1.2, label=label)
        a2.plot(res.time, res.values["friction"], lw=1.2, label=label)
    thr = case4_threshold()
    a1.axhline(thr["v_st"], color="0.5", lw=0.8, ls=":", label=f"$v_{{st}}$ = {thr['v_st']:.2f}")
    a2.axhline(CASE4["m0"], color="0.5", lw=0.8, ls=":", label="$m_0$ (= friction when stuck)")
    a1.set_ylabel(r"(a) $\dot z(\tau)$")
    a2.set_ylabel("(b) friction force $F(\\dot z)\\,p$")
    a2.set_xlabel(r"$\tau$")
    a1.set_title("Case 4 ($m_0$ = 0.14, Bi = 5, $\\gamma$ = 1.87), "
                 "$h_F = h_T = 1$ from $\\tau$ = 0")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    return _save(fig, path)


# ------------------------------------------------------------ stability map
def stability_points(n: int = 34, Bi_values=MAP_BI) -> list[dict]:
    m0 = np.unique(np.r_[np.linspace(0.06, 0.5, n), 0.0922, 0.0925, 0.095])
    return [{"m0": float(m), "Bi": float(Bi), "gamma": GAMMA} for Bi in Bi_values for m in m0]


def plot_stability_map(rows: list[dict], path) -> Path:
    """eps~ against m0 per Bi (log y); sliding is unstable above the curve."""
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    notes = []
    for Bi in sorted({r["Bi"] for r in rows}):
        sel = sorted((r for r in rows if r["Bi"] == Bi and r.get("eps_crit")),
                     key=lambda r: r["m0"])
        ax.semilogy([r["m0"] for r in sel], [r["eps_crit"] for r in sel], "o-", ms=3, lw=1.3,
                    label=f"Bi = {Bi:g}: Hopf threshold $\\tilde\\varepsilon$")
        static = sorted(r["m0"] for r in rows if r["Bi"] == Bi and r.get("static_unstable"))
        none = [r["m0"] for r in rows if r["Bi"] == Bi and r.get("v_st") is None]
        if none:
            notes.append(f"Bi = {Bi:g}: no stationary root at $m_0$ <= {max(none):.3g}")
        if static:
            notes.append(f"Bi = {Bi:g}: a second, statically unstable root (slower) at $m_0$ in "
                         f"[{min(static):.3g}, {max(static):.3g}]")
    if notes:
        ax.text(0.2, 0.3, "\n".join(notes), transform=ax.transAxes, fontsize=7.5, va="center",
                bbox={"boxstyle": "round", "fc": "white", "ec": "0.7"})
    ax.plot([CASE4["m0"]], [586.5], "k*", ms=11,
            label="paper case 4: $\\tilde\\varepsilon$ = 586.5")
    ax.set_xlabel("$m_0$")
    ax.set_ylabel(r"critical $\tilde\varepsilon$ (sliding unstable above)")
    ax.set_title(f"Stability of stationary sliding (SPEC §6), $\\gamma$ = {GAMMA:g}")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="center right")
    return _save(fig, path)


# ------------------------------------------------------- bifurcation diagram
def bifurcation_points(n: int = 31) -> list[dict]:
    """eps1 300..1200 (uniform) refined around the threshold, from rest; plus a few points in the
    bistable window started on the stationary state."""
    eps = np.unique(np.r_[np.linspace(300.0, 1200.0, n), np.arange(545.0, 596.0, 5.0)])
    pts = [{"eps1": float(e), "start": "rest"} for e in eps]
    pts += [{"eps1": e, "start": "stationary"} for e in (560.0, 570.0, 580.0)]
    return pts


def summarize_bifurcation(rows: list[dict], eps_crit: float) -> dict:
    """Onset of stick phases along the rest-start sweep and the kind of Hopf bifurcation:
    subcritical when a converged large oscillation (swing > 1, ~4 % of v_st) is found below eps~
    (it then coexists with the stable stationary sliding), supercritical when the swing grows
    from zero past eps~ (only a dense sweep can show that)."""
    rest = sorted((r for r in rows if r.get("start", "rest") == "rest"), key=lambda r: r["eps1"])
    stick = [r["eps1"] for r in rest if r["stuck_fraction"] > 0.0 or r["zdot_min"] <= 0.0]
    no_stick = [r["eps1"] for r in rest if r["eps1"] < (stick[0] if stick else math.inf)]
    onset = stick[0] if stick else None
    sub = any(r["eps1"] < eps_crit and r["converged"] and r["zdot_max"] - r["zdot_min"] > 1.0
              for r in rest)
    return {"stick_onset": onset, "last_without_stick": no_stick[-1] if no_stick else None,
            "kind": "subcritical" if sub else "supercritical (or undetermined)"}


def plot_bifurcation(rows: list[dict], path, thr: dict | None = None) -> Path:
    thr = case4_threshold() if thr is None else thr
    ec, vst = thr["eps_crit"], thr["v_st"]
    info = summarize_bifurcation(rows, ec)
    rest = sorted((r for r in rows if r.get("start", "rest") == "rest"), key=lambda r: r["eps1"])
    stat = sorted((r for r in rows if r.get("start") == "stationary"), key=lambda r: r["eps1"])
    e = np.array([r["eps1"] for r in rest])
    lo = np.array([r["zdot_min"] for r in rest])
    hi = np.array([r["zdot_max"] for r in rest])
    conv = np.array([r.get("attractor", "cycle" if r["converged"] else "undetermined")
                     != "undetermined" for r in rest])
    sf = np.array([r["stuck_fraction"] for r in rest])
    e_lo, e_hi = min(300.0, e.min()), max(1200.0, e.max())

    fig, (ax, bx) = plt.subplots(2, 1, figsize=(11.0, 6.8), sharex=True,
                                 gridspec_kw={"height_ratios": [3, 1.2]})
    ax.plot([e_lo, ec], [vst, vst], "k-", lw=1.5, label="stationary sliding, stable")
    ax.plot([ec, e_hi], [vst, vst], "k--", lw=1.2, label="stationary sliding, unstable")
    for sel, mfc, tag in ((conv, None, "from rest"),
                          (~conv, "none", "from rest, undetermined at $\\tau_{max}$")):
        if sel.any():
            ax.plot(e[sel], hi[sel], "^", color="C3", mfc=mfc, ms=5, label=f"max $\\dot z$, {tag}")
            ax.plot(e[sel], lo[sel], "v", color="C0", mfc=mfc, ms=5, label=f"min $\\dot z$, {tag}")
    if stat:
        es = [r["eps1"] for r in stat]
        ax.plot(es, [r["zdot_max"] for r in stat], "x", color="C2", ms=7, mew=1.5)
        ax.plot(es, [r["zdot_min"] for r in stat], "x", color="C2", ms=7, mew=1.5,
                label="min/max $\\dot z$, from stationary + $10^{-3}$")
    ax.axvline(ec, color="C1", lw=1.2, ls=":")
    ax.plot([ec], [vst], "o", color="C1", ms=6, zorder=5)
    ax.annotate(f"Hopf $\\tilde\\varepsilon$ = {ec:.1f}", (ec, 0.97),
                xycoords=("data", "axes fraction"), xytext=(4, -2), textcoords="offset points",
                va="top", fontsize=8, color="C1")
    if info["stick_onset"] is not None:
        on = info["stick_onset"]
        left = info["last_without_stick"]
        edge = 0.5 * (on + left) if left is not None else on
        if edge < ec:
            ax.axvspan(edge, ec, color="C1", alpha=0.12, lw=0,
                       label="bistable: stable sliding and stick-slip cycle")
        ax.annotate(f"stick phases from $\\varepsilon_1$ ~ {edge:.0f}\n"
                    f"(last without: {left:g}, first with: {on:g})",
                    (on, 0.0), xytext=(-150, 40), textcoords="offset points", fontsize=8,
                    arrowprops={"arrowstyle": "->", "lw": 0.8})
    ax.set_ylabel(r"$\dot z$ on the attractor (min, max)")
    ax.set_title(f"Case 4 ($m_0$ = 0.14, Bi = 5, $\\gamma$ = 1.87): {info['kind']} Hopf "
                 "bifurcation")
    ax.grid(alpha=0.3)
    ax.set_ylim(bottom=-2.0)
    ax.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    bx.plot(e, sf, "o-", color="C4", ms=3, lw=1.0)
    bx.axvline(ec, color="C1", lw=1.2, ls=":")
    bx.set_ylabel("stuck fraction")
    bx.set_xlabel(r"$\varepsilon_1$")
    bx.set_xlim(e_lo - 10.0, e_hi + 10.0)
    bx.grid(alpha=0.3)
    return _save(fig, path)


# ------------------------------------------------------------------- command
def cmd_figures(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    map_csv, bif_csv = out / "stability_map.csv", out / "bifurcation.csv"
    progress = not args.quiet
    if args.from_csv:
        missing = [str(p) for p in (map_csv, bif_csv) if not p.is_file()]
        if missing:
            raise FileNotFoundError(f"--from-csv: missing {', '.join(missing)} (run without "
                                    f"--from-csv first)")
        map_rows, bif_rows = load_csv(map_csv), load_csv(bif_csv)
    else:
        with sweep_client(args.scheduler) as client:
            map_rows = run_sweep(stability_rows, stability_points(), scheduler=client,
                                 progress=progress, csv_path=map_csv, desc="stability map")
            bif_rows = run_sweep(attractor_extrema, bifurcation_points(), scheduler=client,
                                 progress=progress, csv_path=bif_csv, desc="bifurcation")
        print(f"wrote {map_csv}\nwrote {bif_csv}")
    thr = case4_threshold()
    written = [plot_fig2(out / "fig2_stationary.png"), plot_fig3(out / "fig3_time_histories.png"),
               plot_stability_map(map_rows, out / "stability_map.png"),
               plot_bifurcation(bif_rows, out / "bifurcation.png", thr)]
    for p in written:
        print(f"wrote {p}")
    info = summarize_bifurcation(bif_rows, thr["eps_crit"])
    print(f"bifurcation: {info['kind']} Hopf at eps~ = {thr['eps_crit']:.2f}; stick phases "
          f"from eps1 in ({info['last_without_stick']}, {info['stick_onset']}]")
    print(f"figures: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0
