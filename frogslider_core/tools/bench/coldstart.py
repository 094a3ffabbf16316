"""Cold start: what a fresh process pays to run the FMU, next to a trivial pythonfmu FMU that
imports numpy (the floor of the toolchain), measured side by side in alternating runs.

- ``fresh``: a new Python process runs the paper scene with fmpy's ``simulate_fmu`` (tau 0..20,
  step 0.05) -- the FMU -- or the trivial FMU over the same 400 steps; wall time of the process.
- ``empty_home``: the same with HOME and XDG_CACHE_HOME pointing at a new empty folder (a new
  user, a CI runner, a fresh container): nothing may be compiled or cached on first use.
- ``instantiate_free_ms``: instantiate -> setup -> enter/exit initialization -> terminate ->
  free of an extracted FMU in a warm process (median).
"""
from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RUN = ("from fmpy import simulate_fmu; "
       "simulate_fmu({fmu!r}, stop_time=20.0, output_interval=0.05)")


def _process(fmu: Path, env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", RUN.format(fmu=str(fmu))], env=env, check=True,
                   capture_output=True, timeout=300)
    return time.perf_counter() - t0


def _pair(frog: Path, trivial: Path, repeats: int, env_of) -> dict:
    """Alternating runs of the two FMUs (the machine's load hits both alike)."""
    times = {"frog": [], "trivial": []}
    for _ in range(repeats):
        for key, fmu in (("trivial", trivial), ("frog", frog)):
            with tempfile.TemporaryDirectory(prefix="frogslider_home_") as home:
                times[key].append(_process(fmu, env_of(home)))
    med = {k: statistics.median(v) for k, v in times.items()}
    return {**med, "ratio": med["frog"] / med["trivial"], "runs": times}


def instantiate_free(fmu: Path, cycles: int) -> float:
    """Median ms of one instantiate -> ... -> free cycle of an extracted FMU (warm process)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(fmu))
    unz = extract(str(fmu))
    out = []
    for i in range(cycles + 5):
        t0 = time.perf_counter()
        s = FMU2Slave(guid=md.guid, unzipDirectory=unz,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"c{i}")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.terminate()
        s.freeInstance()
        if i >= 5:  # the first cycles load the libraries and the FMU's code
            out.append(1e3 * (time.perf_counter() - t0))
    return statistics.median(out)


def cold_start(frog: Path, trivial: Path, repeats: int = 5, cycles: int = 50, log=print) -> dict:
    base = dict(os.environ)
    fresh = _pair(frog, trivial, repeats, lambda home: base)
    log(f"fresh process: FMU {fresh['frog']:.3f} s, trivial {fresh['trivial']:.3f} s")
    empty = _pair(frog, trivial, repeats,
                  lambda home: {**base, "HOME": home, "XDG_CACHE_HOME": str(Path(home) / ".c")})
    log(f"empty home: FMU {empty['frog']:.3f} s, trivial {empty['trivial']:.3f} s")
    return {"fresh": fresh, "empty_home": empty, "repeats": repeats, "cycles": cycles,
            "instantiate_free_ms": instantiate_free(frog, cycles),
            "trivial_instantiate_free_ms": instantiate_free(trivial, cycles)}
