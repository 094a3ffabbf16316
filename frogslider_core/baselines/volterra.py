"""Baseline: the paper's Volterra equations (11)-(13) by direct product quadrature (O(N^2)).

This is the solver "a user would otherwise write" from the paper, kept straightforward on purpose
(the benchmark, ``frogslider bench``, compares it with the core). On a uniform grid tau_n = n h:

    p(tau)  = Bi sum_k dh_T,k G_p(tau - t_k)  +  int_0^tau Q(xi) G_p'(tau - xi) dxi          (11)
    theta(1, tau) = the same with G_theta(1, .)                                              (13)
    u' = eps1 (m0 h_F - F(u) p),  z' = d u      (eq. 12, u = |zdot| >= 0 along the direction d)

with Q = gamma F(u) u p (SPEC §3; Q = 0 while stuck) and h_T piecewise constant (h_T(0-) = 0, so
its jumps enter exactly as steps of G). The memory term is a *product trapezoid* rule: Q is taken
piecewise linear between the nodes and G' is integrated exactly against it on each cell, which
needs only the mode sums of G and of its integral (SPEC §4 kernels, modes mu tan mu = Bi):

    int_cell G'(s) (linear hat) ds = sum_m a_m e^{-mu_m^2 (k-1) h} (1 - phi_1(-mu_m^2 h))  (newer node)
                                   = sum_m a_m e^{-mu_m^2 (k-1) h} (phi_1 - e^{-mu_m^2 h})  (older node)

(phi_1(x) = (e^x - 1)/x). The face kernel G_theta'(1, s) ~ 1/sqrt(pi s) is weakly singular; the
exact cell integrals handle it. Each node costs one dot product with the whole history (O(n)),
so a run is O(N^2): the cost the modal core avoids.

Mechanics: trapezoidal rule for u and z; the implicit node equation is scalar (p_n is linear in
Q_n, hence in closed form given u_n) and solved by Newton.

Stick-slip (SPEC §3) on the fixed grid:
- slip -> stop: if the trapezoidal u_n < 0 the plate stopped inside the cell; u_n = 0 and it sticks
  if |m0 h_F| <= F_static p_n, else it reverses (the reversal is first order; the paper's scenes have
  none);
- stuck -> slip: the first node where |m0 h_F| > F_static p_n. With ``locate=True`` (default) the
  break-away instant tau* is interpolated linearly in the stick margin F_static p - |m0 h_F| and the
  plate starts the cell with u_n = eps1 |margin_n| (tau_n - tau*)/2 (the acceleration grows
  linearly from 0 at tau*), which keeps the scheme second order; ``locate=False`` starts at tau_n
  (first order).
"""
from __future__ import annotations

import math

import numpy as np

from ..model.parameters import Parameters
from ..model.thermal_modes import eigenvalues

_ALL_MODES = 20000    # modes summed for the first cell (slowly converging near s = 0)
_EXP_CUT = 60.0       # modes with mu^2 h > this contribute < e^-60 beyond the first cell


def _steps(h):
    """A float (a step at tau = 0) or [(tau_start, value), ...] -> sorted list of (tau, value)."""
    if np.isscalar(h):
        return [(0.0, float(h))]
    return sorted((float(t), float(v)) for t, v in h)


def _value(steps, t):
    """Right-continuous piecewise-constant value; 0 before the first start (h(0-) = 0)."""
    val = 0.0
    for ts, v in steps:
        if ts <= t:
            val = v
    return val


