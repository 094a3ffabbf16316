"""The FMU under fmpy: model description, equality with the core, state, bad input."""
import math
from ctypes import byref
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from frogslider_core import FrogSlider, OUTPUTS
from frogslider_core.scene import Scene, simulate

REALS = [o for o in OUTPUTS if o != "stuck"]


class Instance:
    """A raw fmpy slave with its log, for tests that call FMI functions one by one."""

    def __init__(self, fmu, unzipdir, name="inst", tol=None, **params):
        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.log = []
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="FrogSlider",
                           instanceName=name)
        self.s.instantiate(loggingOn=False, callbacks=None)
        self.s.setupExperiment(tolerance=tol, startTime=0.0)
        self.s.enterInitializationMode()
        if params:
            self.set(**params)
        self.s.exitInitializationMode()
        self.t = 0.0

    def set(self, **values):
        self.s.setReal([self.vr[k] for k in values], list(values.values()))

    def get(self, *names):
        return self.s.getReal([self.vr[n] for n in names])

    def step(self, dt, **inputs):
        if inputs:
            self.set(**inputs)
        self.s.doStep(self.t, dt)
        self.t += dt

    def run(self, n, dt=0.05):
        """n steps of dt; the real outputs after each."""
        out = []
        for _ in range(n):
            self.step(dt)
            out.append(self.get(*REALS))
        return out

    def free(self):
        self.s.terminate()
        self.s.freeInstance()


@pytest.fixture(scope="module")
def unzipdir(fmu_path, tmp_path_factory):
    return extract(str(fmu_path), str(tmp_path_factory.mktemp("unzip")))


def test_model_description_is_clean(fmu_path):
    assert validate_fmu(str(fmu_path)) == []
    md = read_model_description(str(fmu_path))
    cs = md.coSimulation
    assert cs.canHandleVariableCommunicationStepSize and cs.canGetAndSetFMUstate
    assert cs.canSerializeFMUstate
    assert (md.defaultExperiment.startTime, md.defaultExperiment.stopTime,
            md.defaultExperiment.stepSize) == ("0.0", "20.0", "0.05") or \
        (float(md.defaultExperiment.stopTime), float(md.defaultExperiment.stepSize)) == (20.0, 0.05)
    byname = {v.name: v for v in md.modelVariables}
    for n in ("h_F", "h_T"):
        assert byname[n].causality == "input" and float(byname[n].start) == 1.0
    for n in ("Bi", "gamma", "eps1", "m0", "f_c", "f_s", "v_s", "f_v", "z0"):
        assert byname[n].causality == "parameter" and byname[n].variability == "fixed"
    for n in OUTPUTS:
        assert byname[n].causality == "output" and byname[n].description
    assert byname["stuck"].type == "Boolean" and byname["stuck"].variability == "discrete"
    assert float(byname["eps1"].start) == 800.0 and float(byname["Bi"].start) == 5.0
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert deps["friction"] == ["h_F"] and deps["stuck"] == ["h_F"]
    for n in ("z", "zdot", "p", "theta", "theta_center"):
        assert deps[n] == []
    assert {u.variable.name for u in md.initialUnknowns} == set(OUTPUTS)
    with zipfile.ZipFile(fmu_path) as z:
        names = z.namelist()
    # the FMU carries the model and the solver, not the analysis, baselines or tools
    assert "resources/frogslider_fmu/frogslider_core/solver/stepper.py" in names
    assert "resources/frogslider_fmu/frogslider_core/model/thermal_modes.py" in names
    assert not any(n.startswith(tuple(f"resources/frogslider_fmu/frogslider_core/{d}/" for d in
                                      ("analysis", "baselines", "tools", "cli"))) for n in names)


@pytest.mark.parametrize("eps1", [400.0, 800.0])
def test_fmu_equals_core(fmu_path, eps1):
    r = simulate_fmu(str(fmu_path), stop_time=20.0, output_interval=0.05,
                     start_values={"eps1": eps1}, output=list(OUTPUTS))
    core = simulate(Scene.builtin(f"paper_eps{int(eps1)}"))
    for n in OUTPUTS:
        assert np.array_equal(r[n].astype(float), core[n].astype(float)), n


def test_communication_step_independence(fmu_path):
    """Outputs at common points agree within 1e-6 (relative to the signal max) for steps
    0.01, 0.05 and 0.5 with the inputs held, and a variable step sequence."""
    runs = {}
    for dt in (0.01, 0.05, 0.5):
        r = simulate_fmu(str(fmu_path), stop_time=10.0, output_interval=dt, output=REALS)
        keep = np.isclose(np.mod(r["time"] + 1e-9, 0.5), 0.0, atol=1e-6)
        runs[dt] = r[keep]
    base = runs[0.05]
    for dt, r in runs.items():
        assert np.allclose(r["time"], base["time"])
        for n in REALS:
            scale = np.max(np.abs(base[n])) or 1.0
            assert np.max(np.abs(r[n] - base[n])) <= 1e-6 * scale, (dt, n)


