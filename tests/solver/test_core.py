"""The stepping core: invariants, closed forms, state, bad input, stick-slip rules."""
import json
import math

import numpy as np
import pytest

from frogslider_core.baselines.numpy_stepper import NumpyFrogSlider
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import simpson
from scipy.optimize import brentq

from frogslider_core import (Coulomb, FrogSlider, Parameters, SolverError, Tabulated, UserLaw,
                             Stribeck)


def run(slider, dt, n, h_F=1.0, h_T=1.0):
    rows = []
    for _ in range(n):
        slider.advance(dt, h_F, h_T)
        rows.append({"t": slider.time, **slider.outputs()})
    return rows


def col(rows, key):
    return np.array([r[key] for r in rows], dtype=float)


@pytest.mark.parametrize("eps1, window, stuck", [(400.0, (0.5, 4.0), False),
                                                (800.0, (2.40, 2.80), True)])
def test_energy_identity(eps1, window, stuck):
    """dp/dtau = Q - Bi (theta(1) - h_T) integrated over a slip and a stick window (SPEC §3).

    Q = gamma |friction * zdot| is recovered from the outputs; the windows avoid the kinks of Q
    at transitions so that Simpson's rule is exact to ~1e-10.
    """
    P = Parameters(eps1=eps1)
    s = FrogSlider(P, options={"tol": 1e-9})
    s.advance(window[0], 1.0, 1.0)
    rows = [{"t": s.time, **s.outputs()}] + run(s, 0.002, round((window[1] - window[0]) / 0.002))
    t, p, th = col(rows, "t"), col(rows, "p"), col(rows, "theta")
    assert np.all(col(rows, "stuck") == stuck)
    Q = P.gamma * np.abs(col(rows, "friction") * col(rows, "zdot"))
    rhs = Q - P.Bi * (th - 1.0)
    assert abs((p[-1] - p[0]) - simpson(rhs, x=t)) < 1e-8


def stribeck_root(m0, Bi, gamma):
    f = lambda v: 0.045384 + 0.046685 * math.exp(-v / 20.0)
    v = brentq(lambda v: f(v) - m0 / (1 + gamma * m0 * v / Bi), 1.0, 200.0, xtol=1e-14)
    return v, 1.0 / (1.0 - gamma * f(v) * v / Bi)


def test_eps400_settles_on_the_stationary_solution():
    """SPEC §5: at long times eps1 = 400 slides steadily at v_st with theta uniform = p_st."""
    v_st, p_st = stribeck_root(0.14, 5.0, 1.87)
    assert abs(v_st - 27.80) < 5e-3 and abs(p_st - 2.456) < 1e-3
    s = FrogSlider(eps1=400.0)
    while s.time < 200.0 - 1e-9:
        s.advance(1.0, 1.0, 1.0)
    o = s.outputs()
    assert abs(o["zdot"] - v_st) < 1e-6 * v_st
    for k in ("p", "theta", "theta_center"):
        assert abs(o[k] - p_st) < 1e-6 * p_st
    assert not o["stuck"] and abs(o["friction"] - 0.14) < 1e-8


def test_eps800_sticks_periodically():
    """Paper Fig. 3, eps1 = 800: self-excited stick-slip, zdot returns to 0 and sticks."""
    rows = run(FrogSlider(eps1=800.0), 0.01, 2000)
    stuck = col(rows, "stuck").astype(bool)
    starts = np.flatnonzero(stuck[1:] & ~stuck[:-1])
    assert len(starts) >= 4
    period = np.diff(col(rows, "t")[starts])[-2:]
    assert np.all(np.abs(period - period.mean()) < 0.05)
    zdot = col(rows, "zdot")
    assert np.all(zdot[stuck] == 0.0) and np.all(zdot >= 0.0)
    fr = col(rows, "friction")
    assert np.allclose(fr[stuck], 0.14)  # stuck: friction equals the drive m0 h_F


