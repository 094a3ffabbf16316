"""The never-raise wrapper around every method pythonfmu 0.7 calls on a slave.

pythonfmu's native library (PySlaveInstance.cpp) calls, per FMI function, one method of the
instance: ``__init__`` (fmi2Instantiate, and fmi2Reset, which builds a new instance),
``_get_log_queue`` (the slave's own never raises), ``setup_experiment(start, stop, tolerance)``, ``enter_initialization_mode``,
``exit_initialization_mode``, ``do_step(t, h)`` (its truth is the status: False is fmi2Discard),
``terminate``, ``set_real/integer/boolean/string(vrs, values)``,
``get_real/integer/boolean/string(vrs)`` (a list of ``len(vrs)`` values, read without a check),
``_get_fmu_state`` and ``_set_fmu_state(state)``; fmi2FreeFMUstate is a Py_XDECREF. Serializing
and deserializing go to the entry class's static methods (fmi/entry.py), which guard themselves.

An exception out of any of them is fmi2Fatal: pythonfmu fetches and clears it, and the instance
is dead. So ``guard(cls)`` wraps each of these methods a class defines: any exception
(``BaseException``) becomes an fmi2Error message naming the call, its values and the exception,
the instance's attributes are put back as they were before the call (all or nothing even for an
exception nobody foresaw), and the call returns what the failed call stands for (nothing; True
for do_step; ``len(vrs)`` defaults for a getter). A getter's result is checked too (a list of
``len(vrs)`` values of its type), so the native side never reads past it or gets a non-number.

One entry point guards itself instead, by the same rules: ``Slave.do_step``, the hot path (a
wrapper's call and copy of the instance's attributes cost ~1 us a step, as much as the rest of
the adapter); it is all or nothing through the core's checkpoint, and ``never_raises`` tells
``guard`` to leave it alone.

Nothing propagates, deliberately, KeyboardInterrupt and SystemExit included: raised into
pythonfmu they would reach nobody (it clears them) and would only kill the instance. An interrupt
arrives here only when the host is a Python process (fmpy): the call is then abandoned with
fmi2Error ("interrupted"), which an fmpy master raises as an exception in its own thread, and
the instance stays usable. sys.exit in a model cannot end the master's process either.
"""
from __future__ import annotations

import functools

from pythonfmu.enums import Fmi2Status
from pythonfmu.logmsg import LogMsg

# FMI name, and what the call returns when it fails (a function of the call's arguments)
_NOTHING = (lambda args: None)
ENTRY_POINTS = {
    "setup_experiment": ("fmi2SetupExperiment", _NOTHING),
    "enter_initialization_mode": ("fmi2EnterInitializationMode", _NOTHING),
    "exit_initialization_mode": ("fmi2ExitInitializationMode", _NOTHING),
    "do_step": ("fmi2DoStep", lambda args: True),  # the logged error is the status
    "terminate": ("fmi2Terminate", _NOTHING),
    "set_real": ("fmi2SetReal", _NOTHING),
    "set_integer": ("fmi2SetInteger", _NOTHING),
    "set_boolean": ("fmi2SetBoolean", _NOTHING),
    "set_string": ("fmi2SetString", _NOTHING),
    "get_real": ("fmi2GetReal", lambda args: [0.0] * _count(args)),
    "get_integer": ("fmi2GetInteger", lambda args: [0] * _count(args)),
    "get_boolean": ("fmi2GetBoolean", lambda args: [False] * _count(args)),
    "get_string": ("fmi2GetString", lambda args: [""] * _count(args)),
    "_get_fmu_state": ("fmi2GetFMUstate", None),   # the model's rejected state (see guard)
    "_set_fmu_state": ("fmi2SetFMUstate", _NOTHING),
}
_GETTER_TYPE = {"get_real": float, "get_integer": int, "get_boolean": bool, "get_string": str}
# the one message that needs no memory to make (a MemoryError while reporting one)
_LAST_RESORT = LogMsg(Fmi2Status.error, "logStatusError",
                      "an exception could not be reported (out of memory?); the call did nothing")


def _count(args) -> int:
    try:
        return len(args[0])
    except BaseException:  # noqa: BLE001 - pythonfmu always passes a list
        return 0


