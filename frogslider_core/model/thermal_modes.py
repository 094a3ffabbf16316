"""Thermal modes of the half slab: the kernels (11)-(14) of the paper as sums of exponentials.

On x in [0, 1] with theta_x(0) = 0 and theta_x(1) + Bi*theta(1) = g(tau) (g = Bi*h_T + Q is the
boundary flux input), theta = sum_m a_m(tau) cos(mu_m x) with mu_m tan mu_m = Bi (SPEC §4) and

    a_m' = -mu_m^2 a_m + c_m g,      c_m = cos(mu_m) / N_m,   N_m = (1 + sin(2 mu_m)/(2 mu_m)) / 2.

Each mode is a first-order linear ODE, integrated exactly over a step by the phi-functions below,
so the convolutions (11), (13) cost O(M) per step instead of O(N^2). For p the truncated tail
m > M is taken quasi-statically: a_m ~ c_m g / mu_m^2, whose sum is known in closed form because the
static response to a unit flux is the uniform 1/Bi (SPEC §5 with nu = 0). For theta(1) and theta(0),
whose tails converge slowly in M, and for p after a jump of the flux, the tail's dynamics are kept
too: a few exponential states appended to the modes (``thermal_tail``, docs/thermal_tail.md),
integrated like them.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .thermal_tail import build_tail



def eigenvalues(Bi: float, n_modes: int) -> np.ndarray:
    """The first ``n_modes`` positive roots of mu tan mu = Bi (SPEC §4; the paper misprints it).

    mu_m lies in ((m-1)pi, (m-1/2)pi); f(mu) = mu sin mu - Bi cos mu has no poles there and changes
    sign across the bracket, so vectorised bisection followed by two Newton polishes is robust for
    every Bi > 0 (Bi -> 0: mu_1 ~ sqrt(Bi); Bi -> inf: mu_m -> (m-1/2)pi).
    """
    m = np.arange(1, n_modes + 1, dtype=float)
    lo = (m - 1.0) * np.pi
    hi = (m - 0.5) * np.pi

    def f(mu):
        return mu * np.sin(mu) - Bi * np.cos(mu)

    f_lo = f(lo)
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        f_mid = f(mid)
        left = np.sign(f_mid) == np.sign(f_lo)
        lo = np.where(left, mid, lo)
        f_lo = np.where(left, f_mid, f_lo)
        hi = np.where(left, hi, mid)
    mu = 0.5 * (lo + hi)
    for _ in range(2):
        df = np.sin(mu) + mu * np.cos(mu) + Bi * np.sin(mu)
        step = f(mu) / df
        mu = np.where(np.abs(step) < 1e-6 * np.maximum(mu, 1.0), mu - step, mu)
    return mu


def modes_for_tolerance(tol: float, outputs=("theta",), tail: bool = True) -> int:
    """Number of modes for the outputs wanted at ``tol``.

    Without tail states (zdot and p only, or ``tail`` False) p's quasi-static tail sets it: a
    tail mode lags its quasi-static value by ~ c_m g'/mu_m^4, and p weighs the modes by
    sin(mu_m)/mu_m (~ 2Bi/mu^4: the tail error ~ M^-5); zdot, z and friction see the modes only
    through p. The constant is fitted to the paper's stick-slip scene (|g'| up to ~1e3; measured:
    zdot 9.6e-7 with 12 modes, 3.4e-5 with 6) with a factor 2 of margin. With tail states (theta
    wanted) the tail carries the truncated modes' dynamics for p, theta(1) and theta(0) alike, and
    16 modes at most keep every tolerance (docs/bench/bench.md, the mode sweep at tol 1e-10: 16
    modes and their tail give 4.75e-11, as 4096 do; fewer states, so less work).
    """
    n = int(min(20000, max(4, math.ceil(12.0 * (2e-6 / tol) ** 0.2))))
    return min(n, 16) if tail and tail_tol(tol, outputs) is not None else n


def tail_tol(tol: float, outputs) -> float | None:
    """The tolerance the tail states are fitted to: tol if theta(1) or theta(0) is wanted, else
    None (no tail states: p keeps its quasi-static tail)."""
    return float(tol) if ("theta" in outputs or "theta_center" in outputs) else None


@dataclass(frozen=True)
class ThermalModes:
    """Modal data for a given Bi and mode count (paper eq. (14), SPEC §4), and the tail states.

    The arrays lam .. w_center hold the n_modes modes, then the n_tail tail states
    (``thermal_tail``: rate beta_k, c = 1, w_p, w_face, w_center the fitted weights); the stepper
    integrates both alike. tail_p, tail_face and tail_center are then the tail's direct terms.
    """

    Bi: float
    mu: np.ndarray        # eigenvalues mu_m (the n_modes modes)
    lam: np.ndarray       # mu_m^2: decay rates (then the tail rates)
    c: np.ndarray         # input gain of the boundary flux g into a_m
    w_p: np.ndarray       # p = w_p . a        (mean temperature, eq. 7)
    w_face: np.ndarray    # theta(1) = w_face . a
    w_center: np.ndarray  # theta(0) = w_center . a
    tail_p: float         # quasi-static tail gains: output += tail * g
    tail_face: float
    tail_center: float
    tail_tol: float | None = None  # the tolerance the tail states were fitted to (None: none)
    tail_err: float = math.nan     # the fit's largest error of H_N (absolute)

    @classmethod
    def build(cls, Bi: float, n_modes: int, tail_tol: float | None = None) -> "ThermalModes":
        """The modes for (Bi, n_modes), with tail states fitted to ``tail_tol`` unless None;
        cached (read-only arrays): a sweep or a master that instantiates the FMU again and again
        pays the eigenvalue search and the fit once."""
        return _build(cls, float(Bi), int(n_modes),
                      None if tail_tol is None else float(tail_tol))

    @classmethod
    def _compute(cls, Bi: float, n_modes: int, tail_tol: float | None = None) -> "ThermalModes":
        mu_all = eigenvalues(Bi, n_modes)
        mu = mu_all
        lam = mu * mu
        norm = 0.5 * (1.0 + np.sin(2.0 * mu) / (2.0 * mu))
        c = np.cos(mu) / norm
        w_p = np.sin(mu) / mu
        w_face = np.cos(mu)
        w_center = np.ones_like(mu)
        static = c / lam  # static modal response to a unit flux
        # The complete static response is theta = 1/Bi everywhere; summing the kept terms
        # smallest-first limits the cancellation in 1/Bi - sum.
        def tail(w):
            return float(1.0 / Bi - np.sum((static * w)[::-1]))
        tail_p, tail_face, tail_center, err = tail(w_p), tail(w_face), tail(w_center), math.nan
        t = None if tail_tol is None else build_tail(
            Bi, lam, (w_p * c, w_face * c, w_center * c), (tail_p, tail_face, tail_center),
            lambda L: _more(Bi, n_modes, L), tail_tol)
        if t is not None:
            lam, c = np.concatenate([lam, t.beta]), np.concatenate([c, np.ones_like(t.beta)])
            w_p, w_face, w_center = (np.concatenate(x) for x in (
                (w_p, t.w_p), (w_face, t.w_face), (w_center, t.w_center)))
            tail_p, tail_face, tail_center, err = t.D_p, t.D_face, t.D_center, t.err
        for arr in (mu, lam, c, w_p, w_face, w_center):
            arr.flags.writeable = False  # shared by every user of the cache
        return cls(Bi, mu, lam, c, w_p, w_face, w_center, tail_p, tail_face, tail_center,
                   tail_tol if t is not None else None, err)

    @property
    def n_modes(self) -> int:
        """The thermal modes (without the tail states)."""
        return self.mu.size

    @property
    def n_states(self) -> int:
        """Modes and tail states: the length of the amplitude vector."""
        return self.lam.size

    @property
    def n_tail(self) -> int:
        return self.lam.size - self.mu.size


def _more(Bi: float, n_modes: int, L: int):
    """Rates and output gains w c (p, theta(1), theta(0)) of the modes n_modes+1 .. n_modes+L."""
    mu = eigenvalues(Bi, n_modes + L)[n_modes:]
    c = np.cos(mu) / (0.5 * (1.0 + np.sin(2.0 * mu) / (2.0 * mu)))
    return mu * mu, np.sin(mu) / mu * c, np.cos(mu) * c, c


@functools.lru_cache(maxsize=32)
def _build(cls, Bi: float, n_modes: int, tail_tol: float | None) -> ThermalModes:
    return cls._compute(Bi, n_modes, tail_tol)


def phi_functions(z: np.ndarray, order: int = 3) -> list[np.ndarray]:
    """phi_1..phi_order of z (z <= 0), phi_k(z) = sum_j z^j/(j+k)!, stable near z = 0.

    phi_1 = expm1(z)/z; phi_{k+1}(z) = (phi_k(z) - 1/k!)/z cancels badly for small |z|, where a
    20-term Taylor series is used instead (only on those entries).
    """
    z = np.asarray(z, dtype=float)
    zero = z == 0.0
    zs = np.where(zero, 1.0, z)
    phi = np.where(zero, 1.0, np.expm1(z) / zs)
    out = [phi]
    if order == 1:
        return out
    small = np.abs(z) < 1.0
    zsm = z[small]
    for k in range(2, order + 1):
        phi = (phi - 1.0 / math.factorial(k - 1)) / zs
        if zsm.size:
            series = np.zeros_like(zsm)
            term = np.full_like(zsm, 1.0 / math.factorial(k))
            for j in range(20):
                series += term
                term = term * zsm / (j + k + 1)
            phi[small] = series
        out.append(phi)
    return out


# Closed forms of the kernels (14) (used by the tests and the docs, not by the stepper).
def G_p(tau, Bi: float, n_terms: int = 2000) -> np.ndarray:
    """G_p(tau) = 1/Bi - sum 2Bi / (mu^2 [Bi(Bi+1) + mu^2]) e^{-mu^2 tau}  (eq. 14)."""
    mu = eigenvalues(Bi, n_terms)
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    coef = 2.0 * Bi / (mu**2 * (Bi * (Bi + 1.0) + mu**2))
    return 1.0 / Bi - np.exp(-np.outer(tau, mu**2)) @ coef


def G_theta(x, tau, Bi: float, n_terms: int = 2000) -> np.ndarray:
    """G_theta(x, tau) = 1/Bi - sum 2cos(mu x) / (cos mu [Bi(Bi+1) + mu^2]) e^{-mu^2 tau} (SPEC §4)."""
    mu = eigenvalues(Bi, n_terms)
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    coef = 2.0 * np.cos(mu * x) / (np.cos(mu) * (Bi * (Bi + 1.0) + mu**2))
    return 1.0 / Bi - np.exp(-np.outer(tau, mu**2)) @ coef
