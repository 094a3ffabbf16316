"""The base slave of every FrogSlider FMU: the never-raise policy and all-or-nothing calls.

pythonfmu 0.7 turns a Python exception into fmi2Fatal and leaves the embedded interpreter broken
(later calls crash the host), and a do_step returning False only means fmi2Discard. So no call
here ever raises: a problem is logged with status fmi2Error and the call returns normally; the
native status shim (fmu_src/native) returns the worst status logged during the call. The checks
below report what they foresee; every entry point pythonfmu calls (fmi.never_raise, applied to
``Slave`` and to every subclass) also turns any exception nobody foresaw -- OverflowError,
ZeroDivisionError, MemoryError, RecursionError, KeyboardInterrupt, SystemExit, anything -- into
fmi2Error naming the call and its values, with the instance put back as it was. The call
order (the FMI state machine), the time of each doStep and the FMU-state handles are checked by
the shim; what is checked here is what only the model knows: values, units, ranges, states.

Every call that changes something validates everything first and then applies it at once: a
multi-variable fmi2SetReal with one bad value changes nothing, a rejected FMU state changes
nothing, a failed or non-finite doStep leaves the state as it was.

A model subclasses ``Slave`` with ``VARIABLES`` (fmi.variables.Var) and implements
``check_parameters(values) -> error or None``, ``make_core(values)``, ``advance(core, dt)`` and
``outputs(core) -> dict``; the core is a ``frogslider_core.FrogSlider`` (time, get_state,
set_state; on an error it keeps its state and it never commits a non-finite one).

Where a parameter is checked (the FMU's contract): fmi2SetReal checks each value on its own
(finite, its declared range, what the model's ``check_parameters`` says of it); a model whose
parameters are only bad together (FrogSliderSI: the derived tau parameters overflow) says so at
fmi2ExitInitializationMode (``make_core`` raises ValueError naming the parameters and the derived
quantity), which is then fmi2Error and leaves the instance in initialization mode, unchanged: the
master may set other values and call it again. So the order in which a master sets parameters
never matters. Whatever is accepted maps to finite core parameters with finite outputs.
"""
from __future__ import annotations

import ctypes
import json
import math
import os
import sys
import weakref
from pathlib import Path

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Boolean, Real

from . import variables as fv
from .never_raise import describe, guard, report
from ..frogslider_core.model.parameters import OUTPUTS
from ..frogslider_core.solver import cstepper, state as core_state
from ..frogslider_core.solver.stepper import H_MAX

# serialized: MAGIC, the build id and a newline, then the JSON payload (never starts with 0x00)
STATE_MAGIC = b"FROGSLIDER-FMU-STATE\n"
_CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output,
              "parameter": Fmi2Causality.parameter}
_VARIABILITY = {"continuous": Fmi2Variability.continuous, "discrete": Fmi2Variability.discrete,
                "fixed": Fmi2Variability.fixed, "tunable": Fmi2Variability.tunable}
_INITIAL = {"exact": Fmi2Initial.exact, "calculated": Fmi2Initial.calculated}


class FmuState:
    """A (validated) FMU state: its serialized bytes and the decoded payload."""

    def __init__(self, payload: dict, data: bytes | None = None):
        self.payload = payload
        self.data = data if data is not None else (
            STATE_MAGIC + str(payload["build"]).encode("ascii") + b"\n"
            + json.dumps(payload, separators=(",", ":"), allow_nan=False).encode())

    def to_bytes(self) -> bytes:
        return self.data


class RejectedState:
    """Bytes that are no state of this FMU: serializes to 0x00 + the reason, which the shim's
    fmi2DeSerializeFMUstate reports as fmi2Error (pythonfmu calls the deserializer on the class,
    where nothing can be logged)."""

    def __init__(self, reason: str):
        self.reason = reason

    def to_bytes(self) -> bytes:
        return b"\x00" + self.reason.encode("utf-8", "replace")


