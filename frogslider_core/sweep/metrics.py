"""The metrics of a sweep point: numbers from a run's outputs over the design's window.

A metric is a string, its CSV column's name:

- ``max:X``, ``min:X``, ``mean:X``, ``std:X``, ``range:X`` (max - min), ``final:X`` (the value at
  the window's end) of an output X over the output samples in the window [t0, t1] (both ends
  included). X: an output of SPEC §9 (z, zdot, p, theta, theta_center, friction, stuck); in an SI
  scene, of SPEC §10 (x, v, P, T_face, T_center, F_friction, stuck).
- ``stuck_fraction``: the share of the window's samples at which the plate sticks.
- ``events``: the number of stick <-> slip switches between successive samples in the window.
- ``period`` (of zdot; SI: v) or ``period:X``: the mean time between upward crossings of the
  mid-level (max + min)/2 in the window, the crossings interpolated linearly between samples;
  empty when there are fewer than two crossings (no oscillation in the window).

An empty cell (NaN in the DataFrame) is a metric that does not exist at that point.
"""
from __future__ import annotations

import numpy as np

from ..model.parameters import OUTPUTS
from ..model.si import OUTPUTS_SI

REDUCTIONS = {"max": np.max, "min": np.min, "mean": np.mean, "std": np.std,
              "range": lambda y: np.max(y) - np.min(y), "final": lambda y: y[-1]}
PLAIN = ("stuck_fraction", "events", "period")


def parse_metrics(metrics, si: bool = False) -> list[str]:
    """Check the metric strings (errors list what is known); returns them as a list."""
    names = OUTPUTS_SI if si else OUTPUTS
    if not isinstance(metrics, list) or not metrics:
        raise ValueError(f"metrics must be a non-empty list, got {metrics!r}")
    for m in metrics:
        if not isinstance(m, str):
            raise ValueError(f"metric {m!r}: expected a string such as 'max:zdot'")
        kind, _, x = m.partition(":")
        if m in PLAIN:
            continue
        if kind not in (*REDUCTIONS, "period") or not x:
            raise ValueError(f"unknown metric {m!r}; known: {', '.join(k + ':X' for k in REDUCTIONS)}"
                             f", period:X, {', '.join(PLAIN)}")
        if x not in names:
            raise ValueError(f"metric {m!r}: unknown output {x!r}; known: {list(names)}")
    if len(set(metrics)) != len(metrics):
        raise ValueError(f"metrics: repeated entries in {metrics!r}")
    return list(metrics)


def mean_period(t: np.ndarray, y: np.ndarray) -> float | None:
    """Mean spacing of the upward crossings of (max + min)/2, interpolated; None without two."""
    lo, hi = float(np.min(y)), float(np.max(y))
    if not hi - lo > 1e-9 * max(1.0, abs(hi)):
        return None
    d = y - 0.5 * (lo + hi)
    k = np.flatnonzero((d[:-1] < 0.0) & (d[1:] >= 0.0))
    if k.size < 2:
        return None
    tc = t[k] - d[k] * (t[k + 1] - t[k]) / (d[k + 1] - d[k])
    return float((tc[-1] - tc[0]) / (tc.size - 1))


def compute(metrics: list[str], time: np.ndarray, values: dict, window, si: bool = False) -> dict:
    """{metric: value} over the samples with t0 <= t <= t1 (a relative 1e-9 slack on the grid)."""
    t0, t1 = window
    slack = 1e-9 * max(1.0, abs(t1))
    sel = (time >= t0 - slack) & (time <= t1 + slack)
    if not sel.any():
        raise ValueError(f"no output sample in the window [{t0!r}, {t1!r}]")
    t = time[sel]
    speed = "v" if si else "zdot"
    out = {}
    for m in metrics:
        kind, _, x = m.partition(":")
        if m in ("stuck_fraction", "events"):
            stuck = np.asarray(values["stuck"], dtype=float)[sel] != 0.0
            out[m] = (float(stuck.mean()) if m == "stuck_fraction"
                      else int(np.count_nonzero(stuck[1:] != stuck[:-1])))
        elif kind == "period":
            out[m] = mean_period(t, np.asarray(values[x or speed], dtype=float)[sel])
        else:
            out[m] = float(REDUCTIONS[kind](np.asarray(values[x], dtype=float)[sel]))
    return out
