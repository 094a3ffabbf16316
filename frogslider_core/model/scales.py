"""Physical scales of the problem: the paper's eqs. (8)-(10) (SPEC §2).

    t* = L^2/a1,  v* = a1/L,  P* = T0 E1 alpha1/(1 - 2 nu1)                      (8)
    eps1 = 2 P* t*^2/(m L)                                                      (9)
    gamma = E1 alpha1 a1/((1 - 2 nu1) lambda1),  Bi = L alpha_T/lambda1,  m0 = F*/(2 P*)   (10)

The formulas live in one place, ``model.si.PlateSI`` (the SI <-> tau map of SPEC §10); ``scales``
is the paper-style front end to it (per-area mass and drive, the paper's symbol names).

The paper's steel plate (E1 = 19e10 Pa, nu1 = 0.3, lambda1 = 21 W/(m K), a1 = 5.9e-6 m^2/s,
alpha1 = 14e-6 1/K, L = 0.01 m, T0 = 5 K) gives gamma = 1.868, t* = 16.95 s, v* = 5.9e-4 m/s and
P* = 3.325e7 Pa; those are the defaults in ``STEEL``.
"""
from __future__ import annotations

from .validation import check_finite

#: The paper's steel example (SPEC §2), in SI units; keys are the argument names of ``scales``.
STEEL = {"E": 19e10, "nu": 0.3, "lam": 21.0, "a": 5.9e-6, "alpha": 14e-6, "L": 0.01, "T0": 5.0}


def scales(E: float, nu: float, lam: float, a: float, alpha: float, L: float, T0: float,
           alpha_T: float | None = None, m: float | None = None,
           F_star: float | None = None) -> dict:
    """Scales (8) and non-dimensional groups (9)-(10) of a plate, in SI units.

    E: Young's modulus E1 [Pa]; nu: Poisson's ratio nu1, in [0, 0.5) (SPEC §10); lam: conductivity
    lambda1 [W/(m K)]; a: diffusivity a1 [m^2/s]; alpha: expansion coefficient alpha1 [1/K]; L:
    half thickness [m]; T0: temperature scale [K]. Optional: alpha_T, the heat transfer
    coefficient [W/(m^2 K)] (gives Bi); m, the mass per contact area M1/(b1 b2) [kg/m^2] (gives
    eps1); F_star, the drive amplitude per contact area [Pa] (gives m0).

    Returns {"gamma", "t_star" [s], "v_star" [m/s], "P_star" [Pa]} plus "Bi", "eps1", "m0" for
    the optional inputs given. Raises ValueError naming any invalid input (``PlateSI``'s
    messages: SI FMU name, the paper's symbol, value and unit).
    """
    from .si import PlateSI
    kw = {}
    if alpha_T is not None:
        kw["h_c"] = alpha_T
    if m is not None:
        kw["M"] = m          # on A = 1 m^2: the mass per contact area
    plate = PlateSI(L=L, E=E, nu=nu, alpha_th=alpha, k_th=lam, a_th=a, A=1.0, T0=T0, **kw)
    out = {"gamma": plate.gamma, "t_star": plate.t_star, "v_star": plate.v_star,
           "P_star": plate.P_star}
    if alpha_T is not None:
        out["Bi"] = plate.Bi
    if m is not None:
        out["eps1"] = plate.eps1
    if F_star is not None:   # m0 h_F = F/(2 A P*) with h_F = 1, A = 1 m^2
        out["m0"] = plate.h_F(check_finite("F_star", F_star))
    return out
