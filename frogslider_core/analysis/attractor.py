"""The per-point computations of the figures' sweeps (run by ``frogslider_core.sweep``).

``attractor_extrema`` (bifurcation diagram) and ``stability_rows`` (eps~ against m0) are the point
functions ``frogslider figures`` maps over its points with ``sweep.engine.run_sweep``.
"""
from __future__ import annotations

import math

import numpy as np

from ..solver.stepper import FrogSlider
from .stability import stability_map
from .stationary import stationary_roots


# --------------------------------------------------------- bifurcation diagram
def stationary_start(slider: FrogSlider, v_st: float, p_st: float, perturbation: float = 1e-3):
    """Put ``slider`` on stationary sliding (SPEC §5) with the speed perturbed by a factor
    (1 + perturbation): uniform theta = p_st, i.e. the modal amplitudes of the constant field,
    a_m = p_st (sin mu_m / mu_m) / N_m, N_m = (1 + sin(2 mu_m)/(2 mu_m))/2 (the truncated modes are
    the quasi-static tail, which for the stationary flux g = Bi p_st is exactly the rest of the
    uniform field; the tail states sit at their static values g / beta_k alike), h_F = h_T = 1,
    slipping forward."""
    m = slider.modes
    mu = m.mu
    norm = 0.5 * (1.0 + np.sin(2.0 * mu) / (2.0 * mu))
    g = slider.params.Bi * p_st
    a = np.concatenate([p_st * (np.sin(mu) / mu) / norm, m.c[mu.size:] * g / m.lam[mu.size:]])
    st = slider.get_state()
    st.update(a=[float(x) for x in a], u=v_st * (1.0 + perturbation),
              stuck=False, direction=1.0, h_F=1.0, h_T=1.0)
    slider.set_state(st)
    return slider


def attractor_extrema(eps1: float, m0: float = 0.14, Bi: float = 5.0, gamma: float = 1.87,
                      t_transient: float = 20.0, t_sample: float = 20.0, dt: float = 0.05,
                      t_max: float = 400.0, v_tol: float = 0.05, eq_swing: float = 0.5,
                      start: str = "rest", perturbation: float = 1e-3, tol: float = 1e-6) -> dict:
    """min and max of zdot on the attractor reached from ``start`` at h_F = h_T = 1.

    start: "rest" (the paper's start-up: cold plate at rest, unit steps of h_F and h_T at tau = 0;
    a large kick that lands on the stick-slip cycle whenever that cycle exists) or "stationary"
    (the fastest stationary root, speed perturbed by ``perturbation``; finds the stationary state
    where it is stable, also where it coexists with the cycle).

    Durations. The linear decay rate is Re s ~ 6.3e-4 (eps1 - eps~) near eps~ = 586.5 (case 4):
    1/|Re s| = 160 at 10 from eps~, so any fixed transient is either far too short near the
    threshold or wasteful away from it. Instead, after ``t_transient`` (20 ~ 4 periods: the
    start-up jump) windows of ``t_sample`` (~4 periods, sampled every dt) follow one another until

    - "cycle": two successive windows agree, |delta max|, |delta min| <= v_tol (0.05 ~ 0.2 % of
      v_st; dt = 0.05 samples a peak to ~0.01), and the swing max - min does not grow; or
    - "stationary": the swing shrank over the last two window pairs and is below ``eq_swing``
      (0.5 ~ 2 % of v_st: well inside the linear regime, so a shrinking oscillation there goes on
      decaying to the stationary state; in the bistable window it is inside the unstable cycle);
      a swing below 2 v_tol that does not grow also counts;
    - or ``t_max`` is reached: attractor "undetermined", converged False. This happens at the
      fold of the stick-slip cycle (eps1 ~ 558.5 in case 4), where the approach is very slow.

    A slowly growing oscillation (just above eps~, started near the stationary state) is never
    taken as converged. The extrema reported are those of the last window: for "stationary" they
    carry the remaining swing (< eq_swing).

    Returns {eps1, zdot_min, zdot_max, stuck_fraction (share of the time the plate sticks, over the
    whole periods of the last window), period (mean period of the last window, None without
    oscillation), attractor, converged, tau_end, start}.
    """
    if start not in ("rest", "stationary"):
        raise ValueError(f"start must be 'rest' or 'stationary', got {start!r}")
    slider = FrogSlider(Bi=Bi, gamma=gamma, eps1=eps1, m0=m0, options={"tol": tol})
    if start == "stationary":
        roots = [r for r in stationary_roots(m0, Bi, gamma) if not r["runaway"]]
        if not roots:
            raise ValueError(f"no stationary state for m0 = {m0!r}, Bi = {Bi!r}")
        stationary_start(slider, roots[-1]["v_st"], roots[-1]["p_st"], perturbation)

    def window(duration: float):
        """(min, max, stuck fraction, period) of zdot over the next ``duration``; the stuck
        fraction is taken over the whole periods between the first and the last upward crossing
        of the mid level (max + min)/2 (a window is not an integer number of periods)."""
        n = max(1, int(round(duration / dt)))
        z = np.empty(n)
        stuck = np.empty(n, dtype=bool)
        for k in range(n):
            slider.advance(dt, 1.0, 1.0)
            o = slider.outputs(which=("zdot", "stuck"))
            z[k], stuck[k] = o["zdot"], o["stuck"]
        lo, hi = float(z.min()), float(z.max())
        up = np.flatnonzero((z[:-1] < 0.5 * (lo + hi)) & (z[1:] >= 0.5 * (lo + hi)))
        if up.size >= 2 and hi - lo > 1e-9 * max(1.0, abs(hi)):
            return (lo, hi, float(stuck[up[0]:up[-1]].mean()),
                    float(dt * (up[-1] - up[0]) / (up.size - 1)))
        return lo, hi, float(stuck.mean()), None

    window(t_transient)
    swings = []
    prev = window(t_sample)
    swings.append(prev[1] - prev[0])
    attractor = "undetermined"
    while True:
        cur = window(t_sample)
        swings.append(cur[1] - cur[0])
        not_growing = swings[-1] <= swings[-2] * (1.0 + 1e-3) + 1e-9
        agree = abs(cur[0] - prev[0]) <= v_tol and abs(cur[1] - prev[1]) <= v_tol
        shrinking = len(swings) >= 3 and swings[-1] < swings[-2] < swings[-3]
        if (shrinking and swings[-1] < eq_swing) or (agree and not_growing
                                                     and swings[-1] < 2.0 * v_tol):
            attractor = "stationary"
            break
        if agree and not_growing:
            attractor = "cycle"
            break
        prev = cur
        if slider.time + t_sample > t_max + 1e-9:
            break
    return {"eps1": float(eps1), "zdot_min": cur[0], "zdot_max": cur[1],
            "stuck_fraction": cur[2], "period": cur[3], "attractor": attractor,
            "converged": attractor != "undetermined", "tau_end": slider.time, "start": start}


# ------------------------------------------------------------- stability map
def stability_rows(m0: float, Bi: float, gamma: float = 1.87) -> list[dict]:
    """eps~ at m0 (``stability.stability_map``), one row per stationary root, numbered by
    ``root`` (0 = slowest); rows without eps~ keep a ``reason``."""
    rows = stability_map([m0], Bi, gamma)
    out = []
    for k, r in enumerate(rows):
        r = {key: v for key, v in r.items() if key != "m0"}
        r["root"] = k if r.get("v_st") is not None else None
        for key, v in list(r.items()):
            if isinstance(v, float) and not math.isfinite(v):
                r[key] = None
        out.append(r)
    return out
