"""The truncated thermal modes' dynamics as a few exponentials (docs/thermal_tail.md).

The modes m > N respond to the boundary flux g through the kernel

    K_N(s) = sum_{m>N} w_m c_m e^{-lam_m s},   its transfer function H_N(z) = sum_{m>N} w_m c_m / (z + lam_m),

for p (w = sin mu_m / mu_m), theta(1) (w = cos mu_m) and theta(0) (w = 1). Its sum has a closed
form: the kept modes subtracted from the slab's transfer function (Laplace transform of
theta_t = theta_xx with theta_x(1) + Bi theta(1) = g, SPEC §4 and §6)

    H_p(z) = tanh r / (r (r tanh r + Bi)),   H_face(z) = 1 / (r tanh r + Bi),
    H_center(z) = 1 / (r sinh r + Bi cosh r),   r = sqrt z.

The quasi-static tail keeps only H_N(0) (its step response jumps at once to the static value);
here H_N is approximated by a direct term and a sum of exponentials,

    H_N(z) ~ D + sum_k omega_k / (z + beta_k),

each term a first-order state b_k' = -beta_k b_k + g integrated exactly over a step like a mode
(with its weight in p it enters the collocation's pressure too, exactly as a mode does). The
rates beta_k are graded from the first truncated rate lam_{N+1}: beta_0 = lam_{N+1},
beta_k = lam_{N+1} + geometric from the gap lam_{N+2} - lam_{N+1} up to beta_max (the spectrum's
edge at lam_{N+1} needs the poles clustered there). Given the rates, omega and D are the least-squares fit of H_N on the imaginary
axis (log-spaced frequencies), with the static value H_N(0) and the first moment
H_N'(0) = -sum_{m>N} w c / lam^2 matched exactly (so slow changes of g, the mode-acceleration
terms g and g', are exact).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FIT_POINTS = 4        # frequencies per rate in the fit (measured: 4 fit as well as 30)
MAX_STATES = 96       # most tail states a fit may use
TAIL_SUM = 2048       # modes past the kept ones summed for the first moment (small Bi)


OUTPUTS = ("p", "face", "center")


def transfer(z: np.ndarray, Bi: float, which: str) -> np.ndarray:
    """H_p(z), H_face(z) or H_center(z), stable for large |z| (e2 = e^{-2 sqrt z})."""
    r = np.sqrt(z)
    e2 = np.exp(-2.0 * r)
    den = r * (1.0 - e2) + Bi * (1.0 + e2)  # (r sinh r + Bi cosh r) 2 e^{-r}
    if which == "p":  # sinh / (r (r sinh + Bi cosh)) (SPEC §6's H)
        return (1.0 - e2) / (r * den)
    if which == "face":  # cosh / (r sinh + Bi cosh)
        return (1.0 + e2) / den
    return 2.0 * np.exp(-r) / den


def taylor(Bi: float, n: int, which: str) -> np.ndarray:
    """The first n Taylor coefficients h_k of H(z) = sum h_k z^k at z = 0 (series division of
    sinh sqrt z / sqrt z (p), cosh sqrt z (face) or 1 (center) by
    sqrt z sinh sqrt z + Bi cosh sqrt z)."""
    den = np.array([Bi] + [1.0 / math.factorial(2 * k - 1) + Bi / math.factorial(2 * k)
                           for k in range(1, n)])
    num = {"p": np.array([1.0 / math.factorial(2 * k + 1) for k in range(n)]),
           "face": np.array([1.0 / math.factorial(2 * k) for k in range(n)]),
           "center": np.eye(1, n)[0]}[which]
    h = np.zeros(n)
    for k in range(n):
        h[k] = (num[k] - sum(den[j] * h[k - j] for j in range(1, k + 1))) / den[0]
    return h


def beta_max(tol: float) -> float:
    """The fastest tail rate: beyond it the modes stay quasi-static. Their lag g' sum w c/lam^2
    ~ g' 2/(3 pi beta_max^(3/2)) and their transient after a jump (over ~30/beta_max) stay far
    below tol: 1e8 at tol 1e-4, 1e14 at tol 1e-10."""
    return float(min(1e14, max(1e8, 1e4 / tol)))


def rates(lam_next: float, gap: float, n: int, top: float) -> np.ndarray:
    """beta_0 = lam_{N+1}, then lam_{N+1} + gap (top/gap)^(j/(n-2)), j = 0..n-2."""
    g = gap * (top / gap) ** (np.arange(n - 1) / (n - 2))
    return np.concatenate([[lam_next], lam_next + g])


def first_moments(Bi: float, lam: np.ndarray, rhos, more) -> list[float]:
    """S1 = sum_{m>N} rho_m / lam_m^2 (= -H_N'(0)) per output, for the kept modes (lam, rhos).

    As the Taylor coefficient of H minus the kept modes where that difference does not cancel
    (H'(0) ~ 1/Bi^2: small Bi), else summed over the next modes from ``more(L)`` = (lam, rho of
    theta(1), rho of theta(0)) of modes N+1..N+L, with the remainder (rho ~ 2 for theta(1):
    2 / (3 pi^4 (N+L-1/2)^3); alternating +-2 for theta(0): half the next term; p's terms
    ~ 2 Bi / mu^6 leave none that counts)."""
    out = []
    direct = None
    for k, (which, rho) in enumerate(zip(OUTPUTS, rhos)):
        h1 = taylor(Bi, 2, which)[1]
        s1 = float(-h1 - np.sum((rho / lam ** 2)[::-1]))
        if 1e-15 * abs(h1) <= 1e-6 * abs(s1):
            out.append(s1)
            continue
        if direct is None:
            direct = more(TAIL_SUM)
        lm, rm = direct[0], direct[1 + k]
        terms = rm / lm ** 2
        M = lam.size + lm.size
        rest = {"p": 0.0, "face": 2.0 / (3.0 * math.pi ** 4 * (M - 0.5) ** 3),
                "center": -0.5 * terms[-1]}[which]
        out.append(float(np.sum(terms[::-1]) + rest))
    return out


def fit(lam: np.ndarray, rhos, Bi: float, beta: np.ndarray, statics, moments):
    """omega (one column per output), D and the largest |H_N - fit| on the fit's frequencies per
    output, for the modes kept (lam; rhos: w c of p, theta(1), theta(0)) and the rates beta;
    statics = H_N(0) (the quasi-static tail gains), moments = S1 (``first_moments``)."""
    w = np.logspace(math.log10(beta[0]) - 4.0, math.log10(beta[-1]) - 1.0, FIT_POINTS * beta.size)
    z = 1j * w
    inv = 1.0 / (z[:, None] + lam[None, :])
    HN = np.stack([transfer(z, Bi, which) - inv @ rho
                   for which, rho in zip(OUTPUTS, rhos)], axis=1)
    # unknowns x = (omega / beta, D): columns scaled so that all are O(H)
    A = np.hstack([beta[None, :] / (z[:, None] + beta[None, :]), np.ones((z.size, 1))])
    A = np.vstack([A.real, A.imag])
    r = np.vstack([HN.real, HN.imag])
    # equality constraints: D + sum omega/beta = H_N(0), beta_0 sum omega/beta^2 = beta_0 S1
    C = np.vstack([np.ones(beta.size + 1), np.concatenate([beta[0] / beta, [0.0]])])
    d = np.vstack([np.asarray(statics, float), beta[0] * np.asarray(moments, float)])
    Q, R = np.linalg.qr(C.T, mode="complete")
    y1 = np.linalg.solve(R[:2, :2].T, d)
    Y, Z = Q[:, :2], Q[:, 2:]
    y2 = np.linalg.lstsq(A @ Z, r - A @ (Y @ y1), rcond=None)[0]
    x = Y @ y1 + Z @ y2
    omega, D = x[:-1] * beta[:, None], x[-1]
    err = np.max(np.abs(A @ x - r), axis=0)
    return omega, D, err


@dataclass(frozen=True)
class Tail:
    """Tail states for N modes: rates beta, output weights (p, theta(1), theta(0)) and the direct
    terms D that replace the quasi-static gains; err: the fit's largest error (absolute)."""

    beta: np.ndarray
    w_p: np.ndarray
    w_face: np.ndarray
    w_center: np.ndarray
    D_p: float
    D_face: float
    D_center: float
    err: float


def build_tail(Bi: float, lam: np.ndarray, rhos, statics, more, tol: float) -> Tail | None:
    """The tail for the kept modes lam (rhos: w c of p, theta(1) and theta(0); statics: their
    quasi-static gains H_N(0); more(L): rates and rhos of the modes N+1..N+L). The fewest states
    (from a first guess, 4 more at a time) whose fit error is below 0.02 tol for both outputs (a
    jump of g by 10 then moves the outputs by < 0.1 tol more than the exact modes would); where
    the fit stalls above that (round-off), the best one found if it is within 0.1 H_N(0), else
    None (the quasi-static tail is used)."""
    top = beta_max(tol)
    lam_next = more(2)[0]
    gap = float(lam_next[1] - lam_next[0])
    if not top > 4.0 * lam_next[0]:
        return None
    target = 0.02 * tol
    moments = first_moments(Bi, lam, rhos, more)
    # measured (Bi = 5): 12 states reach tol 1e-3, 16 1e-4, 26 1e-6, 36 1e-8, 52 1e-10
    n = int(min(MAX_STATES, max(6, math.ceil(5.0 * math.log10(1.0 / tol) - 8.0))))
    best = None
    while True:
        beta = rates(float(lam_next[0]), gap, n, top)
        om, D, errs = fit(lam, rhos, Bi, beta, statics, moments)
        err = float(np.max(errs))
        if not (np.all(np.isfinite(om)) and math.isfinite(err)):
            break
        stalled = best is not None and err > 0.5 * best[-1]
        if best is None or err < best[-1]:
            best = (beta, om, D, err)
        if err <= target or stalled or n >= MAX_STATES:
            break
        n = min(MAX_STATES, n + 4)
    if best is None or not best[-1] < 0.1 * abs(statics[1]):
        return None
    beta, om, D, err = best
    return Tail(beta, *(np.ascontiguousarray(om[:, k]) for k in range(3)),
                *(float(x) for x in D), err)
