"""FrogSlider in real co-simulation masters from PyPI, coupled to a second (pythonfmu) FMU.

The second FMU, ForceGen, is built here with pythonfmu: output F = 1 + 0.5*sin(t) is connected to
FrogSlider.h_F (paper scene otherwise: defaults, tau 0..20, step 0.05); its input v (ignored) takes
FrogSlider.zdot, so that power-bond algorithms (libcosim's ECCO) and loop solvers (cofmupy) have a
loop to work on. Every master's zdot and p must agree within 1e-6 with an fmpy master scripted
here that steps both FMUs with the same communication points and passes output to input:

* Jacobi (all FMUs step from the inputs of the previous communication point): libcosim fixed step,
  Ecos (in process and through its out-of-process proxyfmu, a C++ host), fmpy's container FMU,
  fmu-manipulation-toolbox's container, cofmupy non-iterative.
* Gauss-Seidel (ForceGen first): what cofmupy's iterative Jacobi with FMU-state rollback converges
  to, since ForceGen's output does not depend on its input.
* libcosim ECCO (variable step): replayed in fmpy on the step sequence ECCO chose.

A master is skipped only where its package is not installed (they are test extras).
"""
from __future__ import annotations

import copy
import ctypes
import glob
import os
import shutil
import subprocess
import sys
import textwrap
import uuid
import zipfile
from pathlib import Path

import numpy as np
import pytest

from frogslider_core.tools.fmu_run import FmuSlave
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

ROOT = Path(__file__).resolve().parents[3]
N, H = 400, 0.05          # the paper scene: tau 0..20, step 0.05
TOL = 1e-6
COMPARED = ("zdot", "p")
GRID = [k * H for k in range(N + 1)]

FORCEGEN = textwrap.dedent('''
    import math

    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
    from pythonfmu.enums import Fmi2Initial
    from pythonfmu.variables import Real


    class ForceGen(Fmi2Slave):
        description = "force history F = offset + amplitude*sin(omega*t)"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.offset, self.amplitude, self.omega = 1.0, 0.5, 1.0
            self.t = 0.0
            self.v = 0.0      # velocity of the driven body: only for power bonds and loops
            self.F = self._f(0.0)
            for name in ("offset", "amplitude", "omega"):
                self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                            variability=Fmi2Variability.fixed,
                                            initial=Fmi2Initial.exact))
            self.register_variable(Real("v", causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous))
            self.register_variable(Real("F", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.calculated))

        def _f(self, t):
            return self.offset + self.amplitude * math.sin(self.omega * t)

        def setup_experiment(self, start_time, stop_time, tolerance):
            self.t = float(start_time or 0.0)

        def exit_initialization_mode(self):
            self.F = self._f(self.t)

        def do_step(self, current_time, step_size):
            self.t = current_time + step_size
            self.F = self._f(self.t)
            return True

        def _get_fmu_state(self):
            return {k: getattr(self, k) for k in ("t", "v", "F", "offset", "amplitude", "omega")}

        def _set_fmu_state(self, state):
            for k, v in state.items():
                setattr(self, k, v)
''')


# --------------------------------------------------------------------------- fixtures
def add_shim(fmu: Path, model_identifier: str) -> None:
    """Put the project's status shim in front of a pythonfmu binary, as build_fmu.py does for
    FrogSlider (the same build, fmu_src/native/build.py): ForceGen then shares FrogSlider's
    native behaviour (error statuses, the exit handling of pythonfmu's library, see
    tests/fmu/test_c_host.py, and the Python finder)."""
    from conftest import native_build as native
    if not sys.platform.startswith("linux") or native.compiler("linux64") is None:
        return
    shim = native.compile_shim("linux64")
    inner = f"binaries/linux64/{model_identifier}.so"
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == inner:
                dst.writestr(f"binaries/linux64/{model_identifier}_pythonfmu.so", data)
                data = shim
            dst.writestr(item.filename, data)
    tmp.replace(fmu)