def test_variable_steps(fmu_path, unzipdir):
    a = Instance(fmu_path, unzipdir, "a")
    for dt in (0.013, 0.2, 0.001, 0.5, 0.286):
        a.step(dt)
    core = FrogSlider()
    core.advance(1.0, 1.0, 1.0)
    got = a.get(*REALS)
    want = [core.outputs()[n] for n in REALS]
    assert np.allclose(got, want, rtol=1e-6, atol=1e-9)
    a.free()


def test_state_get_set_and_serialize(fmu_path, unzipdir):
    a = Instance(fmu_path, unzipdir, "a")
    for _ in range(47):
        a.step(0.05)
    st = a.s.getFMUstate()
    blob = a.s.serializeFMUstate(st)
    first = a.run(60)
    a.s.setFMUstate(st)
    a.t = 47 * 0.05
    assert a.run(60) == first
    # the serialized state moves to a second instance
    b = Instance(fmu_path, unzipdir, "b")
    st_b = b.s.deSerializeFMUstate(blob)
    b.s.setFMUstate(st_b)
    b.t = 47 * 0.05
    assert b.run(60) == first
    a.s.freeFMUstate(st)
    b.s.freeFMUstate(st_b)
    a.free()
    b.free()


LOG = []
_CALLBACKS = []


def capturing_callbacks():
    """fmi2 callbacks whose logger records (status, message) in LOG.

    fmpy's logger proxy forwards *every* instance's messages to the last logger it wrapped, so
    the callback must outlive the test (kept in _CALLBACKS) and also print, like fmpy's own."""
    if not _CALLBACKS:
        from fmpy import calloc, free
        from fmpy.fmi1 import printLogMessage
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy.logging import addLoggerProxy

        def logger(env, inst, status, cat, message):
            LOG.append((status, message.decode()))
            printLogMessage(env, inst, status, cat, message)

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))  # formats the variadic message as a C master would
        _CALLBACKS.append(cb)
    return _CALLBACKS[0]


def fmi_status(call):
    with pytest.raises(FMICallException) as e:
        call()
    return e.value.status


def test_bad_input_is_an_fmi_error_naming_the_value(fmu_path, unzipdir):
    a = Instance(fmu_path, unzipdir, "bad")
    b = Instance(fmu_path, unzipdir, "good")
    a.step(0.05)
    b.step(0.05)
    before = a.get(*REALS)
    assert fmi_status(lambda: a.set(h_F=math.nan)) == 3  # fmi2Error
    assert fmi_status(lambda: a.set(h_T=math.inf)) == 3
    assert fmi_status(lambda: a.set(m0=0.2)) == 3  # parameters are fixed after initialization
    assert fmi_status(lambda: a.s.doStep(a.t, -0.1)) == 3
    assert fmi_status(lambda: a.s.doStep(a.t + 1.0, 0.1)) == 3  # wrong communication point
    assert a.get(*REALS) == before and a.get("h_F") == [1.0]
    a.step(0.05)  # still usable, and still in step with its twin
    b.step(0.05)
    assert a.get(*REALS) == b.get(*REALS)
    assert all(math.isfinite(x) for x in a.get(*REALS))
    a.free()
    b.free()


@pytest.mark.parametrize("name, value, msg", [
    ("Bi", 0.0, "Bi must be > 0, got Bi = 0.0"),
    ("eps1", -5.0, "eps1 must be >= 0, got eps1 = -5.0"),
    ("v_s", -1.0, "v_s must be > 0, got v_s = -1.0"),
    ("f_c", -0.1, "f_c must be >= 0, got f_c = -0.1"),
    ("m0", math.inf, "m0 must be finite, got m0 = inf"),
])
def test_bad_parameter_is_an_fmi_error_with_log(fmu_path, unzipdir, name, value, msg):
    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    log = LOG
    log.clear()
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="FrogSlider",
                  instanceName="p", fmiCallLogger=None)
    cb = capturing_callbacks()
    s.instantiate(loggingOn=False, callbacks=cb)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    assert fmi_status(lambda: s.setReal([vr[name]], [value])) == 3
    assert any(st == 3 and msg in m for st, m in log), log
    assert s.getReal([vr[name]]) != [value]
    s.exitInitializationMode()
    s.doStep(0.0, 0.05)
    assert all(math.isfinite(x) for x in s.getReal([vr[n] for n in REALS]))
    s.terminate()
    s.freeInstance()