def test_starts_sliding_at_once_when_cold():
    s = FrogSlider()
    o = s.outputs(h_F=1.0)
    assert o["p"] == 0.0 and not o["stuck"]
    assert FrogSlider().outputs(h_F=0.0)["stuck"]
    s.advance(0.01, 1.0, 1.0)
    assert s.outputs()["zdot"] > 0


def test_outputs_at_a_jump_of_h_T_are_continuous():
    s = FrogSlider()
    run(s, 0.05, 10)
    before = s.outputs()
    s.advance(0.0, 1.0, 3.0)  # no time passes: nothing changes
    assert s.outputs() == before
    s.advance(1e-9, 1.0, 3.0)
    after = s.outputs()
    for k in ("p", "zdot"):
        assert abs(after[k] - before[k]) < 1e-6
    # theta(1) moves like sqrt(tau - tau_jump); within ~1/mu_M^2 of the jump the quasi-static
    # tail leads it by at most tail_face * Bi * dh (0.01 here), never the algebraic jump Bi dh / Bi
    assert abs(after["theta"] - before["theta"]) < 0.02
    # one communication step of 1e-4 later the tail transient is gone: compare to a tight run
    ref = FrogSlider(options={"tol": 1e-10, "n_modes": 2000})
    run(ref, 0.05, 10)
    ref.advance(1e-4, 1.0, 3.0)
    s.advance(1e-4 - 1e-9, 1.0, 3.0)
    for k in ("p", "theta", "theta_center"):
        assert abs(s.outputs()[k] - ref.outputs()[k]) < 1e-6


def test_reversing_force_reverses_the_plate():
    s = FrogSlider(eps1=800.0)
    run(s, 0.05, 10)
    rows = run(s, 0.01, 300, h_F=-1.0)
    zdot = col(rows, "zdot")
    assert zdot[-1] < 0 and np.all(np.isfinite(zdot))
    assert np.all(col(rows, "p") >= 0)


def test_negative_ambient_temperature_opens_the_contact():
    s = FrogSlider(eps1=800.0)
    run(s, 0.05, 20)
    rows = run(s, 0.05, 200, h_T=-1.0)
    p = col(rows, "p")
    assert np.all(p >= 0) and p[-1] == 0.0
    # free plate: zdot' = eps1 m0 h_F exactly, no friction, no heat
    assert abs(rows[-1]["friction"]) == 0.0
    dz = (rows[-1]["zdot"] - rows[-2]["zdot"]) / 0.05
    assert abs(dz - 800.0 * 0.14) < 1e-6 * 800.0 * 0.14


def test_state_roundtrip_is_bit_for_bit_and_json():
    a = FrogSlider(eps1=800.0)
    run(a, 0.05, 47)  # ends inside a stick phase or near one
    state = json.loads(json.dumps(a.get_state()))
    b = FrogSlider(eps1=800.0)
    b.set_state(state)
    c = a.copy()
    ra, rb, rc = run(a, 0.05, 100), run(b, 0.05, 100), run(c, 0.05, 100)
    assert ra == rb == rc


def test_state_is_not_shared_by_reference():
    a = FrogSlider()
    state = a.get_state()
    run(a, 0.05, 5)
    b = FrogSlider()
    b.set_state(state)
    assert b.time == 0.0 and b.outputs()["p"] == 0.0


@pytest.mark.parametrize("bad, msg", [
    (dict(Bi=0.0), "Bi must be > 0, got Bi = 0.0"),
    (dict(Bi=-1.0), "Bi = -1.0"),
    (dict(eps1=-1.0), "eps1 must be >= 0, got eps1 = -1.0"),
    (dict(v_s=0.0), "v_s must be > 0"),
    (dict(f_c=-0.1), "f_c must be >= 0"),
    (dict(f_s=-0.1), "f_s must be >= 0"),
    (dict(f_v=-1.0), "f_v must be >= 0"),
    (dict(m0=math.inf), "m0 must be finite, got m0 = inf"),
    (dict(gamma=math.nan), "gamma must be finite"),
    (dict(z0=math.nan), "z0 must be finite"),
])
def test_bad_parameters_name_the_value(bad, msg):
    with pytest.raises(ValueError, match=msg.replace("(", r"\(").replace(".", r"\.")):
        FrogSlider(**bad)


