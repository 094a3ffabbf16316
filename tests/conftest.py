"""Shared fixtures and the test tiers.

Tiers (markers, set here from where a test lives; `pytest -m "not slow"` etc.):
- fmu: drives a built FMU (fmpy in process, or a host process);
- masters: co-simulation masters (libcosim, Ecos, containers, cofmupy);
- c_host: a C host process loading the FMU's binary;
- slow: long runs (the 100 C-host runs, the fuzz sequences, the parameter property test, the
  benchmark smoke run, the tests under wine).
The fast tier for work in progress: `pytest -m "not slow and not masters and not c_host"`.
The README's test command (and .ci/run) runs every tier.
"""
import hashlib
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
TESTS = Path(__file__).resolve().parent


def _native_build():
    """fmu_src/native/build.py, the C compile rule of the shim and of the tests' C hosts (loaded
    from the source tree: fmu_src is not an installed package)."""
    spec = importlib.util.spec_from_file_location("frogslider_native_build",
                                                  ROOT / "fmu_src" / "native" / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


native_build = _native_build()

# where a test lives -> its tiers (prefixes of the path relative to tests/)
TIERS = [("fmu/masters/", ("fmu", "masters")), ("fmu/test_c_host.py", ("fmu", "c_host")),
         ("fmu/test_c_host_python.py", ("fmu", "c_host")),
         ("fmu/", ("fmu",)), ("tools/test_doctor.py", ("fmu",)), ("docs/", ("fmu",)),
         ("tools/test_extremes.py::test_case_through_the_fmu", ("fmu",)),
         ("tools/test_extremes.py::test_random_inputs_via_simulate_fmu", ("fmu",)),
         ("sweep/test_sweep.py::test_sweep_through_the_fmu", ("fmu",))]
SLOW = ("test_c_host_equals_fmpy_100_runs", "test_bench_smoke_writes_the_report",
        "test_fmi_call_sequences_fuzz", "test_shim_contract_win64_under_wine",
        "test_python_finder_win64_under_wine",
        "test_any_parameter_values_never_end_the_instance")
SLOW_CASES = ("test_every_platform_steps_like_the_solver[win64]",)  # wine starts slowly


def pytest_configure(config):
    for name, text in (("fmu", "drives a built FMU"), ("masters", "co-simulation masters"),
                       ("c_host", "a C host process"), ("slow", "long runs")):
        config.addinivalue_line("markers", f"{name}: {text}")


def pytest_collection_modifyitems(items):
    for item in items:
        rel = Path(item.fspath).resolve().relative_to(TESTS).as_posix()
        node = rel + "::" + item.name
        for prefix, marks in TIERS:
            if node.startswith(prefix):
                for m in marks:
                    item.add_marker(m)
                break
        if item.name.split("[")[0] in SLOW or item.name in SLOW_CASES:
            item.add_marker("slow")


def build_fmu(tmp_path_factory, units: str, model: str) -> Path:
    """model.fmu, built by the project's own build script into a new folder."""
    out = tmp_path_factory.mktemp(f"fmu_{units}")
    subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--units", units, "--out",
                    str(out)], check=True, capture_output=True)
    fmu = out / f"{model}.fmu"
    assert fmu.is_file()
    return fmu


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory) -> Path:
    """The FMU, built once per session by the project's own build script."""
    return build_fmu(tmp_path_factory, "tau", "FrogSlider")


@pytest.fixture(scope="session")
def si_fmu_path(tmp_path_factory) -> Path:
    """FrogSliderSI.fmu, built once per session by the project's own build script."""
    return build_fmu(tmp_path_factory, "si", "FrogSliderSI")


@pytest.fixture(scope="session")
def c_host(tmp_path_factory) -> Path:
    """tests/fmu/c_host/host.c compiled by the shim's own compile rule (sanitized under the
    switch): the project's stand-in for a C master."""
    if native_build.compiler("linux64") is None:
        pytest.skip("no C compiler (gcc)")
    out = tmp_path_factory.mktemp("c_host") / "host"
    return native_build.compile_c("linux64", [TESTS / "fmu" / "c_host" / "host.c"], out,
                                  shared=False)


def cache_dir() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "frogslider" / "test-references"


@pytest.fixture(scope="session")
def reference_cache():
    """``cached(name, args, compute)``: a reference solution computed once per machine.

    The key is the arguments and the source of the independent reference solvers
    (frogslider_core/baselines/), so a change there recomputes it; results are .npz files under
    ~/.cache/frogslider/test-references (FROGSLIDER_NO_TEST_CACHE=1: always recompute)."""
    source = b"".join(p.read_bytes() for p in sorted((ROOT / "frogslider_core" / "baselines")
                                                      .glob("*.py")))

    def cached(name: str, args: dict, compute):
        key = hashlib.sha256(source + json.dumps(args, sort_keys=True).encode()).hexdigest()[:16]
        path = cache_dir() / f"{name}-{key}.npz"
        if path.is_file() and os.environ.get("FROGSLIDER_NO_TEST_CACHE") != "1":
            with np.load(path) as z:
                return {k: z[k] for k in z.files}
        result = {k: np.asarray(v) for k, v in compute().items()}
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.npz")
            np.savez(tmp, **result)
            os.replace(tmp, path)
        except OSError:  # a read-only home: compute each time
            pass
        return result
    return cached
