"""The native doStep (fmu_src/native's shim calling the C stepper's fs_fast_step, offered by
fmi.slave.offer_fast_step): the same results as the Python path, bit for bit, taken wherever it
can be, and declining to the Python path for everything else (errors, refinements, SI outputs
that overflow). Both FMUs: FrogSliderSI in seconds, N and K (its plate's t* = 2.9e-4 s)."""
import gc
import os

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from fuzz_child import slave_object  # tests/fmu (pytest puts a test's folder on sys.path)

# per model: its reals, inputs (name: at rest), the scene's time unit
MODELS = {
    "FrogSlider": dict(outs=("z", "zdot", "p", "theta", "theta_center", "friction"),
                       drive="h_F", ambient="h_T", F=1.0, T=1.0, unit=1.0),
    "FrogSliderSI": dict(outs=("x", "v", "P", "T_face", "T_center", "F_friction"),
                         drive="F", ambient="T_amb", F=9.31e4, T=298.15, unit=None),
}


@pytest.fixture(scope="module", params=sorted(MODELS))
def fmu(request, fmu_path, si_fmu_path, tmp_path_factory):
    """(model, FMU path, unzipped folder, its time unit)."""
    path = fmu_path if request.param == "FrogSlider" else si_fmu_path
    unzipped = extract(str(path), str(tmp_path_factory.mktemp("fast_step")))
    unit = MODELS[request.param]["unit"]
    if unit is None:  # the SI plate's t*: a step of 0.05 tau is 0.05 t*
        from frogslider_core.model.si import PlateSI
        unit = PlateSI().t_star
    return request.param, path, unzipped, unit