@pytest.fixture(scope="module")
def gen_fmu(tmp_path_factory) -> Path:
    """ForceGen.fmu, built by pythonfmu in a subprocess (its builder imports the model), with
    the ModelStructure completed and the status shim added as build_fmu.py does."""
    d = tmp_path_factory.mktemp("forcegen")
    (d / "ForceGen.py").write_text(FORCEGEN)
    code = textwrap.dedent(f"""
        import sys
        from pathlib import Path
        from pythonfmu.builder import FmuBuilder
        fmu = FmuBuilder.build_FMU({str(d / 'ForceGen.py')!r}, dest={str(d)!r},
                                   canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                                   canHandleVariableCommunicationStepSize=True)
        sys.path.insert(0, {str(ROOT)!r})
        try:
            from build_fmu import fix_model_structure, rewrite_fmu
        except ImportError:
            pass
        else:
            rewrite_fmu(Path(fmu), fix_model_structure)
        print(fmu)
    """)
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, cwd=d)
    fmu = d / "ForceGen.fmu"
    assert fmu.is_file()
    add_shim(fmu, "ForceGen")
    return fmu


@pytest.fixture(scope="module")
def unzipped(fmu_path, gen_fmu, tmp_path_factory):
    d = tmp_path_factory.mktemp("unzipped")
    return {"fs": extract(str(fmu_path), str(d / "fs")),
            "gen": extract(str(gen_fmu), str(d / "gen"))}


def fmpy_master(fmu_path, gen_fmu, unzipped, times, scheme="jacobi"):
    """The reference master: both FMUs on the communication points ``times``.

    jacobi: both step from the outputs of the previous point; gauss-seidel: ForceGen steps first
    and FrogSlider takes its new F for the same step. Returns {name: values at times[1:]}.
    """
    g = FmuSlave(gen_fmu, "gen", unzipped["gen"])
    f = FmuSlave(fmu_path, "fs", unzipped["fs"])
    out = {n: [] for n in COMPARED}
    try:
        for a, b in zip(times[:-1], times[1:]):
            if scheme == "jacobi":
                f.set(h_F=g.get("F"))
                g.set(v=f.get("zdot"))
                g.step(b - a, a)
                f.step(b - a, a)
            else:
                g.set(v=f.get("zdot"))
                g.step(b - a, a)
                f.set(h_F=g.get("F"))
                f.step(b - a, a)
            for n in COMPARED:
                out[n].append(f.get(n))
    finally:
        g.free()
        f.free()
    return {n: np.array(v) for n, v in out.items()}


@pytest.fixture(scope="module")
def jacobi_ref(fmu_path, gen_fmu, unzipped):
    return fmpy_master(fmu_path, gen_fmu, unzipped, GRID, "jacobi")


@pytest.fixture(scope="module")
def gauss_seidel_ref(fmu_path, gen_fmu, unzipped):
    return fmpy_master(fmu_path, gen_fmu, unzipped, GRID, "gauss-seidel")


def assert_agrees(got: dict, ref: dict, what: str):
    for n in COMPARED:
        g, r = np.asarray(got[n], dtype=float), ref[n]
        assert g.shape == r.shape, (what, n, g.shape, r.shape)
        assert np.all(np.isfinite(g)), (what, n)
        dev = float(np.max(np.abs(g - r)))
        print(f"{what}: max |{n} - fmpy| = {dev:.3g}")
        assert dev <= TOL, (what, n, dev)


