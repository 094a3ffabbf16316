"""FrogSliderSI (SPEC §10) against FrogSlider (SPEC §9): the same core behind both, so the SI FMU
equals the tau FMU with mapped inputs, outputs and time; its declared units, ranges and nominals;
bad SI input is fmi2Error naming the variable, its value and its unit, with the state kept."""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from frogslider_core.model.si import PlateSI
from frogslider_core.tools.fmu_run import FmuSlave

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmus(fmu_path, si_fmu_path):
    return fmu_path, si_fmu_path


CASES = {
    "default_plate": ({}, lambda k, p: (9.31e4, p.T_ref + 5.0)),
    "paper_mass": ({"M": 2.388e7}, lambda k, p: (9.31e4, p.T_ref + 5.0)),
    "jumps": ({"M": 2.388e7}, lambda k, p: ((9.31e4, 1.2e5, 6e4)[(k // 40) % 3],
                                            p.T_ref + (5.0, 2.0, 8.0, -3.0)[(k // 25) % 4])),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_si_fmu_is_the_tau_fmu_mapped(fmus, case):
    tau_fmu, si_fmu = fmus
    si_values, inputs = CASES[case]
    plate = PlateSI(**si_values)
    P = plate.parameters().to_dict()
    si = FmuSlave(si_fmu, "si", start=si_values)
    tau = FmuSlave(tau_fmu, "tau", start=P)
    dt = 0.05 * plate.t_star
    worst = 0.0
    for k in range(200):
        F, T_amb = inputs(k, plate)
        si.set(F=F, T_amb=T_amb)
        tau.set(h_F=plate.h_F(F), h_T=plate.h_T(T_amb))
        si.step(dt)
        tau.step(plate.tau(dt))
        a = si.reals("v", "x", "P", "T_face", "T_center", "F_friction")
        b = plate.to_si(tau.reals("zdot", "z", "p", "theta", "theta_center", "friction"))
        for n, x in a.items():
            worst = max(worst, abs(x - b[n]) / max(1e-300, abs(b[n]), 1e-12 * abs(plate.T_ref)
                                                  if n.startswith("T") else abs(b[n])))
        assert si.s.getBoolean([si.vr["stuck"]]) == tau.s.getBoolean([tau.vr["stuck"]])
    assert worst <= 1e-12, worst
    si.free()
    tau.free()


def test_model_descriptions_declare_units_ranges_and_nominals(fmus):
    tau_fmu, si_fmu = fmus
    md = read_model_description(str(si_fmu))
    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert units["N"].kg == 1 and units["N"].m == 1 and units["N"].s == -2
    assert units["Pa"].kg == 1 and units["Pa"].m == -1 and units["Pa"].s == -2
    assert units["W/(m.K)"].K == -1 and units["m/s"].s == -1
    by = {v.name: v for v in md.modelVariables}
    expect = {"F": "N", "T_amb": "K", "v": "m/s", "x": "m", "P": "Pa", "T_face": "K",
              "T_center": "K", "F_friction": "N", "L": "m", "E": "Pa", "nu": "1",
              "alpha_th": "1/K", "k_th": "W/(m.K)", "a_th": "m2/s", "h_c": "W/(m2.K)",
              "M": "kg", "A": "m2", "T_ref": "K", "v_s": "m/s", "f_v": "s/m", "x0": "m"}
    for name, unit in expect.items():
        assert by[name].unit == unit, name
    assert float(by["nu"].max) == 0.5 and "< 0.5" in by["nu"].description
    assert float(by["L"].min) == 0.0 and "(> 0)" in by["L"].description
    assert float(by["E"].nominal) == 1e11 and float(by["P"].nominal) == 1e7
    assert float(by["M"].start) == 1.57 and float(by["F"].start) == 9.31e4
    assert md.license and md.copyright and md.coSimulation.canGetAndSetFMUstate
    assert {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}[
        "F_friction"] == ["F"]
    md_tau = read_model_description(str(tau_fmu))
    assert all(v.unit == "1" for v in md_tau.modelVariables if v.type == "Real")
    assert [u.name for u in md_tau.unitDefinitions] == ["1"] and md_tau.license
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(si_fmu)) == [] and validate_fmu(str(tau_fmu)) == []


@pytest.mark.parametrize("name, value, message", [
    ("nu", 0.5, "nu must be < 0.5, got nu = 0.5"),
    ("L", 0.0, "L must be > 0 m, got L = 0.0 m"),
    ("M", -1.0, "M must be > 0 kg, got M = -1.0 kg"),
    ("A", 0.0, "A must be > 0 m2"),
    ("a_th", -1e-6, "a_th must be > 0 m2/s"),
    ("k_th", 0.0, "k_th must be > 0 W/(m.K)"),
    ("T_ref", 0.0, "T_ref must be > 0 K"),
])
def test_bad_si_parameter_is_an_error_naming_value_and_unit(fmus, name, value, message, capfd):
    s = FmuSlave(fmus[1], "bad")
    s.s.terminate()
    s.s.freeInstance()
    md = s.md
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmus[1])),
                      modelIdentifier="FrogSliderSI", instanceName="bad")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    with pytest.raises(FMICallException) as e:
        slave.setReal([s.vr[name]], [value])
    assert e.value.status == 3
    assert message in capfd.readouterr().out
    slave.exitInitializationMode()  # the bad value was not applied: defaults initialize
    slave.terminate()
    slave.freeInstance()


def test_bad_si_input_keeps_the_state(fmus, capfd):
    s = FmuSlave(fmus[1], "inputs", start={"M": 2.388e7})
    dt = 0.05 * PlateSI().t_star
    s.step(dt)
    before = s.reals("v", "x", "P", "T_face")
    for values, message in (({"T_amb": -1.0}, "T_amb must be > 0 K, got T_amb = -1.0 K"),
                            ({"F": math.nan}, "F must be finite, got F = nan N"),
                            ({"F": 1e5, "T_amb": 0.0}, "T_amb must be > 0 K")):
        with pytest.raises(FMICallException) as e:
            s.set(**values)
        assert e.value.status == 3 and message in capfd.readouterr().out
    assert s.reals("v", "x", "P", "T_face") == before and s.get("F") == 9.31e4
    s.step(dt)
    assert all(np.isfinite(list(s.reals("v", "x", "P", "T_face").values())))
    s.free()
