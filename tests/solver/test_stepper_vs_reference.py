"""The C stepper (solver/csrc, the product) against its numpy reference (baselines.numpy_stepper).

The rest of the suite checks the product against closed forms and the independent method of
lines; here the two readings of the method must take the same steps (same step and event counts,
values to round-off), refine the modes at the same point of a flash, and keep the error contract
(state untouched on error).
"""
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from frogslider_core import Coulomb, FrogSlider, SolverError, Tabulated, UserLaw

from frogslider_core.baselines.numpy_stepper import NumpyFrogSlider
from frogslider_core.scene import Scene, simulate

PATHS = {"C": FrogSlider, "numpy": NumpyFrogSlider}

NAMES = ("z", "zdot", "p", "theta", "theta_center", "friction")


def loop(slider, inputs, dt):
    """advance(dt) per entry of inputs [(h_F, h_T), ...] and the outputs after each."""
    out = []
    for h_F, h_T in inputs:
        slider.advance(dt, h_F, h_T)
        o = slider.outputs()
        out.append([o[n] for n in NAMES] + [float(o["stuck"])])
    return np.array(out)


SCENARIOS = {
    "eps400": (dict(eps1=400.0), lambda k: (1.0, 1.0), 0.05, 400),
    "eps800_reversal": (dict(eps1=800.0), lambda k: (1.0 if k < 300 else -1.0, 1.0), 0.05, 400),
    "hT_steps_open": (dict(eps1=800.0), lambda k: (1.0, [1.0, -0.5, 2.0][(k // 60) % 3]), 0.05,
                      300),
    "small_steps": (dict(eps1=800.0), lambda k: (1.0, 1.0), 1e-3, 2000),
    "long_steps": (dict(eps1=586.5), lambda k: (1.0, 1.0), 2.5, 40),
    "viscous_gamma": (dict(eps1=1e4, gamma=20.0, f_v=0.05), lambda k: (1.0, 1.0), 0.05, 100),
    "stuck_threshold": (dict(m0=0.05), lambda k: (1.84108 * (1.001 if k % 2 else 0.999), 1.0),
                        1e-3, 300),
}


def assert_same_run(kw, seq, dt, tol) -> dict:
    """The compiled and the numpy path over seq: outputs to 1e-10, the same steps, events,
    stuck flag and trusted inputs; returns the compiled path's state."""
    sa = FrogSlider(**kw, options={"tol": tol})
    sb = NumpyFrogSlider(**kw, options={"tol": tol})
    a = loop(sa, seq, dt)
    b = loop(sb, seq, dt)
    scale = 1.0 + np.max(np.abs(b), axis=0)
    assert np.max(np.abs(a - b) / scale) < 1e-10
    ga, gb = sa.get_state(), sb.get_state()
    assert (ga["n_steps"], ga["n_events"]) == (gb["n_steps"], gb["n_events"])
    assert ga["stuck"] == gb["stuck"] and ga["trusted_inputs"] == gb["trusted_inputs"]
    return ga


@pytest.mark.parametrize("name", sorted(SCENARIOS))
@pytest.mark.parametrize("tol", [1e-4, 1e-6, 1e-8])
def test_compiled_and_reference_paths_agree(name, tol):
    kw, inputs, dt, n = SCENARIOS[name]
    assert_same_run(kw, [inputs(k) for k in range(n)], dt, tol)


@pytest.mark.parametrize("tol", [1e-4, 1e-6])
def test_compiled_and_reference_paths_agree_on_a_light_plate(tol):
    """eps1 = 1e10 (SPEC §10): six flashes, each decelerating to its stop through steps of
    shrinking length, the predictive step-size control's case; the same steps and events."""
    assert assert_same_run(dict(eps1=1e10), [(1.0, 1.0)] * 60, 0.05, tol)["n_events"] == 6


def test_a_stop_after_a_failed_step_past_it_is_approached_alike(monkeypatch):
    """eps1 = 1e11: a flash's decelerating step that overshoots its stop fails (Newton, past
    u = 0), and the slip's later steps are capped short of the stop (approach_cap). The cap is
    taken, and the two paths take the same steps through it."""
    from frogslider_core.baselines import numpy_stepper
    calls = []

    def counted(u0, du0, v_s, t):
        calls.append((u0, du0))
        return approach_cap(u0, du0, v_s, t)

    approach_cap = numpy_stepper.approach_cap
    monkeypatch.setattr(numpy_stepper, "approach_cap", counted)
    state = assert_same_run(dict(eps1=1e11), [(1.0, 1.0)] * 40, 0.05, 1e-6)
    assert state["n_events"] >= 4 and len(calls) >= 4
    assert all(u0 > 0.0 and du0 < 0.0 for u0, du0 in calls)


def test_the_stop_approach_cap():
    """approach_cap: from high up, to max(8 v_s, u0 / 10) on the linear fall; near the stop,
    twice the linear time to it; none above 1e6 v_s or near the step-size collapse limit."""
    from frogslider_core.baselines.numpy_stepper import approach_cap
    assert approach_cap(1e4, -1e9, 20.0, 1.0) == pytest.approx((1e4 - 1e3) / 1e9)
    assert approach_cap(1e3, -1e9, 20.0, 1.0) == pytest.approx((1e3 - 160.0) / 1e9)
    assert approach_cap(300.0, -1e9, 20.0, 1.0) == pytest.approx(600.0 / 1e9)
    assert approach_cap(1e4, -1e9, 1e-300, 1.0) == math.inf  # no creeping up on the stop
    assert approach_cap(1e-4, -1e9, 20.0, 1.0) == math.inf  # nor a step near the collapse limit


def test_a_diverging_newton_gives_up_alike(monkeypatch):
    """eps1 = 1e11: a flash's step past its stop makes Newton's update grow instead of shrink.
    The solve gives up there (newton_diverging) instead of running all its iterations, and the
    two paths take the same steps through those failures."""
    from frogslider_core.baselines import numpy_stepper
    fired = []

    def counted(worst, previous, iteration):
        out = diverging(worst, previous, iteration)
        if out:
            fired.append((worst, previous, iteration))
        return out

    diverging = numpy_stepper.newton_diverging
    monkeypatch.setattr(numpy_stepper, "newton_diverging", counted)
    assert_same_run(dict(eps1=1e11), [(1.0, 1.0)] * 40, 0.05, 1e-6)
    assert fired and all(it < numpy_stepper.NEWTON_MAX_ITER - 1 for _, _, it in fired)


def test_the_two_paths_take_the_take_off_in_ln_u_alike(monkeypatch):
    """eps1 = 1e10: the flashes' take-offs are collocated in ln u, and the C stepper and the
    numpy reference take the same steps through them."""
    from frogslider_core.baselines import numpy_stepper as ns
    calls = []
    solve = ns.solve_step

    def counted(*args, **kw):
        calls.append(bool(kw.get("ln_u", args[8] if len(args) > 8 else False)))
        return solve(*args, **kw)

    monkeypatch.setattr(ns, "solve_step", counted)
    assert_same_run(dict(eps1=1e10), [(1.0, 1.0)] * 60, 0.05, 1e-6)
    assert sum(calls) >= 6 * 3  # a doubled take-off step (3 solves) in each of the 6 flashes


def test_the_newton_divergence_rule():
    """Diverging: from the third update on, one that did not shrink while above 1e-3 (scaled).
    Not the first two (a full Newton from a far guess may grow its second update and still
    converge: 2.49 -> 5.09 -> 0.16 -> 4e-16 on a viscous plate at tol 1e-3), not a shrinking
    update, not round-off stagnation."""
    from frogslider_core.baselines.numpy_stepper import newton_diverging
    assert newton_diverging(2.0, 1.3, 2) and newton_diverging(1.0, 1.0, 5)
    assert not newton_diverging(5.09, 2.49, 1)
    assert not newton_diverging(5.0, math.inf, 0)
    assert not newton_diverging(0.5, 1.0, 2)
    assert not newton_diverging(1e-11, 1e-12, 3)  # round-off: the convergence test's to judge


@pytest.mark.parametrize("kw, tol", [(dict(eps1=1e4, gamma=20.0, f_v=0.05), 1e-3),
                                     (dict(eps1=1e8), 1e-3), (dict(eps1=1e10), 1e-6)])
def test_the_divergence_rule_stops_no_solve_that_would_converge(kw, tol, monkeypatch):
    """The numpy reference with the rule and without it: the same steps and outputs, so every
    solve the rule ends would have failed anyway. (The rule from the second update on ended 43
    converging solves of these plates at tol 1e-3.)"""
    from frogslider_core.baselines import numpy_stepper as ns
    seq = [(1.0, 1.0)] * 40
    with_rule = ns.NumpyFrogSlider(**kw, options={"tol": tol})
    a = loop(with_rule, seq, 0.05)
    monkeypatch.setattr(ns, "newton_diverging", lambda worst, previous, it: False)
    without = ns.NumpyFrogSlider(**kw, options={"tol": tol})
    b = loop(without, seq, 0.05)
    assert np.array_equal(a, b)
    assert with_rule.stats()["n_steps"] == without.stats()["n_steps"]


@settings(max_examples=25, deadline=None, derandomize=True)
@given(Bi=st.floats(0.05, 50.0), gamma=st.floats(0.0, 30.0), eps1=st.floats(1.0, 3e4),
       m0=st.floats(-0.5, 0.5), f_v=st.sampled_from([0.0, 0.02]),
       dt=st.sampled_from([0.003, 0.05, 0.4]),
       h_F=st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=4),
       h_T=st.lists(st.floats(-1.0, 2.0), min_size=1, max_size=4))
def test_compiled_and_reference_paths_agree_on_random_cases(Bi, gamma, eps1, m0, f_v, dt, h_F,
                                                            h_T):
    """Random parameters and input sequences (each held for 1/4 of the run): the two paths agree
    far inside the tolerance. (Round-off can flip an accept/reject decision of the step-size
    control, so the bound is the tolerance's scale, not round-off; a logic slip shows as O(1).)"""
    n = int(math.ceil(2.0 / dt))
    seq = [(h_F[min(len(h_F) - 1, 4 * k // n)], h_T[min(len(h_T) - 1, 4 * k // n)])
           for k in range(n)]
    kw = dict(Bi=Bi, gamma=gamma, eps1=eps1, m0=m0, f_v=f_v)
    opts = {"tol": 1e-6, "p_max": 1e4}
    sa, sb = FrogSlider(**kw, options=opts), NumpyFrogSlider(**kw, options=opts)
    try:
        a = loop(sa, seq, dt)
    except SolverError as e:  # then the reference path must fail the same way
        with pytest.raises(SolverError):
            loop(sb, seq, dt)
        return
    b = loop(sb, seq, dt)
    scale = 1.0 + np.max(np.abs(b), axis=0)
    assert np.max(np.abs(a - b) / scale) < 1e-4
    assert sa.modes.n_modes == sb.modes.n_modes


@pytest.mark.parametrize("law", [Coulomb(0.09), Tabulated([0.0, 10.0, 100.0], [0.09, 0.07, 0.06]),
                                 UserLaw(lambda u: 0.05 + 0.04 / (1.0 + u))],
                         ids=["coulomb", "table", "callable"])
def test_every_law_runs_in_c_like_the_reference(law):
    """Coulomb (a Stribeck law), a table (in C) and a Python callable (called back from C)."""
    seq = [(1.0, 1.0)] * 200
    sa, sb = FrogSlider(eps1=800.0, law=law), NumpyFrogSlider(eps1=800.0, law=law)
    a, b = loop(sa, seq, 0.05), loop(sb, seq, 0.05)
    assert np.max(np.abs(a - b) / (1 + np.abs(b))) < 1e-10
    assert sa.get_state()["n_steps"] == sb.get_state()["n_steps"]


def test_a_failing_callable_law_raises_its_error_with_the_state_kept():
    def law(u):
        if u > 5.0:
            raise ValueError(f"law undefined at u = {u}")
        return 0.09
    s = FrogSlider(eps1=800.0, law=UserLaw(law))
    before = s.get_state()
    with pytest.raises(ValueError, match="law undefined"):
        s.advance(1.0, 1.0, 1.0)
    assert s.get_state() == before
    neg = FrogSlider(eps1=800.0, law=UserLaw(lambda u: 0.09 - 0.01 * u))  # < 0 past u = 9
    with pytest.raises(ValueError, match="negative or non-finite"):
        neg.advance(1.0, 1.0, 1.0)


def test_advance_batch_is_the_advance_loop():
    """advance_batch gives bit for bit what advance + outputs give, and leaves the same state."""
    rng = np.random.default_rng(7)
    n = 300
    dt = rng.uniform(0.0, 0.1, n)
    dt[::37] = 0.0
    h_F = rng.choice([1.0, 0.6, -1.0], n)
    h_T = rng.choice([1.0, 0.0, 2.0], n)
    record = rng.random(n) < 0.7
    h_F_out = np.roll(h_F, -1)
    for path, cls in PATHS.items():
        sa, sb = cls(eps1=800.0), cls(eps1=800.0)
        rec = sa.advance_batch(dt, h_F, h_T, record, h_F_out)
        rows = []
        for i in range(n):
            sb.advance(dt[i], h_F[i], h_T[i])
            if record[i]:
                rows.append(sb.outputs(h_F=h_F_out[i]))
        for k in rec:
            assert np.array_equal(rec[k], [r[k] for r in rows]), (path, k)
        assert sa.get_state() == sb.get_state()


def test_simulate_uses_the_batch_and_matches_the_reference_path():
    sc = Scene.builtin("paper_eps800")
    fast = simulate(sc)
    ref = simulate(sc, slider=sc.make_slider(cls=NumpyFrogSlider))
    for n in NAMES:
        assert np.max(np.abs(fast[n] - ref[n])) < 1e-10 * (1 + np.max(np.abs(ref[n]))), n
    assert np.array_equal(fast["stuck"], ref["stuck"])
    assert fast.stats == ref.stats


def test_flash_is_refined_where_the_reference_refines():
    """The friction flash of extremes 'flash_reclose_viscous' needs a mode refinement: the C
    stepper hands the interval back at the point where the modes fall short, the solver doubles
    them there and the C stepper resumes, exactly where the reference refines."""
    seq = [(1.0, -1.0 if k < 20 else 1.0) for k in range(40)]
    # the lean core (zdot, p: no tail states) refines; with theta the tail states follow it
    for kw in (dict(eps1=1e5, gamma=132.0, f_v=0.1, options={"outputs": ("zdot", "p")}),
               dict(eps1=1e5, gamma=132.0, f_v=0.1)):
        sa, sb = FrogSlider(**kw), NumpyFrogSlider(**kw)
        a = loop(sa, seq, 0.05)
        b = loop(sb, seq, 0.05)
        assert sa.modes.n_modes == sb.modes.n_modes >= FrogSlider(**kw).modes.n_modes
        assert (sa.modes.n_modes > FrogSlider(**kw).modes.n_modes) == ("options" in kw)
        assert np.max(np.abs(a - b) / (1 + np.max(np.abs(b), axis=0))) < 1e-9
        assert a[29, NAMES.index("p")] == pytest.approx(49757, rel=1e-3)  # tau = 1.5


@pytest.mark.parametrize("path", sorted(PATHS))
def test_errors_keep_the_state_in_both_paths(path):
    """A runaway (p > p_max) and the event cap: SolverError, the state as before the call (a
    batch keeps the intervals it completed)."""
    s = PATHS[path]()
    s.advance(5.0, 1.0, 1.0)
    before = s.get_state()
    with pytest.raises(SolverError, match="p_max"):
        s.advance(5.0, 1e6, 1.0)
    assert s.get_state() == before
    # events of the scene near tau = 0, 2.3, 3.x, 6.x, 7.x, 10.x, 11.x: one per unit interval
    capped = PATHS[path](options={"max_events": 1})
    for _ in range(4):
        capped.advance(1.0, 1.0, 1.0)
    with pytest.raises(SolverError, match=r"interval 2 .*max_events"):
        capped.advance_batch([3.0, 3.0, 2.0, 1.0], 1.0, 1.0)  # 10..12 holds two events
    assert capped.time == 10.0 and capped.get_state()["n_events"] == 5
    assert all(np.isfinite(list(capped.outputs(which=NAMES).values())))


def test_advance_batch_rejects_bad_input_by_name_and_index():
    s = FrogSlider()
    with pytest.raises(ValueError, match=r"dt\[1\] = -0.1"):
        s.advance_batch([0.1, -0.1], 1.0, 1.0)
    with pytest.raises(ValueError, match=r"h_T\[2\] = nan"):
        s.advance_batch([0.1] * 3, 1.0, [1.0, 1.0, float("nan")])
    with pytest.raises(ValueError, match="unknown output"):
        s.advance_batch([0.1], 1.0, 1.0, which=("speed",))
    assert s.time == 0.0


def test_nothing_is_compiled_at_run_time_and_a_missing_library_is_one_line(tmp_path):
    """The stepper is a prebuilt library (pip install / build_fmu.py build it): importing and
    running the core in a fresh process loads it, compiles nothing and imports no numba or
    scipy; a copy of the solver without its library says so in one line."""
    import json
    import shutil
    import subprocess
    import sys
    code = ("import json, sys; from frogslider_core import FrogSlider; s = FrogSlider(); "
            "s.advance(3.0); print(json.dumps([s.outputs()['p'], "
            "sorted(m for m in ('numba', 'scipy') if m in sys.modules)]))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    p, heavy = json.loads(r.stdout.splitlines()[-1])
    ref = FrogSlider()
    ref.advance(3.0)
    assert p == ref.outputs()["p"] and heavy == []
    # the package without its library
    import frogslider_core
    pkg = tmp_path / "frogslider_core"
    shutil.copytree(Path(frogslider_core.__file__).parent, pkg,
                    ignore=shutil.ignore_patterns("*.so", "*.dll", "__pycache__"))
    r = subprocess.run([sys.executable, "-c", "from frogslider_core import FrogSlider; FrogSlider()"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=60)
    assert r.returncode != 0
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("ImportError: frogslider C stepper not built") and "pip install" in last


@pytest.mark.parametrize("path", sorted(PATHS))
def test_an_interval_that_refines_and_then_fails_keeps_the_state(path):
    """The flash of the test above with p_max below its peak: the interval refines the modes,
    then runs away. SolverError, and the state and mode count as before the call (the numpy
    reference once kept the refined mid-interval state under the restored mode count)."""
    kw = dict(eps1=1e5, gamma=132.0, f_v=0.1, options={"outputs": ("zdot", "p"), "p_max": 1e4})
    s = PATHS[path](**kw)
    n0 = s.modes.n_modes
    for k in range(40):
        before, modes = s.get_state(), s.modes.n_modes
        try:
            s.advance(0.05, 1.0, -1.0 if k < 20 else 1.0)
        except SolverError as e:
            assert "p_max" in str(e)
            break
    else:
        pytest.fail("no runaway")
    assert s.get_state() == before and s.modes.n_modes == modes == n0
    assert s._a.size == s.modes.n_states
