"""fs_fast_step, the held-input step an FMU's native doStep runs (csrc/fs_run.c): the same
state as FrogSlider.advance bit for bit, all or nothing, and its output check."""
import ctypes
import math

import numpy as np
import pytest

from frogslider_core import FrogSlider, OUTPUTS
from frogslider_core.solver import cstepper

LIB = cstepper.load()


def handle(core, h_F=1.0, h_T=1.0, unit=1.0):
    f = cstepper.FsFast(h_F=h_F, h_T=h_T, dt_unit=unit)
    assert core.fill_fast(f)
    f.ready = 1
    return f


def step(f, h):
    return LIB.fs_fast_step(ctypes.addressof(f), h)


@pytest.mark.parametrize("eps1", [800.0, 1e10])
def test_the_fast_step_is_advance(eps1):
    a, b = FrogSlider(eps1=eps1), FrogSlider(eps1=eps1)
    f = handle(b, unit=0.5)
    for k in range(300):
        h_F = 1.0 + 0.2 * math.sin(0.1 * k)
        a.advance(0.02, h_F, 1.0)
        f.h_F = h_F
        assert step(f, 0.01) == 0  # 0.01 / unit 0.5 = 0.02 in tau
    assert a._buf.tobytes() == b._buf.tobytes() and f.steps == 300
    assert a.outputs() == b.outputs()


def test_a_failed_fast_step_leaves_the_state():
    core = FrogSlider()
    f = handle(core)
    assert step(f, 5.0) == 0
    before = core._buf.tobytes()
    f.h_F = 1e6  # a runaway past p_max
    assert step(f, 5.0) == cstepper.PMAX
    assert core._buf.tobytes() == before and f.steps == 1
    for bad in (math.nan, -1.0, math.inf):
        assert step(f, bad) == -1
    f.ready = 0
    f.h_F = 1.0
    assert step(f, 0.05) == -1 and core._buf.tobytes() == before


def test_the_fast_step_refuses_outputs_that_overflow_their_map():
    """check = 1: outputs mapped by offset + scale * y must be finite (FrogSliderSI's outputs of
    a finite tau state); the verdict is Python's for the same numbers."""
    core = FrogSlider()
    ref = FrogSlider()
    f = handle(core)
    f.check = 1
    for k in range(7):
        f.scale[k], f.offset[k] = 1.0, 0.0
    assert step(f, 1.0) == 0
    ref.advance(1.0, 1.0, 1.0)
    p = ref.outputs()["p"]
    before = core._buf.tobytes()
    ip = OUTPUTS.index("p")
    for scale, offset in [(1e308, 0.0), (-1e308, 0.0), (1.0, math.inf), (1e300, 1e300)]:
        f.scale[ip], f.offset[ip] = scale, offset
        ref_state = ref._buf.tobytes()
        ref.advance(1.0, 1.0, 1.0)
        y = ref.outputs()["p"]
        ref._adopt(np.frombuffer(ref_state).copy())
        finite = math.isfinite(offset + scale * y)
        assert step(f, 1.0) == (0 if finite else -1), (scale, offset, y)
        if not finite:
            assert core._buf.tobytes() == before
        else:
            core._adopt(np.frombuffer(before).copy())
            core.fill_fast(f)
    assert p > 1.0  # the scene's p after tau = 1: 1e308 p overflows


def test_the_fast_outputs_are_the_cores():
    """fs_fast_get: the outputs of the handle's state for value references through its tables,
    mapped (scale * y, offset + scale * y), once per step; anything else declined."""
    core = FrogSlider()
    f = handle(core, h_F=1.3)
    real_of = (ctypes.c_int8 * 4)(3, -1, 0, 6)   # vr 0: theta, 1: none, 2: z, 3: stuck
    bool_of = (ctypes.c_int8 * 4)(-1, -1, -1, 6)
    f.n_vr, f.real_of, f.bool_of = 4, ctypes.addressof(real_of), ctypes.addressof(bool_of)
    for k in range(7):
        f.scale[k], f.offset[k] = 1.0, 0.0
    f.scale[3], f.offset[3] = 2.0, 300.0
    f.out_steps = -1
    vr = (ctypes.c_uint * 2)(0, 2)
    out = (ctypes.c_double * 2)()
    flag = (ctypes.c_int * 1)()
    for _ in range(3):
        assert step(f, 0.7) == 0
        assert LIB.fs_fast_get(ctypes.addressof(f), vr, 2, out, None) == 0
        o = core.outputs(h_F=1.3)
        assert list(out) == [300.0 + 2.0 * o["theta"], o["z"]]
        one = (ctypes.c_uint * 1)(3)
        assert LIB.fs_fast_get(ctypes.addressof(f), one, 1, None, flag) == 0
        assert flag[0] == int(o["stuck"])
    bad = (ctypes.c_uint * 1)(1)
    assert LIB.fs_fast_get(ctypes.addressof(f), bad, 1, out, None) == -1   # not an output
    far = (ctypes.c_uint * 1)(9)
    assert LIB.fs_fast_get(ctypes.addressof(f), far, 1, out, None) == -1   # beyond the table
    assert LIB.fs_fast_get(ctypes.addressof(f), vr, 1, None, flag) == -1  # not a Boolean
    f.scale[3] = math.inf
    f.out_steps = -1
    assert LIB.fs_fast_get(ctypes.addressof(f), vr, 2, out, None) == -1   # not finite


def test_a_handle_follows_the_core_filled_last():
    """One handle, filled by one core, then another, then the first again: it points at the
    one filled last (the record of what it points at is the handle's, not the core's)."""
    c1, c2 = FrogSlider(), FrogSlider(eps1=1e4)
    f = handle(c1)
    assert c2.fill_fast(f) and f.st == c2._buf.ctypes.data
    assert c1.fill_fast(f) and f.st == c1._buf.ctypes.data and f.a == f.st + ctypes.sizeof(
        cstepper.FsState)
    assert f.model == ctypes.addressof(c1._model.c)
    c1.advance(0.3, 1.0, 1.0)
    twin = FrogSlider()
    twin.advance(0.3, 1.0, 1.0)
    assert step(f, 0.3) == 0
    twin.advance(0.3, 1.0, 1.0)
    assert c1._buf.tobytes() == twin._buf.tobytes()


def test_a_zero_step_with_the_output_check_checks():
    """dt = 0 with check = 1 runs the outputs' check alone (the Python path refuses a doStep of
    0 whose outputs cannot be represented, too); without check it is a no-op."""
    core = FrogSlider()
    f = handle(core)
    assert step(f, 0.5) == 0
    before = core._buf.tobytes()
    f.check = 1
    for k in range(7):
        f.scale[k], f.offset[k] = 1.0, 0.0
    assert step(f, 0.0) == 0 and f.steps == 1
    f.scale[OUTPUTS.index("p")] = math.inf
    assert step(f, 0.0) == -1 and core._buf.tobytes() == before
    f.check = 0
    assert step(f, 0.0) == 0 and f.steps == 1
