"""FrogSlider in a non-Python host: tests/c_host/host.c, a small C program that dlopens the FMU.

pythonfmu's library links no libpython (its Py_* symbols are undefined): a C host must
LD_PRELOAD the libpython of the interpreter whose numpy/scipy the FMU should use, and point the
embedded interpreter at them (PYTHONPATH; PYTHONHOME for the standard library).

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

from conftest import native_build as native
from frogslider_core.tools import doctor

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


def compile_c(src: Path, out: Path, shared=False) -> Path:
    if native.compiler("linux64") is None:
        pytest.skip("no C compiler (gcc)")
    return native.compile_c("linux64", [src], out, shared=shared)  # sanitized under the switch


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return compile_c(HERE / "host.c", tmp_path_factory.mktemp("host") / "host")


@pytest.fixture(scope="module")
def unzipdir(fmu_path, tmp_path_factory) -> Path:
    return Path(extract(str(fmu_path), str(tmp_path_factory.mktemp("c_host_fmu"))))


@pytest.fixture(scope="module")
def fmpy_zdot(fmu_path):
    r = simulate_fmu(str(fmu_path), stop_time=20.0, output_interval=0.05, output=["zdot"])
    return r["time"][1:], r["zdot"][1:]


def run(host, unzipdir, *args, extra_env=None, timeout=120):
    env = embedded_python_env()
    env.update(extra_env or {})
    return subprocess.run([str(host), str(unzipdir), *args], env=env, capture_output=True,
                          text=True, timeout=timeout)


def parse(stdout: str):
    a = np.loadtxt(stdout.splitlines(), ndmin=2)
    return a[:, 0], a[:, 1]


def shim_has_exit_fix(unzipdir: Path) -> bool:
    """Whether the FMU's status shim calls pythonfmu's finalizePythonInterpreter at exit."""
    shim = unzipdir / "binaries" / "linux64" / "FrogSlider.so"
    return b"finalizePythonInterpreter" in shim.read_bytes()


def test_c_host_equals_fmpy_100_runs(host, unzipdir, fmpy_zdot):
    """The paper scene (400 steps of 0.05) 100 times: every run exits 0 and prints fmpy's zdot."""
    t_ref, z_ref = fmpy_zdot
    assert shim_has_exit_fix(unzipdir)
    bad = []
    with ThreadPoolExecutor(max_workers=2) as pool:
        for r in pool.map(lambda _: run(host, unzipdir), range(RUNS)):
            t, z = parse(r.stdout)  # printed (and flushed) before any trouble at exit
            assert np.allclose(t, t_ref, rtol=0, atol=1e-12)
            assert np.array_equal(z, z_ref)
            if r.returncode != 0:
                bad.append((r.returncode, r.stderr.strip()[-200:]))
    assert not bad, f"{len(bad)}/{RUNS} runs failed, e.g. {bad[0]}"


def test_c_host_without_ld_preload_fails_loudly(host, unzipdir):
    """No libpython in the process: the shim reports why, and fmi2Instantiate returns NULL."""
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    r = subprocess.run([str(host), str(unzipdir), "--steps", "1"], env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 4
    assert "undefined symbol" in r.stderr and "FrogSlider_pythonfmu.so" in r.stderr


@pytest.mark.parametrize("variant", [
    [], ["--no-free"], ["--no-terminate", "--no-free"], ["--dlclose"], ["--exit", "exit"],
    ["--runs", "3"], ["--runs", "2", "--reload"],
])
def test_clean_exit_in_every_call_sequence(host, unzipdir, fmpy_zdot, variant):
    """Clean exit in every call sequence, also under the malloc stress (no tcache) that made
    pythonfmu's late write abort, with the same numbers."""
    for env in (None, NO_TCACHE):
        r = run(host, unzipdir, "--quiet", *variant, extra_env=env)
        assert r.returncode == 0, (variant, env, r.returncode, r.stderr[-300:])
        last = [float(x) for x in r.stdout.split()]
        assert last and all(x == fmpy_zdot[1][-1] for x in last)
