"""Physical scales of the problem: the paper's eqs. (8)-(10) (SPEC §2).

    t* = L^2/a1,  v* = a1/L,  P* = T0 E1 alpha1/(1 - 2 nu1)                      (8)
    eps1 = 2 P* t*^2/(m L)                                                      (9)
    gamma = E1 alpha1 a1/((1 - 2 nu1) lambda1),  Bi = L alpha_T/lambda1,  m0 = F*/(2 P*)   (10)

The paper's steel plate (E1 = 19e10 Pa, nu1 = 0.3, lambda1 = 21 W/(m K), a1 = 5.9e-6 m^2/s,
alpha1 = 14e-6 1/K, L = 0.01 m, T0 = 5 K) gives gamma = 1.868, t* = 16.95 s, v* = 5.9e-4 m/s and
P* = 3.325e7 Pa; those are the defaults in ``STEEL``.
"""
from __future__ import annotations

from .validation import check_finite, check_positive

#: The paper's steel example (SPEC §2), in SI units; keys are the argument names of ``scales``.
STEEL = {"E": 19e10, "nu": 0.3, "lam": 21.0, "a": 5.9e-6, "alpha": 14e-6, "L": 0.01, "T0": 5.0}


def scales(E: float, nu: float, lam: float, a: float, alpha: float, L: float, T0: float,
           alpha_T: float | None = None, m: float | None = None,
           F_star: float | None = None) -> dict:
    """Scales (8) and non-dimensional groups (9)-(10) of a plate, in SI units.

    E: Young's modulus E1 [Pa]; nu: Poisson's ratio nu1, in (-1, 0.5); lam: conductivity lambda1
    [W/(m K)]; a: diffusivity a1 [m^2/s]; alpha: expansion coefficient alpha1 [1/K]; L: half
    thickness [m]; T0: ambient temperature amplitude [K]. Optional: alpha_T, the heat transfer
    coefficient [W/(m^2 K)] (gives Bi); m, the mass per contact area M1/(b1 b2) [kg/m^2] (gives
    eps1); F_star, the drive amplitude per contact area [Pa] (gives m0).

    Returns {"gamma", "t_star" [s], "v_star" [m/s], "P_star" [Pa]} plus "Bi", "eps1", "m0" for
    the optional inputs given. Raises ValueError naming any invalid input.
    """
    E = check_positive("E", E)
    nu = check_finite("nu", nu)
    if not -1.0 < nu < 0.5:
        raise ValueError(f"nu must be in (-1, 0.5), got nu = {nu!r}")
    lam = check_positive("lambda", lam)
    a = check_positive("a", a)
    alpha = check_positive("alpha", alpha)
    L = check_positive("L", L)
    T0 = check_positive("T0", T0)

    t_star = L * L / a
    P_star = T0 * E * alpha / (1.0 - 2.0 * nu)
    out = {
        "gamma": E * alpha * a / ((1.0 - 2.0 * nu) * lam),
        "t_star": t_star,
        "v_star": a / L,
        "P_star": P_star,
    }
    if alpha_T is not None:
        out["Bi"] = L * check_positive("alpha_T", alpha_T) / lam
    if m is not None:
        out["eps1"] = 2.0 * P_star * t_star ** 2 / (check_positive("m", m) * L)
    if F_star is not None:
        out["m0"] = check_finite("F_star", F_star) / (2.0 * P_star)
    return out
