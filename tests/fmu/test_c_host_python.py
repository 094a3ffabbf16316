"""Any master, no set-up: the status shim finds and loads the embedded Python in a C host.

The host (tests/fmu/c_host/host.c) runs from an empty environment (`env -i PATH=/usr/bin:/bin
HOME=...`): no LD_PRELOAD, PYTHONHOME or PYTHONPATH. The shim's order (fmu_src/native/
fmi2_python.c): a Python already in the process; FROGSLIDER_PYTHON; the Python that built the
FMU (resources/frogslider_python.txt); python3, then python, on PATH. The first with a shared
libpython, its standard library and numpy wins; none usable is one fmi2Error message naming
each candidate, fmi2Instantiate returns NULL, and the host goes on.

Pythons with and without numpy are made here as venvs without pip (nothing is downloaded): a
venv sees numpy through a .pth file naming this interpreter's site folders, a bare one sees none.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, simulate_fmu

from frogslider_core.tools import doctor
from frogslider_core.tools.doctor import desktop_environment

ROOT = Path(__file__).resolve().parents[2]
SI_STEP = 0.847457627  # FrogSliderSI's DefaultExperiment stepSize


if doctor.embedded_environment() is None:
    pytest.skip("this Python has no shared libpython: a C host cannot embed it",
                allow_module_level=True)


def make_python(where: Path, with_numpy: bool, pth: str = "") -> Path:
    """A venv without pip at `where`: with numpy (this interpreter's site folders through a
    .pth file) or without; `pth` adds lines to that file (an `import` line runs at start-up)."""
    venv.EnvBuilder(with_pip=False, symlinks=True).create(where)
    site = Path(subprocess.run([str(where / "bin" / "python"), "-c",
                                "import sysconfig;print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    lines = [pth] if pth else []
    if with_numpy:
        lines += [p for p in sys.path[1:] if p and os.path.isdir(p) and "site-packages" in p]
        lines.append(str(ROOT))
    (site / "frogslider_test.pth").write_text("\n".join(lines) + "\n")
    return where / "bin" / "python"


def run(c_host, unzipdir, env, *args, timeout=120):
    return subprocess.run([str(c_host), str(unzipdir), *args], env=env, capture_output=True,
                          text=True, timeout=timeout)


def values(stdout: str):
    a = np.loadtxt(stdout.splitlines(), ndmin=2)
    return a[:, 0], a[:, 1:]


@pytest.fixture(scope="module")
def tau_dir(fmu_path, tmp_path_factory) -> Path:
    return Path(extract(str(fmu_path), str(tmp_path_factory.mktemp("tau"))))


@pytest.fixture(scope="module")
def si_dir(si_fmu_path, tmp_path_factory) -> Path:
    return Path(extract(str(si_fmu_path), str(tmp_path_factory.mktemp("si"))))


CASES = {  # model: (fixture, output, steps, dt)
    "FrogSlider": ("tau_dir", "zdot", 400, 0.05),
    "FrogSliderSI": ("si_dir", "x", 400, SI_STEP),
}


@pytest.mark.parametrize("model", list(CASES))
def test_both_fmus_from_an_empty_environment_equal_fmpy(request, c_host, model, tmp_path,
                                                         fmu_path, si_fmu_path):
    """No set-up: the host runs each FMU as it runs a C FMU, and prints what fmpy reads."""
    fixture, output, steps, dt = CASES[model]
    unzipdir = request.getfixturevalue(fixture)
    fmu = fmu_path if model == "FrogSlider" else si_fmu_path
    ref = simulate_fmu(str(fmu), stop_time=steps * dt, output_interval=dt, output=[output])
    r = run(c_host, unzipdir, desktop_environment(tmp_path), "--model", model, "--output", output,
            "--steps", str(steps), "--dt", repr(dt))
    assert r.returncode == 0, r.stderr[-500:]
    assert r.stderr == ""  # loggingOn is off: the choice is not logged
    t, z = values(r.stdout)
    assert np.allclose(t, ref["time"][1:], rtol=0, atol=1e-9)
    assert np.max(np.abs(z[:, 0] - ref[output][1:])) <= 1e-12 * max(1.0, np.max(np.abs(z)))


def test_50_cycles_and_two_live_instances(c_host, tau_dir, tmp_path):
    """50 instantiate -> free cycles in one process, then two live instances side by side:
    the same numbers every time, a clean exit."""
    r = run(c_host, tau_dir, desktop_environment(tmp_path), "--quiet", "--runs", "50")
    assert r.returncode == 0, r.stderr[-500:]
    last = [float(x) for x in r.stdout.split()]
    assert len(last) == 50 and len(set(last)) == 1
    r2 = run(c_host, tau_dir, desktop_environment(tmp_path), "--instances", "2")
    assert r2.returncode == 0, r2.stderr[-500:]
    _, z = values(r2.stdout)
    assert z.shape[1] == 2 and np.array_equal(z[:, 0], z[:, 1]) and z[-1, 0] == last[0]


def test_the_choice_goes_to_the_logger(c_host, tau_dir, tmp_path):
    """With loggingOn the shim logs which Python it took and the steps before it."""
    r = run(c_host, tau_dir, desktop_environment(tmp_path), "--quiet", "--log")
    assert r.returncode == 0, r.stderr[-500:]
    line = next(ln for ln in r.stderr.splitlines() if "embedded interpreter" in ln)
    assert "FROGSLIDER_PYTHON unset" in line
    assert f"build Python {sys.executable}: chosen" in line


@pytest.fixture(scope="module")
def deleted_venv_fmu(c_host, tmp_path_factory) -> Path:
    """FrogSlider built by a venv that is then deleted (extracted)."""
    tmp = tmp_path_factory.mktemp("deleted")
    py = make_python(tmp / "buildvenv", with_numpy=True)
    out = tmp / "dist"
    subprocess.run([str(py), str(ROOT / "build_fmu.py"), "--units", "tau", "--out", str(out)],
                   check=True, capture_output=True, cwd=tmp)
    shutil.rmtree(tmp / "buildvenv")
    return Path(extract(str(out / "FrogSlider.fmu"), str(tmp / "unzipped")))


def test_fmu_from_a_deleted_venv_takes_python3_on_path(c_host, deleted_venv_fmu, tau_dir, tmp_path):
    record = (deleted_venv_fmu / "resources" / "frogslider_python.txt").read_text()
    assert "buildvenv/bin/python" in record
    withnp = make_python(tmp_path / "withnp", with_numpy=True)
    r = run(c_host, deleted_venv_fmu, desktop_environment(tmp_path, f"{withnp.parent}:/usr/bin:/bin"),
            "--quiet", "--log")
    assert r.returncode == 0, r.stderr[-800:]
    line = next(ln for ln in r.stderr.splitlines() if "embedded interpreter" in ln)
    assert "buildvenv/bin/python: missing" in line
    assert f"python3 on PATH = {withnp.parent}/python3: chosen" in line
    ref = run(c_host, tau_dir, desktop_environment(tmp_path), "--quiet")
    assert r.stdout == ref.stdout


def test_no_usable_python_is_one_error_and_the_host_goes_on(c_host, deleted_venv_fmu, tmp_path):
    """Only a Python without numpy on PATH: fmi2Instantiate returns NULL after one fmi2Error
    message naming each candidate and what to do; no crash, no exit of the host."""
    bare = make_python(tmp_path / "bare", with_numpy=False)
    r = run(c_host, deleted_venv_fmu, desktop_environment(tmp_path, f"{bare.parent}:/usr/bin:/bin"),
            "--steps", "1")
    assert r.returncode == 4, (r.returncode, r.stderr)  # the host's own "NULL" code, no signal
    errors = [ln for ln in r.stderr.splitlines() if "status 3" in ln]
    assert len(errors) == 1
    msg = errors[0]
    assert "FrogSlider: no Python with numpy found: FROGSLIDER_PYTHON unset; " in msg
    assert "buildvenv/bin/python: missing" in msg
    assert f"python3 on PATH = {bare.parent}/python3: no numpy" in msg
    assert "Install numpy" in msg and "FROGSLIDER_PYTHON" in msg.split("found:")[1]
    assert "host: fmi2Instantiate returned NULL" in r.stderr


def test_frogslider_python_wins_and_its_venv_is_started(c_host, tau_dir, tmp_path):
    """FROGSLIDER_PYTHON beats the (usable) build Python, and the interpreter starts as that
    venv: its .pth files run with its sys.prefix."""
    marker = tmp_path / "marker.txt"
    pth = ("import os, sys; p = os.environ.get('FS_MARKER'); "
           "p and open(p, 'w').write(sys.prefix + '|' + sys.executable)")
    user = make_python(tmp_path / "user", with_numpy=True, pth=pth)
    env = desktop_environment(tmp_path, FROGSLIDER_PYTHON=str(user), FS_MARKER=str(marker))
    r = run(c_host, tau_dir, env, "--quiet", "--log")
    assert r.returncode == 0, r.stderr[-800:]
    assert f"FROGSLIDER_PYTHON = {user}: chosen" in r.stderr
    prefix, exe = marker.read_text().split("|")
    assert Path(prefix) == tmp_path / "user" and Path(exe) == user
    assert "PYTHONHOME" not in env and "PYTHONPATH" not in env


@pytest.mark.parametrize("value", ["/nonexistent/python", "bare"])
def test_frogslider_python_naming_nothing_usable_is_reported(c_host, tau_dir, tmp_path, value):
    """A set FROGSLIDER_PYTHON decides: an unusable one is an error naming it and why, not a
    reason to take another Python."""
    exe = str(make_python(tmp_path / "bare", with_numpy=False)) if value == "bare" else value
    r = run(c_host, tau_dir, desktop_environment(tmp_path, FROGSLIDER_PYTHON=exe), "--steps", "1")
    assert r.returncode == 4
    why = "missing" if value != "bare" else "no numpy"
    assert f"not usable: FROGSLIDER_PYTHON = {exe}: {why}" in r.stderr


def test_pythonfmu_deploy_convention(c_host, fmu_path, tmp_path):
    """`pythonfmu deploy -f FMU` installs resources/requirements.txt into the current Python;
    a C host then finds that Python on PATH, also for an FMU built elsewhere (no record)."""
    fmu = tmp_path / "FrogSlider.fmu"
    shutil.copy(fmu_path, fmu)
    r = subprocess.run([sys.executable, "-m", "pythonfmu", "deploy", "-f", str(fmu)],
                       capture_output=True, text=True, env={**os.environ, "PIP_NO_INDEX": "1"})
    assert r.returncode == 0, r.stderr[-500:]
    unzipdir = Path(extract(str(fmu), str(tmp_path / "unzipped")))
    (unzipdir / "resources" / "frogslider_python.txt").unlink()  # as if built on another machine
    bindir = Path(sys.executable).parent
    r = run(c_host, unzipdir, desktop_environment(tmp_path, f"{bindir}:/usr/bin:/bin"), "--quiet", "--log")
    assert r.returncode == 0, r.stderr[-800:]
    assert "build Python: no record" in r.stderr
    assert f"python3 on PATH = {bindir}/python3: chosen" in r.stderr