@pytest.mark.parametrize("args, msg", [
    ((0.05, math.nan, 1.0), "h_F must be finite, got h_F = nan"),
    ((0.05, 1.0, math.inf), "h_T must be finite, got h_T = inf"),
    ((-0.1, 1.0, 1.0), "dt must be >= 0"),
    ((math.nan, 1.0, 1.0), "dt must be finite"),
])
def test_bad_inputs_raise_and_keep_state(args, msg):
    s = FrogSlider()
    run(s, 0.05, 3)
    before = s.get_state()
    with pytest.raises(ValueError, match=msg):
        s.advance(*args)
    assert s.get_state() == before


def test_runaway_is_a_clear_error_and_keeps_state():
    # friction heat is self-limiting (p grows until the plate sticks): p_max caps it earlier
    s = FrogSlider(gamma=5.0, m0=10.0, options={"p_max": 100.0})
    with pytest.raises(SolverError, match="thermal runaway: p = .* exceeds p_max"):
        for _ in range(400):
            s.advance(0.05, 1.0, 1.0)
    st = s.get_state()
    assert all(np.isfinite(st["a"])) and s.outputs()["p"] <= 100.0


def test_set_state_rejects_foreign_states():
    s = FrogSlider()
    st = s.get_state()
    with pytest.raises(ValueError, match="other parameters"):
        FrogSlider(eps1=10.0).set_state(st)
    bad = dict(st, a=st["a"][:-1])
    with pytest.raises(ValueError, match="state.a must be a list of n_modes"):
        FrogSlider().set_state(bad)


def test_a_state_after_a_long_stick_round_trips():
    """A light plate's flash leaves h_next ~ 2e-9, which a stick keeps; stuck to tau = 1e8 that
    is far below the step-size collapse limit 1e-14 tau, and the core's own state must still be
    accepted (it was refused) and go on exactly as the original."""
    s = FrogSlider(eps1=1e10)
    s.advance_batch([0.05] * 40, 1.0, 1.0)
    assert s.stats()["n_events"] >= 4
    s.advance(1e8, 0.0, 1.0)
    st = s.get_state()
    assert st["stuck"] and st["h_next"] < 1e-14 * st["t"]
    r = FrogSlider(eps1=1e10)
    r.set_state(st)
    a = s.advance_batch([0.05] * 60, 0.5, 1.5)
    b = r.advance_batch([0.05] * 60, 0.5, 1.5)
    assert a["p"].tolist() == b["p"].tolist() and a["theta"].tolist() == b["theta"].tolist()
    assert r.get_state() == s.get_state()


@pytest.mark.parametrize("change, message", [
    ({"a": 5.0}, "state.a must be a list"),
    ({"t": float("inf")}, "state.t must be finite"),
    ({"t": "0"}, "state.t must be a number"),
    ({"h_next": 0.0}, "state.h_next must be in"),
    ({"n_steps": -1}, "state.n_steps must be an integer"),
    ({"n_events": 1.5}, "state.n_events must be an integer"),
    ({"direction": 0.5}, "state.direction"),
    ({"stuck": 1}, "state.stuck must be true or false"),
    ({"u": -1.0}, "state.u"),
    ({"n_modes": 0}, "state.n_modes"),
    ({"version": 1}, "another build or version"),
    ({"trusted_inputs": [1.0]}, "state.trusted_inputs"),
    ({"extra": 1}, "unknown field"),
])
def test_set_state_validates_every_field_before_applying(change, message):
    """One schema (solver/state.py): a damaged state names the field, and nothing is applied."""
    s = FrogSlider()
    s.advance(1.0, 1.0, 1.0)
    before = s.get_state()
    with pytest.raises(ValueError, match=message):
        s.set_state({**before, **change})
    assert s.get_state() == before
    missing = dict(before)
    del missing["z"]
    with pytest.raises(ValueError, match="lacks"):
        s.set_state(missing)


