"""The tail states of docs/thermal_tail.md: their count and fit error over Bi and tol, and their
step response against the exact truncated modes.

    PYTHONPATH=. python docs/thermal_tail.py          (a few seconds)
"""
import numpy as np

from frogslider_core.model.thermal_modes import ThermalModes, eigenvalues, modes_for_tolerance

TOLS = (1e-4, 1e-6, 1e-8, 1e-10)


def fit_table():
    print("| Bi | " + " | ".join(f"tol {t:g}: modes + tail, fit err / (0.02 tol)" for t in TOLS)
          + " |")
    print("|---|" + "---|" * len(TOLS))
    for Bi in (1e-4, 1e-2, 1.0, 5.0, 100.0, 1e4):
        cells = []
        for tol in TOLS:
            m = ThermalModes.build(Bi, modes_for_tolerance(tol), tol)
            cells.append(f"{m.n_modes} + {m.n_tail}, {m.tail_err / (0.02 * tol):.2f}")
        print(f"| {Bi:g} | " + " | ".join(cells) + " |")


def step_table(Bi=5.0, n_exact=40000):
    """theta(1)'s response to a unit step of the flux g, of the modes past N: exact (n_exact
    modes, so s >= 1e-7) against the tail states + direct term, and against the quasi-static
    tail (the step at once)."""
    mu = eigenvalues(Bi, n_exact)
    lam = mu * mu
    rho = np.cos(mu) ** 2 / (0.5 * (1.0 + np.sin(2.0 * mu) / (2.0 * mu)))
    s = np.logspace(-7, 1, 161)
    print("| tol | modes + tail | max over s in [1e-7, 10] of the step-response error: tail "
          "states | quasi-static |")
    print("|---|---|---|---|")
    for tol in TOLS:
        N = modes_for_tolerance(tol)
        m = ThermalModes.build(Bi, N, tol)
        q = ThermalModes.build(Bi, N)
        beyond = q.tail_face - np.sum((rho[N:] / lam[N:])[::-1])  # modes past n_exact: static
        exact = np.array([np.sum((rho[N:] / lam[N:] * -np.expm1(-lam[N:] * x))[::-1])
                          for x in s]) + beyond
        b, w = m.lam[N:], m.w_face[N:]
        tail = np.array([np.sum(w / b * -np.expm1(-b * x)) for x in s]) + m.tail_face
        print(f"| {tol:g} | {N} + {m.n_tail} | {np.max(np.abs(tail - exact)):.2e} | "
              f"{np.max(np.abs(q.tail_face - exact)):.2e} |")


if __name__ == "__main__":
    fit_table()
    print()
    step_table()
