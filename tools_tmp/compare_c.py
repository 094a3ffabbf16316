"""Compare the C stepper (frogslider_core/solver) with the numba path and the numpy reference.

Run: /work/main/.venv/bin/python tools_tmp/compare_c.py   (from the worktree)
Builds the library into frogslider_core/solver/fsstep-linux64.so first.
"""
from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools_tmp"))

import numpy as np  # noqa: E402

import frogslider_core  # noqa: E402
from frogslider_core import Coulomb, FrogSlider, SolverError, Tabulated, UserLaw  # noqa: E402
from frogslider_core.solver import cstepper as cs  # noqa: E402

assert Path(frogslider_core.__file__).resolve().parent == ROOT / "frogslider_core", \
    frogslider_core.__file__
LIB = cs.build_library(cs.HERE / "fsstep-linux64.so")
from cdriver import CBail, CDriver  # noqa: E402

sys.path.insert(0, str(ROOT / "tests"))
from test_kernel import SCENARIOS  # noqa: E402

NAMES = ("z", "zdot", "p", "theta", "theta_center", "friction", "stuck")
FAIL = []


def check(ok, what):
    if not ok:
        FAIL.append(what)
        print("   FAIL:", what)


def py_loop(slider, seq, dt, use_kernel):
    """advance + outputs per interval (the test_kernel loop) and the counters after each."""
    slider._col.use_kernel = use_kernel
    rows, cnt = [], []
    for h_F, h_T in seq:
        slider.advance(dt, h_F, h_T)
        o = slider.outputs()
        rows.append([float(o[n]) for n in NAMES])
        s = slider._s
        cnt.append((s["n_steps"], s["n_events"], s["h_next"]))
    return np.array(rows), cnt


def c_loop(slider, seq, dt):
    """the C stepper, one call per interval (as advance + outputs)."""
    d = CDriver(slider)
    rows, cnt = [], []
    for h_F, h_T in seq:
        rows.append(d.run([dt], h_F, h_T)[0])
        s = slider._s
        cnt.append((s["n_steps"], s["n_events"], s["h_next"]))
    return np.array(rows), cnt, d


def c_batch(slider, seq, dt):
    d = CDriver(slider)
    seq = np.array(seq, dtype=float)
    return d.run(np.full(len(seq), dt), seq[:, 0], seq[:, 1]), d


def reldiff(a, b):
    scale = 1.0 + np.max(np.abs(b), axis=0)
    return float(np.max(np.abs(a - b) / scale)) if a.size else 0.0


def compare(label, make, seq, dt, ref_kernel=True, bitwise=True, tol_rel=1e-12):
    """C (per interval and batch) against the numba path (ref_kernel) or the numpy reference."""
    sr, sc, sb = make(), make(), make()
    err_r = err_c = None
    try:
        a, ca = py_loop(sr, seq, dt, ref_kernel)
    except SolverError as e:
        err_r = e
    try:
        b, cb, drv = c_loop(sc, seq, dt)
    except CBail as e:
        err_c = e
    if err_r is not None or err_c is not None:
        print(f"{label:40s} ref error: {type(err_r).__name__ if err_r else None}, "
              f"C bail: {cs.CODE_NAMES[err_c.code] if err_c else None}")
        check((err_r is None) == (err_c is None), f"{label}: both must fail")
        return None
    bb, _ = c_batch(sb, seq, dt)
    same_bits = bool(np.array_equal(a, b))
    d = reldiff(b, a)
    steps_ok = [x[:2] for x in ca] == [x[:2] for x in cb]
    hnext_ok = [x[2] for x in ca] == [x[2] for x in cb]
    hdiff = max(abs(x[2] - y[2]) / abs(x[2]) for x, y in zip(ca, cb))
    batch_same = bool(np.array_equal(b, bb)) and sb._s == sc._s if False else \
        bool(np.array_equal(b, bb)) and sb.get_state() == sc.get_state()
    nm_r, nm_c = sr.modes.n_modes, sc.modes.n_modes
    print(f"{label:40s} bitwise={same_bits!s:5s} maxrel={d:.2e} steps/events/interval="
          f"{'same' if steps_ok else 'DIFF'} h_next={'same' if hnext_ok else f'{hdiff:.1e}'} "
          f"n_steps={ca[-1][0]}/{cb[-1][0]} events={ca[-1][1]}/{cb[-1][1]} modes={nm_r}/{nm_c} "
          f"refine={drv.refinements} batch=per-interval:{batch_same}")
    check(d < tol_rel, f"{label}: maxrel {d:.3e} >= {tol_rel}")
    if bitwise:
        check(same_bits and hnext_ok, f"{label}: not bit-identical")
    check(steps_ok, f"{label}: step/event counts differ")
    check(nm_r == nm_c, f"{label}: mode counts differ")
    check(batch_same, f"{label}: batch != per-interval")
    return a, b


