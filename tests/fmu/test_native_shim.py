"""The FMI 2.0 shim (fmu_src/native/fmi2_status_shim.c) on its own and in the FMU.

tests/native/shim_host.c runs one fixed script over the shim's contract (status per call and per
thread, the co-simulation state machine, argument and time checks, the last successful time
after a failed step, the FMU-state registry) against tests/native/standin_fmu.c, a stand-in for
pythonfmu's library that aborts if something the shim must stop reaches it. The script runs
natively (gcc) and as win64 binaries under wine (MinGW-w64): both must pass, with the same lines.
The last tests hold the real FMU (build_fmu.py) to the same contract under fmpy.
"""
from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2FMUstate

from conftest import ROOT, native_build as build
from frogslider_core import FrogSlider

NATIVE = Path(__file__).resolve().parent / "native"

EXT = {"linux64": ".so", "win64": ".dll"}


def compile_host(target: str, folder: Path) -> Path:
    """shim as fmu<ext>, the stand-in behind it as fmu_pythonfmu<ext>, and the host."""
    if build.compiler(target) is None:
        pytest.skip(f"no C compiler for {target} ({' or '.join(build.TARGETS[target][0])}; "
                    f"Debian: apt-get install {'gcc' if target == 'linux64' else 'mingw-w64'})")
    ext = EXT[target]
    (folder / f"fmu{ext}").write_bytes(build.compile_shim(target))
    build.compile_c(target, [NATIVE / "standin_fmu.c"], folder / f"fmu_pythonfmu{ext}")
    host = folder / ("shim_host.exe" if target == "win64" else "shim_host")
    build.compile_c(target, [NATIVE / "shim_host.c"], host, shared=False)
    return host


def result_lines(r: subprocess.CompletedProcess) -> list[str]:
    lines = r.stdout.replace("\r\n", "\n").splitlines()
    assert r.returncode == 0, f"rc {r.returncode}\n{r.stderr[-3000:]}\n{lines[-5:]}"
    assert lines[-1] == "failures 0"
    names = [ln.split()[0] for ln in lines]
    assert len(names) == len(set(names)) and len(names) > 100
    return lines


@pytest.fixture(scope="module")
def native_lines(tmp_path_factory):
    folder = tmp_path_factory.mktemp("shim_linux64")
    host = compile_host("linux64", folder)
    r = subprocess.run([str(host), str(folder / "fmu.so")], capture_output=True, text=True,
                       timeout=120)
    return result_lines(r)


def test_shim_contract_native(native_lines):
    got = dict(ln.split() for ln in native_lines)
    # a few of the contract's lines, spelled out (the host checks every one of them)
    assert got["exitInit_in_step"] == "3" and got["doStep_before_init"] == "3"
    assert got["lastSuccessfulTime_after_failed"] == "0.1"
    assert got["freeState_double"] == "3" and got["freeState_null_ignored"] == "0"
    assert got["thread_error_calls_wrong_status"] == "0"


def test_shim_contract_win64_under_wine(native_lines, tmp_path_factory):
    wine = shutil.which("wine") or shutil.which("wine64")
    if wine is None:
        pytest.skip("wine is not installed (Debian: apt-get install wine wine64)")
    folder = tmp_path_factory.mktemp("shim_win64")
    host = compile_host("win64", folder)
    env = dict(os.environ, WINEDEBUG="-all")
    # a prefix of its own unless one is given (the first run creates it: a few seconds)
    env.setdefault("WINEPREFIX", str(tmp_path_factory.mktemp("wineprefix")))
    r = subprocess.run([wine, host.name, "fmu.dll"], cwd=folder, env=env, capture_output=True,
                       text=True, timeout=600)
    assert result_lines(r) == native_lines


def test_build_drops_win64_without_mingw(tmp_path, monkeypatch):
    """No MinGW: compile_shim("win64") warns and gives None (build_fmu.py then drops win64)."""
    monkeypatch.setattr(build.shutil, "which", lambda name: None)
    assert build.compile_shim("win64") is None
    sys.path.insert(0, str(ROOT))
    try:
        import build_fmu
    finally:
        sys.path.remove(str(ROOT))
    import zipfile
    fmu = tmp_path / "x.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", '<fmiModelDescription description="d"><ModelVariables>'
                   '</ModelVariables><ModelStructure/></fmiModelDescription>')
        z.writestr("binaries/win64/FrogSlider.dll", b"pythonfmu")
        z.writestr("binaries/linux64/FrogSlider.so", b"pythonfmu")
    monkeypatch.setattr(build_fmu.native, "compile_shim",
                        lambda target: b"shim" if target == "linux64" else None)
    build_fmu.finish_fmu(fmu, "FrogSlider", ["linux64", "win64"])
    names = zipfile.ZipFile(fmu).namelist()
    assert not any(n.startswith("binaries/win64") for n in names)
    assert {"binaries/linux64/FrogSlider.so", "binaries/linux64/FrogSlider_pythonfmu.so"} <= set(names)


def test_fmu_ships_both_shims(fmu_path):
    import zipfile
    names = set(zipfile.ZipFile(fmu_path).namelist())
    assert {"binaries/linux64/FrogSlider.so", "binaries/linux64/FrogSlider_pythonfmu.so"} <= names
    if build.compiler("win64") is not None:
        assert {"binaries/win64/FrogSlider.dll", "binaries/win64/FrogSlider_pythonfmu.dll"} <= names


