"""Thermal modes against closed forms computed independently (SPEC §4)."""
import numpy as np
import pytest
from scipy.optimize import brentq

from frogslider_core import FrogSlider
from frogslider_core.model.thermal_modes import G_p, ThermalModes, eigenvalues, phi_functions


def roots_brentq(Bi, n):
    """mu tan mu = Bi, one root per ((m-1)pi, (m-1/2)pi), by scipy's brentq."""
    f = lambda mu: mu * np.sin(mu) - Bi * np.cos(mu)
    return np.array([brentq(f, max((m - 1) * np.pi, 1e-300), (m - 0.5) * np.pi, xtol=1e-15)
                     for m in range(1, n + 1)])


@pytest.mark.parametrize("Bi", [1e-4, 0.3, 5.0, 20.0, 1e4])
def test_eigenvalues_match_brentq(Bi):
    mu = eigenvalues(Bi, 60)
    ref = roots_brentq(Bi, 60)
    assert np.max(np.abs(mu - ref) / ref) < 1e-13
    assert np.all(np.diff(mu) > 0)


@pytest.mark.parametrize("Bi", [0.5, 5.0, 20.0])
def test_static_tails_are_complements(Bi):
    """Kept modes + quasi-static tail reproduce the static response 1/Bi (SPEC §5 with nu = 0)."""
    m = ThermalModes.build(Bi, 50)
    static = m.c / m.lam
    for w, tail in ((m.w_p, m.tail_p), (m.w_face, m.tail_face), (m.w_center, m.tail_center)):
        assert abs(static @ w + tail - 1.0 / Bi) < 1e-12 / Bi
    big = ThermalModes.build(Bi, 4000)
    # the face tail shrinks like 1/M: 2/(pi^2 M)
    assert abs(big.tail_face) < 1.2 * 2 / (np.pi**2 * 4000)


def test_face_kernel_from_modes_matches_eq14():
    """Modal unit-flux response at x = 1 equals the corrected G_theta(1, tau) of SPEC §4."""
    Bi = 5.0
    m = ThermalModes.build(Bi, 3000)
    mu = roots_brentq(Bi, 3000)
    tau = np.array([0.01, 0.1, 1.0])
    modal = np.array([np.sum(m.c * m.w_face * (1 - np.exp(-m.lam * t)) / m.lam) for t in tau])
    closed = np.array([1 / Bi - np.sum(2 / (Bi * (Bi + 1) + mu**2) * np.exp(-mu**2 * t))
                       for t in tau])
    assert np.max(np.abs(modal + m.tail_face - closed)) < 1e-6


def test_phi_functions_match_definition():
    z = -np.logspace(-6, 4, 40)
    p1, p2, p3 = phi_functions(z)
    # high-precision reference by mpmath-free Taylor in exact rational steps for small, direct for big
    ref3 = np.array([np.expm1(x) / x**3 - 1 / x**2 - 0.5 / x if abs(x) > 1 else
                     sum(x**j / np.prod(np.arange(1, j + 4, dtype=float)) for j in range(30))
                     for x in z])
    assert np.allclose(p1, np.expm1(z) / z, rtol=1e-12)
    assert np.allclose(p3, ref3, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("Bi", [0.5, 5.0, 20.0])
def test_pure_heating_matches_closed_form(Bi):
    """No friction heat (gamma = 0), unit step of h_T: p(tau) = Bi G_p(tau) (SPEC §8)."""
    s = FrogSlider(Bi=Bi, gamma=0.0)
    mu = roots_brentq(Bi, 400)
    times, p = [], []
    for k in range(40):
        s.advance(0.05, 1.0, 1.0)
        times.append(s.time)
        p.append(s.outputs()["p"])
    tau = np.array(times)
    closed = Bi * (1 / Bi - np.exp(-np.outer(tau, mu**2)) @ (2 * Bi / (mu**2 * (Bi * (Bi + 1) + mu**2))))
    assert np.max(np.abs(np.array(p) - closed)) < 1e-9
    assert np.allclose(Bi * G_p(tau, Bi), closed, atol=1e-12)
