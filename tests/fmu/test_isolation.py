"""The FMU in a host process: no memory growth over instantiate/free cycles, no sys.path
growth, a cheap instantiate, and each FMU running the code it carries -- two FMUs named
FrogSlider with different code in one process, a host that imported (and patched) another
frogslider_core, and the slave class loaded under the FMU's build id."""
from __future__ import annotations

import gc
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from conftest import ROOT
from frogslider_core.tools import sanitizers

RESULT = "ISOLATION-RESULT "
OUTPUTS = ["z", "zdot", "p", "theta", "theta_center", "friction"]
STOP = 5.0


def run_child(code: str, timeout: float = 300.0) -> dict:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=timeout, cwd=str(ROOT.parent))
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith(RESULT)]
    assert r.returncode == 0 and lines, f"rc {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
    return json.loads(lines[-1][len(RESULT):])


# ---------------------------------------------------------------- memory and sys.path
CYCLES_CODE = r"""
import json, os, resource, statistics, sys, time
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = {fmu!r}
ud = extract(fmu, {tmp!r})
md = read_model_description(ud)
s = FMU2Slave(guid=md.guid, unzipDirectory=ud, modelIdentifier="FrogSlider", instanceName="m")
page = os.sysconf("SC_PAGE_SIZE")
def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * page
def cycle():
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 0.05)
    s.terminate()
    s.fmi2FreeInstance(s.component)   # (fmpy's freeInstance also unloads the library)
rss_at, paths = {{}}, []
for i in range({cycles}):
    cycle()
    if i == 0:
        path0 = list(sys.path)
    if list(sys.path) != path0:
        paths.append((i, [p for p in sys.path if p not in path0]))
    if i + 1 in (1, {warmup}, {cycles} // 2, {cycles}):
        rss_at[i + 1] = rss()
# instantiate -> free, warm
times = []
for i in range({timed}):
    t = time.perf_counter()
    s.instantiate()
    s.fmi2FreeInstance(s.component)
    times.append(time.perf_counter() - t)
print({result!r} + json.dumps({{"rss": rss_at, "paths": paths[:5], "n_path_changes": len(paths),
      "maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
      "inst_free_median": statistics.median(times) if times else None,
      "inst_free_min": min(times, default=None),
      "inst_free_p90": sorted(times)[int(0.9 * len(times))] if times else None}}))
"""

# the growth is taken over cycles 300..1000: from 50 to 300 the allocator's arenas still grow in
# steps, and the same build measured 1.6 or 2.2 KB/cycle there from run to run (1.62-1.64 after 300)
CYCLES, WARMUP, TIMED = 1000, 300, 200
# the sanitized build (docs/sanitizers.md) holds freed memory in ASan's quarantine, pads every
# block with redzones and runs 2-3 times slower: resident memory and times mean nothing there
NOT_UNDER_SANITIZERS = pytest.mark.skipif(
    sanitizers.enabled(), reason="under the sanitizers: ASan's quarantine and redzones make "
                                 "resident memory and timings meaningless")


@pytest.fixture(scope="module")
def cycles(fmu_path, tmp_path_factory):
    code = CYCLES_CODE.format(fmu=str(fmu_path), tmp=str(tmp_path_factory.mktemp("cycles")),
                              cycles=CYCLES, warmup=WARMUP, timed=TIMED, result=RESULT)
    r = run_child(code)
    rss = {int(k): v for k, v in r["rss"].items()}
    r["growth_per_cycle"] = (rss[CYCLES] - rss[WARMUP]) / (CYCLES - WARMUP)
    print(f"\nisolation: RSS after 1 / {WARMUP} / {CYCLES // 2} / {CYCLES} cycles: "
          + " / ".join(f"{rss[k] / 2**20:.2f} MiB" for k in sorted(rss))
          + f"; growth after the warm-up {r['growth_per_cycle']:.0f} B/cycle; "
          f"sys.path changes {r['n_path_changes']}; instantiate+free median "
          f"{r['inst_free_median'] * 1e3:.2f} ms (min {r['inst_free_min'] * 1e3:.2f}, p90 "
          f"{r['inst_free_p90'] * 1e3:.2f})")
    return r


@NOT_UNDER_SANITIZERS
def test_no_memory_growth_over_1000_cycles(cycles):
    """<= 2 KB of resident memory per instantiate .. freeInstance cycle (what is left is
    pythonfmu 0.7's own: the strings and lists its class lookup never releases). Found at
    ~22 KB/cycle: the entry module defined a class at every instantiation, and the instance's
    reference cycles kept the core's C memory until the next garbage collection."""
    assert cycles["growth_per_cycle"] <= 2048, cycles


def test_sys_path_unchanged_over_1000_cycles(cycles):
    assert cycles["n_path_changes"] == 0, cycles["paths"]


