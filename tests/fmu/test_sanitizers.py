"""The sanitizer tier (frogslider_core/tools/sanitizers.py, docs/sanitizers.md) can fail, runs
sanitized code, and the FMU leaks nothing allocated in the project's C.

- A deliberately faulty C file (tests/fmu/native/sanitizer_faults.c), built with the tier's
  flags and called from a Python child whose stderr and exit status are thrown away: the tier's
  detector (``sanitizers.reports`` on its log folder) still finds ASan's and UBSan's reports.
- Under the switch (the tier): this process and the FMU under test are sanitized.
- Under the switch: one LeakSanitizer run of 300 instantiate .. free cycles of the FMU through
  its status shim (PYTHONMALLOC=malloc, so that Python's objects are malloc blocks LSan sees).
"""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from frogslider_core.solver import cstepper
from frogslider_core.tools import doctor, sanitizers
from test_isolation import CYCLES_CODE, RESULT

CYCLES, WARMUP = 300, 50  # test_isolation's cycle: the leaks' stacks, not the memory

FAULTS = Path(__file__).resolve().parent / "native" / "sanitizer_faults.c"
TIER_ONLY = pytest.mark.skipif(not sanitizers.enabled(), reason="the sanitized build only "
                               "(FROGSLIDER_SANITIZE=1: python -m frogslider_core.tools.sanitizers)")


@pytest.fixture(scope="module")
def faults(tmp_path_factory) -> Path:
    try:
        sanitizers.runtime()
    except RuntimeError as e:
        pytest.skip(str(e))
    out = tmp_path_factory.mktemp("faults") / "faults.so"
    subprocess.run(["gcc", "-shared", "-fPIC", *cstepper.SANITIZER_FLAGS, "-o", str(out),
                    str(FAULTS)], check=True, capture_output=True, text=True)
    return out


def call_quietly(lib: Path, call: str, log_dir: Path) -> None:
    """``call`` on the library in a Python child under the tier's environment, its output and
    exit status discarded (as a careless test would)."""
    code = f"import ctypes, sys; lib = ctypes.CDLL(sys.argv[1]); print(lib.{call})"
    subprocess.run([sys.executable, "-c", code, str(lib)], env=sanitizers.environment(log_dir),
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=120)


@pytest.mark.parametrize("call, report", [
    ("heap_overflow(24)", "AddressSanitizer: heap-buffer-overflow"),
    ("signed_overflow(2147483647)", "runtime error: signed integer overflow"),
    ("float_cast_overflow(ctypes.c_double(1e300))",
     "runtime error: 1e+300 is outside the range of representable values of type 'int'"),
])
def test_a_swallowed_report_still_fails_the_tier(faults, tmp_path, call, report):
    call_quietly(faults, call, tmp_path)
    found = sanitizers.reports(tmp_path)
    assert len(found) == 1, [p.name for p in tmp_path.iterdir()]
    text = found[0].read_text()
    assert report in text and "sanitizer_faults.c" in text, text[:3000]


def test_the_control_reports_nothing(faults, tmp_path):
    call_quietly(faults, "fine(7)", tmp_path)
    assert sanitizers.reports(tmp_path) == []


@TIER_ONLY
def test_the_tier_runs_sanitized_code(fmu_path, tmp_path):
    maps = Path("/proc/self/maps").read_text()
    assert "libasan.so" in maps and "libubsan.so" in maps
    with zipfile.ZipFile(fmu_path) as z:
        z.extractall(tmp_path)
    # the stepper this process loaded, the FMU's shim and the FMU's stepper
    for lib in (Path(cstepper.load()._name), tmp_path / "binaries/linux64/FrogSlider.so",
                tmp_path / "resources/frogslider_fmu/frogslider_core/solver/fsstep-linux64.so"):
        needed, _ = doctor.elf_dynamic(lib)
        assert any(n.startswith("libasan.so") for n in needed), (lib, needed)


@TIER_ONLY
def test_no_leak_in_the_projects_c_over_300_instantiate_free_cycles(fmu_path, tmp_path):
    """LeakSanitizer at the exit of a Python host after 300 of test_isolation's cycles (instantiate
    .. doStep .. free): no leak whose stack passes through the project's C (the shim, the
    stepper), and none that grows with the cycles (a per-cycle leak shows as one stack with
    >= 300 objects). What lsan.supp holds back is pythonfmu's constructor (~650 B per
    instantiation)."""
    logs = tmp_path / "lsan"
    env = sanitizers.environment(logs, leaks=True)
    env["PYTHONMALLOC"] = "malloc"
    code = CYCLES_CODE.format(fmu=str(fmu_path), tmp=str(tmp_path / "ud"), cycles=CYCLES,
                              warmup=WARMUP, timed=0, result=RESULT)
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=600)
    assert RESULT in r.stdout, r.stderr[-3000:]
    found = sanitizers.reports(logs)
    assert len(found) == 1, [p.name for p in logs.iterdir()]
    report = found[0].read_text()
    assert "ERROR: LeakSanitizer" in report or "Suppressions used" in report, report[:3000]
    leaks = sanitizers.leaks(report)
    held = sanitizers.suppressed(report)
    print(f"\nLeakSanitizer after the cycles: {sum(k.bytes for k in leaks)} B in "
          f"{sum(k.objects for k in leaks)} objects reported, "
          f"{sum(k.bytes for k in leaks if k.in_project_c)} B of them through the project's C; "
          "suppressed: " + ", ".join(f"{t} {b} B in {n} objects" for t, (n, b) in held.items()))
    ours = [k for k in leaks if k.in_project_c]
    assert not ours, "\n\n".join("\n".join(k.frames) for k in ours)
    growing = [k for k in leaks if k.objects >= CYCLES]
    assert not growing, "\n\n".join(f"{k.bytes} B in {k.objects}\n" + "\n".join(k.frames)
                                    for k in growing)
    # the suppression matched what it is there for, and nothing else is held back
    assert set(held) == {"PySlaveInstance::PySlaveInstance"}, held
    assert held["PySlaveInstance::PySlaveInstance"][0] >= CYCLES


def test_child_processes_keep_the_sanitizer_preload(monkeypatch):
    """The doctor's probes and the C hosts' environment strip LD_PRELOAD but keep the sanitizer
    runtime, first: a sanitized FMU or host does not start without it ("ASan runtime does not
    come first")."""
    asan, ubsan = "/usr/lib/x86_64-linux-gnu/libasan.so.8", "/usr/lib/x86_64-linux-gnu/libubsan.so.1"
    helper = f"/tmp/logs/{sanitizers.LOG_HELPER_SO}"
    monkeypatch.setenv("LD_PRELOAD", f"{asan} {ubsan}:{helper} /opt/other/libfoo.so")
    assert sanitizers.preloaded() == [asan, ubsan, helper]
    assert doctor._clean_env()["LD_PRELOAD"] == f"{asan} {ubsan} {helper}"
    embedded = doctor.embedded_environment()
    if embedded is not None:  # a shared libpython: after the runtime
        assert embedded["LD_PRELOAD"].split()[:3] == [asan, ubsan, helper]
        assert "libpython" in embedded["LD_PRELOAD"].split()[3]
    monkeypatch.setenv("LD_PRELOAD", "/opt/other/libfoo.so")
    assert sanitizers.preloaded() == [] and "LD_PRELOAD" not in doctor._clean_env()
