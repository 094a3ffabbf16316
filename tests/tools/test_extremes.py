"""The extreme cases (frogslider_core.tools.extremes) through the core and through the FMU.

Every case runs under a wall-clock guard (SIGALRM) and the core's own work caps, so a hang is a
failure, not a stuck CI job. Cases that fail today are marked xfail(strict=True) with the minimal
reproduction in the reason: fix the core, and the xpass tells you to drop the mark.

The FMU is driven in a child process (this file run as a script): an FMU call that ends in
fmi2Fatal leaves pythonfmu's interpreter state corrupted and the host process aborts
("corrupted double-linked list") on fmi2Terminate or at exit, which would take pytest down.
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

from frogslider_core import FrogSlider, SolverError
from frogslider_core.tools import extremes as X
from frogslider_core.analysis.stationary import stationary_roots

# ------------------------------------------------------------------ known failures
# Found by this suite and fixed in the core (kept as regression cases): gamma_1e6,
# coulomb_m0_10, flash_reclose (CollocationFailure escaping advance(); an fmi2Fatal in the FMU,
# after which the host aborts), open_contact_viscous (p > 0 and heat from nothing with h_T = -1: the
# quasi-static tail closure p = num/(1 - tail_p gamma F(u) u) changed sign).
# flash_reclose_viscous (a contact reclosing at zdot ~ 1.8e4 with viscous friction) collapsed the
# step size at the default 192 modes; the core now refines the modes (192 -> 768) and follows the
# flash: p(1.5) = 49757, as reference_mol (finite volumes, 800 graded cells) gives.
XFAIL: dict = {}

# Light plates (SPEC §10: a real plate has eps1 ~ 1e10): every slip is a flash of duration
# ~ eps1^(-1/2) (zdot ~ 7e4, theta(1) ~ 90 at eps1 = 1e10). With the tail states (issue 18) the
# flashes' truncated modes are followed and eps1 = 1e8, 1e9, 1e11, 1e12 and the SI default plate
# now converge within the bounds (si_default_plate: 4.9e-5 at tol 1e-5, 2.6e-7 at 1e-7); eps1 =
# 1e10 still has 2.6e-3 at tol 1e-5 (9.4e-7 at 1e-7): a communication point inside a flash sees
# the burst's timing error as an O(1e-3) error of zdot and theta(1).
# random_inputs_hT_neg (h_T jumps at every step of 0.01) did not converge (1.64e-8 at tol 1e-5,
# 1.73e-8 at tol 1e-7): after a jump of h_T, p and theta move like a power of (tau - tau_jump)
# below the method's order, and the Richardson estimate of step doubling underestimated the
# first step's error. That step now takes the raw difference (csrc/fs_slip.c, step_error):
# 1.7e-7 at tol 1e-5, 1.3e-9 at 1e-7, 6.3e-10 at 1e-8 (random_inputs_hT_neg_tight).
_LIGHT = ("eps1_1e8", "eps1_1e9", "eps1_1e10", "eps1_1e11", "eps1_1e12", "si_default_plate")
XFAIL_CONVERGENCE: dict = {
    "eps1_1e10": "light plate: slip flashes of duration ~eps1^-1/2; a communication point inside "
                 "one sees the flash's timing error as an O(1e-3) error of zdot, theta at tol "
                 "1e-5 (see docs/si_coupling.md)",
}


def param(name: str, xfail: dict | None = None):
    xfail = XFAIL if xfail is None else {**XFAIL, **xfail}
    if name in xfail:
        return pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=xfail[name]))
    return name


@pytest.fixture(autouse=True)
def wall_clock_guard(request):
    """Fail (do not hang) a test after 120 s; extremes._Deadline nests inside this."""
    if not hasattr(signal, "setitimer"):
        yield
        return

    def handler(signum, frame):
        raise TimeoutError(f"{request.node.name}: no result within 120 s (hang?)")

    old = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, 120.0)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)


ALL = [c.name for c in X.CASES]
OK_CASES = [c.name for c in X.CASES if c.expect == "ok"]
SHORT_OK = [n for n in OK_CASES if not n.startswith("long")]
CONSTANT = [n for n in SHORT_OK if X.constant_inputs(X.CASES_BY_NAME[n])]
FMU_CASES = [c.name for c in X.CASES if c.fmu]


def quick(name: str) -> X.Case:
    return X.CASES_BY_NAME[name].shortened(True)


# ------------------------------------------------------------------ the core
@pytest.mark.parametrize("name", [param(n) for n in ALL if n != "long_steady"])
def test_case_through_the_core(name):
    """Bounded time, finite outputs, p >= 0, zdot >= 0 and z non-decreasing under forward drive,
    the heat identity on probe windows, sub-stepping = one step; the documented SolverError
    (state unchanged) where the case expects one."""
    case = quick(name)
    r = X.run_case(case, with_reference=False)
    err = r["error"] or ""
    assert "CaseTimeout" not in err, f"hang: {err}"
    assert not err or err.startswith("SolverError"), f"undocumented exception: {err}"
    if case.expect == "ok":
        assert not err, err
        assert r["t_reached"] == pytest.approx(case.t_end)
    elif case.expect == "solver_error":
        assert err.startswith("SolverError"), "expected the documented SolverError"
    assert r["finite"]
    assert r["p_min"] >= 0.0
    if r["forward"]:
        assert r["zdot_min"] >= 0.0
        assert r["z_backstep"] >= -1e-12
    if r["open_contact_violation"] is not None:  # h_T <= 0 throughout: the contact stays open
        assert r["open_contact_violation"] <= 1e-6
    if r["identity_residual"] is not None:
        assert r["identity_residual"] < X.IDENTITY_LIMIT
    if r["substep_mismatch"] is not None:
        assert r["substep_mismatch"] < X.SUBSTEP_LIMIT
    assert r["run_time"] < case.budget
    assert r["status"] == "ok" or r["status"].startswith("expected"), r["status"]


@pytest.mark.parametrize("name", [param(n, XFAIL_CONVERGENCE) for n in SHORT_OK])
def test_converges_as_the_tolerance_tightens(name):
    """Against a tol = 1e-9 run: the error at tol 1e-7 is below the one at 1e-5, or both are
    tiny (<= 1e-8); and neither is far off its tolerance."""
    case = quick(name)
    ref = X.reference(case, 1e-9)
    assert ref.error is None, ref.error
    errs = {}
    for tol in (1e-5, 1e-7):
        tr = X.simulate_case(case, tol, budget=case.budget)
        assert tr.error is None, tr.error
        errs[tol] = X.compare(tr, ref)
    assert errs[1e-7] < errs[1e-5] or max(errs.values()) <= 1e-8, errs
    assert errs[1e-5] < 1e-3 and errs[1e-7] < 1e-5, errs


@pytest.mark.parametrize("name", [c.name for c in X.CASES if c.max_error is not None])
def test_error_within_the_tolerance_after_input_jumps(name):
    """Input jumps at tight tolerance, outputs read just after them: the error against the tight
    run (max over z, zdot, p, theta, theta_center and all communication points) stays below the
    case's bound, its tolerance."""
    case = quick(name)
    r = X.run_case(case, probes=0)
    assert r["error"] is None and r["ref_error"] is None, (r["error"], r["ref_error"])
    assert r["max_rel_error"] <= case.max_error, r["max_rel_error"]
    assert r["status"] == "ok", r["status"]


