"""Any parameter values, through both FMUs (FrogSlider in tau, FrogSliderSI): a property test.

Hypothesis draws 1 to all parameters of an FMU and a float for each -- any float (subnormals,
+-huge, +-0, inf, nan), or a start value scaled by 10^k (valid one by one, extreme together) --
and whether they are set in one fmi2SetReal or one by one. Each example runs on a fresh instance
in a worker process (tests/fmu/param_child.py, many examples per process; a crash or a hang
fails the example): set in initialization mode, exitInitializationMode, three doSteps. Asserted:
- never fmi2Fatal, a crash or a hang;
- an fmi2Error changes nothing: the serialized FMU state and the parameters are the same, and
  the instance stays usable (start values again, then it initializes and steps; after a failed
  doStep, the outputs and fmi2LastSuccessfulTime are as before);
- where a call was accepted, the values read back bit for bit and the outputs are finite.
Seeded (derandomized: the same examples for the same command; Hypothesis also mixes in constants
of the modules loaded, so a wider run may draw others). The counts are printed (`pytest -s`).
"""
from __future__ import annotations

import collections
import json
import math
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from hypothesis import HealthCheck, given, settings, strategies as st

CHILD = Path(__file__).resolve().parent / "param_child.py"
PREFIX = "PARAM-RESULT "
# examples per FMU: ~15 s each on the 2-core machine (tau examples step longer)
EXAMPLES = {"FrogSlider": 250, "FrogSliderSI": 450}
EXAMPLE_TIMEOUT = 30.0    # the worker's own watchdog stops a call after 10 s
STEPS = 3
SPECIAL = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-300, 1e300,
           1.7976931348623157e308, -1.7976931348623157e308, math.inf, -math.inf, math.nan]


class Worker:
    """A param_child.py process serving examples; restarted after a crash or a hang."""

    def __init__(self, unzipdir: str):
        self.unzipdir = unzipdir
        self.proc = None
        self.stats = collections.Counter()

    def _start(self):
        self.proc = subprocess.Popen([sys.executable, str(CHILD), self.unzipdir],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, bufsize=1)

    def run(self, example: dict) -> dict:
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        self.stats["examples"] += 1
        self.proc.stdin.write(json.dumps(example) + "\n")
        self.proc.stdin.flush()
        deadline = time.monotonic() + EXAMPLE_TIMEOUT
        while True:
            ready, _, _ = select.select([self.proc.stdout], [], [],
                                        max(0.0, deadline - time.monotonic()))
            line = self.proc.stdout.readline() if ready else None
            if line is None or line == "":  # a hang the watchdog missed, or the worker died
                return self._lost("hang" if line is None else "crash")
            if line.startswith(PREFIX):
                res = json.loads(line[len(PREFIX):])
                if res.get("hang"):
                    return self._lost("hang", res["hang"])
                self._count(res)
                return res

    def _lost(self, what: str, detail=None) -> dict:
        self.proc.kill()
        _, err = self.proc.communicate()
        self.proc = None
        self.stats[what] += 1
        return {"violations": [{"what": what, "detail": detail, "rc": None,
                                "stderr": (err or "")[-1500:]}]}

    def _count(self, res: dict):
        for what, status, _ in res["statuses"]:
            kind = what.split("(")[0]
            self.stats[f"{kind} {'error' if status == 3 else 'ok' if status == 0 else status}"] += 1
            self.stats["fatal"] += status == 4
        self.stats["accepted"] += res["accepted"]
        self.stats["violations"] += len(res["violations"])

    def close(self):
        if self.proc is not None:
            self.proc.stdin.close()
            self.proc.wait(timeout=30)


@pytest.fixture(scope="module")
def fmus(fmu_path, si_fmu_path, tmp_path_factory):
    return {"FrogSlider": fmu_path, "FrogSliderSI": si_fmu_path}


def value_for(start: float):
    """Any float, a special one, or the start value (1 where it is 0) scaled by 10^k."""
    base = start if start != 0.0 else 1.0
    return st.one_of(st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
                     st.sampled_from(SPECIAL),
                     st.integers(-330, 330).map(lambda k: base * 10.0 ** k if k < 309
                                                else base * 1e308 * 10.0 ** (k - 308)))


def examples(md):
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    names = sorted(start)

    @st.composite
    def example(draw):
        chosen = draw(st.lists(st.sampled_from(names), min_size=1, max_size=len(names),
                               unique=True))
        values = [[n, draw(value_for(start[n]))] for n in chosen]
        return {"values": values, "split": draw(st.booleans()), "steps": STEPS}
    return example()


@pytest.mark.parametrize("model", ["FrogSlider", "FrogSliderSI"])
def test_any_parameter_values_never_end_the_instance(fmus, model, tmp_path_factory):
    unzipdir = extract(str(fmus[model]), str(tmp_path_factory.mktemp(f"param_{model}")))
    md = read_model_description(unzipdir)
    worker = Worker(unzipdir)
    t0 = time.perf_counter()
    counter = iter(range(10 ** 9))

    @settings(max_examples=EXAMPLES[model], derandomize=True, database=None, deadline=None,
              suppress_health_check=list(HealthCheck), print_blob=True)
    @given(examples(md))
    def prop(example):
        res = worker.run({"id": next(counter), **example})
        assert not res["violations"], json.dumps(res, default=str)[:3000]

    try:
        prop()
    finally:
        worker.close()
        seconds = time.perf_counter() - t0
        print(f"\n{model}: {worker.stats['examples']} examples in {seconds:.1f} s: "
              f"{dict(sorted(worker.stats.items()))}")
    # both outcomes reached: values refused one by one, settings accepted and stepped (and for
    # SI, combinations refused at exitInitializationMode)
    assert worker.stats["examples"] >= EXAMPLES[model]
    assert worker.stats["setReal error"] > 0 and worker.stats["doStep ok"] > 0
    assert model == "FrogSlider" or worker.stats["exitInit error"] > 0
