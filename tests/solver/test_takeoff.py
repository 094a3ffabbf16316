"""A light plate's take-off: where the friction law falls with speed (the Stribeck drop), a slip's
speed grows like e^(lam t), lam = -eps1 F'(u) p (~4e7 on the SI default plate), and a step over
one e-fold or more collocates w = ln u instead of u (csrc/fs_slip.c takeoff_rate, fs_newton's
ln_u; numpy_stepper.takeoff_rate)."""
import math

import numpy as np
import pytest

from frogslider_core import FrogSlider
from frogslider_core.baselines import numpy_stepper as ns
from frogslider_core.model.parameters import Parameters


def take_off(eps1=1e10, u0=1e-3):
    """(col, prob, a0, u0, lam): a warm plate's modes (tau 0..1 run) and a slip at u0 in its
    take-off: the drive's excess over the static friction 1 % of lam u0 (a flash's take-off
    after its first step: u' ~ lam u)."""
    s = ns.NumpyFrogSlider(Parameters(eps1=eps1), options={"tol": 1e-10})
    s.advance(1.0, 1.0, 1.0)
    a0 = s._dict()["a"]
    law, P = s.law, s.params
    f0 = law.scalar(u0)
    p0 = s._pressure(a0, P.gamma * f0 * u0, 1.0)
    lam = -P.eps1 * float(law.derivative(np.array([u0]))[0]) * p0
    drive = law.scalar(0.0) * p0 + 1e-2 * lam * u0 / P.eps1
    prob = ns.SlipProblem(P.eps1, P.gamma, P.Bi, drive, 1.0, 1.0, law)
    col = ns.ExpRadau(s.modes, K=ns.K)
    assert ns.takeoff_rate(law, P.eps1, u0, p0, P.eps1 * (prob.drive - f0 * p0)) == lam
    return col, prob, a0, u0, lam


def test_the_take_off_rate():
    """lam = -eps1 F'(u0) p0 where the slip speeds up under a falling law; 0 where it slows
    down or the law does not fall (Coulomb)."""
    col, prob, a0, u0, lam = take_off()
    law = prob.law
    p0 = float(col.coefficients(1e-9).WpE[0] @ a0)
    assert lam == pytest.approx(1e10 * law.f_s / law.v_s * math.exp(-u0 / law.v_s) * p0,
                                rel=1e-3)
    assert ns.takeoff_rate(law, 1e10, u0, p0, -1.0) == 0.0  # slowing down
    from frogslider_core import Coulomb
    assert ns.takeoff_rate(Coulomb(0.09), 1e10, u0, p0, 1.0) == 0.0


@pytest.mark.parametrize("efolds, bound", [(2.0, 1e-7), (4.0, 1e-5)])
def test_a_take_off_step_in_ln_u_against_many_steps_in_u(efolds, bound):
    """One step over lam h = 2 and 4 e-folds in w = ln u against 256 steps of u's collocation
    over the same span (1/64 e-fold each at most: they agree with 1024 to ~1e-9, Newton's
    round-off): u at the end within 1e-7 and 1e-5 relative (measured 1.2e-8 and 1.6e-6: the
    law's curvature and the drive's 1 % are not a pure exponential), the modes to 1e-12. A
    single step in u over the same span is >= 1000x further off (measured 2.7e-4 and 0.11): the
    reason for ln u."""
    col, prob, a0, u0, lam = take_off()
    h = efolds / lam
    ln = ns.solve_step(col, prob, a0, 0.0, u0, h, ln_u=True)
    a, z, u = a0, 0.0, u0
    for _ in range(256):
        r = ns.solve_step(col, prob, a, z, u, h / 256)
        a, z, u = r.a_end, r.z_end, float(r.U[-1])
    plain = ns.solve_step(col, prob, a0, 0.0, u0, h)
    assert u > u0 * math.exp(0.9 * efolds)  # it did take off
    err_ln = abs(float(ln.U[-1]) - u) / u
    err_plain = abs(float(plain.U[-1]) - u) / u
    assert err_ln <= bound
    assert err_plain >= 1e3 * err_ln
    # z, the nodes' quadrature of e^w: 2e-6 / 2e-4 relative of a take-off's gain of ~u / lam
    assert abs(ln.z_end - z) <= 1e-3 * abs(z)
    assert np.max(np.abs(ln.a_end - a)) <= 1e-12 * (1.0 + np.max(np.abs(a)))


def test_a_slip_from_rest_starts_with_a_take_off_step():
    """A slip from rest starts with a step of TAKEOFF_EFOLDS / lam, not the last slip's h_next
    (the ns of a flash's end): the SI default plate's flashes take fewer steps than with the
    old start, and the paper scene (lam ~ 5: that step is longer than its 0.05 intervals) the same
    steps as before."""
    from frogslider_core.model.si import PlateSI
    plate = PlateSI()
    s = FrogSlider(plate.parameters(), options={"tol": 1e-6})
    s.advance_batch([0.05] * 40, plate.h_F(9.31e4), plate.h_T(plate.T_ref + 5.0))
    n_light = s.stats()["n_steps"]
    assert n_light < 40 * 60  # (a bound on the flashes' cost, not a timing)
    paper = FrogSlider(Parameters(eps1=800.0), options={"tol": 1e-6})
    paper.advance_batch([0.05] * 400, 1.0, 1.0)
    assert paper.stats()["n_steps"] == 418
