"""The compiled stepper (numba: stepper_kernel.run_intervals) and the numpy reference path.

The reference path (``use_kernel = False``: slider._run, collocation._newton) is what the rest of
the suite checks against closed forms and the independent method of lines; here the compiled path
must take the same steps (same step and event counts, values to round-off), hand every unusual
interval back to the reference path, and keep the error contract (state untouched on error).
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from frogslider_core import Coulomb, FrogSlider, SolverError, Tabulated

from frogslider_core.solver import kernel
from frogslider_core.scene import Scene, simulate

pytestmark = pytest.mark.skipif(kernel.stepper() is None,
                                reason="numba not installed or disabled (FROGSLIDER_NUMBA=0)")

NAMES = ("z", "zdot", "p", "theta", "theta_center", "friction")


def loop(slider, use_kernel, inputs, dt):
    """advance(dt) per entry of inputs [(h_F, h_T), ...] and the outputs after each."""
    slider._col.use_kernel = use_kernel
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


@pytest.mark.parametrize("name", sorted(SCENARIOS))
@pytest.mark.parametrize("tol", [1e-4, 1e-8])
def test_compiled_and_reference_paths_agree(name, tol):
    kw, inputs, dt, n = SCENARIOS[name]
    seq = [inputs(k) for k in range(n)]
    sa = FrogSlider(**kw, options={"tol": tol})
    sb = FrogSlider(**kw, options={"tol": tol})
    a = loop(sa, True, seq, dt)
    b = loop(sb, False, seq, dt)
    scale = 1.0 + np.max(np.abs(b), axis=0)
    assert np.max(np.abs(a - b) / scale) < 1e-10
    ga, gb = sa.get_state(), sb.get_state()
    assert (ga["n_steps"], ga["n_events"]) == (gb["n_steps"], gb["n_events"])
    assert ga["stuck"] == gb["stuck"] and ga["trusted_inputs"] == gb["trusted_inputs"]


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
    sa, sb = FrogSlider(**kw, options=opts), FrogSlider(**kw, options=opts)
    try:
        a = loop(sa, True, seq, dt)
    except SolverError as e:  # then the reference path must fail the same way
        with pytest.raises(SolverError):
            loop(sb, False, seq, dt)
        return
    b = loop(sb, False, seq, dt)
    scale = 1.0 + np.max(np.abs(b), axis=0)
    assert np.max(np.abs(a - b) / scale) < 1e-4
    assert sa.modes.n_modes == sb.modes.n_modes


def test_coulomb_law_compiled_and_tabulated_law_reference():
    seq = [(1.0, 1.0)] * 200
    a = loop(FrogSlider(eps1=800.0, law=Coulomb(0.09)), True, seq, 0.05)
    b = loop(FrogSlider(eps1=800.0, law=Coulomb(0.09)), False, seq, 0.05)
    assert np.max(np.abs(a - b) / (1 + np.abs(b))) < 1e-10
    tab = FrogSlider(eps1=800.0, law=Tabulated([0.0, 10.0, 100.0], [0.09, 0.07, 0.06]))
    assert tab._stepper() is None  # other laws run on the reference path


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
    for use_kernel in (True, False):
        sa, sb = FrogSlider(eps1=800.0), FrogSlider(eps1=800.0)
        sa._col.use_kernel = sb._col.use_kernel = use_kernel
        rec = sa.advance_batch(dt, h_F, h_T, record, h_F_out)
        rows = []
        for i in range(n):
            sb.advance(dt[i], h_F[i], h_T[i])
            if record[i]:
                rows.append(sb.outputs(h_F=h_F_out[i]))
        for k in rec:
            assert np.array_equal(rec[k], [r[k] for r in rows]), (use_kernel, k)
        assert sa.get_state() == sb.get_state()


def test_simulate_uses_the_batch_and_matches_the_reference_path():
    sc = Scene.builtin("paper_eps800")
    fast = simulate(sc)
    ref_slider = sc.make_slider()
    ref_slider._col.use_kernel = False
    ref = simulate(sc, slider=ref_slider)
    for n in NAMES:
        assert np.max(np.abs(fast[n] - ref[n])) < 1e-10 * (1 + np.max(np.abs(ref[n]))), n
    assert np.array_equal(fast["stuck"], ref["stuck"])
    assert fast.stats == ref.stats


def test_flash_is_handed_back_and_refined_like_the_reference():
    """The friction flash of extremes 'flash_reclose_viscous' needs a mode refinement: the compiled
    loop hands the interval back, the reference path refines, the compiled loop goes on."""
    kw = dict(eps1=1e5, gamma=132.0, f_v=0.1)
    seq = [(1.0, -1.0 if k < 20 else 1.0) for k in range(40)]
    sa, sb = FrogSlider(**kw), FrogSlider(**kw)
    a = loop(sa, True, seq, 0.05)
    b = loop(sb, False, seq, 0.05)
    assert sa.modes.n_modes == sb.modes.n_modes > FrogSlider(**kw).modes.n_modes
    assert np.max(np.abs(a - b) / (1 + np.max(np.abs(b), axis=0))) < 1e-9
    assert a[29, NAMES.index("p")] == pytest.approx(49757, rel=1e-3)  # tau = 1.5


@pytest.mark.parametrize("use_kernel", [True, False])
def test_errors_keep_the_state_in_both_paths(use_kernel):
    """A runaway (p > p_max) and the event cap: SolverError, the state as before the call (a
    batch keeps the intervals it completed)."""
    s = FrogSlider()
    s._col.use_kernel = use_kernel
    s.advance(5.0, 1.0, 1.0)
    before = s.get_state()
    with pytest.raises(SolverError, match="p_max"):
        s.advance(5.0, 1e6, 1.0)
    assert s.get_state() == before
    # events of the scene near tau = 0, 2.3, 3.x, 6.x, 7.x, 10.x, 11.x: one per unit interval
    capped = FrogSlider(options={"max_events": 1})
    capped._col.use_kernel = use_kernel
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


def test_kernel_cache_falls_back_to_the_temp_folder(tmp_path):
    """A host without a writable home (XDG cache unusable) still caches the compiled stepper,
    in the temp folder, and runs the same numbers."""
    import json
    import os
    import subprocess
    import sys
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("")
    env = {**os.environ, "XDG_CACHE_HOME": str(blocker), "TMPDIR": str(tmp_path)}
    code = ("import json; from frogslider_core import FrogSlider; from frogslider_core.solver import kernel; "
            "s = FrogSlider(); s.advance(3.0); "
            "print(json.dumps([kernel.stepper() is not None, s.outputs()['p']]))")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    compiled, p = json.loads(r.stdout.splitlines()[-1])
    ref = FrogSlider()
    ref.advance(3.0)
    assert compiled and p == ref.outputs()["p"]
    assert list(tmp_path.glob("frogslider-*/frogslider/kernel-*/frogslider_stepper_kernel.py"))