@NOT_UNDER_SANITIZERS
def test_instantiate_free_is_cheap(cycles):
    # goal <= 10 ms (target 2 ms): a warm process, the FMU extracted once
    assert cycles["inst_free_median"] <= 0.010, cycles


# ---------------------------------------------------------------- code isolation
RUN_CODE = r"""
import json
from fmpy import simulate_fmu
def run(fmu):
    r = simulate_fmu(fmu, stop_time={stop}, output_interval=0.05, output={outputs!r})
    return {{n: [float(x) for x in r[n]] for n in {outputs!r}}}
"""


def runs_in_one_process(fmus: list[str], prelude: str = "") -> list[dict]:
    code = RUN_CODE.format(stop=STOP, outputs=OUTPUTS) + prelude + \
        f"\nprint({RESULT!r} + json.dumps([run(f) for f in {fmus!r}]))\n"
    return run_child(code)


@pytest.fixture(scope="module")
def fmu_b(tmp_path_factory):
    """FrogSlider.fmu built from a copy of the repository whose default eps1 is 700."""
    tmp = tmp_path_factory.mktemp("repo_b")
    repo = tmp / "repo"
    shutil.copytree(ROOT, repo, ignore=shutil.ignore_patterns(
        ".git", ".venv", "dist", "out", "__pycache__", ".pytest_cache", ".hypothesis"))
    params = repo / "frogslider_core" / "model" / "parameters.py"
    text = params.read_text()
    assert text.count("eps1: float = 800.0") == 1
    params.write_text(text.replace("eps1: float = 800.0", "eps1: float = 700.0"))
    out = tmp / "out"
    r = subprocess.run([sys.executable, str(repo / "build_fmu.py"), "--units", "tau", "--out",
                        str(out)], capture_output=True, text=True, cwd=str(repo))
    assert r.returncode == 0, r.stderr[-3000:]
    fmu = out / "FrogSlider.fmu"
    md = read_model_description(str(fmu))
    assert float({v.name: v for v in md.modelVariables}["eps1"].start) == 700.0
    return fmu


def test_two_frogslider_fmus_with_different_code_in_one_process(fmu_path, fmu_b):
    a, b = str(fmu_path), str(fmu_b)
    fresh_a = runs_in_one_process([a])[0]
    fresh_b = runs_in_one_process([b])[0]
    assert fresh_a != fresh_b  # the two builds do compute different numbers
    got_a1, got_b, got_a2 = runs_in_one_process([a, b, a])
    assert got_a1 == fresh_a
    assert got_b == fresh_b
    assert got_a2 == fresh_a


PATCH_CORE = r"""
import frogslider_core
import frogslider_core.solver.stepper as stepper
assert frogslider_core.__file__.startswith({root!r}), frogslider_core.__file__
stepper.LTOL_FACTOR = 1.0
def broken(self, *args, **kwargs):
    raise RuntimeError("the host's patched frogslider_core ran")
frogslider_core.FrogSlider.advance = broken
frogslider_core.FrogSlider.advance_batch = broken
frogslider_core.FrogSlider.outputs = broken
"""


def test_host_with_another_frogslider_core_imported_and_patched(fmu_path):
    fmu = str(fmu_path)
    clean = runs_in_one_process([fmu])[0]
    patched = runs_in_one_process([fmu], prelude=PATCH_CORE.format(root=str(ROOT)))[0]
    assert patched == clean


def test_the_fmu_runs_its_own_code_under_its_build_id(fmu_path, tmp_path):
    import frogslider_core  # the host has the repository's core imported too
    ud = extract(str(fmu_path), str(tmp_path / "ud"))
    build = json.loads((Path(ud) / "resources" / "frogslider_fmu.json").read_text())["build"]
    md = read_model_description(ud)
    s = FMU2Slave(guid=md.guid, unzipDirectory=ud, modelIdentifier="FrogSlider",
                  instanceName="own-code")
    s.instantiate()
    try:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.doStep(0.0, 0.05)
        gc.collect()
        slaves = [o for o in gc.get_objects()
                  if isinstance(o, object) and not isinstance(o, type)
                  and any(c.__name__ == "Fmi2Slave" for c in type(o).__mro__[1:])
                  and getattr(o, "instance_name", None) == "own-code"]
        assert slaves, "no Python slave instance found"
        for o in slaves:
            mod = type(o).__module__
            assert mod.startswith(f"_frogslider_fmu_{build}."), mod
            assert not mod.startswith("frogslider_core"), mod
            core = o._core
            assert type(core).__module__.startswith(f"_frogslider_fmu_{build}.frogslider_core."), \
                type(core).__module__
            assert type(core) is not frogslider_core.FrogSlider
        s.terminate()
    finally:
        s.fmi2FreeInstance(s.component)
