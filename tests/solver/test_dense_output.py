"""Dense output (SolverOptions.dense_output, csrc fs_run_dense): a run of intervals with equal
inputs is one held-input run whose steps the output grid does not cut; the outputs between come
from a step of the method (or the closed form) from the start of the step that passes them.

References: the core at tol 1e-11 without dense output (its own cross-check against the method
of lines is bench.md's, 5.8e-12) and, in test_accuracy.py, the method of lines itself."""
import math

import numpy as np
import pytest

from frogslider_core.model.parameters import OUTPUTS, Parameters
from frogslider_core.model.si import PlateSI
from frogslider_core.solver.options import SolverOptions
from frogslider_core.solver.stepper import FrogSlider, SolverError

GRID = [0.05] * 400  # tau 0..20, the paper scene's output grid
SIGNALS = ("zdot", "p", "theta", "theta_center", "z")


def run(tol, dense, params=None, h_F=1.0, h_T=1.0, dts=GRID, record=None, **opts):
    s = FrogSlider(params or Parameters(eps1=800.0),
                   options=SolverOptions(tol=tol, dense_output=dense, **opts))
    return s, s.advance_batch(dts, h_F, h_T, record)


@pytest.fixture(scope="module")
def reference():
    return run(1e-11, False)[1]


def rel_err(out, ref, start=20):
    """max over tau >= 1 (grid points 20..) of |x - x_ref| / max |x_ref|, worst signal"""
    return max(np.max(np.abs(out[k][start:] - ref[k][start:])) / np.max(np.abs(ref[k][start:]))
               for k in SIGNALS)


def test_the_error_follows_the_tolerance(reference):
    """err <= tol at every tolerance, and proportional to it (least-squares slope >= 0.9)"""
    tols = [1e-4, 1e-5, 1e-6, 1e-8, 1e-10]
    errs = [rel_err(run(t, True)[1], reference) for t in tols]
    for t, e in zip(tols, errs):
        assert e <= t, (t, e)
    k = np.polyfit(np.log10(tols), np.log10(errs), 1)[0]
    assert k >= 0.9, (k, errs)


def test_the_grid_does_not_cut_the_steps():
    """at tol 1e-4 the cut run takes a step per output interval at least; the dense one the
    steps tol allows (a few dozen)"""
    cut, dense = run(1e-4, False)[0].stats(), run(1e-4, True)[0].stats()
    assert cut["n_steps"] >= 400
    assert dense["n_steps"] <= cut["n_steps"] / 4
    assert dense["n_events"] == cut["n_events"]


def test_the_outputs_do_not_change_the_run():
    """recording every interval or only the last: the same state at the end, bit for bit"""
    s_all, out_all = run(1e-6, True)
    s_end, out_end = run(1e-6, True, record=[False] * 399 + [True])
    assert s_all.get_state() == s_end.get_state()
    for k in OUTPUTS:
        assert out_all[k][-1] == out_end[k][0], k


def test_lone_intervals_take_the_steps_of_advance():
    """inputs that change every interval leave nothing to merge: the same steps and outputs as
    the cut run (and so as a loop of advance calls), bit for bit"""
    h_F = 1.0 + 0.01 * (np.arange(200) % 2)
    a_s, a_out = run(1e-6, False, h_F=h_F, dts=GRID[:200])
    b_s, b_out = run(1e-6, True, h_F=h_F, dts=GRID[:200])
    assert a_s.get_state() == b_s.get_state()
    for k in OUTPUTS:
        assert np.array_equal(a_out[k], b_out[k]), k


def test_runs_of_equal_inputs_between_jumps():
    """h_T and h_F held in runs of 100 intervals, jumping between: each run merged, the
    jumps kept; err <= tol against the tight cut run"""
    h_T = np.repeat([1.0, 1.3, 0.8, 1.1], 100)
    h_F = np.repeat([1.0, 1.0, 1.05, 0.95], 100)
    ref = run(1e-11, False, h_F=h_F, h_T=h_T)[1]
    for tol in (1e-5, 1e-8):
        s, out = run(tol, True, h_F=h_F, h_T=h_T)
        assert rel_err(out, ref) <= tol, tol
        assert s.stats()["n_steps"] < run(tol, False, h_F=h_F, h_T=h_T)[0].stats()["n_steps"]


def test_a_light_plate_with_mode_refinements():
    """the SI default plate (eps1 ~ 1.2e10, flashes of ~1e-5 in tau, modes refined on the way):
    dense and cut runs agree to the tolerance, the dense one in fewer steps"""
    plate = PlateSI()
    args = dict(params=plate.parameters(), h_F=plate.h_F(9.31e4), h_T=plate.h_T(plate.T_ref + 5.0),
                dts=GRID[:200])
    ref = run(1e-10, False, **args)[1]
    s, out = run(1e-6, True, **args)
    cut = run(1e-6, False, **args)[0]
    for k in ("zdot", "p", "theta"):
        scale = np.max(np.abs(ref[k]))
        assert np.max(np.abs(out[k] - ref[k])) <= 1e-6 * scale, k
    assert s.stats()["n_events"] == cut.stats()["n_events"]
    assert s.stats()["n_steps"] < cut.stats()["n_steps"]


def test_a_failed_run_keeps_the_state_of_its_start():
    """a thermal runaway inside a merged run (p passes p_max at tau ~ 0.107): SolverError naming
    the interval, the state that at the start of the run of equal inputs, nothing lost"""
    s = FrogSlider(gamma=5.0, m0=10.0, options=SolverOptions(dense_output=True, p_max=100.0))
    before = s.get_state()
    with pytest.raises(SolverError, match=r"interval 2 .*thermal runaway"):
        s.advance_batch(GRID, 1.0, 1.0)
    assert s.get_state() == before
    out = s.advance_batch([0.05, 0.05], 1.0, 1.0)  # and it steps on from there
    assert math.isclose(s.time, 0.1) and np.all(np.isfinite(out["p"]))


@pytest.mark.parametrize("dense", [False, True])
def test_the_work_caps_count_per_interval(dense):
    """max_steps caps each interval's share of a merged run, as it caps each advance: the paper
    scene at tol 1e-4 passes with max_steps = 6 (the dense run's 59 steps are ~10x that), and
    with 2 (below its first slip's step-size search) both fail cleanly, the state kept"""
    s, _ = run(1e-4, dense, max_steps=6)
    assert s.stats()["n_steps"] >= 8 * 6
    s = FrogSlider(Parameters(eps1=800.0),
                   options=SolverOptions(tol=1e-4, dense_output=dense, max_steps=2))
    before = s.get_state()
    with pytest.raises(SolverError, match="max_steps"):
        s.advance_batch(GRID, 1.0, 1.0)
    assert s.get_state() == before


def test_the_option_is_checked():
    with pytest.raises(ValueError, match="dense_output"):
        SolverOptions(dense_output=1)


def test_a_scene_asks_for_it():
    """``dense_output = true`` in a scene: simulate runs it dense (the scene's error then follows
    its tol); a wrong value is named"""
    from frogslider_core.scene import Scene, simulate
    d = dict(name="dense", tol=1e-4, dense_output=True, parameters={"eps1": 800.0})
    r = simulate(Scene.from_dict(d))
    cut = simulate(Scene.from_dict({**d, "dense_output": False}))
    assert r.stats["n_steps"] < cut.stats["n_steps"] / 4
    with pytest.raises(ValueError, match="dense_output"):
        Scene.from_dict({**d, "dense_output": "yes"})