def test_two_instances_do_not_interfere(fmu_path, unzipdir):
    a = Instance(fmu_path, unzipdir, "a", eps1=400.0)
    b = Instance(fmu_path, unzipdir, "b", eps1=800.0)
    ca, cb = FrogSlider(eps1=400.0), FrogSlider(eps1=800.0)
    for k in range(40):
        a.step(0.05)
        b.step(0.05, h_F=0.5 if k > 20 else 1.0)
        ca.advance(0.05, 1.0, 1.0)
        cb.advance(0.05, 0.5 if k > 20 else 1.0, 1.0)
    assert a.get(*REALS) == [ca.outputs()[n] for n in REALS]
    assert b.get(*REALS) == [cb.outputs(h_F=0.5)[n] for n in REALS]
    a.free()
    b.free()


def test_tolerance_from_setup_experiment(fmu_path, unzipdir):
    loose = Instance(fmu_path, unzipdir, "loose", tol=1e-3)
    tight = Instance(fmu_path, unzipdir, "tight", tol=1e-8)
    core = FrogSlider(options={"tol": 1e-8})
    for _ in range(20):
        loose.step(0.05)
        tight.step(0.05)
        core.advance(0.05, 1.0, 1.0)
    assert tight.get(*REALS) == [core.outputs()[n] for n in REALS]
    assert loose.get("zdot") != tight.get("zdot")
    loose.free()
    tight.free()


def test_direct_feedthrough_of_h_F(fmu_path, unzipdir):
    """friction/stuck follow a newly set h_F at once; the state outputs do not."""
    a = Instance(fmu_path, unzipdir, "a", eps1=800.0)
    while True:  # run into the first stick phase
        a.step(0.05)
        if a.s.getBoolean([a.vr["stuck"]])[0]:
            break
    zdot, fr = a.get("zdot", "friction")
    assert zdot == 0.0 and abs(fr - 0.14) < 1e-12
    a.set(h_F=0.5)
    assert a.get("friction") == [0.07] and a.get("zdot") == [0.0]
    a.set(h_F=100.0)  # beyond the static limit: right-continuous, slipping
    assert a.s.getBoolean([a.vr["stuck"]]) == [False]
    a.free()


def test_lean_scene_fmu(tmp_path):
    """build_fmu.py --scene: parameters fixed, only the scene's outputs, same numbers."""
    import subprocess
    import sys

    from conftest import ROOT
    scene = tmp_path / "lean.toml"
    scene.write_text('name = "lean"\nt_end = 5.0\ndt = 0.05\noutputs = ["zdot", "p"]\n'
                     '[parameters]\neps1 = 700.0\n')
    subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--out", str(tmp_path),
                    "--scene", str(scene)], check=True, capture_output=True)
    fmu = str(tmp_path / "FrogSlider.fmu")
    assert validate_fmu(fmu) == []
    md = read_model_description(fmu)
    assert [v.name for v in md.modelVariables] == ["h_F", "h_T", "zdot", "p"]
    assert "lean scene 'lean'" in md.description
    assert float(md.defaultExperiment.stopTime) == 5.0
    r = simulate_fmu(fmu, stop_time=5.0, output_interval=0.05)
    core = FrogSlider(eps1=700.0)
    zdot, p = [0.0], [0.0]
    for _ in range(100):
        core.advance(0.05, 1.0, 1.0)
        zdot.append(core.outputs()["zdot"])
        p.append(core.outputs()["p"])
    assert np.max(np.abs(r["zdot"] - zdot)) <= 1e-6 * np.max(zdot)
    assert np.max(np.abs(r["p"] - p)) <= 1e-6 * np.max(p)


def test_documentation_folder(fmu_path):
    with zipfile.ZipFile(fmu_path) as z:
        page = z.read("documentation/index.html").decode()
        assert z.read("resources/requirements.txt").decode().split() == ["numpy>=1.24"]
    for name in OUTPUTS + ("h_F", "h_T", "Bi", "eps1"):
        assert f"<td>{name}</td>" in page


def test_wrong_type_access_is_an_error_not_fatal(fmu_path, unzipdir):
    """fmi2GetReal on the Boolean `stuck`, fmi2SetBoolean on a Real, an unknown value reference:
    fmi2Error, and the instance keeps working (pythonfmu alone returns fmi2Fatal)."""
    a = Instance(fmu_path, unzipdir, "types")
    a.step(0.05)
    before = a.get(*REALS)
    assert fmi_status(lambda: a.s.getReal([a.vr["stuck"]])) == 3
    assert fmi_status(lambda: a.s.setBoolean([a.vr["zdot"]], [True])) == 3
    assert fmi_status(lambda: a.s.getReal([9999])) == 3
    assert a.get(*REALS) == before
    a.step(0.05)
    assert all(math.isfinite(x) for x in a.get(*REALS))
    a.free()
