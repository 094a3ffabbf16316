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
from frogslider_core.tools import sanitizers

NATIVE = Path(__file__).resolve().parent / "native"

EXT = {"linux64": ".so", "win64": ".dll"}


def standin_python(target: str, folder: Path, version: str = "399") -> tuple[Path, str]:
    """A stand-in Python install under folder (tests/native/standin_python.c as its libpython):
    (its folder, the python executable's path as the shim sees it). linux64: bin/python3, a
    script answering the finder's probe; win64: python.exe beside python3XY.dll, python3.dll
    and Lib/ (the finder reads only files there)."""
    major, minor = version[0], version[1:]
    if target == "linux64":
        root = folder / "standin_py"
        (root / "bin").mkdir(parents=True)
        (root / "lib" / f"python{major}.{minor}").mkdir(parents=True)
        (root / "lib" / f"python{major}.{minor}" / "os.py").write_text("")
        build.compile_c(target, [NATIVE / "standin_python.c"],
                        root / "lib" / f"libpython{major}.{minor}.so")
        exe = root / "bin" / "python3"
        exe.write_text(f"""#!/bin/sh
echo version={major}.{minor}
echo executable={exe}
echo libpython={root}/lib/libpython{major}.{minor}.so
echo stdlib={root}/lib/python{major}.{minor}
echo missing=
""")
        exe.chmod(0o755)
        return root, str(exe)
    root = folder / f"Python{version}"
    (root / "Lib" / "site-packages").mkdir(parents=True)
    (root / "Lib" / "os.py").write_text("")
    (root / "python.exe").write_bytes(b"MZ")  # the finder only looks for the file
    for dll in (f"python{version}.dll", "python3.dll"):
        build.compile_c(target, [NATIVE / "standin_python.c"], root / dll)
    return root, winpath(root / "python.exe")


def winpath(p: Path) -> str:
    """The path under wine's Z: drive."""
    return "Z:" + str(p).replace("/", "\\")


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
    _, exe = standin_python("linux64", folder)
    log = folder / "program_name.txt"
    r = subprocess.run([str(host), str(folder / "fmu.so")], capture_output=True, text=True,
                       timeout=120, env=dict(os.environ, FROGSLIDER_PYTHON=exe,
                                             FS_STANDIN_LOG=str(log)))
    assert log.read_text() == exe  # the interpreter would start as that executable
    return result_lines(r)


def finder(host, lib, env, cwd=None, wine=None):
    """One instantiation through the shim's Python finder: (instantiated, status, message)."""
    cmd = [wine, host.name, lib] if wine else [str(host), lib]
    r = subprocess.run([*cmd, "--instantiate-only"], capture_output=True, text=True,
                       timeout=300, env=env, cwd=cwd)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.replace("\r\n", "\n").splitlines()
    logs = [ln.split(" ", 2)[1:] for ln in lines if ln.startswith("log ")]
    assert logs, r.stdout  # the finder always says what it did (loggingOn is on)
    status, message = logs[0]  # the finder's message comes first
    return int(lines[-1] == "instantiated 1"), int(status), message


def test_python_finder_native(tmp_path):
    """linux64: nothing usable is one fmi2Error naming each candidate; python3 on PATH is
    probed and chosen; FROGSLIDER_PYTHON wins."""
    host = compile_host("linux64", tmp_path)
    root, exe = standin_python("linux64", tmp_path)
    empty = tmp_path / "empty"
    empty.mkdir()
    log = tmp_path / "program_name.txt"
    base = {"HOME": str(tmp_path), "FS_STANDIN_LOG": str(log), **sanitizers.kept()}
    ok, st, msg = finder(host, str(tmp_path / "fmu.so"), {**base, "PATH": str(empty)})
    assert (ok, st) == (0, 3)
    assert msg.startswith("fmu: no Python with the FMU's requirements found: FROGSLIDER_PYTHON "
                          "unset; build Python: no record")
    assert "python3 on PATH: not found; python on PATH: not found." in msg
    assert "set FROGSLIDER_PYTHON" in msg and not log.exists()
    ok, st, msg = finder(host, str(tmp_path / "fmu.so"), {**base, "PATH": str(root / "bin")})
    assert (ok, st) == (1, 0)
    assert f"python3 on PATH = {exe}: chosen (Python 3.99: {exe}," in msg
    assert log.read_text() == exe