@pytest.mark.parametrize("name", [param(n) for n in CONSTANT])
def test_comm_step_10_equals_steps_of_0_05(name):
    """Held constant inputs: the state at tau = 20 after two steps of 10 equals 400 of 0.05."""
    d = X.comm_step_difference(X.CASES_BY_NAME[name], t_end=20.0, coarse=10.0, fine=0.05)
    assert d["coarse_error"] is None and d["fine_error"] is None, d
    assert d["difference"] <= 1e-5, d


def test_runaway_is_the_documented_error_and_leaves_the_state():
    s = FrogSlider()
    s.advance(0.5, 1.0, 1.0)
    before = s.get_state()
    with pytest.raises(SolverError, match="thermal runaway"):
        s.advance(0.05, 1e6, 1.0)
    assert s.get_state() == before
    s.advance(0.05, 1.0, 1.0)
    assert all(math.isfinite(float(v)) for v in s.outputs().values())


@pytest.mark.parametrize("name", [param(n) for n in ("gamma_100", "gamma_1e4", "gamma_1e6")])
def test_strong_heating_self_limits(name):
    """nu = gamma F(v) v/Bi >= 1 is reached in the first slip (p grows exponentially), but the
    plate sticks once F_static p > m0 h_F: p stays bounded, the plate then creeps (SPEC §5: at a
    root of (16) nu < 1 always)."""
    case = X.CASES_BY_NAME[name]
    gamma = case.params["gamma"]
    tr = X.simulate_case(case, 1e-6, budget=60)
    assert tr.error is None, tr.error
    p = tr.values["p"]
    assert np.all(np.isfinite(p)) and p.max() < 10.0
    assert np.any(tr.values["stuck"] == 1.0)
    assert X._nu_max(tr) is not None
    # the slow creep at the end sits on the stationary root
    root = stationary_roots(0.14, 5.0, gamma)[0]
    assert tr.values["zdot"][-1] == pytest.approx(root["v_st"], rel=1e-3)


