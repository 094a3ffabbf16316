"""The tail states (model/thermal_tail.py, docs/thermal_tail.md) against the exact truncated modes."""
import numpy as np
import pytest

from frogslider_core.model import thermal_tail as tt
from frogslider_core.model.thermal_modes import ThermalModes, eigenvalues, modes_for_tolerance


def exact(Bi, n):
    mu = eigenvalues(Bi, n)
    c = np.cos(mu) / (0.5 * (1.0 + np.sin(2.0 * mu) / (2.0 * mu)))
    return mu * mu, {"p": np.sin(mu) / mu * c, "face": np.cos(mu) * c, "center": c}


@pytest.mark.parametrize("Bi", [0.3, 5.0, 100.0])
def test_transfer_functions_are_the_modal_sums(Bi):
    """H_p, H_face, H_center in closed form against sum_m w c / (z + lam) over 20000 modes: their
    differences between z values, where the modes past 20000 (nearly static there, ~2/(pi^2 M))
    cancel to ~|dz| / (3 pi^4 M^3)."""
    lam, rho = exact(Bi, 20000)
    z = np.array([0.5, 3.0 + 40.0j, 1e3j, 2e4 + 1e4j])
    for which in tt.OUTPUTS:
        modal = (rho[which][None, :] / (z[:, None] + lam[None, :])).sum(axis=1)
        closed = tt.transfer(z, Bi, which)
        assert np.max(np.abs(np.diff(closed) - np.diff(modal))) < 1e-10, which


@pytest.mark.parametrize("Bi", [0.3, 5.0, 100.0])
def test_taylor_coefficients_are_the_modal_moments(Bi):
    """h_0 = 1/Bi (the static response to a unit flux is uniform), h_1 = -sum w c / lam^2."""
    lam, rho = exact(Bi, 20000)
    for which in tt.OUTPUTS:
        h = tt.taylor(Bi, 2, which)
        assert h[0] == pytest.approx(1.0 / Bi, rel=1e-15)
        assert h[1] == pytest.approx(-np.sum((rho[which] / lam ** 2)[::-1]), rel=1e-9)


@pytest.mark.parametrize("Bi", [1e-2, 5.0, 1e4])
@pytest.mark.parametrize("tol", [1e-4, 1e-8])
def test_fit_meets_its_target(Bi, tol):
    m = ThermalModes.build(Bi, modes_for_tolerance(tol), tol)
    assert m.tail_tol == tol and 0 < m.n_tail <= tt.MAX_STATES
    assert m.tail_err <= 0.02 * tol
    assert np.all(m.lam[m.n_modes:] >= m.lam[m.n_modes - 1])  # the tail is faster than the modes
    assert np.all(m.c[m.n_modes:] == 1.0)


@pytest.mark.parametrize("tol", [1e-4, 1e-6, 1e-8])
def test_step_response_of_the_tail_matches_the_truncated_modes(tol):
    """theta(1)'s and theta(0)'s response to a unit step of the flux g, of the modes past N:
    exact (40000 modes, s >= 1e-7) against the tail states + direct term, within 0.02 tol
    (the quasi-static tail is off by ~H_N(0), > 10 tol)."""
    Bi = 5.0
    lam, rho = exact(Bi, 40000)
    N = modes_for_tolerance(tol)
    m = ThermalModes.build(Bi, N, tol)
    q = ThermalModes.build(Bi, N)
    s = np.logspace(-7, 1, 81)
    for which, w, D, static in (("face", m.w_face, m.tail_face, q.tail_face),
                                ("center", m.w_center, m.tail_center, q.tail_center)):
        r, L = rho[which][N:], lam[N:]
        beyond = static - np.sum((r / L)[::-1])
        truth = np.array([np.sum((r / L * -np.expm1(-L * x))[::-1]) for x in s]) + beyond
        b, om = m.lam[N:], w[N:]
        tail = np.array([np.sum(om / b * -np.expm1(-b * x)) for x in s]) + D
        assert np.max(np.abs(tail - truth)) < 0.02 * tol, which
        assert np.max(np.abs(static - truth)) > 10 * tol, which


def test_no_tail_for_the_lean_core_or_without_theta():
    m = ThermalModes.build(5.0, 14)
    assert m.n_tail == 0 and m.tail_tol is None and m.n_states == m.n_modes
    assert modes_for_tolerance(1e-10, ("zdot", "p")) == 87
    assert modes_for_tolerance(1e-10, ("theta",)) == 16
    assert modes_for_tolerance(1e-10, ("theta",), tail=False) == 87
