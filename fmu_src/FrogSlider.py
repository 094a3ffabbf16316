"""FrogSlider FMU (FMI 2.0 co-simulation): a thin pythonfmu adapter over frogslider_core.

The variables and capabilities are declared in VARIABLES below; the equations live in
frogslider_core (SPEC §3). Time is the paper's tau. Errors (bad parameters, non-finite inputs,
runaway, work caps) are logged with status fmi2Error and the call returns normally: a Python
exception would make pythonfmu 0.7 return fmi2Fatal and break the interpreter state, so the status
shim (native/fmi2_status_shim.c, built by build_fmu.py) turns the logged error into the call's
fmi2Error. The core leaves its state untouched on error, so fmi2SetFMUstate can resume.
"""
import json
import math
from pathlib import Path

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Boolean, Real

from frogslider_core import FrogSlider as Core
from frogslider_core import OUTPUTS, Parameters, SolverOptions, __version__

_DEFAULTS = Parameters()

# (name, description) of every variable, grouped by causality (SPEC §9)
INPUTS = [
    ("h_F", "force history h_F(tau): drive m0*h_F in units of (12)"),
    ("h_T", "ambient temperature history h_T(tau), in units of T0"),
]
PARAMETERS = [
    ("Bi", "Biot number L*alpha_T/lambda1 (> 0)"),
    ("gamma", "thermoelastic coupling E1*alpha1*a1/((1-2nu1)*lambda1) (>= 0)"),
    ("eps1", "inertia parameter 2 P* t*^2/(m L) (>= 0)"),
    ("m0", "force ratio F*/(2P*)"),
    ("f_c", "Stribeck Coulomb level (>= 0)"),
    ("f_s", "Stribeck static excess (>= 0); F_static = f_c + f_s"),
    ("v_s", "Stribeck velocity (> 0), in units of v*"),
    ("f_v", "viscous friction coefficient (>= 0)"),
    ("z0", "initial displacement z(0)"),
]
OUTPUT_DESCRIPTIONS = {
    "z": "plate displacement z = Z/L",
    "zdot": "plate velocity dz/dtau",
    "p": "contact pressure p = P/P* (= mean temperature, eq. 7)",
    "theta": "contact (face) temperature theta(1, tau)",
    "theta_center": "mid-plane temperature theta(0, tau)",
    "friction": "friction force in units of (12): F(zdot)p sliding, m0*h_F stuck",
    "stuck": "true while the plate sticks",
}


def load_scene(resources):
    """A lean scene FMU (build_fmu.py --scene) carries resources/scene.json: its parameters are
    fixed (not exposed) and only its outputs exist, so the core computes only those. Read per
    instance from the resources folder: pythonfmu shares one module among FMUs of this name."""
    path = Path(resources or ".") / "scene.json"
    return json.loads(path.read_text()) if path.is_file() else None


