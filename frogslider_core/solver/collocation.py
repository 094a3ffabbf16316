"""The slip phase's method: exponential Radau IIA collocation (SPEC §3-§4), its constants.

Why not a plain exponential Runge-Kutta: the heat input enters the modes through the boundary,
a_m' = -mu_m^2 a_m + c_m g(tau) with c_m ~ 1/mu_m, and exponential RK methods then lose order
(observed order 2.5 for ETDRK4 on this problem). Here the scalar flux g = Bi h_T + Q is the
collocation unknown: on a step it is the polynomial through its values at the K Radau nodes, every
mode is integrated *exactly* for that polynomial (phi-functions), and the mechanics (z, u) use the
Radau IIA formulas on the same nodes. Newton solves for the 2K unknowns (u_j, g_j) with the exact
Jacobian. Order 2K-1 at the step end for the smooth part (K = 4: order 7), stiffly accurate.
A light plate's take-off step (u ~ e^(lam tau), csrc/fs_slip.c takeoff_rate) collocates w = ln u
in place of u, on the same nodes.

The stepper (csrc/fs_newton.c, fs_slip.c) takes the constants below; the numpy reference of the
same method is ``baselines.numpy_stepper``.
"""
from __future__ import annotations

import functools
import math

import numpy as np
from numpy.polynomial import legendre as leg

K = 4            # Radau stages: order 2K - 1 = 7
ORDER = 2 * K - 1
N_DENSE = 32     # samples of the dense output per step (the stop's first guess, the dip check)


def radau_iia(K: int):
    """Nodes c (c_K = 1), matrix A and the Lagrange coefficients L of the K-stage Radau IIA
    method on [0, 1]."""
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
def method_constants(K: int = K):
    """c, A, L of radau_iia, k! (k < K), the dense-output samples and the Lagrange matrix of
    the dense output (through 0, c_1..c_K) on them; read-only, shared by every solver."""
    c, A, L = radau_iia(K)
    fact = np.array([math.factorial(k) for k in range(K)], dtype=float)
    x = np.concatenate([[0.0], c])
    samples = np.linspace(0.0, 1.0, N_DENSE + 1)[1:]
    dense = np.array([[np.prod([(s - xj) / (xi - xj) for j, xj in enumerate(x) if j != i])
                       for i, xi in enumerate(x)] for s in samples])
    out = tuple(np.ascontiguousarray(a) for a in (c, A, L, fact, samples, dense))
    for a in out:
        a.flags.writeable = False
    return out