def test_state_carries_the_tail_states_and_refuses_old_or_foreign_ones():
    """Format 3: a = modes, then tail states (n_tail, tail_tol). A version-2 state (modes only)
    is refused naming the version; a state whose tail was fitted at another tolerance too."""
    s = FrogSlider()
    s.advance(1.0, 1.0, 1.0)
    st = s.get_state()
    assert st["version"] == 3 and st["n_tail"] == s.modes.n_tail > 0
    assert len(st["a"]) == st["n_modes"] + st["n_tail"] and st["tail_tol"] == 1e-6
    twin = FrogSlider()
    twin.set_state(json.loads(json.dumps(st)))
    s.advance(0.5, 1.0, 1.0)
    twin.advance(0.5, 1.0, 1.0)
    assert twin.outputs() == s.outputs()
    old = {k: v for k, v in st.items() if k not in ("n_tail", "tail_tol")}
    old.update(version=2, a=st["a"][:st["n_modes"]])
    with pytest.raises(ValueError, match="version 2"):
        FrogSlider().set_state(old)
    with pytest.raises(ValueError, match="tail"):
        FrogSlider(options={"tol": 1e-8}).set_state(st)


def test_error_converges_as_tolerance_tightens():
    def final(tol):
        s = FrogSlider(eps1=800.0, options={"tol": tol, "n_modes": 400})
        run(s, 0.5, 12)
        return np.array([s.outputs()[k] for k in ("zdot", "p", "theta")])
    ref = final(1e-10)
    errs = [np.max(np.abs(final(t) - ref) / np.abs(ref)) for t in (1e-4, 1e-6, 1e-8)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-7


def test_face_temperature_converges_with_the_tolerance_driven_mode_count():
    """theta(1) carries the slowest mode tail (weights 2/mu^2): tighter tol -> more modes -> closer."""
    def theta(tol, n_modes=None):
        s = FrogSlider(eps1=800.0, options={"tol": tol, "n_modes": n_modes})
        out = []
        for _ in range(60):
            s.advance(0.05, 1.0, 1.0)
            out.append(s.outputs()["theta"])
        return np.array(out)
    ref = theta(1e-11, n_modes=6000)
    errs = [np.max(np.abs(theta(t) - ref)) / np.max(ref) for t in (1e-5, 1e-7, 1e-9)]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-9


def test_friction_laws_are_pluggable():
    base = run(FrogSlider(eps1=800.0), 0.1, 50)
    u = np.linspace(0.0, 400.0, 4001)
    table = Tabulated(u, Stribeck().magnitude(u))
    tab = run(FrogSlider(eps1=800.0, law=table), 0.1, 50)
    assert max(abs(a["zdot"] - b["zdot"]) for a, b in zip(base, tab)) < 0.05
    user = UserLaw(lambda v: 0.045384 + 0.046685 * math.exp(-v / 20.0))
    usr = run(FrogSlider(eps1=800.0, law=user, options={"tol": 1e-5}), 0.1, 50)
    assert max(abs(a["zdot"] - b["zdot"]) for a, b in zip(base, usr)) < 1e-3
    coul = run(FrogSlider(eps1=800.0, law=Coulomb(0.09)), 0.1, 50)
    assert all(np.isfinite(r["zdot"]) for r in coul)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(1e-3, 2.0), st.floats(-2.0, 2.0), st.floats(-1.0, 2.0)),
                min_size=1, max_size=12))
def test_any_held_inputs_give_finite_outputs(steps):
    s = FrogSlider(eps1=800.0, options={"tol": 1e-5})
    for dt, hF, hT in steps:
        s.advance(dt, hF, hT)
        o = s.outputs()
        assert all(math.isfinite(float(v)) for v in o.values())
        assert o["p"] >= 0.0
        if o["stuck"]:
            assert o["zdot"] == 0.0