# ---------------------------------------------------------------- the real FMU under fmpy
def status(call) -> int:
    """The FMI status of call (fmpy raises for anything worse than fmi2Warning)."""
    try:
        call()
    except FMICallException as e:
        return e.status
    return 0


@pytest.fixture(scope="module")
def unzipdir(fmu_path, tmp_path_factory):
    return extract(str(fmu_path), str(tmp_path_factory.mktemp("native_unzip")))


def slave(fmu_path, unzipdir, name):
    md = read_model_description(str(fmu_path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="FrogSlider",
                  instanceName=name)
    s.instantiate(loggingOn=False)
    return s, {v.name: v.valueReference for v in md.modelVariables}


def test_real_fmu_illegal_call_order_then_a_normal_run(fmu_path, unzipdir):
    s, vr = slave(fmu_path, unzipdir, "order")
    assert status(lambda: s.doStep(0.0, 0.05)) == 3          # before initialization
    assert status(lambda: s.exitInitializationMode()) == 3
    assert status(lambda: s.getReal([vr["zdot"]])) == 3      # not in state instantiated
    assert status(lambda: s.setupExperiment(startTime=math.nan)) == 3
    assert status(lambda: s.setupExperiment(startTime=1.0, stopTime=0.5)) == 3
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    assert status(lambda: s.enterInitializationMode()) == 3  # twice
    assert status(lambda: s.setupExperiment(startTime=0.0)) == 3
    s.exitInitializationMode()
    assert status(lambda: s.exitInitializationMode()) == 3   # in step mode
    assert status(lambda: s.doStep(math.nan, 0.05)) == 3
    assert status(lambda: s.doStep(0.0, math.inf)) == 3
    core = FrogSlider()
    for k in range(20):  # the normal run: the core's numbers
        s.doStep(k * 0.05, 0.05)
        core.advance(0.05, 1.0, 1.0)
    assert s.getReal([vr["zdot"], vr["p"]]) == [core.outputs()["zdot"], core.outputs()["p"]]
    s.terminate()
    assert status(lambda: s.doStep(1.0, 0.05)) == 3          # after terminate
    s.reset()
    assert status(lambda: s.doStep(0.0, 0.05)) == 3          # instantiated again
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 0.05)
    assert s.getRealStatus(2) == 0.05                        # fmi2LastSuccessfulTime
    s.terminate()
    s.freeInstance()


def test_real_fmu_last_successful_time_after_a_failing_step(fmu_path, unzipdir):
    s, vr = slave(fmu_path, unzipdir, "lst")
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 0.05)
    before = s.getReal([vr["zdot"]])
    s.setReal([vr["h_F"]], [1e300])  # finite, accepted; the next step is a thermal runaway
    assert status(lambda: s.doStep(0.05, 0.05)) == 3
    assert s.getRealStatus(2) == 0.05  # fmi2LastSuccessfulTime: not t + dt of the failed step
    assert s.getStatus(0) == 3         # fmi2DoStepStatus: the failed step's fmi2Error
    assert s.getBooleanStatus(3) is False  # fmi2Terminated
    assert status(lambda: s.getStatus(1)) == 2  # fmi2PendingStatus: fmi2Discard
    s.setReal([vr["h_F"]], [1.0])
    assert s.getReal([vr["zdot"]]) == before
    s.doStep(0.05, 0.05)  # the retry from the last successful time works
    assert s.getRealStatus(2) == 0.1 and s.getStatus(0) == 0
    s.terminate()
    s.freeInstance()


def test_real_fmu_state_registry(fmu_path, unzipdir):
    a, vr = slave(fmu_path, unzipdir, "sa")
    b, _ = slave(fmu_path, unzipdir, "sb")
    for s in (a, b):
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
    a.doStep(0.0, 0.05)
    st = a.getFMUstate()
    z1 = a.getReal([vr["zdot"]])
    assert status(lambda: a.setFMUstate(fmi2FMUstate())) == 3   # NULL
    assert status(lambda: a.freeFMUstate(fmi2FMUstate())) == 0  # NULL: ignored
    blob = a.serializeFMUstate(st)
    assert blob[:4] == b"FSH1"
    a.doStep(0.05, 0.05)
    a.setFMUstate(st)
    assert a.getReal([vr["zdot"]]) == z1 and a.getRealStatus(2) == 0.05
    a.doStep(0.05, 0.05)  # from the restored time
    dup = fmi2FMUstate(st.value)
    a.freeFMUstate(st)
    assert not st  # fmi2FreeFMUstate sets the master's handle to NULL
    assert status(lambda: a.freeFMUstate(dup)) == 3             # double free: stopped by the shim
    assert status(lambda: a.setFMUstate(dup)) == 3              # freed
    assert status(lambda: a.deSerializeFMUstate(b"not a state")) == 3  # no shim header
    s2 = b.deSerializeFMUstate(blob)  # into another instance, with its time
    b.setFMUstate(s2)
    assert b.getReal([vr["zdot"]]) == z1 and b.getRealStatus(2) == 0.05
    b.doStep(0.05, 0.05)
    assert b.getReal([vr["zdot"]]) == a.getReal([vr["zdot"]])
    b.freeFMUstate(s2)
    for s in (a, b):
        s.terminate()
        s.freeInstance()