def decode_state(data: bytes, model: str, build: str):
    """FmuState, or RejectedState naming what is wrong (format, another model or build)."""
    if not isinstance(data, (bytes, bytearray)) or not data:
        return RejectedState("fmi2DeSerializeFMUstate: no bytes")
    data = bytes(data)
    if not data.startswith(STATE_MAGIC):
        return RejectedState(f"fmi2DeSerializeFMUstate: not a FrogSlider FMU state ({len(data)} "
                             f"bytes, no header)")
    try:
        payload = json.loads(data[len(STATE_MAGIC):].split(b"\n", 1)[1].decode("utf-8"))
    except (IndexError, UnicodeDecodeError, ValueError, RecursionError) as e:
        return RejectedState(f"fmi2DeSerializeFMUstate: damaged state ({type(e).__name__}: "
                             f"{str(e)[:200]})")
    if not isinstance(payload, dict):
        return RejectedState("fmi2DeSerializeFMUstate: damaged state (not an object)")
    if payload.get("model") != model or payload.get("build") != build:
        return RejectedState(
            f"fmi2DeSerializeFMUstate: the state is of {payload.get('model')!r} build "
            f"{payload.get('build')!r}; this FMU is {model!r} build {build!r}")
    error = check_payload(payload)
    if error:
        return RejectedState(f"fmi2DeSerializeFMUstate: damaged state ({error})")
    return FmuState(payload, data)


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def check_payload(p: dict) -> str | None:
    """What a state's payload must be whatever the instance (fmi2SetFMUstate then checks it
    against the instance): finite numbers, a tolerance in range, a core state that passes its
    own schema (frogslider_core/solver/state.py). The reason, or None."""
    values, t0, tol, core = (p.get(k) for k in ("values", "t0", "tolerance", "core"))
    if set(p) != {"model", "build", "values", "t0", "tolerance", "core"}:
        return f"fields {sorted(p)}"
    if not isinstance(values, dict) or not all(_number(x) for x in values.values()):
        return "values must be an object of finite numbers"
    if not _number(t0):
        return f"t0 = {t0!r}"
    if tol is not None and not (_number(tol) and 1e-13 <= tol <= 1e-2):
        return f"tolerance = {tol!r}"
    if core is not None:
        if not isinstance(core, dict):
            return "core must be an object"
        try:  # the core state against the parameters and law it names itself
            core_state.from_json(core, core.get("params"), core.get("law"), H_MAX)
        except ValueError as e:
            return str(e)
    return None


# FROGSLIDER_FMU_FAST_STEP=0: every doStep through pythonfmu and Python (the same results; for
# comparisons and for debugging the Python path)
FAST_STEP_ENV = "FROGSLIDER_FMU_FAST_STEP"
_BINARY = {"linux": ("linux", ".so"), "win32": ("win", ".dll"), "darwin": ("darwin", ".dylib")}
# the handles offered to the shim, by id of their slave: alive whatever happens to the slave's
# attributes (never_raise's restore, an interrupt before the assignment) until the slave goes,
# which the shim's fmi2Reset / fmi2FreeInstance only let happen after dropping the handle
_OFFERED: dict = {}


