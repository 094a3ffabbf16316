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


def test_a_flash_from_rest_starts_with_a_take_off_step(monkeypatch):
    """eps1 = 1e10: a slip from rest (a break-away) starts with a step of 4 / lam on the step
    grid, not the last flash's h_next (ns); the paper's take-off (lam ~ 5, below
    TAKEOFF_FLASH) keeps h_next."""
    from frogslider_core.solver.stepper import H_MAX, quantize_step
    firsts = []  # (lam, the first solve's h) of each slip step from rest
    rate, solve = ns.takeoff_rate, ns.solve_step
    last = {}

    def rate_rec(law, eps1, u0, p0, du0):
        lam = rate(law, eps1, u0, p0, du0)
        last["lam"] = lam if u0 == 0.0 else None
        return lam

    def solve_rec(col, prob, a0, z0, u0, h, *args, **kw):
        if u0 == 0.0 and last.get("lam") is not None:
            firsts.append((last["lam"], h))
            last["lam"] = None
        return solve(col, prob, a0, z0, u0, h, *args, **kw)

    monkeypatch.setattr(ns, "takeoff_rate", rate_rec)
    monkeypatch.setattr(ns, "solve_step", solve_rec)
    light = ns.NumpyFrogSlider(Parameters(eps1=1e10), options={"tol": 1e-6})
    light.advance_batch([0.05] * 200, 1.0, 1.0)
    flashes = [(lam, h) for lam, h in firsts if lam >= ns.TAKEOFF_FLASH]
    assert len(flashes) >= 5
    assert all(h == quantize_step(min(ns.TAKEOFF_EFOLDS / lam, H_MAX)) for lam, h in flashes)
    firsts.clear()
    paper = ns.NumpyFrogSlider(Parameters(eps1=800.0), options={"tol": 1e-6})
    paper.advance_batch([0.05] * 100, 1.0, 1.0)
    assert firsts and all(0.0 < lam < ns.TAKEOFF_FLASH for lam, _ in firsts)
    assert all(h != quantize_step(ns.TAKEOFF_EFOLDS / lam) for lam, h in firsts)


def test_dense_output_inside_a_take_off_is_solved_as_its_step(monkeypatch):
    """eps1 = 1e10, from a state in a flash's take-off (u ~ 1e-4, its steps in ln u): the C
    stepper's dense output at points 5e-9 apart against the same run cut at those points (steps
    of 5e-9 = 0.2 e-fold: far more accurate), in the solver's norm |du| / (1 + |u|): within
    10 tol while u < v_s. Each dense point is one solve from its step's start in ln u, as the step
    was; one in u across the step's e-folds is off by ~1e-4 there."""
    P = Parameters(eps1=1e10)
    starts = []
    slip = ns.NumpyFrogSlider._advance_slip

    def rec(self, s, *args, **kw):
        starts.append((s["t"], s["u"]))
        return slip(self, s, *args, **kw)

    probe = ns.NumpyFrogSlider(P, options={"tol": 1e-6})
    monkeypatch.setattr(ns.NumpyFrogSlider, "_advance_slip", rec)
    for k in range(40):
        probe.advance(0.05, 1.0, 1.0)
        t_rest = [t for t, u in starts if u == 0.0 and t > 0.01]
        if t_rest:
            break
    c = FrogSlider(P, options={"tol": 1e-6})
    c.advance_batch([0.05] * k, 1.0, 1.0)
    c.advance_batch([t_rest[0] - 0.05 * k + 2e-7], 1.0, 1.0)  # into the take-off
    state = c.get_state()
    assert 1e-7 < state["u"] < 1e-1, state["u"]

    def run(dense):
        s = FrogSlider(P, options={"tol": 1e-6, "dense_output": dense})
        s.set_state(state)
        return s.advance_batch([5e-9] * 120, 1.0, 1.0)["zdot"]

    dense, cut = run(True), run(False)
    take_off = cut < 20.0  # below v_s: the ln u steps
    assert take_off.sum() >= 10 and cut.max() > 20.0
    err = np.max(np.abs(dense - cut)[take_off] / (1.0 + cut[take_off]))
    assert err <= 1e-5, err