# --------------------------------------------------------------------------- the reference
def test_reference_master_is_the_paper_scene_when_F_is_constant(fmu_path, gen_fmu, unzipped):
    """Anchor: with amplitude 0 the coupled reference is FrogSlider's paper scene, bit for bit."""
    alone = simulate_fmu(str(fmu_path), stop_time=N * H, output_interval=H, output=["zdot"])
    md = read_model_description(str(gen_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    g = FMU2Slave(guid=md.guid, unzipDirectory=unzipped["gen"], modelIdentifier="ForceGen",
                  instanceName="gen0")
    g.instantiate()
    g.setupExperiment(startTime=0.0)
    g.enterInitializationMode()
    g.setReal([vr["amplitude"]], [0.0])
    g.exitInitializationMode()
    f = FmuSlave(fmu_path, "fs0", unzipped["fs"])
    z = []
    for a, b in zip(GRID[:-1], GRID[1:]):
        f.set(h_F=g.getReal([vr["F"]])[0])
        g.doStep(a, b - a)
        f.step(b - a, a)
        z.append(f.get("zdot"))
    g.terminate()
    g.freeInstance()
    f.free()
    assert np.array_equal(np.array(z), alone["zdot"][1:])


# --------------------------------------------------------------------------- libcosim (OSP)
def _cosim_execution(fmu_path, gen_fmu, algorithm=None):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    ex = (CosimExecution.from_algorithm(algorithm) if algorithm is not None
          else CosimExecution.from_step_size(int(round(H * 1e9))))  # libcosim time is in ns
    slaves = [CosimLocalSlave(str(gen_fmu), "gen"), CosimLocalSlave(str(fmu_path), "fs")]
    gi, fi = (ex.add_local_slave(s) for s in slaves)
    vr = {i: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for i in (gi, fi)}
    assert ex.connect_real_variables(gi, vr[gi]["F"], fi, vr[fi]["h_F"]) == 0
    assert ex.connect_real_variables(fi, vr[fi]["zdot"], gi, vr[gi]["v"]) == 0
    return ex, slaves, gi, fi, vr


def test_libcosim_fixed_step(fmu_path, gen_fmu, jacobi_ref):
    pytest.importorskip("libcosimpy", reason="libcosimpy (OSP libcosim) is not installed")
    from libcosimpy.CosimObserver import CosimObserver

    ex, _slaves, gi, fi, vr = _cosim_execution(fmu_path, gen_fmu)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    refs = [vr[fi][n] for n in COMPARED]
    got = {n: [] for n in COMPARED}
    for _ in range(N):
        assert ex.step(), ex.status()
        for n, x in zip(COMPARED, obs.last_real_values(fi, refs)):
            got[n].append(x)
    assert ex.status().current_time == int(round(N * H * 1e9))
    assert_agrees(got, jacobi_ref, "libcosim fixed step")


def test_libcosim_ecco_variable_step(fmu_path, gen_fmu, unzipped):
    """libcosim's ECCO (energy-conservation step control) over the F-zdot power bond; the step
    sequence it chose is replayed in the fmpy master."""
    pytest.importorskip("libcosimpy", reason="libcosimpy (OSP libcosim) is not installed")
    from libcosimpy.CosimAlgorithm import CosimAlgorithm, EccoParams
    from libcosimpy.CosimObserver import CosimObserver

    params = EccoParams(step_size=H, min_step_size=0.005, max_step_size=0.2,
                        min_change_rate=0.5, max_change_rate=1.5,
                        abs_tolerance=1e-2, rel_tolerance=1e-2)
    algorithm = CosimAlgorithm.create_ecco_algorithm(params)
    ex, _slaves, gi, fi, vr = _cosim_execution(fmu_path, gen_fmu, algorithm)
    assert algorithm.add_power_bond(gi, vr[gi]["F"], vr[gi]["v"],
                                    fi, vr[fi]["zdot"], vr[fi]["h_F"]) == 0
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    refs = [vr[fi][n] for n in COMPARED]
    times_ns, got = [0], {n: [] for n in COMPARED}
    while times_ns[-1] < 10_000_000_000:  # tau 0..10
        assert ex.step(), ex.status()
        times_ns.append(ex.status().current_time)
        for n, x in zip(COMPARED, obs.last_real_values(fi, refs)):
            got[n].append(x)
    steps = np.diff(times_ns)
    assert len(np.unique(steps)) > 10, "ECCO kept a fixed step"
    ref = fmpy_master(fmu_path, gen_fmu, unzipped, [t * 1e-9 for t in times_ns], "jacobi")
    assert_agrees(got, ref, f"libcosim ECCO ({len(steps)} steps, {len(np.unique(steps))} sizes)")


# --------------------------------------------------------------------------- Ecos
def _import_ecospy():
    """ecospy's libecosc.so needs libtbb.so.12 (PyPI package tbb, installed in <prefix>/lib,
    not on the loader path): load it first so the dynamic linker finds it by soname."""
    libs = sorted(glob.glob(os.path.join(sys.prefix, "lib", "libtbb.so.12*")))
    if not libs:
        pytest.skip("ecospy needs libtbb.so.12: pip install tbb")
    ctypes.CDLL(libs[0], mode=ctypes.RTLD_GLOBAL)
    return pytest.importorskip("ecospy", reason="ecospy (Ecos) is not installed")


def _ecos_run(fs_uri: str, gen_fmu: Path):
    ecospy = _import_ecospy()
    ecospy.EcosLib.set_log_level("warn")
    ss = ecospy.EcosSimulationStructure()
    ss.add_model("gen", str(gen_fmu))
    ss.add_model("fs", fs_uri)
    ss.make_real_connection("gen::F", "fs::h_F")
    ss.make_real_connection("fs::zdot", "gen::v")
    sim = ecospy.EcosSimulation(structure=ss, step_size=H)
    got = {n: [] for n in COMPARED}
    try:
        assert sim.init()
        for _ in range(N):
            sim.step()
            for n in COMPARED:
                got[n].append(sim.get_real(f"fs::{n}"))
        assert abs(sim.get_time() - N * H) < 1e-9
        sim.terminate()
    finally:
        sim.free()
        ss.free()
    return got


def test_ecos_in_process(fmu_path, gen_fmu, jacobi_ref):
    assert_agrees(_ecos_run(str(fmu_path), gen_fmu), jacobi_ref, "ecos (in process)")


def embedded_python_env() -> dict:
    """What a non-Python process needs to run the FMU with this interpreter's numpy and scipy:
    LD_PRELOAD of its libpython, PYTHONHOME and PYTHONPATH (as `frogslider doctor` prints)."""
    from frogslider_core.tools.doctor import embedded_environment

    env = embedded_environment()
    if env is None:
        pytest.skip("this Python has no shared libpython: a non-Python host cannot load the "
                    "pythonfmu FMU")
    return {**env, "PYTHONNOUSERSITE": "1"}


def test_ecos_proxyfmu_out_of_process(fmu_path, gen_fmu, jacobi_ref, tmp_path, monkeypatch):
    """FrogSlider in Ecos' proxyfmu: a separate C++ process, i.e. a non-Python host.

    Without LD_PRELOAD the proxy cannot load FrogSlider_pythonfmu.so (undefined _Py_NoneStruct),
    and Ecos does not notice: init() is True and zdot reads 0.0."""
    ecospy = _import_ecospy()
    with zipfile.ZipFile(fmu_path) as z:
        shim = z.read("binaries/linux64/FrogSlider.so")
    if b"finalizePythonInterpreter" not in shim:
        pytest.skip("the FMU's status shim lacks the exit fix (fmu_src/native/fmi2_status_shim.c): "
                    "the proxy process then ends with status 1 about half the time, and Ecos "
                    "segfaults this process in EcosSimulation.free()")
    shipped = Path(ecospy.__file__).parent / "binaries" / "proxyfmu"
    if not shipped.is_file():
        pytest.skip(f"ecospy ships no proxyfmu executable ({shipped})")
    bindir = tmp_path / "bin"  # the wheel installs proxyfmu without its executable bit
    bindir.mkdir()
    shutil.copy(shipped, bindir / "proxyfmu")
    (bindir / "proxyfmu").chmod(0o755)
    monkeypatch.setenv("PATH", f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}")
    for k, v in embedded_python_env().items():  # read by the proxy process only
        monkeypatch.setenv(k, v)
    monkeypatch.chdir(tmp_path)  # proxyfmu writes logs/<instance>.txt in the working directory
    got = _ecos_run(f"proxyfmu://localhost?file={fmu_path}", gen_fmu)
    assert_agrees(got, jacobi_ref, "ecos proxyfmu (C++ process)")


# --------------------------------------------------------------------------- FMU containers
def test_fmpy_container_fmu(fmu_path, gen_fmu, jacobi_ref, tmp_path):
    """fmpy's container_fmu (Rust binary) with both FMUs inside, run by fmpy.

    Two workarounds for fmpy 0.3.32 with FMI 2 components: connections must carry FMI 3 type
    names ("Float64"; it writes "Real" and the binary rejects the configuration), and the
    container's first variable must be an independent "time" (value reference 0 is taken as
    time)."""
    pytest.importorskip("fmpy.container_fmu", reason="fmpy without container_fmu")
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Configuration, Connection
    from fmpy.model_description import CoSimulation, DefaultExperiment, ModelDescription, \
        ModelVariable

    gmd, fmd = read_model_description(str(gen_fmu)), read_model_description(str(fmu_path))
    gv = {v.name: v for v in gmd.modelVariables}
    fv = {v.name: v for v in fmd.modelVariables}

    def float64(v):
        w = copy.copy(v)
        w.type = "Float64"
        return w

    outs = {n: ModelVariable(type="Real", initial="calculated", variability="continuous",
                             causality="output", name=n) for n in COMPARED}
    md = ModelDescription(
        fmiVersion="2.0", modelName="Coupled", instantiationToken="{%s}" % uuid.uuid4(),
        defaultExperiment=DefaultExperiment(startTime="0", stopTime="20", stepSize=str(H)),
        coSimulation=CoSimulation(fixedInternalStepSize=H),
        modelVariables=[ModelVariable(type="Real", variability="continuous",
                                      causality="independent", name="time"), *outs.values()])
    gen = Component(name="gen", filename=Path(gen_fmu), modelDescription=gmd)
    fs = Component(name="fs", filename=Path(fmu_path), modelDescription=fmd)
    config = Configuration(
        parallelDoStep=False, modelDescription=md, components=[gen, fs],
        connections=[Connection(gen, [float64(gv["F"])], fs, [float64(fv["h_F"])]),
                     Connection(fs, [float64(fv["zdot"])], gen, [float64(gv["v"])])],
        variableMappings={outs[n]: [(fs, fv[n])] for n in COMPARED})
    work = tmp_path / "container"
    work.mkdir()
    container = tmp_path / "Coupled.fmu"
    create_container_fmu(config, work, container)
    r = simulate_fmu(str(container), stop_time=N * H, output_interval=H, output=list(COMPARED))
    assert np.allclose(r["time"], GRID)
    assert_agrees({n: r[n][1:] for n in COMPARED}, jacobi_ref, "fmpy container_fmu")


def test_fmu_manipulation_toolbox_container(fmu_path, gen_fmu, jacobi_ref, tmp_path):
    pytest.importorskip("fmu_manipulation_toolbox",
                        reason="fmu-manipulation-toolbox is not installed")
    from fmu_manipulation_toolbox.assembly import AssemblyNode

    shutil.copy(gen_fmu, tmp_path / "ForceGen.fmu")
    shutil.copy(fmu_path, tmp_path / "FrogSlider.fmu")
    node = AssemblyNode("Coupled.fmu", step_size=H, auto_link=False, auto_input=False,
                        auto_output=False)
    node.add_fmu("ForceGen.fmu")
    node.add_fmu("FrogSlider.fmu")
    node.add_link("ForceGen.fmu", "F", "FrogSlider.fmu", "h_F")
    node.add_link("FrogSlider.fmu", "zdot", "ForceGen.fmu", "v")
    for n in COMPARED:
        node.add_output("FrogSlider.fmu", n, n)
    node.make_fmu(tmp_path)
    container = tmp_path / "Coupled.fmu"
    with zipfile.ZipFile(container) as z:  # the status shim's inner library came along
        assert any(p.endswith("binaries/linux64/FrogSlider_pythonfmu.so") for p in z.namelist())
    r = simulate_fmu(str(container), stop_time=N * H, output_interval=H, output=list(COMPARED))
    assert np.allclose(r["time"], GRID)
    assert_agrees({n: r[n][1:] for n in COMPARED}, jacobi_ref, "fmu-manipulation-toolbox container")


# --------------------------------------------------------------------------- cofmupy
@pytest.fixture
def cofmupy_patched(monkeypatch):
    """cofmupy 1.0.0 with two workarounds, both cofmupy's (not the FMU's) problems:

    * DefaultMaster takes np.min of the FMUs' defaultExperiment.stepSize, which fmpy gives as
      strings: numpy 2 has no minimum loop for strings (UFuncNoLoopError) -> make it a float;
    * Fmu2Handler.step reads every output with fmi2GetReal, also the Boolean `stuck`: pythonfmu
      raises TypeError -> fmi2Fatal -> read each output with its own type.
    """
    pytest.importorskip("cofmupy", reason="cofmupy is not installed")
    import cofmupy.wrappers as wrappers

    original = wrappers.read_model_description

    def read_md(path, *a, **k):
        md = original(path, *a, **k)
        if md.defaultExperiment is not None and md.defaultExperiment.stepSize is not None:
            md.defaultExperiment.stepSize = float(md.defaultExperiment.stepSize)
        return md

    def step(self, current_time, step_size, input_dict):
        for name, value in input_dict.items():
            self.fmu.setReal([self.var_name2attr[name].valueReference], value)
        self.fmu.doStep(currentCommunicationPoint=current_time, communicationStepSize=step_size)
        return {name: self.get_variable(name) for name in self.get_output_names()}

    calls = {"get_state": 0, "set_state": 0}

    def counted(name):
        f = getattr(wrappers.FmuXHandler, name)

        def g(self, *a):
            calls[name] += 1
            return f(self, *a)
        return g

    monkeypatch.setattr(wrappers, "read_model_description", read_md)
    monkeypatch.setattr(wrappers.Fmu2Handler, "step", step)
    for name in calls:
        monkeypatch.setattr(wrappers.FmuXHandler, name, counted(name))
    return calls


def _cofmupy_run(fmu_path, gen_fmu, iterative):
    from cofmupy import Coordinator

    config = {
        "fmus": [{"id": "gen", "path": str(gen_fmu), "initialization": {}},
                 {"id": "fs", "path": str(fmu_path),
                  "initialization": {"h_F": 1.0, "h_T": 1.0}}],  # cofmupy zeroes inputs
        "connections": [
            {"source": {"id": "gen", "variable": "F"}, "target": {"id": "fs", "variable": "h_F"}},
            {"source": {"id": "fs", "variable": "zdot"}, "target": {"id": "gen", "variable": "v"}},
        ],
        "cosim_method": "jacobi",
        "iterative": iterative,
    }
    c = Coordinator()
    c.start(config)
    assert [sorted(s) for s in c.graph_engine.sequence_order] == [["fs", "gen"]]  # one loop
    for _ in range(N):
        c.do_step(H)
    res = c.master.get_results()
    return {n: np.array(res[("fs", n)], dtype=float) for n in COMPARED}


def test_cofmupy_jacobi(fmu_path, gen_fmu, jacobi_ref, cofmupy_patched):
    got = _cofmupy_run(fmu_path, gen_fmu, iterative=False)
    assert cofmupy_patched["set_state"] == 0
    assert_agrees(got, jacobi_ref, "cofmupy Jacobi")


def test_cofmupy_iterative_jacobi_with_rollback(fmu_path, gen_fmu, gauss_seidel_ref,
                                                cofmupy_patched):
    """Iterative Jacobi: each step is repeated from fmi2SetFMUstate until the coupling converges,
    which here is the Gauss-Seidel answer (F at the end of the step drives FrogSlider)."""
    got = _cofmupy_run(fmu_path, gen_fmu, iterative=True)
    assert cofmupy_patched["get_state"] >= 2 * N
    assert cofmupy_patched["set_state"] >= 2 * N  # at least one rollback per FMU and step
    assert_agrees(got, gauss_seidel_ref, "cofmupy iterative Jacobi (rollback)")