def test_shim_contract_native(native_lines):
    got = dict(ln.split() for ln in native_lines)
    # a few of the contract's lines, spelled out (the host checks every one of them)
    assert got["exitInit_in_step"] == "3" and got["doStep_before_init"] == "3"
    assert got["lastSuccessfulTime_after_failed"] == "0.1"
    assert got["freeState_double"] == "3" and got["freeState_null_ignored"] == "0"
    assert got["thread_error_calls_wrong_status"] == "0"


@pytest.fixture(scope="module")
def wine_env(tmp_path_factory):
    wine = shutil.which("wine") or shutil.which("wine64")
    if wine is None:
        pytest.skip("wine is not installed (Debian: apt-get install wine wine64)")
    if sanitizers.enabled():
        pytest.skip("wine does not start under the sanitizer preload (and win64 is not sanitized)")
    env = dict(os.environ, WINEDEBUG="-all")
    # a prefix of its own unless one is given (the first run creates it: a few seconds)
    env.setdefault("WINEPREFIX", str(tmp_path_factory.mktemp("wineprefix")))
    return wine, env


def test_shim_contract_win64_under_wine(native_lines, wine_env, tmp_path_factory):
    wine, env = wine_env
    folder = tmp_path_factory.mktemp("shim_win64")
    host = compile_host("win64", folder)
    _, exe = standin_python("win64", folder)
    log = folder / "program_name.txt"
    r = subprocess.run([wine, host.name, "fmu.dll"], cwd=folder, capture_output=True, text=True,
                       timeout=600, env=dict(env, FROGSLIDER_PYTHON=exe, FS_STANDIN_LOG=str(log)))
    assert log.read_text() == exe
    assert result_lines(r) == native_lines


def test_python_finder_win64_under_wine(wine_env, tmp_path):
    """win64 against stand-in DLLs: nothing usable is one fmi2Error naming each candidate; the
    PEP 514 registry key, then PATH, then FROGSLIDER_PYTHON (a venv: its pyvenv.cfg's home holds
    python3XY.dll, python3.dll and Lib) are found and python3XY.dll is loaded by full path."""
    wine, env = wine_env
    host = compile_host("win64", tmp_path)
    root, exe = standin_python("win64", tmp_path)
    log = tmp_path / "program_name.txt"
    env = dict(env, FS_STANDIN_LOG=str(log))
    env.pop("FROGSLIDER_PYTHON", None)

    def run(**extra):
        if log.exists():
            log.unlink()
        return finder(host, "fmu.dll", dict(env, **extra), cwd=tmp_path, wine=wine)

    ok, st, msg = run()
    assert (ok, st) == (0, 3), msg
    assert "FROGSLIDER_PYTHON unset; build Python: no record" in msg
    assert "registry (PEP 514): no Python registered; python3.exe on PATH: not found; " \
           "python.exe on PATH: not found." in msg
    key = "HKCU\\Software\\Python\\PythonCore\\3.99\\InstallPath"
    subprocess.run([wine, "reg", "add", key, "/ve", "/d", winpath(root), "/f"], env=env,
                   check=True, capture_output=True, timeout=300)
    try:
        ok, st, msg = run()
        assert (ok, st) == (1, 0), msg
        assert f"registry HKCU\\3.99 = {exe}: chosen (Python 3.99: {exe}, " \
               f"{winpath(root / 'python399.dll')})" in msg
        assert log.read_text() == exe
    finally:
        subprocess.run([wine, "reg", "delete", "HKCU\\Software\\Python", "/f"], env=env,
                       capture_output=True, timeout=300)
    ok, st, msg = run(WINEPATH=winpath(root))
    assert (ok, st) == (1, 0), msg
    assert "registry (PEP 514): no Python registered; python3.exe on PATH: not found; " \
           "python.exe on PATH = " in msg and ": chosen (Python 3.99" in msg
    venv = tmp_path / "venv"
    (venv / "Scripts").mkdir(parents=True)
    (venv / "Scripts" / "python.exe").write_bytes(b"MZ")
    (venv / "pyvenv.cfg").write_text(f"home = {winpath(root)}\nversion = 3.99.0\n")
    vexe = winpath(venv / "Scripts" / "python.exe")
    ok, st, msg = run(FROGSLIDER_PYTHON=vexe)
    assert (ok, st) == (1, 0), msg
    assert f"FROGSLIDER_PYTHON = {vexe}: chosen (Python 3.99: {vexe}, " \
           f"{winpath(root / 'python399.dll')})" in msg
    assert log.read_text() == vexe  # the venv's python: Python finds its pyvenv.cfg from it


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
