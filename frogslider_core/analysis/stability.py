"""Linear stability of stationary sliding (SPEC §6), about a root (v_st, p_st) of (15)-(16).

Linearising (11)-(12) with F = F(v_st), F' = dF/dv(v_st) gives the characteristic function

    D(s) = s (1 - gamma F v_st H(s)) + eps1 p_st (F' + gamma F^2 H(s)),
    H(s) = tanh(sqrt s) / (sqrt s (sqrt s tanh(sqrt s) + Bi)),   H(0) = 1/Bi,

H being the Laplace transfer function boundary flux -> mean temperature of (11) (G_p of (14) is
its step response). H is even in sqrt s, so single valued; its poles -mu_m^2 lie on the negative
real axis, and |H(s)| <= 1/Bi for Re s >= 0 (a sum of positive first-order modes).

Facts used below:
* D(0) = eps1 p_st S with S = F' + gamma F^2/Bi, which is the slope of the residual of (16) at the
  root. For S < 0 there is a real root s > 0 for every eps1 > 0 (D(0) < 0, D(+inf) = +inf): static
  instability. For S > 0 every root lies in Re s < 0 as eps1 -> 0+ (since gamma F v_st |H| <= nu
  < 1 there), so stability is lost exactly at the smallest eps1 > 0 at which a pair s = +-i omega
  crosses the imaginary axis: that is the critical eps~ (586.5 in the paper's case 4).
* D is linear in eps1: D = A(s) + eps1 B(s). D(i omega) = 0 with eps1 real means
  Im(A conj B) = 0 and then eps1 = -Re(A conj B)/|B|^2, a smooth real equation in omega alone.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from ..model.friction import make_law
from .stationary import stationary_roots
from ..model.validation import check_finite, check_nonnegative, check_positive


def transfer_H(s, Bi: float):
    """H(s) = T/(s T + Bi), T = tanh(sqrt s)/sqrt s, for complex s (vectorised).

    T is evaluated as -expm1(-2q)/(q (1 + exp(-2q))) with q = sqrt s, Re q >= 0, so nothing
    overflows for large |s|, and by its Taylor series 1 - s/3 + 2s^2/15 - 17s^3/315 for |s| < 1e-4
    (H(0) = 1/Bi exactly)."""
    s = np.asarray(s, dtype=complex)
    q = np.sqrt(s)
    small = np.abs(s) < 1e-4
    qs = np.where(small, 1.0, q)
    e = np.exp(-2.0 * qs)
    T_big = -np.expm1(-2.0 * qs) / (qs * (1.0 + e))
    z = np.where(small, s, 0.0)
    T_small = 1.0 - z / 3.0 + 2.0 * z ** 2 / 15.0 - 17.0 * z ** 3 / 315.0
    T = np.where(small, T_small, T_big)
    return T / (s * T + Bi)


def _slope(law, v: float) -> float:
    """F'(v) for v > 0: the law's ``derivative`` if it has one, else a central difference."""
    if hasattr(law, "derivative"):
        return float(law.derivative(v))
    h = 1e-6 * max(v, 1.0)
    lo = max(v - h, 0.0)
    return float((law.magnitude(v + h) - law.magnitude(lo)) / (v + h - lo))


class _Linearisation:
    """The coefficients of D(s) = A(s) + eps1 B(s) at a stationary state."""

    def __init__(self, v_st, p_st, Bi, gamma, law):
        self.law = make_law(law)
        self.v = abs(check_finite("v_st", v_st))
        if self.v == 0.0:
            raise ValueError("v_st must be nonzero (stationary sliding), got v_st = 0.0")
        self.p = check_positive("p_st", p_st)
        self.Bi = check_positive("Bi", Bi)
        self.gamma = check_nonnegative("gamma", gamma)
        self.F = float(self.law.magnitude(self.v))
        self.Fp = _slope(self.law, self.v)
        self.S = self.Fp + self.gamma * self.F ** 2 / self.Bi  # D(0)/(eps1 p_st)

    def A(self, s):
        s = np.asarray(s, dtype=complex)
        return s * (1.0 - self.gamma * self.F * self.v * transfer_H(s, self.Bi))

    def B(self, s):
        return self.p * (self.Fp + self.gamma * self.F ** 2 * transfer_H(s, self.Bi))

    def D(self, s, eps1):
        return self.A(s) + eps1 * self.B(s)

    def dD_ds(self, s, eps1):
        h = 1e-6 * max(abs(s), 1e-3)
        return (self.D(s + h, eps1) - self.D(s - h, eps1)) / (2.0 * h)


def characteristic(s, eps1: float, v_st: float, p_st: float, Bi: float, gamma: float, law=None):
    """D(s) of SPEC §6 (vectorised in complex s)."""
    return _Linearisation(v_st, p_st, Bi, gamma, law).D(s, check_nonnegative("eps1", eps1))


def count_unstable_roots(eps1: float, v_st: float, p_st: float, Bi: float, gamma: float, law=None,
                         n_omega: int = 4000) -> int:
    """Number of roots of D(s) in Re s > 0, by the argument principle.

    D is analytic in Re s >= 0 and D ~ s as |s| -> inf there, so with Delta the change of
    arg D(i omega) for omega from 0 to inf, N = (pi - 2 Delta)/(2 pi) (conjugate symmetry gives the
    lower half of the axis). The phase is unwrapped on a log grid, bisected until no step exceeds
    pi/8; the tail beyond omega_max (where D(i omega) ~ i omega) is the small remaining angle.
    Raises ValueError if a root lies on (or numerically at) the imaginary axis."""
    lin = _Linearisation(v_st, p_st, Bi, gamma, law)
    eps1 = check_nonnegative("eps1", eps1)
    K = (1.0 + eps1 * lin.p * (abs(lin.Fp) + lin.gamma * lin.F ** 2 / lin.Bi)
         + lin.gamma * lin.F * lin.v)  # |D(i w) - i w| <~ K
    w = np.concatenate(([0.0], np.geomspace(1e-9, 1e5 * K, int(n_omega))))
    d = lin.D(1j * w, eps1)
    if d[0].real == 0.0:
        raise ValueError("D(0) = 0: a root at s = 0 (F' + gamma F^2/Bi = 0 or eps1 = 0)")
    for _ in range(40):
        jump = np.abs(np.angle(d[1:] / d[:-1]))
        bad = np.flatnonzero(jump > math.pi / 8)
        if bad.size == 0:
            break
        mid = 0.5 * (w[bad] + w[bad + 1])
        w = np.insert(w, bad + 1, mid)
        d = np.insert(d, bad + 1, lin.D(1j * mid, eps1))
    else:
        raise ValueError(f"a root of D lies on the imaginary axis (eps1 = {eps1!r} is critical)")
    delta = float(np.sum(np.angle(d[1:] / d[:-1])) + np.angle(1j / d[-1]))
    n = (math.pi - 2.0 * delta) / (2.0 * math.pi)
    if abs(n - round(n)) > 1e-3:
        raise ValueError(f"argument principle did not converge (N = {n!r})")
    return int(round(n))


def critical_eps(v_st: float, p_st: float, Bi: float, gamma: float, law=None,
                 omega_range: tuple[float, float] = (1e-6, 1e6), n_scan: int = 4000) -> dict:
    """The critical eps~ of SPEC §6: the smallest eps1 > 0 at which a root pair of D crosses the
    imaginary axis, s = +-i omega.

    The crossing condition Im(A conj B)(omega) = 0 (see the module docstring), divided by omega to
    remove the trivial root omega = 0, is scanned on a log grid of ``n_scan`` points over
    ``omega_range``; each sign change is refined with brentq, and gives eps1 = -Re(A conj B)/|B|^2.

    Returns {"eps_crit", "omega", "period" = 2 pi/omega, "dRe_s_deps" (the crossing speed, > 0 when
    the pair moves into Re s > 0), "crossings" (every crossing with eps1 > 0, by eps1),
    "static_unstable": False}; or, when there is no such eps1, {"eps_crit": None, "reason", ...},
    either because the state is statically unstable (F' + gamma F^2/Bi < 0: a real root s > 0 for
    every eps1 > 0, "static_unstable": True) or because no pair crosses (stable for all eps1).
    """
    lin = _Linearisation(v_st, p_st, Bi, gamma, law)
    lo = check_positive("omega_min", omega_range[0])
    hi = check_positive("omega_max", omega_range[1])

    def g(w: float) -> float:
        s = 1j * w
        return float(np.imag(lin.A(s) * np.conj(lin.B(s)))) / w

    grid = np.geomspace(lo, hi, int(n_scan))
    gv = np.array([g(w) for w in grid])
    crossings = []
    for i in np.flatnonzero(gv[:-1] * gv[1:] <= 0):
        if gv[i] == 0.0 and i > 0:
            continue
        w = brentq(g, grid[i], grid[i + 1], xtol=1e-14 * grid[i], rtol=1e-15) if gv[i] else grid[i]
        a, b = lin.A(1j * w), lin.B(1j * w)
        if abs(b) == 0.0:
            continue
        eps = float(-np.real(a * np.conj(b)) / abs(b) ** 2)
        if eps > 0.0:
            ds = -b / lin.dD_ds(1j * w, eps)  # implicit differentiation of D(s, eps1) = 0
            crossings.append({"eps": eps, "omega": float(w), "dRe_s_deps": float(np.real(ds))})
    crossings.sort(key=lambda c: c["eps"])
    out = {"v_st": lin.v, "p_st": lin.p, "F": lin.F, "dF": lin.Fp, "crossings": crossings,
           "static_unstable": bool(lin.S < 0.0)}
    if lin.S < 0.0:
        out.update(eps_crit=None, reason="statically unstable: F' + gamma F^2/Bi < 0, so a real "
                   "root s > 0 exists for every eps1 > 0")
    elif lin.S == 0.0:
        out.update(eps_crit=None, reason="marginal: F' + gamma F^2/Bi = 0, a root at s = 0")
    elif not crossings:
        out.update(eps_crit=None, reason=f"no root crosses the imaginary axis for omega in "
                   f"[{lo:g}, {hi:g}]: stable for every eps1 > 0")
    else:
        c = crossings[0]
        out.update(eps_crit=c["eps"], omega=c["omega"], period=2.0 * math.pi / c["omega"],
                   dRe_s_deps=c["dRe_s_deps"])
    return out


def stability_map(m0_values, Bi: float, gamma: float, law=None, v_max: float = 1e3) -> list[dict]:
    """eps~ against m0: one row per stationary root of (16) for each m0 (a row with v_st = None
    when there is none), with the fields of ``critical_eps`` except the crossing list."""
    law = make_law(law)
    rows = []
    for m0 in m0_values:
        roots = stationary_roots(m0, Bi, gamma, law, v_max=v_max)
        if not roots:
            rows.append({"m0": float(m0), "v_st": None, "p_st": None, "eps_crit": None,
                         "reason": "no stationary root of (16)"})
        for r in roots:
            if r["runaway"]:
                rows.append({"m0": float(m0), "v_st": r["v_st"], "p_st": None, "eps_crit": None,
                             "reason": "thermal runaway (nu >= 1)"})
                continue
            c = critical_eps(r["v_st"], r["p_st"], Bi, gamma, law)
            c.pop("crossings")
            rows.append({"m0": float(m0), **c, "v_st": r["v_st"]})
    return rows
