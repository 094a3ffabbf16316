"""Exponential Radau IIA collocation for the slip phase (modes + mechanics), SPEC §3-§4.

Why not a plain exponential Runge-Kutta: the heat input enters the modes through the boundary,
a_m' = -mu_m^2 a_m + c_m g(tau) with c_m ~ 1/mu_m, and exponential RK methods then lose order
(observed order 2.5 for ETDRK4 on this problem). Here the scalar flux g = Bi h_T + Q is the
collocation unknown: on a step it is the polynomial through its values at the K Radau nodes, every
mode is integrated *exactly* for that polynomial (phi-functions), and the mechanics (z, u) use the
Radau IIA formulas on the same nodes. The nonlinear system has only 2K unknowns (u_j, g_j), solved by
Newton with the exact Jacobian; the M modes enter through K x K and K x M matrices cached per step
size. Order 2K-1 at the step end for the smooth part (K = 4: order 7), stiffly accurate.
"""
from __future__ import annotations

import functools
import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.polynomial import legendre as leg

from . import kernel
from ..model.friction import Stribeck
from ..model.thermal_modes import ThermalModes, phi_functions


def radau_iia(K: int):
    """Nodes c (c_K = 1) and matrix A of the K-stage Radau IIA method on [0, 1]."""
    if K == 1:
        c = np.array([1.0])
    else:
        # zeros of P_K(2x-1) - P_{K-1}(2x-1): the right Radau points
        coef = np.zeros(K + 1)
        coef[K], coef[K - 1] = 1.0, -1.0
        x = np.sort(np.real(leg.legroots(coef)))
        c = (x + 1.0) / 2.0
        c[-1] = 1.0
    V = np.vander(c, K, increasing=True)          # V[j, k] = c_j^k
    L = np.linalg.inv(V).T                         # l_i(x) = sum_k L[i, k] x^k
    powers = np.arange(1, K + 1)
    A = np.array([[np.sum(L[i] * cj**powers / powers) for i in range(K)] for cj in c])
    return c, A, L


@functools.lru_cache(maxsize=4)
def _method_constants(K: int):
    """c, A, L of radau_iia, k! (k < K), and the Lagrange matrix of the dense output (through
    0, c_1..c_K) on 32 samples of the step; read-only, shared by every ExpRadau of this K."""
    c, A, L = radau_iia(K)
    fact = np.array([math.factorial(k) for k in range(K)], dtype=float)
    x = np.concatenate([[0.0], c])
    samples = np.linspace(0.0, 1.0, 33)[1:]
    dense = np.array([[np.prod([(s - xj) / (xi - xj) for j, xj in enumerate(x) if j != i])
                       for i, xi in enumerate(x)] for s in samples])
    out = tuple(np.ascontiguousarray(a) for a in (c, A, L, fact, samples, dense))
    for a in out:
        a.flags.writeable = False
    return out


@dataclass
class StepCoefficients:
    E_nodes: np.ndarray   # (K, M) exp(-lam c_j h)
    WpE: np.ndarray       # (K, M) w_p * E_nodes: free response of p at the nodes
    B: np.ndarray         # (K, K) p_j = WpE_j . a0 + B_j . g   (quasi-static tail on the diagonal)
    CW_end: np.ndarray    # (M, K) a(h) = E_end a0 + CW_end @ g
    E_end: np.ndarray


class ExpRadau:
    """One collocation step of length h from (a0, z0, u0) with held inputs."""

    def __init__(self, modes: ThermalModes, K: int = 4, cache_size: int = 24,
                 use_kernel: bool = True):
        self.modes = modes
        self.use_kernel = use_kernel  # the compiled Newton where numba is there (kernel.py)
        self.K = K
        self.c, self.A, self.L, self._fact, self.samples, self.dense = _method_constants(K)
        self.order = 2 * K - 1
        self.eye = np.eye(K)
        self._cache: OrderedDict = OrderedDict()
        self._cache_size = cache_size
        self.n_solves = 0

    def coefficients(self, h: float) -> StepCoefficients:
        co = self._cache.get(h)
        if co is not None:
            self._cache.move_to_end(h)
            return co
        m, K, c = self.modes, self.K, self.c
        z = -np.outer(c * h, m.lam)                     # (K, M)
        phis = phi_functions(z, order=K)                 # phi_1..phi_K, each (K, M)
        # W[j, i, m] = h sum_k L[i, k] k! c_j^(k+1) phi_{k+1}(-lam c_j h)
        P = np.stack(phis, axis=1)                       # (K_nodes, K_orders, M)
        scale = (self._fact[None, :] * c[:, None] ** np.arange(1, K + 1)[None, :])  # (K, K)
        W = h * np.einsum("ik,jk,jkm->jim", self.L, scale, P)
        E_nodes = np.exp(z)
        B = np.einsum("m,jim->ji", m.w_p * m.c, W) + m.tail_p * np.eye(K)
        co = StepCoefficients(E_nodes, m.w_p * E_nodes, B, (m.c[None, :] * W[-1]).T,
                              E_nodes[-1])
        self._cache[h] = co
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return co


@dataclass(frozen=True)
class SlipProblem:
    """Held inputs and constants of one slip phase: u' = eps1 (drive - f(u) p), eq. (12)."""

    eps1: float
    gamma: float
    Bi: float
    drive: float        # d * m0 * h_F, the drive along the slip direction d
    h_T: float
    direction: float
    law: object         # FrictionLaw: smooth(u), derivative(u)


