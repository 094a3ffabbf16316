"""`frogslider doctor [FMU]`: the host checklist on the built FMU and on a Python without numpy."""
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

import frogslider_core
from frogslider_core.tools import doctor
from frogslider_core.cli import main


def run_cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "frogslider_core.cli", "doctor", *args],
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, **(env or {})})


@pytest.fixture(scope="module")
def bare_python(tmp_path_factory) -> Path:
    """A fresh venv without pip: no numpy, scipy or fmpy."""
    d = tmp_path_factory.mktemp("bare") / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(d)], check=True,
                   capture_output=True)
    exe = d / "bin" / "python"
    assert subprocess.run([str(exe), "-c", "import numpy"], capture_output=True).returncode != 0
    return exe


def test_doctor_passes_on_the_built_fmu(fmu_path, capsys):
    assert main(["doctor", str(fmu_path)]) == 0
    out = capsys.readouterr().out
    assert "[FAIL]" not in out and "all checks passed" in out
    lib = Path(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME"))
    if sysconfig.get_config_var("Py_ENABLE_SHARED"):
        assert f"LD_PRELOAD={lib}" in out
    assert "links no libpython" in out and "Python C-API symbols" in out
    assert f"frogslider_core {frogslider_core.__version__}" in out and "(from the FMU's resources)" in out
    assert "numpy>=1.24:" in out and "scipy" not in out.split("requirements")[-1]
    assert "smoke test (fmpy)" in out and "zdot = " in out
    # a C/C++ host needs no set-up: the shim's own choice, the by-hand line only as a fallback
    assert "the Python the FMU's shim will embed: " in out
    assert "would be chosen" in out and "fallback, not needed" in out
    assert "imports as a C/C++ host sees them" in out


def test_doctor_says_a_c_host_would_find_no_python(fmu_path, bare_python):
    """FROGSLIDER_PYTHON naming a Python without numpy: the C/C++ host check fails, with the
    shim's own message."""
    r = run_cli(str(fmu_path), "--no-smoke", env={"FROGSLIDER_PYTHON": str(bare_python)})
    assert r.returncode == 1
    assert "[FAIL] C/C++ host (no set-up): the Python the FMU's shim will embed: none usable" \
        in r.stdout
    assert f"FROGSLIDER_PYTHON = {bare_python}: no numpy" in r.stdout


def test_doctor_reports_a_python_without_numpy(fmu_path, bare_python):
    r = run_cli(str(fmu_path), "--python", str(bare_python))
    assert r.returncode == 1, r.stdout + r.stderr
    assert f"Python the FMU will use: {bare_python}" in r.stdout
    assert "numpy: MISSING - ModuleNotFoundError: No module named 'numpy'" in r.stdout
    assert "pythonfmu would fail at fmi2Instantiate" in r.stdout
    assert "numpy>=1.24: not installed" in r.stdout
    assert "fmpy is not importable" in r.stdout
    assert "check(s) failed" in r.stdout


def test_doctor_python_from_the_environment(fmu_path, bare_python):
    r = run_cli(str(fmu_path), "--no-smoke", env={doctor.PYTHON_ENV: str(bare_python)})
    assert r.returncode == 1
    assert "No module named 'numpy'" in r.stdout and "smoke test" not in r.stdout


def test_doctor_missing_fmu(tmp_path, capsys):
    assert main(["doctor", str(tmp_path / "nope.fmu")]) == 1
    out = capsys.readouterr().out
    assert "[FAIL]" in out and "not found" in out


def test_doctor_not_a_pythonfmu_fmu(tmp_path, capsys):
    import zipfile
    fmu = tmp_path / "Other.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", '<fmiModelDescription fmiVersion="2.0" guid="x">'
                   '<CoSimulation modelIdentifier="Other"/></fmiModelDescription>')
    assert main(["doctor", str(fmu)]) == 1
    assert "not a pythonfmu FMU" in capsys.readouterr().out


def test_elf_reader_agrees_with_the_shim(fmu_path, tmp_path):
    import zipfile
    with zipfile.ZipFile(fmu_path) as z:
        z.extract("binaries/linux64/FrogSlider_pythonfmu.so", tmp_path)
    needed, undefined = doctor.elf_dynamic(tmp_path / "binaries/linux64/FrogSlider_pythonfmu.so")
    assert "libc.so.6" in needed and not any(n.startswith("libpython") for n in needed)
    assert {"Py_Initialize", "PyGILState_Ensure", "Py_IsInitialized"} <= set(undefined)
