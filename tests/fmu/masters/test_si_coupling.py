"""FrogSliderSI (SPEC §10) coupled to a spring-damper FMU: the classic stick-slip rig.

SpringDamper (built here with pythonfmu, like tests/test_masters.py builds ForceGen): inputs x [m],
v [m/s] (the plate's outputs), parameters k [N/m], c [N s/m], v_d [m/s]; output
F = k (v_d t - x) + c (v_d - v), computed at the end of each step from the inputs held over it
(no direct feedthrough, so every master's order of exchange gives the same numbers).

(a) libcosim fixed step against the same system stepped in one Python loop with fmpy FMU2Slave
    (same communication points, Jacobi exchange), to <= 1e-9 relative on v, x, P;
(b) the same system as an OSP system structure (OspSystemStructure.xml, which libcosim reads via
    CosimExecution.from_osp_config_file), same comparison;
(c) the same system as an SSP (SSP 1.0 SystemStructure.ssd with the FMUs under resources/, as a
    folder and as an .ssp archive; CosimExecution.from_ssp_file), same comparison.

The SI FMU comes from ``python build_fmu.py --units si --out DIR`` (DIR/FrogSliderSI.fmu); where that
does not produce it the tests skip. FROGSLIDER_SI_FMU=/path/FrogSliderSI.fmu uses a given FMU instead.
"""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))
from frogslider_core.model.si import PlateSI  # noqa: E402
from frogslider_core.tools.fmu_run import FmuSlave  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
H = 0.05            # communication step [s]
N = 400             # 20 s
COMPARED = ("v", "x", "P")
RTOL = 1e-9

# The rig: the paper's inertia (eps1 ~ 800: M = 2.388e7 kg on A = 0.01 m^2), T_amb = T_ref + 5 K.
# The driver runs at a fraction of the stationary sliding speed v_st v* (v_st = 27.8, SPEC §8);
# the spring's natural period 2 pi sqrt(M/k) = 6.3 s spans many communication steps.
PLATE = {"M": 2.388e7}
PLATE_SI = PlateSI(**PLATE)
V_D = 0.25 * 27.8 * PLATE_SI.v_star          # 4.1 mm/s
K_SPRING = 2.388e7                          # N/m
C_DAMPER = 0.0
T_AMB = PLATE_SI.T_ref + 5.0

SPRING = textwrap.dedent('''
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
    from pythonfmu.enums import Fmi2Initial
    from pythonfmu.variables import Real


    class SpringDamper(Fmi2Slave):
        description = "F = k (v_d t - x) + c (v_d - v): a spring-damper pulled at speed v_d"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.k, self.c, self.v_d = 1.0e6, 0.0, 1.0e-3
            self.x, self.v = 0.0, 0.0
            self.t = 0.0
            self.F = 0.0
            for name in ("k", "c", "v_d"):
                self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                            variability=Fmi2Variability.fixed,
                                            initial=Fmi2Initial.exact))
            for name in ("x", "v"):
                self.register_variable(Real(name, causality=Fmi2Causality.input,
                                            variability=Fmi2Variability.continuous))
            self.register_variable(Real("F", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.calculated))

        def _f(self):
            return self.k * (self.v_d * self.t - self.x) + self.c * (self.v_d - self.v)

        def setup_experiment(self, start_time, stop_time, tolerance):
            self.t = float(start_time or 0.0)

        def exit_initialization_mode(self):
            self.F = self._f()

        def do_step(self, current_time, step_size):
            self.t = current_time + step_size
            self.F = self._f()
            return True
''')


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="session")
def si_fmu(tmp_path_factory) -> Path:
    given = os.environ.get("FROGSLIDER_SI_FMU")
    if given:
        if not Path(given).is_file():
            pytest.skip(f"FROGSLIDER_SI_FMU={given} is not a file")
        return Path(given)
    out = tmp_path_factory.mktemp("fmu_si")
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--units", "si", "--out",
                           str(out)], capture_output=True, text=True)
    fmu = out / "FrogSliderSI.fmu"
    if not fmu.is_file():
        pytest.skip(f"`python build_fmu.py --units si --out DIR` did not write DIR/FrogSliderSI.fmu "
                    f"(exit {proc.returncode}: {proc.stderr.strip()[-300:]})")
    return fmu


@pytest.fixture(scope="session")
def spring_fmu(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("spring")
    (d / "SpringDamper.py").write_text(SPRING)
    code = textwrap.dedent(f"""
        from pythonfmu.builder import FmuBuilder
        print(FmuBuilder.build_FMU({str(d / 'SpringDamper.py')!r}, dest={str(d)!r},
                                   canHandleVariableCommunicationStepSize=True))
    """)
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, cwd=d)
    fmu = d / "SpringDamper.fmu"
    assert fmu.is_file()
    return fmu


