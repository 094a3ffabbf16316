"""The never-raise wrapper (fmu_src/fmi/never_raise.py) through the real FMUs: exceptions nobody
foresaw (OverflowError, MemoryError, SystemExit, KeyboardInterrupt, a message that is not valid
UTF-8, an __init__ failing at fmi2Reset), injected into a live instance's Python slave in a
child process (tests/fmu/never_raise_child.py), are fmi2Error naming the call and the exception,
never fmi2Fatal; the FMU state is unchanged and the instance works afterwards. And the settings
of issue 22 (the SI map overflowing) are fmi2Error naming the parameters and the quantity."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

CHILD = Path(__file__).resolve().parent / "never_raise_child.py"

# case -> what the message must say
EXPECT = {
    "setReal/OverflowError": " = 2.0): OverflowError: (34, 'range')",
    "setReal/surrogate": "ValueError: bad \\udcff byte",
    "getReal/SystemExit": "fmi2GetReal(",
    "doStep/KeyboardInterrupt": "fmi2DoStep(currentCommunicationPoint = 0.15, "
                                "communicationStepSize = 0.05): interrupted (KeyboardInterrupt)",
    "doStep/KeyboardInterrupt in the core": "doStep from t = 0.2 by 0.05: KeyboardInterrupt",
    "getFMUstate/MemoryError": "fmi2GetFMUstate: MemoryError",
    "setFMUstate/KeyboardInterrupt": "fmi2SetFMUstate: interrupted (KeyboardInterrupt)",
    "exitInit/MemoryError": "fmi2ExitInitializationMode: MemoryError",
    "reset/MemoryError in __init__": "the instance could not be created (MemoryError",
    "setupExperiment/SystemExit": "fmi2SetupExperiment(startTime = 0.0, stopTime = None, "
                                  "tolerance = None): SystemExit: 3",
}


@pytest.mark.parametrize("which", ["tau", "si"])
def test_unforeseen_exceptions_are_errors_not_fatal(fmu_path, si_fmu_path, which, tmp_path):
    ud = extract(str(fmu_path if which == "tau" else si_fmu_path), str(tmp_path / "ud"))
    r = subprocess.run([sys.executable, str(CHILD), ud], capture_output=True, text=True,
                       timeout=120)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("NEVER-RAISE ")]
    assert r.returncode == 0 and lines, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    cases = json.loads(lines[-1][len("NEVER-RAISE "):])
    assert set(cases) == set(EXPECT) - ({"setupExperiment/SystemExit"} if which == "si" else set())
    for name, c in cases.items():
        text = " | ".join(c["messages"])
        assert c["status"] == 3, (name, c)
        assert EXPECT[name] in text and "fatal" not in text.lower(), (name, text)
        assert c["unchanged"], (name, c)
        assert c["after"] == 0, (name, c)   # the same call (or a normal one) works afterwards
    assert "the call changed nothing" in " ".join(cases["doStep/KeyboardInterrupt"]["messages"])


@pytest.mark.parametrize("values, message", [
    ({"a_th": 1e-300}, "L = 0.01 m, a_th = 1e-300 m^2/s make t*^2 = (L^2/a_th)^2 > 1.8e+308 "
                       "s^2: it overflows"),
    ({"k_th": 5e-324}, "k_th = 5e-324 W/(m K) make Bi = L h_c/k_th > 1.8e+308: it overflows"),
    ({"M": 5e-324}, "M = 5e-324 kg make eps1 = 2 P* t*^2 A/(M L) > 1.8e+308: it overflows"),
    ({"x0": 1e-320}, "x0 = 1e-320 m, L = 0.01 m make z0 = x0/L = 1e-318, below 2.2e-308: it "
                     "underflows"),
])
def test_si_settings_that_overflow_the_map_are_errors_at_initialization(si_fmu_path, values,
                                                                        message, capfd):
    """Issue 22: each value is valid alone (fmi2SetReal accepts it); together they have no tau
    model: fmi2ExitInitializationMode is fmi2Error naming them, and the instance stays in
    initialization mode, usable: the start values again, and it initializes and steps."""
    md = read_model_description(str(si_fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(si_fmu_path)),
                  modelIdentifier="FrogSliderSI", instanceName="overflow")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr[k] for k in values], list(values.values()))  # each value alone is valid
    with pytest.raises(FMICallException) as e:
        s.exitInitializationMode()
    assert e.value.status == 3
    assert message in capfd.readouterr().out
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    s.setReal([vr[k] for k in values], [start[k] for k in values])
    s.exitInitializationMode()
    s.doStep(0.0, 0.05)
    s.terminate()
    s.freeInstance()
