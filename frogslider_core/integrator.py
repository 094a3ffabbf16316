"""Exponential Runge-Kutta integration of u' = L u + N(u) with a diagonal L.

The thermal modes of ``thermal_modes`` are stiff (mu_m^2 up to ~1e8) but linear: ETDRK4 (Cox and
Matthews 2002) integrates the linear part exactly through the phi-functions, so the step is limited
only by the slow mechanics and the smooth friction heating, never by the stiff modes. For L = 0 it
reduces to the classical RK4, which is what the mechanical unknowns (z, zdot) get.

Local error is estimated by step doubling (one step of h against two of h/2); the accepted value is
the Richardson extrapolation y2 + (y2 - y1)/15, locally of order 5.
"""
from __future__ import annotations

from collections import OrderedDict
from typing import Callable

import numpy as np

from .thermal_modes import phi_functions


class ETDRK4:
    """One-step ETDRK4 for u' = L u + N(u) with ``L`` a vector (the diagonal)."""

    def __init__(self, L: np.ndarray, fun: Callable[[np.ndarray], np.ndarray]):
        self.L = np.asarray(L, dtype=float)
        self.fun = fun
        self._cache: OrderedDict = OrderedDict()
        self.nfev = 0

    def _coefficients(self, h: float):
        # Adaptive stepping revisits a handful of step sizes (h, h/2, the truncated last step):
        # a small cache keeps the exponentials out of the hot loop.
        co = self._cache.get(h)
        if co is not None:
            self._cache.move_to_end(h)
            return co
        z = self.L * h
        phi1, phi2, phi3 = phi_functions(z)
        half1 = phi_functions(z / 2.0, order=1)[0]
        co = (np.exp(z), np.exp(z / 2.0), 0.5 * h * half1,
              h * (phi1 - 3.0 * phi2 + 4.0 * phi3),
              2.0 * h * (phi2 - 2.0 * phi3),
              h * (4.0 * phi3 - phi2))
        self._cache[h] = co
        if len(self._cache) > 16:
            self._cache.popitem(last=False)
        return co

    def step(self, y: np.ndarray, h: float) -> np.ndarray:
        E, E2, Q2, f1, f2, f3 = self._coefficients(h)
        fun = self.fun
        N0 = fun(y)
        ey2 = E2 * y
        a = ey2 + Q2 * N0
        Na = fun(a)
        b = ey2 + Q2 * Na
        Nb = fun(b)
        c = E2 * a + Q2 * (2.0 * Nb - N0)
        Nc = fun(c)
        self.nfev += 4
        return E * y + f1 * N0 + f2 * (Na + Nb) + f3 * Nc

    def double_step(self, y: np.ndarray, h: float):
        """(y1, y2, y_extrapolated): one step of h, two of h/2, and their Richardson value."""
        y1 = self.step(y, h)
        y2 = self.step(self.step(y, 0.5 * h), 0.5 * h)
        return y1, y2, y2 + (y2 - y1) / 15.0