SPRING_START = {"k": K_SPRING, "c": C_DAMPER, "v_d": V_D}
PLATE_START = {**PLATE, "T_amb": T_AMB}


def python_master(si_fmu, spring_fmu, tmp_path, n=N, h=H) -> dict:
    """Both FMUs on t_k = k h; Jacobi: at each point the plate takes the spring's F and the spring
    the plate's x, v, then both step. Returns {name: values at t_1..t_n} (and stuck, F)."""
    plate = FmuSlave(si_fmu, "plate", extract(str(si_fmu), str(tmp_path / "p")), PLATE_START)
    spring = FmuSlave(spring_fmu, "spring", extract(str(spring_fmu), str(tmp_path / "s")),
                      SPRING_START)
    out = {k: [] for k in (*COMPARED, "T_face", "F", "stuck")}
    try:
        for i in range(n):
            t = i * h
            plate.set(F=spring.get("F"))
            spring.set(x=plate.get("x"))
            spring.set(v=plate.get("v"))
            spring.step(h, t)
            plate.step(h, t)
            for k in (*COMPARED, "T_face"):
                out[k].append(plate.get(k))
            out["F"].append(spring.get("F"))
            out["stuck"].append(plate.get_bool("stuck"))
    finally:
        plate.free()
        spring.free()
    return {k: np.array(v, dtype=float) for k, v in out.items()}


@pytest.fixture(scope="module")
def reference(si_fmu, spring_fmu, tmp_path_factory):
    return python_master(si_fmu, spring_fmu, tmp_path_factory.mktemp("ref"))


def assert_agrees(got: dict, ref: dict, what: str):
    for k in COMPARED:
        g, r = np.asarray(got[k], dtype=float), ref[k]
        assert g.shape == r.shape, (what, k, g.shape, r.shape)
        dev = float(np.max(np.abs(g - r))) / max(float(np.max(np.abs(r))), 1e-300)
        print(f"{what}: max |{k} - python master| / max |{k}| = {dev:.3g}")
        assert dev <= RTOL, (what, k, dev)


# --------------------------------------------------------------------------- the rig itself
def test_the_rig_stick_slips(reference):
    """Real stick-slip within 20 s: stuck toggles several times, the plate follows the driver on
    average, the spring force stays near the friction levels."""
    stuck = reference["stuck"]
    toggles = int(np.count_nonzero(np.diff(stuck)))
    print(f"stuck toggles {toggles} times; stuck {100 * stuck.mean():.0f} % of the points")
    assert toggles >= 4
    assert 0.05 < stuck.mean() < 0.95
    assert np.all(np.isfinite(reference["v"]))  # v < 0 briefly: the spring pulls back
    x_end = reference["x"][-1]
    assert 0.5 * V_D * N * H < x_end < 1.5 * V_D * N * H


# --------------------------------------------------------------------------- libcosim
def _ensure_libcosim():
    pytest.importorskip("libcosimpy", reason="libcosimpy (OSP libcosim) is not installed")


def _run_execution(ex, plate_i, spring_i, n=N) -> dict:
    from libcosimpy.CosimObserver import CosimObserver
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(plate_i)}
    refs = [vr[k] for k in COMPARED]
    got = {k: [] for k in COMPARED}
    for _ in range(n):
        assert ex.step(), ex.status()
        for k, x in zip(COMPARED, obs.last_real_values(plate_i, refs)):
            got[k].append(x)
    assert ex.status().current_time == int(round(n * H * 1e9))
    return got


def test_libcosim_fixed_step(si_fmu, spring_fmu, reference):
    _ensure_libcosim()
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(int(round(H * 1e9)))  # libcosim time is in ns
    slaves = [CosimLocalSlave(str(spring_fmu), "spring"), CosimLocalSlave(str(si_fmu), "plate")]
    si, pi = (ex.add_local_slave(s) for s in slaves)
    vr = {i: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for i in (si, pi)}
    for k, v in SPRING_START.items():
        ex.real_initial_value(si, vr[si][k], v)
    for k, v in PLATE_START.items():
        ex.real_initial_value(pi, vr[pi][k], v)
    assert ex.connect_real_variables(si, vr[si]["F"], pi, vr[pi]["F"]) == 0
    assert ex.connect_real_variables(pi, vr[pi]["x"], si, vr[si]["x"]) == 0
    assert ex.connect_real_variables(pi, vr[pi]["v"], si, vr[si]["v"]) == 0
    got = _run_execution(ex, pi, si)
    assert_agrees(got, reference, "libcosim fixed step")