def main():
    print(f"library: {LIB}")
    print("\n== test_kernel SCENARIOS vs numba (default compiled path)")
    for name in sorted(SCENARIOS):
        kw, inputs, dt, n = SCENARIOS[name]
        seq = [inputs(k) for k in range(n)]
        for tol in (1e-4, 1e-8):
            compare(f"{name} tol={tol:g}", lambda: FrogSlider(**kw, options={"tol": tol}),
                    seq, dt)

    print("\n== Coulomb vs numba")
    compare("coulomb eps800", lambda: FrogSlider(eps1=800.0, law=Coulomb(0.09)),
            [(1.0, 1.0)] * 200, 0.05)

    print("\n== random cases (the strategies of test_kernel, 25 derandomized examples)")
    random_cases()

    print("\n== flash (eps1=1e5, gamma=132, f_v=0.1) vs the numpy reference (use_kernel=False)")
    seq = [(1.0, -1.0 if k < 20 else 1.0) for k in range(30)]  # to tau = 1.5
    r = compare("flash to tau 1.5", lambda: FrogSlider(eps1=1e5, gamma=132.0, f_v=0.1), seq,
                0.05, ref_kernel=False, bitwise=False, tol_rel=1e-9)
    if r is not None:
        print(f"   p(1.5): numpy {r[0][-1, 2]!r}, C {r[1][-1, 2]!r} "
              f"(rel {abs(r[1][-1, 2] / r[0][-1, 2] - 1):.2e})")
        check(abs(r[1][-1, 2] - 49757) < 50, "flash p(1.5) ~ 49757")
    compare("flash vs numba path (hands back+refines)",
            lambda: FrogSlider(eps1=1e5, gamma=132.0, f_v=0.1), seq, 0.05, bitwise=False,
            tol_rel=1e-9)

    print("\n== laws the numba path does not run, vs the numpy reference")
    tab = lambda: FrogSlider(eps1=800.0, law=Tabulated([0.0, 10.0, 100.0], [0.09, 0.07, 0.06]))
    compare("Tabulated eps800", tab, [(1.0, 1.0)] * 200, 0.05, ref_kernel=False, bitwise=False,
            tol_rel=1e-10)
    tab2 = lambda: FrogSlider(eps1=400.0, law=Tabulated([0.0, 0.5, 3.0, 20.0, 60.0],
                                                        [0.095, 0.08, 0.06, 0.05, 0.052]))
    compare("Tabulated 5 points, reversal", tab2,
            [(1.0 if k < 150 else -1.0, 1.0) for k in range(300)], 0.05, ref_kernel=False,
            bitwise=False, tol_rel=1e-10)
    user = lambda: FrogSlider(eps1=800.0, law=UserLaw(lambda u: 0.05 + 0.04 / (1.0 + u / 10.0)))
    compare("UserLaw 0.05+0.04/(1+u/10)", user, [(1.0, 1.0)] * 200, 0.05, ref_kernel=False,
            bitwise=False, tol_rel=1e-10)
    strib = lambda: FrogSlider(law=UserLaw(lambda u: 0.045384 + 0.046685 * math.exp(-u / 20.0)))
    compare("UserLaw = the paper's Stribeck", strib, [(1.0, 1.0)] * 100, 0.05, ref_kernel=False,
            bitwise=False, tol_rel=1e-10)

    print("\n== law evaluation: TABLE against Tabulated.smooth/.derivative, bit for bit")
    law_table_bits()

    print("\n== error bails")
    error_bails()

    print("\n== timing")
    timing()

    print("\nFAILURES:" if FAIL else "\nall checks passed")
    for f in FAIL:
        print("  ", f)
    return 1 if FAIL else 0