def offer_fast_step(slave, model: str, resources, output_table) -> "cstepper.FsFast | None":
    """A handle of the C stepper's doStep and outputs without Python (cstepper.FsFast, not
    ready), offered to the native status shim of the FMU whose resources these are (fmu_src/native:
    its fmi2DoStep, fmi2GetReal and fmi2GetBoolean then call ``fs_fast_step`` / ``fs_fast_get``
    first), or None: the variable above says no, the shim is not loaded in this process (this
    instance runs without it, e.g. in-process tests) or it takes no offer (not inside one of its
    calls). ``output_table()``: {value reference: (type, index of the core output)} of the
    outputs the shim may answer. Never raises."""
    try:
        if os.environ.get(FAST_STEP_ENV, "1") == "0" or not resources:
            return None
        plat, ext = _BINARY.get(sys.platform, (None, None))
        if plat is None:
            return None
        path = str(Path(resources).parent / "binaries" / f"{plat}{8 * ctypes.sizeof(ctypes.c_void_p)}"
                   / f"{model}{ext}")
        lib = cstepper.load()
        fast = cstepper.FsFast(ready=0, dt_unit=1.0, out_steps=-1)
        for k in range(cstepper.N_OUTPUTS):  # the core's outputs as they are (a model may map)
            fast.scale[k], fast.offset[k] = 1.0, 0.0
        outputs = output_table()
        n_vr = 1 + max(outputs, default=-1)
        tables = (ctypes.c_int8 * max(n_vr, 1))(), (ctypes.c_int8 * max(n_vr, 1))()
        for t in tables:
            ctypes.memset(t, 0xFF, ctypes.sizeof(t))  # -1: not an output of that type
        for vr, (kind, index) in outputs.items():
            tables[kind == "Boolean"][vr] = index
        fast.n_vr = n_vr
        fast.real_of, fast.bool_of = (ctypes.addressof(t) for t in tables)
        fast._tables = tables  # alive with the handle
        _OFFERED[id(slave)] = fast  # before the shim holds it
        fn = ctypes.cast(lib.fs_fast_step, ctypes.c_void_p).value
        get = ctypes.cast(lib.fs_fast_get, ctypes.c_void_p).value
        proto = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p)
        if os.name == "nt":  # the loaded module only (no new reference)
            k32 = ctypes.WinDLL("kernel32", use_last_error=True)
            k32.GetModuleHandleW.restype = k32.GetProcAddress.restype = ctypes.c_void_p
            k32.GetProcAddress.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
            module = k32.GetModuleHandleW(ctypes.c_wchar_p(path))
            at = module and k32.GetProcAddress(ctypes.c_void_p(module),
                                               b"fmi2_shim_offer_fast_step")
            if not at:
                return None
            taken = proto(at)(fn, get, ctypes.addressof(fast))
        else:  # RTLD_NOLOAD: the library already loaded, or nothing (never loads the shim)
            try:
                shim = ctypes.CDLL(path, mode=os.RTLD_NOLOAD)
            except OSError:
                return None
            offer = getattr(shim, "fmi2_shim_offer_fast_step", None)
            taken = offer is not None and proto(ctypes.cast(offer, ctypes.c_void_p).value)(
                fn, get, ctypes.addressof(fast))
        if not taken:
            _OFFERED.pop(id(slave), None)
        return fast if taken else None
    except BaseException:  # noqa: BLE001 - without it, every doStep takes the Python path
        return None