OSP_XML = """<?xml version="1.0" encoding="utf-8"?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.0</StartTime>
  <BaseStepSize>{h!r}</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="spring" source="SpringDamper.fmu">
      <InitialValues>
{spring}
      </InitialValues>
    </Simulator>
    <Simulator name="plate" source="FrogSliderSI.fmu">
      <InitialValues>
{plate}
      </InitialValues>
    </Simulator>
  </Simulators>
  <Connections>
    <VariableConnection><Variable simulator="spring" name="F"/><Variable simulator="plate" name="F"/></VariableConnection>
    <VariableConnection><Variable simulator="plate" name="x"/><Variable simulator="spring" name="x"/></VariableConnection>
    <VariableConnection><Variable simulator="plate" name="v"/><Variable simulator="spring" name="v"/></VariableConnection>
  </Connections>
</OspSystemStructure>
"""


def osp_system(si_fmu, spring_fmu, d: Path) -> Path:
    """The rig as an OSP system structure (FMUs copied next to it: sources are relative)."""
    import shutil
    d.mkdir(parents=True, exist_ok=True)
    shutil.copy(si_fmu, d / "FrogSliderSI.fmu")
    shutil.copy(spring_fmu, d / "SpringDamper.fmu")

    def values(start):
        return "\n".join(f'        <InitialValue variable="{k}"><Real value="{v!r}"/></InitialValue>'
                         for k, v in start.items())
    path = d / "OspSystemStructure.xml"
    path.write_text(OSP_XML.format(h=H, spring=values(SPRING_START), plate=values(PLATE_START)))
    return path


def test_libcosim_osp_system_structure(si_fmu, spring_fmu, reference, tmp_path):
    _ensure_libcosim()
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)
    path = osp_system(si_fmu, spring_fmu, tmp_path / "osp")
    ex = CosimExecution.from_osp_config_file(str(path))
    pi = ex.slave_index_from_instance_name("plate")
    si = ex.slave_index_from_instance_name("spring")
    got = _run_execution(ex, pi, si)
    assert_agrees(got, reference, "libcosim OspSystemStructure.xml")


SSD_XML = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    name="stick-slip rig" version="1.0">
  <ssd:System name="rig">
    <ssd:Elements>
      <ssd:Component name="spring" source="resources/SpringDamper.fmu">
        <ssd:Connectors>
          <ssd:Connector name="x" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="v" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="F" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="spring"><ssv:Parameters>
{spring}
          </ssv:Parameters></ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="plate" source="resources/FrogSliderSI.fmu">
        <ssd:Connectors>
          <ssd:Connector name="F" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="v" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="plate"><ssv:Parameters>
{plate}
          </ssv:Parameters></ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="spring" startConnector="F" endElement="plate" endConnector="F"/>
      <ssd:Connection startElement="plate" startConnector="x" endElement="spring" endConnector="x"/>
      <ssd:Connection startElement="plate" startConnector="v" endElement="spring" endConnector="v"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0"/>
</ssd:SystemStructureDescription>
"""


def ssp_system(si_fmu, spring_fmu, d: Path) -> Path:
    """The rig as an SSP (SSP 1.0 SystemStructure.ssd, the FMUs under resources/)."""
    import shutil
    (d / "resources").mkdir(parents=True, exist_ok=True)
    shutil.copy(si_fmu, d / "resources" / "FrogSliderSI.fmu")
    shutil.copy(spring_fmu, d / "resources" / "SpringDamper.fmu")

    def values(start):
        return "\n".join(f'            <ssv:Parameter name="{k}"><ssv:Real value="{v!r}"/>'
                         f'</ssv:Parameter>' for k, v in start.items())
    path = d / "SystemStructure.ssd"
    path.write_text(SSD_XML.format(spring=values(SPRING_START), plate=values(PLATE_START)))
    return d


@pytest.mark.parametrize("packed", [False, True], ids=["ssd_folder", "ssp_archive"])
def test_libcosim_ssp_system_structure(si_fmu, spring_fmu, reference, tmp_path, packed):
    """The same rig loaded by libcosim from an SSP: the folder with SystemStructure.ssd, and the
    .ssp archive (a zip of it)."""
    _ensure_libcosim()
    import zipfile
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)
    folder = ssp_system(si_fmu, spring_fmu, tmp_path / "ssp")
    source = folder
    if packed:
        source = tmp_path / "rig.ssp"
        with zipfile.ZipFile(source, "w") as z:
            for f in folder.rglob("*"):
                if f.is_file():
                    z.write(f, f.relative_to(folder).as_posix())
    ex = CosimExecution.from_ssp_file(str(source), step_size=int(round(H * 1e9)))
    pi = ex.slave_index_from_instance_name("plate")
    si = ex.slave_index_from_instance_name("spring")
    got = _run_execution(ex, pi, si)
    assert_agrees(got, reference, "libcosim SystemStructure.ssd")