class CollocationFailure(ArithmeticError):
    pass


class HeatBeyondResolution(ArithmeticError):
    """The friction heat gain gamma F(u) u is no longer small against the truncated modes'
    rates: the quasi-static tail closure (B's diagonal) stops being valid. A runaway."""

    def __init__(self, heat_gain: float):
        super().__init__(heat_gain)
        self.heat_gain = heat_gain


def newton_converged(worst: float, previous: float, iteration: int) -> bool:
    """Converged to 1e-13, or stagnating at round-off (ill-conditioned Jacobian, e.g. huge gamma)."""
    return worst <= 1e-13 or (iteration >= 3 and worst <= 1e-10 and worst > 0.25 * previous)


class StepResult(NamedTuple):
    a_end: np.ndarray   # modal amplitudes at the step end
    z_end: float
    U: np.ndarray       # u at the nodes (U[-1] is the end value)
    G: np.ndarray       # boundary flux g at the nodes
    P: np.ndarray       # pressure at the nodes
    F: np.ndarray       # u' at the nodes


def solve_step(col: ExpRadau, prob: SlipProblem, a0, z0: float, u0: float, h: float,
               start=None) -> StepResult:
    """Newton on (u_j, g_j), j = 1..K; ``start`` = (p0, g0, u0') at the step start, for the
    initial guess. Raises CollocationFailure when Newton fails (the caller shortens the step)."""
    K = col.K
    co = col.coefficients(h)
    P0 = co.WpE @ a0
    hA = h * col.A
    if start is None:
        f0 = float(prob.law.smooth(u0))
        p0 = max(0.0, P0[0])
        start = (p0, prob.Bi * prob.h_T + prob.gamma * f0 * u0 * p0,
                 prob.eps1 * (prob.drive - f0 * p0))
    U = u0 + col.c * h * start[2]
    G = np.full(K, start[1])
    law = prob.law
    compiled = kernel.newton_stribeck() if col.use_kernel and isinstance(law, Stribeck) else None
    if compiled is not None:
        status = compiled(P0, co.B, hA, u0, prob.eps1, prob.gamma, prob.Bi,
                          prob.h_T, prob.drive, law.f_c, law.f_s, law.v_s, law.f_v, U, G, 30)
        if status:
            raise CollocationFailure(f"compiled Newton failed (status {status})")
        return _finish(col, prob, co, P0, a0, z0, hA, U, G)
    with np.errstate(over="ignore", invalid="ignore"):  # a wild iterate is caught inside
        return _newton(col, prob, co, P0, a0, z0, u0, hA, U, G)


def _newton(col, prob, co, P0, a0, z0, u0, hA, U, G) -> StepResult:
    K = col.K
    law, eps1, gamma = prob.law, prob.eps1, prob.gamma
    J = np.empty((2 * K, 2 * K))
    eye = col.eye
    previous = np.inf
    for it in range(30):
        p_raw = P0 + co.B @ G
        if p_raw.min() > 0.0:
            p, Bm = p_raw, co.B
        else:  # contact open at some node: p = 0 there, and it does not depend on g
            open_ = p_raw <= 0.0
            p = np.where(open_, 0.0, p_raw)
            Bm = np.where(open_[:, None], 0.0, co.B)
        f = law.smooth(U)
        fp = law.derivative(U)
        F = eps1 * (prob.drive - f * p)
        fU = f * U
        R = np.concatenate([U - u0 - hA @ F, G - prob.Bi * prob.h_T - gamma * fU * p])
        if not np.isfinite(R).all():
            raise CollocationFailure("Newton iterate left the domain")
        J[:K, :K] = eye + hA * (eps1 * fp * p)
        J[:K, K:] = eps1 * (hA * f) @ Bm
        J[K:, :K] = np.diag(-gamma * (fp * U + f) * p)
        J[K:, K:] = eye - gamma * fU[:, None] * Bm
        try:
            dX = np.linalg.solve(J, R)
        except np.linalg.LinAlgError:
            raise CollocationFailure("singular Newton matrix") from None
        U = U - dX[:K]
        G = G - dX[K:]
        if not (np.isfinite(U).all() and np.isfinite(G).all()):
            raise CollocationFailure("Newton diverged")
        worst = float(np.max(np.abs(dX) / (1.0 + np.abs(np.concatenate([U, G])))))
        if newton_converged(worst, previous, it):
            break
        previous = worst
    else:
        raise CollocationFailure("Newton did not converge")
    return _finish(col, prob, co, P0, a0, z0, hA, U, G)


def _finish(col, prob, co, P0, a0, z0, hA, U, G) -> StepResult:
    col.n_solves += 1
    P_raw = P0 + co.B @ G
    closed = P_raw > 0.0  # where the contact is open there is no heat, and no closure to fail
    if closed.any():
        gain = float(np.max((prob.gamma * prob.law.smooth(U) * U)[closed]))
        if col.modes.tail_p * gain >= 0.5:
            raise HeatBeyondResolution(gain)
    P = np.maximum(P_raw, 0.0)
    F = prob.eps1 * (prob.drive - prob.law.smooth(U) * P)
    a_end = co.E_end * a0 + co.CW_end @ G
    z_end = z0 + prob.direction * float(hA[-1] @ U)
    return StepResult(a_end, z_end, U, G, P, F)