class Slave(Fmi2Slave):
    """Variables from ``VARIABLES``; every call validated, applied all or nothing, never raising."""

    VARIABLES: tuple = ()
    MODEL: str = ""
    BUILD: str = "dev"        # the build id (build_fmu.py: a hash of the code the FMU carries)
    # whether finite core states can map onto outputs that are not representable (a scale that
    # overflows, as in FrogSliderSI): then doStep computes the outputs at once and refuses such
    # a step. Otherwise they are computed when read (the hot path), and the core never commits
    # a state that is not finite.
    OUTPUTS_MAY_OVERFLOW: bool = False
    _broken = None            # why the instance cannot work (never_raise sets it), or None
    _fast = None              # the native doStep's handle (offer_fast_step), or None
    author = "FrogSlider developers"
    license = "MIT"
    copyright = "Copyright (c) 2026 FrogSlider developers"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = self.MODEL  # pythonfmu names the model after the class
        self.variables = self.declared_variables()
        self._by_name = {v.name: v for v in self.variables}
        self.values = {v.name: v.start for v in self.variables if v.causality != "output"}
        self._core = None     # built at exitInitializationMode; parameters fixed from then on
        self._cache = None    # (key, outputs)
        self._t0 = 0.0        # the master's start time
        self._tolerance = None
        for v in self.variables:
            cls = Boolean if v.type == "Boolean" else Real
            self.register_variable(cls(
                v.name, causality=_CAUSALITY[v.causality],
                variability=_VARIABILITY[v.variability],
                initial=_INITIAL.get(v.initial), description=v.description,
                getter=self._getter(v), setter=None if v.causality == "output" else
                (lambda x, _n=v.name: None)))  # writes go through set_real (all or nothing)
        # the typed calls' tables (a master's every step): value reference -> declaration,
        # per variable type
        self._by_vr = {"Real": {}, "Boolean": {}, "Integer": {}, "String": {}}
        for vr, var in self.vars.items():
            self._by_vr[type(var).__name__][vr] = self._by_name[var.name]
        # doStep and the outputs in the native layer (offer_fast_step), armed by _arm
        self._fast = offer_fast_step(self, self.MODEL, kwargs.get("resources"),
                                     self._output_table)

    def __del__(self):
        try:  # the shim has dropped the handle by now (fmi2Reset, fmi2FreeInstance)
            _OFFERED.pop(id(self), None)
        except BaseException:  # noqa: BLE001 - at interpreter exit the module may be gone
            pass

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        guard(cls)  # a model's own entry points never raise either

    # ---------------------------------------------------------------- declarations
    def declared_variables(self):
        """The variables of this instance (a lean scene FMU exposes fewer)."""
        return self.VARIABLES

    def to_xml(self, model_options=None):
        if self.__dict__.get("_broken"):  # at build time: fail loudly
            raise RuntimeError(self._broken)
        root = super().to_xml(model_options or {})
        # class attributes: Fmi2Slave.__init__ sets instance attributes of these names to None
        return fv.complete(root, self.variables, type(self).license, type(self).copyright)

    # ---------------------------------------------------------------- model hooks
    def check_parameters(self, values: dict) -> str | None:
        raise NotImplementedError

    def check_inputs(self, values: dict) -> str | None:
        """An error message for input values a model refuses (None: fine). Applied when values
        are set (setReal, setFMUstate), not again at doStep: start values must pass it."""
        return None

    def make_core(self, values: dict):
        raise NotImplementedError

    def advance(self, core, dt: float) -> None:
        raise NotImplementedError

    def outputs(self, core) -> dict:
        raise NotImplementedError

    def fast_inputs(self, fast) -> bool:
        """Set the native doStep's handle from the values now: the core's held inputs h_F, h_T,
        the time unit dt_unit (the master's time per tau) and, for a model whose outputs may
        overflow, check = 1 and the outputs' map (offset + scale * y per core output, as
        ``outputs`` computes them). False: this model's doSteps always take the Python path."""
        return False

    def _output_table(self) -> dict:
        """{value reference: (type, index of the core output)} of this instance's outputs."""
        index = {name: k for k, name in enumerate(OUTPUTS)}
        return {vr: (type(var).__name__, index[self.core_output_of(var.name)])
                for vr, var in self.vars.items() if self._by_name[var.name].causality == "output"}

    def core_output_of(self, name: str) -> str:
        """The core output (parameters.OUTPUTS) that this model's output ``name`` is."""
        return name

    def _arm(self) -> None:
        """Make the native doStep current after a call that may have changed the core, its
        state or the inputs (never_raise runs it after every call that changes something; do_step
        after its own): ready while an initialized core can take the step without Python, with
        the inputs held now; off otherwise. Never raises (off, then)."""
        fast = self.__dict__.get("_fast")
        if fast is None:
            fast = _OFFERED.get(id(self))
            if fast is None:
                return
            self._fast = fast  # lost from the attributes; the shim holds it (the outputs' key)
        try:
            core = self._core
            fast.out_steps = -1  # the outputs again: the call may have changed the inputs
            fast.ready = (core is not None and not self._broken and self.fast_inputs(fast)
                          and core.fill_fast(fast))
        except BaseException:  # noqa: BLE001 - the Python path is always there
            fast.ready = 0

    def core_state(self, core) -> dict:
        return core.get_state()

    def restore_core(self, values: dict, payload) -> object:
        core = self.make_core(values)
        core.set_state(payload)
        return core

    # ---------------------------------------------------------------- errors
    def fail(self, msg: str) -> None:
        """Report an error without raising; returns None."""
        self.log(msg, Fmi2Status.error)

    def log(self, msg, status=Fmi2Status.ok, category=None, debug=None):
        """pythonfmu's log, with a message its native side can always encode (a str without lone
        surrogates: it reads ``msg`` as strict UTF-8 without checking)."""
        msg = str(msg)
        try:
            msg.encode("utf-8")
        except UnicodeEncodeError:
            msg = msg.encode("utf-8", "backslashreplace").decode("utf-8")
        super().log(msg, status, category)

    def _get_log_queue(self):
        try:  # after every call (pythonfmu): the cheap path, and a queue even before __init__ ran
            return self.log_queue
        except AttributeError:
            return self.__dict__.setdefault("log_queue", [])

    @staticmethod
    def rejected_state(reason: str) -> "RejectedState":
        """What fmi2GetFMUstate returns when it fails (the shim frees it)."""
        return RejectedState(reason)

    def _names(self, vrs):
        return [self.vars[v].name if v in self.vars else f"#{v}" for v in vrs]

    # ---------------------------------------------------------------- outputs
    def _new_core(self):
        """A core for the current values (None, with the error logged, if they are bad)."""
        error = self.check_parameters(self.values)
        if error:
            return self.fail(error)
        try:
            return self.make_core(self.values)
        except (ValueError, ArithmeticError, RuntimeError) as e:
            return self.fail(str(e))

    def _current_outputs(self):
        """The outputs now (None, with an error logged, when they cannot be computed)."""
        core = self._core
        if core is None:  # before initialization: the initial state for the current values
            core = self._new_core()
            if core is None:
                return None
        # the cache is dropped by every doStep and setReal and is old after a native doStep
        # (its count of steps); before initialization the key holds the temporary core, so it is
        # never current
        key = (core, self._fast.steps if self._fast is not None else 0)
        if (self._cache is None or self._cache[0] != key or core is not self._core):
            try:
                out = self.outputs(core)
            except (ValueError, ArithmeticError, RuntimeError) as e:
                return self.fail(f"outputs: {type(e).__name__}: {e}")
            bad = [k for k, x in out.items() if not isinstance(x, bool) and not math.isfinite(x)]
            if bad:
                return self.fail(f"outputs {bad} are not finite ({ {k: out[k] for k in bad} })")
            self._cache = (key, out)
        return self._cache[1]

    def _getter(self, v: fv.Var):
        # pythonfmu's per-variable getter: its own get_* and FMU state call it, and this class
        # replaces both (``_get`` reads ``_by_vr``); given, so that pythonfmu does not install
        # its default, a closure over the instance. Through a weak reference: no reference
        # cycle instance -> vars -> getter -> instance, so fmi2FreeInstance frees the instance
        # (and the core's C memory) at once, not at the next cyclic garbage collection
        ref, name = weakref.ref(self), v.name
        if v.causality == "output":
            default = False if v.type == "Boolean" else 0.0

            def get():
                out = ref()._outputs_now()
                return default if out is None else out[name]  # never NaN: the call errs
            return get
        return lambda: ref().values[name]

    # ---------------------------------------------------------------- typed access
    def get_real(self, vrs):
        return self._get("GetReal", "Real", vrs, 0.0)

    def get_boolean(self, vrs):
        return self._get("GetBoolean", "Boolean", vrs, False)

    def get_integer(self, vrs):
        return self._get("GetInteger", "Integer", vrs, 0)

    def get_string(self, vrs):
        return self._get("GetString", "String", vrs, "")

    def _get(self, call, kind, vrs, default):
        table, values = self._by_vr[kind], self.values
        out, now = [], None
        for vr in vrs:
            decl = table.get(vr)
            if decl is None:
                var = self.vars.get(vr)
                self.fail(f"fmi2{call}: value reference {vr} is "
                          + (f"{var.name}, a {type(var).__name__}" if var else "unknown"))
                return [default] * len(vrs)
            if decl.causality != "output":
                out.append(values[decl.name])
                continue
            if now is None:  # the outputs once per call (one error logged if they fail)
                now = self._outputs_now() or False
            out.append(now[decl.name] if now else default)  # never NaN: the call errs
        return out

    def _outputs_now(self):
        """The cached outputs when they are current (the hot path of a master's getReal)."""
        c, f = self._cache, self._fast
        if (c is not None and c[0][0] is self._core and self._core is not None
                and c[0][1] == (f.steps if f is not None else 0)):
            return c[1]
        return self._current_outputs()

    def set_real(self, vrs, values):
        self._set("SetReal", "Real", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("SetBoolean", "Boolean", vrs, values)

    def set_integer(self, vrs, values):
        self._set("SetInteger", "Integer", vrs, values)

    def set_string(self, vrs, values):
        self._set("SetString", "String", vrs, values)

    def _set(self, call, kind, vrs, values):
        """All or nothing: every value checked (type, finiteness, range, when it may be set),
        then the parameters as a whole, and only then applied."""
        staged, table, parameters = dict(self.values), self._by_vr[kind], False
        for vr, x in zip(vrs, values):
            decl = table.get(vr)
            if decl is None:
                var = self.vars.get(vr)
                return self.fail(f"fmi2{call}: value reference {vr} is "
                                 + (f"{var.name}, a {type(var).__name__}" if var else "unknown"))
            if decl.causality == "output":
                return self.fail(f"fmi2{call}: {decl.name} is an output (read only)")
            if decl.causality == "parameter" and self._core is not None:
                return self.fail(f"parameter {decl.name} is fixed after initialization "
                                 f"(tried {decl.name} = {x!r})")
            x = float(x)
            error = decl.bounds_error(x)
            if error:
                return self.fail(f"fmi2{call}: {error}")
            staged[decl.name] = x
            parameters = parameters or decl.causality == "parameter"
        if parameters:
            error = self.check_parameters(staged)
            if error:
                return self.fail(f"fmi2{call}: {error}")
        error = self.check_inputs(staged)
        if error:
            return self.fail(f"fmi2{call}: {error}")
        self.values = staged
        self._cache = None  # friction and stuck feed through from the inputs

    # ---------------------------------------------------------------- FMI calls
    def setup_experiment(self, start_time, stop_time, tolerance):
        if tolerance is not None and not (math.isfinite(tolerance) and tolerance > 0.0):
            return self.fail(f"fmi2SetupExperiment: tolerance must be finite and > 0, got "
                             f"{tolerance!r}")
        if not math.isfinite(start_time or 0.0):
            return self.fail(f"fmi2SetupExperiment: startTime must be finite, got {start_time!r}")
        self._t0 = float(start_time or 0.0)
        # the solver's tolerance range (SolverOptions): a master's request is clipped to it
        self._tolerance = None if tolerance is None else min(max(float(tolerance), 1e-13), 1e-2)

    def exit_initialization_mode(self):
        core = self._new_core()
        if core is None:
            return
        self._core, self._cache = core, None
        if self._current_outputs() is None:  # e.g. a Bi so small the modes overflow
            self._core = None

    def do_step(self, current_time, step_size):
        """fmi2DoStep. Guards itself by never_raise's rules (the hot path: no wrapper around it)
        and is all or nothing: the core's checkpoint and the output cache are the only state a
        step changes. Always True: after fail() the shim returns fmi2Error (False would mean
        fmi2Discard)."""
        try:
            if self._broken:
                raise RuntimeError(self._broken)
            core = self._core
            if core is None:
                self.fail("fmi2DoStep called before initialization")
                return True
            if not 0.0 <= step_size < math.inf:  # NaN fails both
                self.fail(f"communicationStepSize must be finite and >= 0, got {step_size!r}")
                return True
            # the communication point itself is the shim's to check (the last successful time);
            # the inputs were checked when they were set (setReal, setFMUstate)
            token = core.checkpoint()
            try:  # the core keeps its state on any error, and never commits a non-finite one
                self._cache = None
                self.advance(core, step_size)
                # the outputs now (cached for the master's getReal): a state whose outputs
                # cannot be represented (a finite tau state times an SI scale overflows) is
                # not committed
                if self.OUTPUTS_MAY_OVERFLOW and self._current_outputs() is None:
                    core.rollback(token)  # the cache stays empty: the outputs failed
                    self.fail(f"doStep from t = {current_time!r} by {step_size!r}: refused, "
                              f"the outputs after it are not representable (see above); the "
                              f"state is kept")
            except BaseException as e:  # noqa: BLE001 - any escape would be fmi2Fatal
                core.rollback(token)  # also after an interrupt between the core's own updates
                self._cache = None
                self.fail(f"doStep from t = {current_time!r} by {step_size!r}: "
                          f"{type(e).__name__}: {e}")
        except BaseException as e:  # noqa: BLE001 - never_raise's rules, by hand
            report(self, describe(self, "do_step", (current_time, step_size)), e)
        self._arm()  # the step may have refined the modes or rolled back: new buffers
        return True
    do_step.never_raises = True

    def _inputs(self) -> dict:
        return {v.name: self.values[v.name] for v in self.variables if v.causality == "input"}

    # ---------------------------------------------------------------- FMU state
    def _get_fmu_state(self):
        return FmuState({"model": self.MODEL, "build": self.BUILD, "values": self.values,
                         "t0": self._t0, "tolerance": self._tolerance,
                         "core": None if self._core is None else self.core_state(self._core)})

    def _set_fmu_state(self, state):
        """All or nothing: the whole state is checked and the new core built before anything
        of this instance changes."""
        if isinstance(state, RejectedState):
            return self.fail(state.reason)
        if not isinstance(state, FmuState):
            return self.fail(f"fmi2SetFMUstate: not an FMU state ({type(state).__name__})")
        p = state.payload
        try:
            if p.get("model") != self.MODEL or p.get("build") != self.BUILD:
                raise ValueError(f"the state is of {p.get('model')!r} build {p.get('build')!r}; "
                                 f"this FMU is {self.MODEL!r} build {self.BUILD!r}")
            values, t0, tol = p["values"], p["t0"], p["tolerance"]
            if not isinstance(values, dict) or set(values) != set(self.values):
                raise ValueError("its variables are not this FMU's")
            for name, x in values.items():
                if isinstance(x, bool) or not isinstance(x, (int, float)):
                    raise ValueError(f"{name} = {x!r} is not a number")
                error = self._by_name[name].bounds_error(float(x))
                if error:
                    raise ValueError(error)
            values = {k: float(x) for k, x in values.items()}
            if not (isinstance(t0, (int, float)) and math.isfinite(t0)):
                raise ValueError(f"t0 = {t0!r}")
            if tol is not None and not (isinstance(tol, (int, float)) and 1e-13 <= tol <= 1e-2):
                raise ValueError(f"tolerance = {tol!r}")
            error = self.check_parameters(values) or self.check_inputs(values)
            if error:
                raise ValueError(error)
            if (p["core"] is None) != (self._core is None):
                raise ValueError("it was taken " + ("before" if p["core"] is None else "after")
                                 + " initialization, this instance is "
                                 + ("not " if self._core is None else "") + "initialized")
            saved = self._tolerance
            self._tolerance = tol  # make_core reads it
            try:
                core = None if p["core"] is None else self.restore_core(values, p["core"])
            finally:
                self._tolerance = saved
        except (KeyError, TypeError, ValueError, ArithmeticError, RuntimeError) as e:
            return self.fail(f"fmi2SetFMUstate: state rejected: {e}")
        self.values, self._t0, self._tolerance = values, float(t0), tol
        self._core, self._cache = core, None


guard(Slave)
