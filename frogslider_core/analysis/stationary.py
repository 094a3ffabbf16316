"""Stationary sliding: the paper's eqs. (15)-(16) (SPEC §5).

With h_F = h_T = 1 and zdot = v_st constant, theta is uniform and

    p_st = theta_st = 1/(1 - nu),   nu = gamma F(v_st) v_st / Bi                 (15)
    F(v_st) = m0 / (1 + gamma m0 v_st / Bi)                                    (16)

(16) is the force balance m0 = F p_st with (15) substituted. A consequence worth knowing: at
every root of (16) with m0 > 0, nu = x/(1 + x) with x = gamma m0 v_st/Bi > 0, so nu < 1 and
p_st = 1 + x. A root of (16) is therefore never a thermal runaway; nu >= 1 (no bounded stationary
temperature, SPEC §5) only arises when the sliding speed is imposed, see ``stationary_state``.

The plate is driven in the direction of m0: for m0 < 0 the roots are those of |m0| with v_st < 0
(F is odd). m0 = 0 has no sliding stationary state.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..model.friction import make_law
from ..model.validation import check_finite, check_nonnegative, check_positive


def stationary_state(v: float, Bi: float, gamma: float, law=None) -> dict:
    """(15) at the sliding speed v: {"v_st", "p_st", "nu", "runaway"}.

    runaway is nu >= 1: the friction heat outgrows the cooling and no bounded stationary
    temperature exists; p_st is then None (the formula 1/(1 - nu) would be infinite or negative).
    """
    law = make_law(law)
    v = check_finite("v", v)
    Bi = check_positive("Bi", Bi)
    gamma = check_nonnegative("gamma", gamma)
    nu = gamma * float(law.magnitude(abs(v))) * abs(v) / Bi
    runaway = nu >= 1.0
    return {"v_st": v, "p_st": None if runaway else 1.0 / (1.0 - nu), "nu": nu,
            "runaway": bool(runaway)}


def residual(v, m0: float, Bi: float, gamma: float, law) -> np.ndarray:
    """R(v) = F(v) - m0/(1 + gamma m0 v/Bi), v >= 0: the roots of R are those of (16)."""
    v = np.asarray(v, dtype=float)
    return law.magnitude(v) - m0 / (1.0 + gamma * m0 * v / Bi)


def _grid(v_max: float, n_grid: int) -> np.ndarray:
    """Log-spaced (down to 1e-9 v_max) union linearly spaced points on (0, v_max]."""
    g = np.union1d(np.geomspace(1e-9 * v_max, v_max, n_grid), np.linspace(0.0, v_max, n_grid)[1:])
    return g[g <= v_max]


def _find_roots(fun, r: np.ndarray, grid: np.ndarray, scale: float) -> list[tuple[float, bool]]:
    """Roots (v, tangent) of the scalar ``fun``, whose values on ``grid`` are ``r``: brentq on each
    sign change; at each interior local minimum of |fun| without a sign change, the extremum is
    located with minimize_scalar: two roots if it crosses zero, a tangential root if it touches."""
    found: list[tuple[float, bool]] = []

    def refine(lo: float, hi: float) -> float:
        return brentq(fun, lo, hi, xtol=1e-16 * lo, rtol=1e-15)

    zero = r == 0.0
    # an exact zero is a root only where isolated: a run of zeros is a plateau below floating
    # resolution (e.g. F(v) -> m0 from above as v -> inf), not a set of stationary states
    isolated = zero & ~np.concatenate([[False], zero[:-1]]) & ~np.concatenate([zero[1:], [False]])
    for i in np.flatnonzero(isolated):
        found.append((float(grid[i]), False))
    for i in np.flatnonzero(r[:-1] * r[1:] < 0):
        found.append((refine(grid[i], grid[i + 1]), False))
    a = np.abs(r)
    touch_tol = 1e-11 * scale
    inner = np.arange(1, len(grid) - 1)
    local_min = (a[inner] < a[inner - 1]) & (a[inner] <= a[inner + 1])
    same_sign = (r[inner - 1] * r[inner] > 0) & (r[inner] * r[inner + 1] > 0)  # not bracketed
    for i in inner[local_min & same_sign]:
        sgn = math.copysign(1.0, r[i])
        lo, hi = grid[i - 1], grid[i + 1]
        res = minimize_scalar(lambda v: sgn * fun(v), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-14 * hi})
        vm = float(res.x)
        fm = fun(vm)
        if sgn * fm < -touch_tol and lo < vm < hi:  # the extremum crosses zero: a close pair
            found.append((refine(lo, vm), False))
            found.append((refine(vm, hi), False))
        elif abs(fm) <= touch_tol:
            found.append((vm, True))
    found.sort()
    out: list[tuple[float, bool]] = []
    for v, tangent in found:  # a pair closer than 1e-9 v is one (numerically) double root
        if out and abs(v - out[-1][0]) <= 1e-9 * v:
            out[-1] = (0.5 * (v + out[-1][0]), True)
        else:
            out.append((v, tangent))
    return out


def stationary_roots(m0: float, Bi: float, gamma: float, law=None, v_max: float = 1e3,
                     n_grid: int = 4000) -> list[dict]:
    """Every stationary sliding state, i.e. every root of (16) on (0, v_max], with (15).

    law: a FrictionLaw or anything ``make_law`` accepts (default: the Stribeck law of SPEC §7).
    The residual of (16) is sampled on a log + linear grid of about 2 n_grid points; sign changes
    are refined with brentq, and near-zero minima of |residual| without a sign change with
    minimize_scalar (tangential double roots, flagged "tangent": True, or close pairs).

    Returns a list, sorted by speed, of {"v_st", "p_st", "nu", "runaway", "tangent"}; empty when
    (16) has no root. For m0 > 0 every root has nu < 1 (see the module docstring), so runaway is
    False and p_st = 1/(1 - nu) = 1 + gamma m0 v_st/Bi.
    """
    law = make_law(law)
    m0 = check_finite("m0", m0)
    Bi = check_positive("Bi", Bi)
    gamma = check_nonnegative("gamma", gamma)
    v_max = check_positive("v_max", v_max)
    if int(n_grid) < 16:
        raise ValueError(f"n_grid must be >= 16, got n_grid = {n_grid!r}")
    if m0 == 0.0:
        return []
    sign, m = math.copysign(1.0, m0), abs(m0)

    def fun(v: float) -> float:
        return float(residual(v, m, Bi, gamma, law))

    roots = []
    grid = _grid(v_max, int(n_grid))
    r = residual(grid, m, Bi, gamma, law)
    for v, tangent in _find_roots(fun, r, grid, scale=max(m, law.static, 1e-300)):
        state = stationary_state(sign * v, Bi, gamma, law)
        state["tangent"] = tangent
        roots.append(state)
    return roots