class Run:
    """An initialized FrogSlider instance, its doSteps taken natively or not (``fast``): the
    switch is read when the instance is made."""

    def __init__(self, fmu, name, fast: bool):
        self.model, fmu_path, unzipped, self.unit = fmu
        self.m = MODELS[self.model]
        md = read_model_description(str(fmu_path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        old = os.environ.get("FROGSLIDER_FMU_FAST_STEP")
        os.environ["FROGSLIDER_FMU_FAST_STEP"] = "1" if fast else "0"
        try:
            self.s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                               modelIdentifier=self.model, instanceName=name)
            self.s.instantiate(loggingOn=False, callbacks=None)
        finally:
            if old is None:
                os.environ.pop("FROGSLIDER_FMU_FAST_STEP")
            else:
                os.environ["FROGSLIDER_FMU_FAST_STEP"] = old
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        self.s.exitInitializationMode()
        self.py = slave_object(name)
        self.python_steps = self.python_gets = 0
        step, get_real, get_boolean = self.py.do_step, self.py.get_real, self.py.get_boolean

        # pythonfmu calls the instance's methods: these while they are set
        def counted(t, h):
            self.python_steps += 1
            return step(t, h)

        def counted_real(vrs):
            self.python_gets += 1
            return get_real(vrs)

        def counted_boolean(vrs):
            self.python_gets += 1
            return get_boolean(vrs)
        self.py.do_step, self.py.get_real = counted, counted_real
        self.py.get_boolean = counted_boolean
        self.t = 0.0

    def step(self, dtau, drive=None, ambient=None):
        """A doStep of dtau in tau (the model's time unit); drive, ambient: factors on the
        inputs at rest (h_F, h_T = 1; F = 9.31e4 N, T_amb = T_ref + 5 K)."""
        m = self.m
        names, values = [], []
        if drive is not None:
            names.append(self.vr[m["drive"]])
            values.append(m["F"] * drive)
        if ambient is not None:
            names.append(self.vr[m["ambient"]])
            values.append(m["T"] * ambient if self.model == "FrogSlider" else
                          m["T"] - 5.0 + 5.0 * ambient)
        if names:
            self.s.setReal(names, values)
        dt = dtau * self.unit
        self.s.doStep(self.t, dt)
        self.t += dt
        return self.s.getReal([self.vr[k] for k in m["outs"]]) + \
            [float(self.s.getBoolean([self.vr["stuck"]])[0])]

    def state_bytes(self):
        st = self.s.getFMUstate()
        data = bytes(self.s.serializeFMUstate(st))
        self.s.freeFMUstate(st)
        return data

    def free(self):
        self.s.terminate()
        self.s.freeInstance()


def scenario(r: Run) -> np.ndarray:
    """Inputs changing every step, steps of several sizes (0 too), an FMU state taken, the run
    continued and the state put back, a second stretch from there, and a reset."""
    rows = []
    dts = [0.05, 0.001, 0.0, 0.2, 0.013]
    for k in range(120):
        rows.append(r.step(dts[k % 5], drive=1.0 + 0.3 * np.sin(0.07 * k),
                           ambient=1.0 if k < 60 else 1.5))
    st = r.s.getFMUstate()
    t_saved = r.t
    for k in range(40):
        rows.append(r.step(0.05))
    r.s.setFMUstate(st)
    r.s.freeFMUstate(st)
    r.t = t_saved
    for k in range(40):
        rows.append(r.step(0.05, drive=0.9))
    r.s.reset()
    r.s.setupExperiment(startTime=0.0)
    r.s.enterInitializationMode()
    r.s.exitInitializationMode()
    r.t = 0.0
    for k in range(60):
        rows.append(r.step(0.05))
    return np.array(rows)


def test_the_native_dostep_gives_the_python_paths_bits(fmu):
    python = Run(fmu, "python-path", fast=False)
    native = Run(fmu, "native-path", fast=True)
    try:
        a, b = scenario(python), scenario(native)
        assert np.array_equal(a, b)  # every output of every step, exactly
        assert python.state_bytes() == native.state_bytes()
    finally:
        python.free()
        native.free()


def test_the_native_dostep_is_taken_where_it_can_be(fmu):
    native = Run(fmu, "native-taken", fast=True)
    python = Run(fmu, "python-taken", fast=False)
    try:
        for r in (native, python):
            for k in range(100):
                r.step(0.05, drive=1.0 + 0.01 * k)
        assert native.python_steps == 0 and python.python_steps == 100
        # the outputs too (getReal, getBoolean each step), but not a getReal of an input
        assert native.python_gets == 0 and python.python_gets == 200
        drive = native.s.getReal([native.vr[native.m["drive"]]])
        assert drive == [native.m["F"] * (1.0 + 0.01 * 99)]
        assert native.python_gets == 1
        assert native.py._fast is not None and native.py._fast.steps == 100
        assert python.py._fast is None
    finally:
        native.free()
        python.free()


def test_a_step_the_native_path_declines_is_the_python_paths(fmu):
    """A runaway (p > p_max): fs_fast_step leaves the state as it was and declines; the Python
    path repeats the step and reports it (fmi2Error), the instance unchanged; the steps after it
    are native again and equal the Python path's."""
    native = Run(fmu, "native-declines", fast=True)
    python = Run(fmu, "python-declines", fast=False)
    drive = MODELS[native.model]["drive"]
    try:
        for r in (native, python):
            r.step(5.0)
        before = native.state_bytes()
        for r in (native, python):
            r.s.setReal([r.vr[drive]], [1e6 * r.m["F"]])
            with pytest.raises(FMICallException):
                r.s.doStep(r.t, 5.0 * r.unit)
        assert native.python_steps == 1  # the declined step, repeated by the Python path
        for r in (native, python):
            r.s.setReal([r.vr[drive]], [r.m["F"]])  # the input as before, to compare the states
        after = native.state_bytes()
        assert after == python.state_bytes()
        # unchanged but for the shim header's last doStep status (bytes 24..31, now fmi2Error)
        assert after[:24] == before[:24] and after[32:] == before[32:]
        a = [r.step(0.05) for r in (native, python) for _ in range(20)]
        assert np.array_equal(np.array(a[:20]), np.array(a[20:]))
        assert native.python_steps == 1
    finally:
        native.free()
        python.free()



def test_the_handle_outlives_a_lost_attribute(fmu):
    """The shim holds the handle's address: it stays alive with the slave even when the slave's
    attribute is gone (a never_raise restore that failed, an interrupt before the assignment),
    and _arm still finds it. Under the sanitizer tier a freed handle would be a report."""
    native = Run(fmu, "native-lost", fast=True)
    python = Run(fmu, "python-lost", fast=False)
    try:
        handle = native.py._fast
        del native.py.__dict__["_fast"]
        gc.collect()
        rows = [[r.step(0.05, drive=1.0 + 0.01 * k) for k in range(30)] for r in (native, python)]
        assert np.array_equal(np.array(rows[0]), np.array(rows[1]))
        assert native.python_steps == 0 and handle.steps == 30
        assert native.py._fast is handle  # put back by the first call that re-armed it
    finally:
        native.free()
        python.free()