def test_long_run_no_drift_flat_memory():
    """tau = 1e4 with comm step 1 (eps1 = 400): ends on the stationary root (15)-(16) to 1e-9, the
    heat identity holds at the end, resident memory does not grow."""
    case = X.CASES_BY_NAME["long_steady"]
    r = X.run_case(case, with_reference=False)
    assert r["error"] is None and r["t_reached"] == pytest.approx(1e4)
    root = stationary_roots(0.14, 5.0, 1.87)[0]
    assert r["final"]["p"] == pytest.approx(root["p_st"], rel=1e-9)
    assert r["final"]["zdot"] == pytest.approx(root["v_st"], rel=1e-9)
    assert r["final"]["theta"] == pytest.approx(root["p_st"], rel=1e-9)  # uniform theta
    assert r["identity_residual"] < 1e-9
    assert r["memory_growth_kb"] < 4096, r["memory_growth_kb"]
    assert r["run_time"] < case.budget


def test_long_run_python_heap_is_flat():
    """tracemalloc over 1000 steps after a warm-up: the Python heap does not grow."""
    s = FrogSlider(eps1=800.0)
    for _ in range(50):
        s.advance(1.0, 1.0, 1.0)
    tracemalloc.start()
    try:
        for _ in range(20):
            s.advance(1.0, 1.0, 1.0)
        base = tracemalloc.get_traced_memory()[0]
        for _ in range(200):
            s.advance(1.0, 1.0, 1.0)
        grown = tracemalloc.get_traced_memory()[0] - base
    finally:
        tracemalloc.stop()
    assert grown < 64 * 1024, f"{grown} bytes"


def test_light_plates_sit_on_the_paper_cycle_counts():
    """eps1 = 1e8 .. 1e12 (SPEC §10's real plates): every run finishes with a few dozen events,
    and the work grows slowly with eps1 (internal steps within 8x the paper scene's)."""
    paper = X.simulate_case(quick("eps1_1e3"), 1e-6, budget=60)
    for name in _LIGHT:
        tr = X.simulate_case(quick(name), 1e-6, budget=60)
        assert tr.error is None, (name, tr.error)
        assert 40 <= tr.n_events <= 60, (name, tr.n_events)
        assert tr.n_steps <= 8 * paper.n_steps, (name, tr.n_steps, paper.n_steps)
        assert np.any(tr.values["stuck"] == 1.0)


def test_event_storm_resolves_one_event_per_step():
    """h_F alternating 0.1 % above/below the static limit at every step of 1e-3: one event per
    step (break-away, then stop and stick), about two internal steps each: no chattering."""
    case = quick("storm_threshold")
    tr = X.simulate_case(case, 1e-6, budget=60)
    assert tr.error is None
    storm_steps = round((case.t_end - 5.0) / case.dt)
    assert 0.9 * storm_steps <= tr.n_events <= storm_steps + 2
    assert tr.n_steps <= 5 * storm_steps + round(5.0 / case.dt) + 10
    stuck = tr.values["stuck"][-storm_steps:]
    assert 0.3 < np.mean(stuck) < 0.7  # stuck after every other step


# ------------------------------------------------------------------ the FMU (child process)
def _run_driver(fmu_path, name, mode="slave", timeout=120):
    proc = subprocess.run([sys.executable, __file__, str(fmu_path), name, mode],
                          capture_output=True, text=True, timeout=timeout)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    assert lines, f"driver died (rc {proc.returncode}): {proc.stderr[-2000:]}"
    out = json.loads(lines[-1])
    out["returncode"] = proc.returncode
    return out


