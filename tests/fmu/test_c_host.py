"""FrogSlider in a non-Python host: tests/fmu/c_host/host.c, a small C program that dlopens the FMU.

pythonfmu's library links no libpython (its Py_* symbols are undefined). The FMU's status shim
(fmu_src/native/fmi2_python.c) finds a Python and loads its libpython globally before it loads
that library, so a C host needs no set-up: the tests below run the host from an empty
environment (`env -i PATH=/usr/bin:/bin HOME=...`), as a master started from a desktop has.
The former recipe (LD_PRELOAD=<libpython>, PYTHONHOME, PYTHONPATH) still works: a Python already
in the process is used as it is.

The exit crash: pythonfmu 0.7's library, NODELETE through its STB_GNU_UNIQUE symbols,
keeps its interpreter guard in a static std::shared_ptr that the exit handlers destroy, then its
__attribute__((destructor)) assigns to that destroyed shared_ptr from _dl_fini: a read-modify-write
of freed heap memory in every process that loaded the FMU, Python hosts included (valgrind:
"Invalid read of size 4 ... finalizePythonInterpreter ... free'd by __run_exit_handlers").
Whether that aborts ("free(): corrupted unsorted chunks") depends on the heap: it did every time
with glibc's tcache off and no fmi2FreeInstance. The status shim (fmu_src/native/) calls the
library's finalizePythonInterpreter from an exit handler that runs first; the tests below hold it
to a clean exit in every call sequence, under that malloc stress too.
"""
from __future__ import annotations

import os
import subprocess
import sysconfig
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, simulate_fmu

from frogslider_core.tools import doctor
from frogslider_core.tools.doctor import desktop_environment

HERE = Path(__file__).resolve().parent / "c_host"
RUNS = 100
# glibc without its per-thread cache: a freed chunk goes straight to the unsorted bin, where the
# late write corrupts the list pointers, so the use-after-free at exit aborts deterministically
NO_TCACHE = {"GLIBC_TUNABLES": "glibc.malloc.tcache_count=0"}
_SYSCONFIG_LOCK = threading.Lock()


def embedded_python_env() -> dict:
    """This process's environment plus what a C host needs to embed this interpreter."""
    # Python 3.11's sysconfig fills its config-vars cache unlocked at the first call: two pool
    # threads calling it at once saw None (a spurious skip) or a partial PYTHONPATH (a C host
    # without numba, other last bits). Filled here, under the lock, before any thread asks.
    with _SYSCONFIG_LOCK:
        sysconfig.get_config_vars()
    extra = doctor.embedded_environment()
    if extra is None:
        pytest.skip("this Python has no shared libpython: a C host cannot embed it")
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME", "GLIBC_TUNABLES")}
    env.update(extra, PYTHONNOUSERSITE="1")
    return env


@pytest.fixture(scope="module")
def unzipdir(fmu_path, tmp_path_factory) -> Path:
    return Path(extract(str(fmu_path), str(tmp_path_factory.mktemp("c_host_fmu"))))


@pytest.fixture(scope="module")
def fmpy_zdot(fmu_path):
    r = simulate_fmu(str(fmu_path), stop_time=20.0, output_interval=0.05, output=["zdot"])
    return r["time"][1:], r["zdot"][1:]


def run(c_host, unzipdir, *args, extra_env=None, env=None, timeout=120):
    """The host on unzipdir: in `env` as given, else with this interpreter preloaded by hand."""
    if env is None:
        env = embedded_python_env()
        env.update(extra_env or {})
    return subprocess.run([str(c_host), str(unzipdir), *args], env=env, capture_output=True,
                          text=True, timeout=timeout)


def parse(stdout: str):
    a = np.loadtxt(stdout.splitlines(), ndmin=2)
    return a[:, 0], a[:, 1]


def shim_has_exit_fix(unzipdir: Path) -> bool:
    """Whether the FMU's status shim calls pythonfmu's finalizePythonInterpreter at exit."""
    shim = unzipdir / "binaries" / "linux64" / "FrogSlider.so"
    return b"finalizePythonInterpreter" in shim.read_bytes()


def test_c_host_equals_fmpy_100_runs(c_host, unzipdir, fmpy_zdot, tmp_path):
    """The paper scene (400 steps of 0.05) 100 times from an empty environment: every run exits
    0 and prints fmpy's zdot."""
    t_ref, z_ref = fmpy_zdot
    assert shim_has_exit_fix(unzipdir)
    bad = []
    with ThreadPoolExecutor(max_workers=2) as pool:
        for r in pool.map(lambda _: run(c_host, unzipdir, env=desktop_environment(tmp_path)), range(RUNS)):
            t, z = parse(r.stdout)  # printed (and flushed) before any trouble at exit
            assert np.allclose(t, t_ref, rtol=0, atol=1e-12)
            assert np.array_equal(z, z_ref)
            if r.returncode != 0:
                bad.append((r.returncode, r.stderr.strip()[-200:]))
    assert not bad, f"{len(bad)}/{RUNS} runs failed, e.g. {bad[0]}"


@pytest.mark.parametrize("variant", [
    [], ["--no-free"], ["--no-terminate", "--no-free"], ["--dlclose"], ["--exit", "exit"],
    ["--runs", "3"], ["--runs", "2", "--reload"],
])
@pytest.mark.parametrize("setup", ["empty environment", "preloaded by hand"])
def test_clean_exit_in_every_call_sequence(c_host, unzipdir, fmpy_zdot, variant, setup, tmp_path):
    """Clean exit in every call sequence, also under the malloc stress (no tcache) that made
    pythonfmu's late write abort, with the same numbers: with the Python the shim loads, and
    with the one a user preloaded by hand (the former recipe)."""
    for stress in (None, NO_TCACHE):
        if setup == "empty environment":
            r = run(c_host, unzipdir, "--quiet", *variant, env=desktop_environment(tmp_path, **(stress or {})))
        else:
            r = run(c_host, unzipdir, "--quiet", *variant, extra_env=stress)
        assert r.returncode == 0, (variant, stress, r.returncode, r.stderr[-300:])
        last = [float(x) for x in r.stdout.split()]
        assert last and all(x == fmpy_zdot[1][-1] for x in last)