def random_cases():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    worst = [0.0, 0, 0, 0]

    @settings(max_examples=25, deadline=None, derandomize=True, database=None)
    @given(Bi=st.floats(0.05, 50.0), gamma=st.floats(0.0, 30.0), eps1=st.floats(1.0, 3e4),
           m0=st.floats(-0.5, 0.5), f_v=st.sampled_from([0.0, 0.02]),
           dt=st.sampled_from([0.003, 0.05, 0.4]),
           h_F=st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=4),
           h_T=st.lists(st.floats(-1.0, 2.0), min_size=1, max_size=4))
    def case(Bi, gamma, eps1, m0, f_v, dt, h_F, h_T):
        n = int(math.ceil(2.0 / dt))
        seq = [(h_F[min(len(h_F) - 1, 4 * k // n)], h_T[min(len(h_T) - 1, 4 * k // n)])
               for k in range(n)]
        kw = dict(Bi=Bi, gamma=gamma, eps1=eps1, m0=m0, f_v=f_v)
        opts = {"tol": 1e-6, "p_max": 1e4}
        nfail = len(FAIL)
        r = compare(f"random Bi={Bi:.3g} g={gamma:.3g} e={eps1:.3g}",
                    lambda: FrogSlider(**kw, options=opts), seq, dt)
        worst[1] += 1
        if r is not None:
            worst[0] = max(worst[0], reldiff(r[1], r[0]))
            worst[2] += bool(np.array_equal(r[0], r[1]))
        else:
            worst[3] += 1
        assert len(FAIL) == nfail or True

    case()
    print(f"   random: {worst[1]} cases, {worst[2]} bit-identical, {worst[3]} failing in both "
          f"paths, max rel diff {worst[0]:.2e}")


def law_table_bits():
    import ctypes
    lib = cs.load()
    for u, f in (([0.0, 10.0, 100.0], [0.09, 0.07, 0.06]),
                 ([0.0, 0.5, 3.0, 20.0, 60.0], [0.095, 0.08, 0.06, 0.05, 0.052]),
                 ([0.0, 1e-3], [0.1, 0.1])):
        law = Tabulated(u, f)
        ua, fa = np.array(u), np.array(f)
        cl, keep = cs.table_law(ua, fa)
        rng = np.random.default_rng(1)
        xs = np.concatenate([ua, -ua, ua * (1 + 1e-16), rng.uniform(-5, 1.5 * ua[-1], 2000),
                             [-0.0, 1e300, -1e300, ua[-1] * 2]])
        ok_f = ok_d = 0
        fv, dv = ctypes.c_double(), ctypes.c_double()
        for x in xs:
            lib.fs_law_value(ctypes.byref(cl), float(x), ctypes.byref(fv), ctypes.byref(dv))
            ok_f += float(law.smooth(x)) == fv.value
            ok_d += float(law.derivative(x)) == dv.value
        print(f"   table {u}: f equal {ok_f}/{len(xs)}, df equal {ok_d}/{len(xs)}")
        check(ok_f == len(xs) and ok_d == len(xs), f"table law bits {u}")


def error_bails():
    # a runaway: p > p_max; the state as before the call
    s = FrogSlider()
    d = CDriver(s)
    d.run([5.0], 1.0, 1.0)
    before = s.get_state()
    try:
        d.run([5.0], 1e6, 1.0)
        check(False, "p_max: no bail")
    except CBail as e:
        print(f"   runaway h_F=1e6: {cs.CODE_NAMES[e.code]} (t={e.rep.t:.6g}, p={e.rep.p:.6g}); "
              f"state kept: {s.get_state() == before}")
        check(e.code == cs.PMAX and s.get_state() == before, "p_max bail")
    # a runaway in p with p_max small
    s = FrogSlider(options={"p_max": 0.5})
    d = CDriver(s)
    try:
        d.run([0.05] * 100, 1.0, 1.0)
        check(False, "p_max small: no bail")
    except CBail as e:
        ref = FrogSlider(options={"p_max": 0.5})  # the numba path (bit-identical state)
        try:
            for _ in range(100):
                ref.advance(0.05, 1.0, 1.0)
        except SolverError as err:
            msg = str(err)[:60]
        print(f"   p_max=0.5: {cs.CODE_NAMES[e.code]} at interval {e.rep.interval}, "
              f"t={s.time!r} (p={e.rep.p:.6g} at t={e.rep.t:.6g}); numba path raises at "
              f"t={ref.time!r}: {msg}...")
        check(e.code == cs.PMAX and s.time == ref.time and s.get_state() == ref.get_state(),
              "p_max small: same interval and state as the numba path")
    # the event cap
    capped = FrogSlider(options={"max_events": 1})
    d = CDriver(capped)
    for _ in range(4):
        d.run([1.0], 1.0, 1.0)
    try:
        d.run([3.0, 3.0, 2.0, 1.0], 1.0, 1.0)
        check(False, "max_events: no bail")
    except CBail as e:
        print(f"   max_events=1: {cs.CODE_NAMES[e.code]} at interval {e.rep.interval}, "
              f"t = {capped.time}, n_events = {capped.get_state()['n_events']}")
        check(e.code == cs.EVENTS and e.rep.interval == 2 and capped.time == 10.0
              and capped.get_state()["n_events"] == 5, "max_events bail")
    # the step cap
    s = FrogSlider(options={"max_steps": 5})
    d = CDriver(s)
    try:
        d.run([0.05] * 40, 1.0, 1.0)
        check(False, "max_steps: no bail")
    except CBail as e:
        print(f"   max_steps=5: {cs.CODE_NAMES[e.code]} at interval {e.rep.interval}, "
              f"t = {s.time}")
        check(e.code == cs.STEPS, "max_steps bail")
    # a user law failing
    s = FrogSlider(law=UserLaw(lambda u: 0.09 if u < 1.0 else -1.0))
    d = CDriver(s)
    try:
        d.run([0.05] * 40, 1.0, 1.0)
        check(False, "LAW: no bail")
    except CBail as e:
        print(f"   law negative for u >= 1: {cs.CODE_NAMES[e.code]} at interval "
              f"{e.rep.interval}, t = {s.time}, u = {e.rep.u:.4g}")
        check(e.code == cs.LAW, "LAW bail")
    s = FrogSlider(law=UserLaw(lambda u: 0.09 if u < 1.0 else 1 / 0))
    d = CDriver(s)
    try:
        d.run([0.05] * 40, 1.0, 1.0)
    except CBail as e:
        print(f"   law raising for u >= 1: {cs.CODE_NAMES[e.code]} at interval {e.rep.interval}")
        check(e.code == cs.LAW, "LAW bail (exception)")


def timing():
    n = 400
    dt = np.full(n, 0.05)
    tc, tn = [], []
    ref = FrogSlider()
    ref.advance_batch(dt, 1.0, 1.0)  # warm-up numba
    c0 = FrogSlider()
    CDriver(c0).run(dt, 1.0, 1.0)
    for _ in range(5):
        s = FrogSlider()
        t0 = time.perf_counter()
        out = s.advance_batch(dt, 1.0, 1.0)
        tn.append(time.perf_counter() - t0)
        s2 = FrogSlider()
        d = CDriver(s2)
        t0 = time.perf_counter()
        rows = d.run(dt, 1.0, 1.0)
        tc.append(time.perf_counter() - t0)
    same = all(np.array_equal(rows[:, i], out[k].astype(float)) for i, k in enumerate(NAMES))
    print(f"   paper scene 400 x 0.05, all outputs, one call: numba {statistics.median(tn)*1e3:.2f}"
          f" ms, C {statistics.median(tc)*1e3:.2f} ms (median of 5; rows identical: {same}; "
          f"{s2._s['n_steps']} steps, M = {s2.modes.n_modes})")
    check(same, "timing run: rows identical")
    py = sys.executable
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmds = {
        "python -c pass": "pass",
        "import numpy": "import numpy",
        "import cstepper by path (no package __init__) + load()":
            "import importlib.util as u; s = u.spec_from_file_location('cstepper', "
            f"{str(cs.HERE / 'cstepper.py')!r}); m = u.module_from_spec(s); "
            "s.loader.exec_module(m); m.load()",
        "import frogslider_core.solver.cstepper + load()":
            "import frogslider_core.solver.cstepper as c; c.load()",
        "numba path: FrogSlider().advance(0.05) (kernel cache warm)":
            "from frogslider_core import FrogSlider; FrogSlider().advance(0.05)",
    }
    for label, code in cmds.items():
        ts = []
        for _ in range(7):
            t0 = time.perf_counter()
            subprocess.run([py, "-c", code], env=env, check=True)
            ts.append(time.perf_counter() - t0)
        print(f"   fresh process, {label}: {statistics.median(ts)*1e3:.0f} ms (median of 7)")


if __name__ == "__main__":
    sys.exit(main())