def test_friction_flash_refines_the_modes_and_matches_the_method_of_lines():
    """A contact reclosing at zdot ~ 1.8e4 with viscous friction. Reference: the finite-volume
    method of lines (800 cells graded to the face) gives p(1.5) = 49757.4. With theta wanted the
    tail states follow the flash (no refinement); a lean core (zdot, p) keeps p's quasi-static
    tail, whose heat gain outruns its modes: it doubles them (state included) and follows too."""
    for outputs in (None, ("zdot", "p")):
        opts = {} if outputs is None else {"outputs": outputs}
        s = FrogSlider(eps1=1e5, gamma=132.0, f_v=0.1, options=opts)
        for _ in range(20):
            s.advance(0.05, 1.0, -1.0)  # contact open: the plate flies free
        n0 = s.modes.n_modes
        assert s.outputs()["p"] == 0.0
        for _ in range(10):
            s.advance(0.05, 1.0, 1.0)
        assert (s.modes.n_modes > n0) == (outputs is not None)
        assert abs(s.outputs()["p"] - 49757.4) < 1e-4 * 49757.4
        twin = FrogSlider(eps1=1e5, gamma=132.0, f_v=0.1, options=opts)
        twin.set_state(json.loads(json.dumps(s.get_state())))  # a refined state restores as well
        assert twin.modes.n_modes == s.modes.n_modes
        s.advance(0.1, 1.0, 1.0)
        twin.advance(0.1, 1.0, 1.0)
        assert s.outputs() == twin.outputs()


@pytest.mark.parametrize("path", ["C", "numpy"])
def test_negative_m0_is_the_mirror_image(path):
    """Only the drive m0 h_F enters (12) and the stick rules: m0 < 0 with h_F > 0 is the mirror of
    m0 > 0 (zdot, z, friction change sign; p, theta do not). Before the slip direction followed
    the drive, m0 < 0 broke away along h_F, against the force: a stop and a 'reversal' into the
    same direction at every step, 1e5 events in tau 0.003 (found by the random kernel test)."""
    cls = FrogSlider if path == "C" else NumpyFrogSlider
    a, b = cls(m0=-0.14), cls(m0=0.14)
    for _ in range(100):
        a.advance(0.1, 1.0, 1.0)
        b.advance(0.1, 1.0, 1.0)
        oa, ob = a.outputs(), b.outputs()
        for k in ("zdot", "z", "friction"):
            assert oa[k] == pytest.approx(-ob[k], rel=1e-12, abs=1e-12), k
        for k in ("p", "theta", "stuck"):
            assert oa[k] == pytest.approx(ob[k], rel=1e-12, abs=1e-12), k
    assert a.get_state()["n_events"] == b.get_state()["n_events"] < 30


def test_open_contact_flight_has_finite_outputs():
    """Issue 22's sweep: an open contact (p = 0) under a huge eps1 flies at zdot ~ 1e154, where
    F(u) u overflows; the outputs must still be finite: no friction heat and no friction without
    pressure (not inf * 0 = nan). p is 0 to within round-off (8.5e-307 with issue 18's mode
    count and tail), and the friction that pressure carries at zdot ~ 1e154 is tiny."""
    c = FrogSlider(Parameters(z0=0.0, eps1=1.400680029594347e+156, Bi=7656841254101756.0,
                              f_c=0.0, f_s=0.0, f_v=1.0))
    c.advance(0.05, 1.0, 1.0)
    out = c.outputs(h_F=1.0)
    assert out["zdot"] > 1e150
    assert 0.0 <= out["p"] < 1e-300 and 0.0 <= out["friction"] < 1e-150
    assert all(math.isfinite(x) for k, x in out.items() if k != "stuck"), out


def test_checkpoint_and_rollback_restore_the_state_bit_for_bit():
    c = FrogSlider(Parameters())
    c.advance(0.3, 1.0, 1.0)
    before, token = c.get_state(), c.checkpoint()
    c.advance(0.7, 0.5, 2.0)
    assert c.get_state() != before
    c.rollback(token)
    assert c.get_state() == before
    c.advance(0.7, 0.5, 2.0)  # and it steps on from there as before
    d = FrogSlider(Parameters())
    d.advance(0.3, 1.0, 1.0)
    d.advance(0.7, 0.5, 2.0)
    assert c.get_state() == d.get_state()