class _Kernel:
    """G(s) = 1/Bi - sum a_m e^{-lam_m s} and its product-trapezoid cell weights on step h."""

    def __init__(self, a, lam, Bi, h, N):
        self.a, self.lam, self.Bi, self.h = a, lam, Bi, h
        lh = lam * h
        phi1 = -np.expm1(-lh) / lh
        new_c = 1.0 - phi1                     # weight of the newer node of a cell
        old_c = phi1 - np.exp(-lh)             # weight of the older node
        # first cell (k = 1): sum over all modes; sum a_m = 1/Bi exactly (G(0) = 0)
        self.w_new1 = 1.0 / Bi - float(np.sum((a * phi1)[::-1]))
        w_old1 = float(np.sum((a * old_c)[::-1]))
        keep = lh <= _EXP_CUT
        ak, lk = a[keep], lam[keep]
        k = np.arange(N + 1)
        E = np.exp(-np.outer(k * h, lk))       # E[k, m] = e^{-lam_m k h}, (N+1, M_kept)
        w_new = E @ (ak * new_c[keep])          # w_new[k-1]: cell k, newer node
        w_old = E @ (ak * old_c[keep])
        w_old[0] = w_old1
        # C[m] = weight of Q_{n-m} in the value at node n (m >= 1): older node of cell m plus
        # newer node of cell m + 1
        C = np.zeros(N + 1)
        C[1:] = w_old[:N]
        C[1:N] += w_new[1:N]
        self.C = C
        self.C_rev = np.ascontiguousarray(C[::-1])   # C_rev[N - m] = C[m]
        self.w_old = w_old                            # w_old[n-1]: weight of Q_0 at node n
        self.G_nodes = 1.0 / Bi - E @ ak
        self.G_nodes[0] = 0.0

    def G(self, s):
        """G at lags s >= 0 (all modes; only for the few lags off the grid, e.g. h_T jumps)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        out = np.zeros_like(s)
        pos = s > 0
        if np.any(pos):
            out[pos] = 1.0 / self.Bi - np.exp(-np.outer(s[pos], self.lam)) @ self.a
        return out


def simulate_volterra(params: Parameters | dict | None = None, t_end: float = 20.0,
                      N: int = 4000, h_F=1.0, h_T=1.0, t_eval=None, locate: bool = True,
                      law=None) -> dict:
    """Solve (11)-(13) with stick-slip by product trapezoid quadrature on N uniform steps.

    params: Parameters or dict (SPEC defaults for missing keys). h_F, h_T: float (a step at
    tau = 0) or [(tau_start, value), ...]. Returns a dict of node values (time, zdot, p, theta,
    z, stuck, friction) at ``t_eval`` (default: every node); off-grid t_eval are interpolated
    linearly (O(h) near a stick/slip kink: choose N so that t_eval lies on the grid).
    """
    if params is None:
        params = Parameters()
    elif isinstance(params, dict):
        params = Parameters.from_dict(params)
    P = params
    law = law if law is not None else P.friction_law()
    F_static = float(law.static)
    N = int(N)
    if N < 1:
        raise ValueError(f"N must be >= 1, got {N}")
    h = float(t_end) / N
    Bi, gamma, eps1, m0 = P.Bi, P.gamma, P.eps1, P.m0
    mu = eigenvalues(Bi, _ALL_MODES)
    lam = mu * mu
    den = Bi * (Bi + 1.0) + lam
    Kp = _Kernel(2.0 * Bi / (lam * den), lam, Bi, h, N)     # G_p       (14)
    Kt = _Kernel(2.0 / den, lam, Bi, h, N)                  # G_theta(1, .)
    tau = h * np.arange(N + 1)

    # the h_T part of (11), (13): exact for piecewise-constant h_T
    sT = _steps(h_T)
    pT = np.zeros(N + 1)
    thT = np.zeros(N + 1)
    prev = 0.0
    for ts, v in sT:
        dh, prev = v - prev, v
        if dh == 0.0:
            continue
        lag = tau - ts
        j = int(round(ts / h))
        if abs(ts - j * h) <= 1e-12 * max(1.0, abs(ts)) and 0 <= j <= N:
            pT[j:] += Bi * dh * Kp.G_nodes[:N + 1 - j]
            thT[j:] += Bi * dh * Kt.G_nodes[:N + 1 - j]
        else:
            pT += Bi * dh * Kp.G(np.maximum(lag, 0.0))
            thT += Bi * dh * Kt.G(np.maximum(lag, 0.0))
    sF = _steps(h_F)

    f = lambda u: float(law.smooth(u))
    df = lambda u: float(law.derivative(u))

    Q = np.zeros(N + 1)
    u = np.zeros(N + 1)
    z = np.zeros(N + 1)
    p = np.zeros(N + 1)
    d_arr = np.zeros(N + 1)
    stuck = np.zeros(N + 1, dtype=bool)
    z[0] = P.z0
    p[0] = max(0.0, pT[0])
    hF0 = _value(sF, 0.0)
    is_stuck = abs(m0 * hF0) <= F_static * p[0]
    d = math.copysign(1.0, hF0) if hF0 != 0.0 else 1.0
    stuck[0] = is_stuck
    d_arr[0] = d
    w1 = Kp.w_new1
    Crev = Kp.C_rev
    for n in range(1, N + 1):
        hist = float(np.dot(Crev[N - n + 1:N], Q[1:n])) + Kp.w_old[n - 1] * Q[0]
        base = pT[n] + hist                    # p_n = base + w1 Q_n
        drive = d * m0 * _value(sF, tau[n] - 0.5 * h)
        if is_stuck:
            pn = max(0.0, base)
            m0hF = m0 * _value(sF, tau[n])
            if abs(m0hF) > F_static * pn:       # break-away inside (tau_{n-1}, tau_n]
                is_stuck = False
                d = math.copysign(1.0, m0hF)
                un = 0.0
                if locate:
                    s0 = F_static * p[n - 1] - abs(m0hF)
                    s1 = F_static * pn - abs(m0hF)
                    delta = h * (-s1) / (s0 - s1) if s0 > 0.0 else h
                    un = 0.5 * eps1 * (-s1) * delta
                    z[n] = z[n - 1] + d * un * delta / 3.0
                else:
                    z[n] = z[n - 1]
                # p_n with the (small) heat of the new slip, exactly (linear in Q_n)
                k = 1.0 - w1 * gamma * f(un) * un
                pn = max(0.0, base / k)
                u[n], p[n], Q[n] = un, pn, gamma * f(un) * un * pn
            else:
                u[n], p[n], Q[n] = 0.0, pn, 0.0
                z[n] = z[n - 1]
        else:
            a_prev = drive - f(u[n - 1]) * p[n - 1]
            # Newton on R(x) = x - u_{n-1} - h/2 eps1 (a_prev + drive - F(x) p(x))
            x = u[n - 1] + h * eps1 * a_prev
            for _ in range(50):
                fx, dfx = f(x), df(x)
                k = 1.0 - w1 * gamma * fx * x
                if base > 0.0:
                    px = base / k
                    dpx = px * w1 * gamma * (dfx * x + fx) / k
                else:
                    px, dpx = 0.0, 0.0
                R = x - u[n - 1] - 0.5 * h * eps1 * (a_prev + drive - fx * px)
                dR = 1.0 + 0.5 * h * eps1 * (dfx * px + fx * dpx)
                dx = R / dR
                x -= dx
                if abs(dx) <= 1e-14 * (1.0 + abs(x)):
                    break
            else:
                raise RuntimeError(f"Newton failed at tau = {tau[n]!r} (h = {h!r}: too large?)")
            if x < 0.0:                          # stopped inside the cell
                frac = u[n - 1] / (u[n - 1] - x) if u[n - 1] > 0.0 else 0.0
                z[n] = z[n - 1] + d * 0.5 * u[n - 1] * frac * h
                pn = max(0.0, base)
                u[n], p[n], Q[n] = 0.0, pn, 0.0
                m0hF = m0 * _value(sF, tau[n])
                if abs(m0hF) <= F_static * pn:
                    is_stuck = True
                else:
                    d = math.copysign(1.0, m0hF)
            else:
                fx = f(x)
                px = max(0.0, base / (1.0 - w1 * gamma * fx * x))
                u[n], p[n], Q[n] = x, px, gamma * fx * x * px
                z[n] = z[n - 1] + d * 0.5 * h * (u[n - 1] + x)
        stuck[n] = is_stuck
        d_arr[n] = d

    if t_eval is None:
        idx = np.arange(N + 1)
        t_out = tau
    else:
        t_out = np.asarray(t_eval, dtype=float)
        idx = np.rint(t_out / h).astype(int)
    on_grid = np.allclose(idx * h, t_out, rtol=0.0, atol=1e-9 * max(1.0, t_end))
    # theta(1) only where it is output (it does not feed back): one dot product per output
    theta_nodes = idx if on_grid else np.arange(N + 1)
    theta = np.empty(theta_nodes.size)
    for i, n in enumerate(theta_nodes):
        n = int(n)
        hist = (float(np.dot(Kt.C_rev[N - n + 1:N], Q[1:n])) + Kt.w_old[n - 1] * Q[0]) if n else 0.0
        theta[i] = thT[n] + Kt.w_new1 * Q[n] + hist
    zdot = d_arr * u
    fr = np.where(stuck, 0.0, d_arr * np.array([f(x) for x in u]) * p)
    for n in np.flatnonzero(stuck):
        fr[n] = m0 * _value(sF, tau[n])
    if on_grid:
        out = {"zdot": zdot[idx], "p": p[idx], "theta": theta, "z": z[idx], "stuck": stuck[idx],
               "friction": fr[idx]}
    else:
        interp = lambda y: np.interp(t_out, tau, y)
        out = {"zdot": interp(zdot), "p": interp(p), "theta": interp(theta), "z": interp(z),
               "stuck": stuck[np.clip(idx, 0, N)], "friction": interp(fr)}
    out["time"] = t_out
    out["N"] = N
    out["h"] = h
    return out