class FrogSlider(Fmi2Slave):
    author = "FrogSlider developers"
    DESCRIPTION = ("Frictional thermoelastic contact with self-excited stick-slip (the "
                   "frog-slider); time is tau = t/t*")
    version = __version__

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        scene = load_scene(self.resources)
        self._outputs_wanted = tuple(scene["outputs"]) if scene else OUTPUTS
        self._exposed = [(n, d) for n, d in PARAMETERS if not scene or n not in scene["parameters"]]
        defaults = Parameters(**scene["parameters"]) if scene else _DEFAULTS
        self.default_experiment = DefaultExperiment(
            start_time=0.0, stop_time=float(scene["t_end"]) if scene else 20.0,
            step_size=float(scene["dt"]) if scene else 0.05)
        self.description = self.DESCRIPTION + (f" - lean scene {scene['name']!r}" if scene else "")
        self.h_F = 1.0
        self.h_T = 1.0
        self._fixed = defaults.to_dict()  # the scene's parameters (the defaults in the full FMU)
        for name, _ in PARAMETERS:
            setattr(self, "_" + name, getattr(defaults, name))
        self._tol = scene.get("tol") if scene else None
        self._t0 = 0.0
        self._core = None     # built at exit_initialization_mode, parameters frozen from then
        self._cache = None    # (core time, h_F, outputs)
        for name, desc in INPUTS:
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous,
                                        description=desc, getter=self._input_getter(name),
                                        setter=self._input_setter(name)))
        for name, desc in self._exposed:
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed,
                                        initial=Fmi2Initial.exact, description=desc,
                                        getter=self._param_getter(name),
                                        setter=self._param_setter(name)))
        for name in self._outputs_wanted:
            var = Boolean if name == "stuck" else Real
            self.register_variable(var(name, causality=Fmi2Causality.output,
                                       variability=(Fmi2Variability.discrete if name == "stuck"
                                                    else Fmi2Variability.continuous),
                                       initial=Fmi2Initial.calculated,
                                       description=OUTPUT_DESCRIPTIONS[name],
                                       getter=self._output_getter(name)))

    # ------------------------------------------------------------ accessors
    def _input_getter(self, name):
        return lambda: getattr(self, name)

    def _input_setter(self, name):
        def set_(value):
            x = float(value)
            if not math.isfinite(x):
                return self._fail(f"input {name} must be finite, got {name} = {x!r}")
            setattr(self, name, x)
        return set_

    def _param_getter(self, name):
        return lambda: getattr(self, "_" + name)

    def _param_setter(self, name):
        def set_(value):
            if self._core is not None:
                return self._fail(f"parameter {name} is fixed after initialization "
                                  f"(tried {name} = {value!r})")
            try:
                Parameters(**{name: value})  # validates, naming the variable and its value
            except ValueError as e:
                return self._fail(str(e))
            setattr(self, "_" + name, float(value))
        return set_

    def _output_getter(self, name):
        def get():
            out = self._outputs()
            return 0.0 if out is None else out[name]  # never NaN: the call reports fmi2Error
        return get

    def _fail(self, msg):
        """Report an error without raising (see the module docstring); returns None."""
        self.log(msg, Fmi2Status.error)

    def _params(self) -> Parameters:
        values = dict(self._fixed)
        values.update({name: getattr(self, "_" + name) for name, _ in self._exposed})
        return Parameters(**values)

    def _make_core(self) -> Core:
        opts = {"outputs": self._outputs_wanted}
        if self._tol:
            opts["tol"] = self._tol
        return Core(self._params(), options=SolverOptions(**opts))

    def _outputs(self):
        core = self._core
        if core is None:  # before initialization: the initial state for the current parameters
            try:
                core = self._make_core()
            except ValueError as e:
                return self._fail(str(e))
        key = (core.time, self.h_F, id(core))
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, core.outputs(h_F=self.h_F, which=self._outputs_wanted))
        return self._cache[1]

    # ------------------------------------------------------------- FMI calls
    def setup_experiment(self, start_time, stop_time, tolerance):
        self._t0 = float(start_time or 0.0)
        if tolerance is not None and tolerance > 0:
            self._tol = min(max(float(tolerance), 1e-13), 1e-2)

    def exit_initialization_mode(self):
        try:
            self._core = self._make_core()
        except ValueError as e:
            self._fail(str(e))

    def do_step(self, current_time, step_size):
        # Returning True after _fail: the shim reports fmi2Error (False would mean fmi2Discard).
        core = self._core
        if core is None:
            self._fail("fmi2DoStep called before initialization")
            return True
        t = core.time + self._t0
        if abs(current_time - t) > 1e-9 * max(1.0, abs(t)):
            self._fail(f"fmi2DoStep at currentCommunicationPoint = {current_time!r}, but the "
                       f"FMU is at tau = {t!r}")
            return True
        if not (math.isfinite(step_size) and step_size >= 0.0):
            self._fail(f"communicationStepSize must be finite and >= 0, got {step_size!r}")
            return True
        try:
            core.advance(step_size, self.h_F, self.h_T)
        except Exception as e:  # noqa: BLE001 - any escape would be fmi2Fatal and a broken host
            self._fail(f"doStep from tau = {t!r} by {step_size!r}: {type(e).__name__}: {e}")
        self._cache = None
        return True

    # ------------------------------------------- typed access that never raises
    # pythonfmu 0.7 turns any exception into fmi2Fatal with a broken interpreter state, e.g. a
    # master reading the Boolean `stuck` with fmi2GetReal (cofmupy does): report fmi2Error instead.
    def _guarded(self, kind, base, vrs, *args, default=None):
        try:
            return base(self, vrs, *args)
        except (TypeError, KeyError, ValueError, IndexError) as e:
            names = [self.vars[v].name if v in self.vars else f"#{v}" for v in vrs]
            self._fail(f"fmi2{kind} on {names}: {e}")
            return None if default is None else [default] * len(vrs)

    def get_real(self, vrs):
        return self._guarded("GetReal", Fmi2Slave.get_real, vrs, default=0.0)

    def get_boolean(self, vrs):
        return self._guarded("GetBoolean", Fmi2Slave.get_boolean, vrs, default=False)

    def get_integer(self, vrs):
        return self._guarded("GetInteger", Fmi2Slave.get_integer, vrs, default=0)

    def get_string(self, vrs):
        return self._guarded("GetString", Fmi2Slave.get_string, vrs, default="")

    def set_real(self, vrs, values):
        self._guarded("SetReal", Fmi2Slave.set_real, vrs, values)

    def set_boolean(self, vrs, values):
        self._guarded("SetBoolean", Fmi2Slave.set_boolean, vrs, values)

    def set_integer(self, vrs, values):
        self._guarded("SetInteger", Fmi2Slave.set_integer, vrs, values)

    def set_string(self, vrs, values):
        self._guarded("SetString", Fmi2Slave.set_string, vrs, values)

    # ------------------------------------------------------ FMU state (all of it)
    def _get_fmu_state(self):
        return {"h_F": self.h_F, "h_T": self.h_T, "tol": self._tol, "t0": self._t0,
                "params": self._params().to_dict(),
                "core": None if self._core is None else self._core.get_state()}

    def _set_fmu_state(self, state):
        try:
            params = Parameters.from_dict(state["params"])
            exposed = dict(self._exposed)
            if any(getattr(params, n) != v for n, v in self._fixed.items() if n not in exposed):
                return self._fail("fmi2SetFMUstate: the state belongs to another scene")
            for name, _ in PARAMETERS:
                setattr(self, "_" + name, getattr(params, name))
            self._tol, self._t0 = state["tol"], float(state["t0"])
            self.h_F, self.h_T = float(state["h_F"]), float(state["h_T"])
            if state["core"] is None:
                self._core = None
            else:
                core = self._make_core()
                core.set_state(state["core"])
                self._core = core
            self._cache = None
        except (KeyError, TypeError, ValueError) as e:
            self._fail(f"fmi2SetFMUstate: malformed state ({e})")