@pytest.mark.parametrize("name", [param(n) for n in FMU_CASES])
def test_case_through_the_fmu(fmu_path, name):
    """A master's view: fmi2OK to the end and the core's numbers (ok cases), or fmi2Error with
    finite outputs and the state left as it was (SolverError cases); never NaN, never fmi2Fatal."""
    case = quick(name)
    out = _run_driver(fmu_path, name)
    assert out["status"] in (0, 3), f"fmi2 status {out['status']} at step {out['error_step']}"
    assert all(math.isfinite(x) for row in out["values"] for x in row)
    if case.expect == "ok":
        assert out["status"] == 0, f"fmi2Error at step {out['error_step']}"
        core = X.simulate_case(case, case.tol, budget=case.budget)
        assert core.error is None
        fmu_vals = np.array(out["values"])
        for j, k in enumerate(out["names"]):
            want = core.values[k]
            scale = max(1.0, float(np.max(np.abs(want))))
            assert np.max(np.abs(fmu_vals[:, j] - want)) <= 1e-12 * scale, k
        if all(h >= 0 for h in core.h_F):
            assert fmu_vals[:, out["names"].index("zdot")].min() >= 0.0
        if all(h <= 0 for h in core.h_T):  # the contact stays open
            assert fmu_vals[:, out["names"].index("p")].max() == 0.0
    else:
        assert out["status"] == 3, "expected fmi2Error"
        assert out["unchanged_after_error"] and out["continued"]


def test_random_inputs_via_simulate_fmu(fmu_path):
    """fmpy.simulate_fmu with an input table that jumps at every communication point (repeated
    time stamps: the value after the event is applied) reproduces the core."""
    name = "random_inputs"
    case = quick(name)
    out = _run_driver(fmu_path, name, mode="simulate")
    assert out["status"] == 0
    core = X.simulate_case(case, case.tol, budget=case.budget)
    vals = np.array(out["values"])
    assert vals.shape[0] == core.time.size
    for j, k in enumerate(out["names"]):
        want = core.values[k]
        scale = max(1.0, float(np.max(np.abs(want))))
        # fmpy's step sizes are (n+1)dt - n dt, not dt: equal to rounding, not bit for bit
        assert np.max(np.abs(vals[:, j] - want)) <= 1e-8 * scale, k


# ------------------------------------------------------------------ child-process driver
def _driver(fmu: str, name: str, mode: str) -> dict:
    from fmpy import extract, read_model_description, simulate_fmu
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave

    case = quick(name)
    names = list(X.SIGNALS)
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    n = case.n_steps
    hF = [X.input_value(case.h_F, k, k * case.dt) for k in range(n)]
    hT = [X.input_value(case.h_T, k, k * case.dt) for k in range(n)]
    if mode == "simulate":
        t = np.repeat(case.dt * np.arange(n + 1), 2)[1:-1]
        sig = np.zeros(t.size, dtype=[("time", float), ("h_F", float), ("h_T", float)])
        sig["time"], sig["h_F"], sig["h_T"] = t, np.repeat(hF, 2), np.repeat(hT, 2)
        r = simulate_fmu(fmu, stop_time=case.t_end, output_interval=case.dt, input=sig,
                         start_values=dict(case.params), relative_tolerance=case.tol,
                         output=names)
        return {"status": 0, "names": names, "error_step": None,
                "values": [[float(r[k][i]) for k in names] for i in range(r.size)]}
    unzip = extract(fmu)
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="FrogSlider",
                  instanceName=name)
    s.instantiate()
    s.setupExperiment(tolerance=case.tol, startTime=0.0)
    s.enterInitializationMode()
    if case.params:
        s.setReal([vr[k] for k in case.params], [float(v) for v in case.params.values()])
    s.exitInitializationMode()
    get = lambda: [float(x) for x in s.getReal([vr[k] for k in names])]
    values = [get()]
    out = {"status": 0, "names": names, "error_step": None, "values": values}
    t = 0.0
    for k in range(n):
        s.setReal([vr["h_F"], vr["h_T"]], [hF[k], hT[k]])
        before = get()
        try:
            s.doStep(t, case.dt)
        except FMICallException as e:
            out["status"], out["error_step"] = int(e.status), k
            if e.status == 3:  # fmi2Error: the state must be unchanged and the instance usable
                after = get()
                out["values"].append(after)
                out["unchanged_after_error"] = after == before
                s.setReal([vr["h_F"], vr["h_T"]], [1.0, 1.0])
                try:
                    s.doStep(t, case.dt)
                    out["continued"] = all(math.isfinite(x) for x in get())
                except FMICallException:
                    out["continued"] = False
                s.terminate()
                s.freeInstance()
            return out  # after fmi2Fatal no call is allowed: leave without terminate/free
        t += case.dt
        values.append(get())
    s.terminate()
    s.freeInstance()
    return out


if __name__ == "__main__":
    result = _driver(*sys.argv[1:4])
    print(json.dumps(result), flush=True)
    os._exit(0)  # skip atexit: after an fmi2Fatal pythonfmu's teardown aborts the process