def describe(slave, name: str, args) -> str:
    """The call with its values, e.g. ``fmi2SetReal(a_th = 1e-300)``."""
    fmi = ENTRY_POINTS[name][0] if name in ENTRY_POINTS else name
    try:
        if name.startswith("set_") and len(args) == 2:
            names = slave._names(args[0])
            return f"{fmi}({', '.join(f'{n} = {x!r}' for n, x in zip(names, args[1]))})"
        if name.startswith("get_") and args:
            return f"{fmi}({', '.join(slave._names(args[0]))})"
        if name == "do_step" and len(args) == 2:
            return (f"{fmi}(currentCommunicationPoint = {args[0]!r}, communicationStepSize = "
                    f"{args[1]!r})")
        if name == "setup_experiment" and len(args) == 3:
            return f"{fmi}(startTime = {args[0]!r}, stopTime = {args[1]!r}, tolerance = {args[2]!r})"
    except BaseException:  # noqa: BLE001 - a description is never worth an escape
        pass
    return fmi


def report(slave, call: str, e: BaseException) -> None:
    """Log ``e`` as the fmi2Error of ``call``; never raises."""
    try:
        what = ("interrupted (KeyboardInterrupt)" if isinstance(e, KeyboardInterrupt) else
                f"{type(e).__name__}: {str(e)[:1000]}")
        slave.fail(f"{call}: {what} -- an unexpected error; the call changed nothing")
    except BaseException:  # noqa: BLE001 - e.g. MemoryError again
        try:
            slave.__dict__.setdefault("log_queue", []).append(_LAST_RESORT)
        except BaseException:  # noqa: BLE001
            pass


def _arm(slave) -> None:
    try:
        arm = getattr(type(slave), "_arm", None)
        if arm is not None:
            arm(slave)
    except BaseException:  # noqa: BLE001 - _arm never raises; this is for a broken instance
        pass


def _wrap(name: str, fn):
    on_error = ENTRY_POINTS[name][1]
    kind = _GETTER_TYPE.get(name)
    mutates = kind is None

    @functools.wraps(fn)
    def call(self, *args):
        broken = self.__dict__.get("_broken")
        saved = dict(self.__dict__) if mutates else None
        try:
            if broken:
                raise RuntimeError(broken)
            result = fn(self, *args)
            if kind is not None:  # read by the native side without a check: make it right
                if type(result) is not list or len(result) != len(args[0]):
                    raise TypeError(f"{name} returned {type(result).__name__} of "
                                    f"{len(result) if hasattr(result, '__len__') else '?'} "
                                    f"values for {len(args[0])} value references")
                result = list(map(kind, result))
            return result
        except BaseException as e:  # noqa: BLE001 - see the module docstring
            if saved is not None:
                try:
                    self.__dict__.clear()
                    self.__dict__.update(saved)
                except BaseException:  # noqa: BLE001
                    pass
            report(self, describe(self, name, args), e)
            if on_error is None:
                return self.rejected_state(f"fmi2GetFMUstate failed: {type(e).__name__}")
            return on_error(args)
        finally:
            if mutates:  # the native doStep follows what the call left (Slave._arm)
                _arm(self)
    call.never_raises = True
    return call


def _wrap_init(fn):
    @functools.wraps(fn)
    def init(self, **kwargs):
        try:
            fn(self, **kwargs)
        except BaseException as e:  # noqa: BLE001 - fmi2Reset builds the instance: no fatal
            self.__dict__.setdefault("log_queue", [])
            self.__dict__.setdefault("vars", {})
            if not self.__dict__.get("_broken"):
                self._broken = (f"the instance could not be created ({type(e).__name__}: "
                                f"{str(e)[:500]}); free it")
            report(self, "fmi2Instantiate", e)
    init.never_raises = True
    return init


def guard(cls) -> None:
    """Wrap the entry points ``cls`` itself defines (see the module docstring)."""
    for name in ENTRY_POINTS:
        fn = cls.__dict__.get(name)
        if fn is not None and not getattr(fn, "never_raises", False):
            setattr(cls, name, _wrap(name, fn))
    init = cls.__dict__.get("__init__")
    if init is not None and not getattr(init, "never_raises", False):
        cls.__init__ = _wrap_init(init)
