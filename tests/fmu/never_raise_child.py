"""Exceptions nobody foresaw, injected into a live FMU's Python slave (the child of
tests/fmu/test_never_raise.py; a fatal status, a crash or a hang must not take pytest with it).

    python tests/fmu/never_raise_child.py UNZIPDIR

For each case a hook the entry point calls is made to raise, the FMI call is made through the
raw C functions, the hook is put back and the instance used again. Prints one line
``NEVER-RAISE `` + JSON: per case the status, the messages, whether the serialized FMU state is
the same as before and the status of a normal call afterwards.
"""
from __future__ import annotations

import json
import sys
from ctypes import byref, c_double, c_uint, c_void_p
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fuzz_child import Harness, slave_object  # noqa: E402


def raiser(exc):
    def hook(*args, **kwargs):
        raise exc
    return hook


class BadScene(dict):
    """A lean scene whose every lookup raises (setup_experiment reads it)."""

    def __bool__(self):
        return True

    def get(self, key, default=None):
        raise SystemExit(3)


class Cases(Harness):
    def result(self):
        return {"hang": self.hang}

    def slave_object(self, name):
        return slave_object(name)

    def fresh(self, name, initialize=True):
        s = self.new_slave(name)
        d, c = s.dll, s.component
        assert d.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0
        assert d.fmi2EnterInitializationMode(c) == 0
        if initialize:
            assert d.fmi2ExitInitializationMode(c) == 0
            assert d.fmi2DoStep(c, 0.0, 0.05, 1) == 0
        return s, d, c, self.slave_object(name)

    def run(self):
        self.start_watchdog()
        inp = self.inputs[0]
        out = {}

        def case(label, obj, attr, value, fmi_call, after, kind=""):
            """obj.attr = value during fmi_call(); then put back and after() (a status)."""
            d, c = self.d, self.c
            before, _ = self.serialized(d, c)
            had = attr in obj.__dict__
            old = obj.__dict__.get(attr)
            setattr(obj, attr, value)
            st = self.raw(label, fmi_call)
            msgs = [m for _, m in self.messages]
            if had:
                setattr(obj, attr, old)
            else:
                delattr(obj, attr)
            now, _ = self.serialized(d, c)
            same = (before[:24] == now[:24] and before[32:] == now[32:]) if kind == "doStep" \
                else before == now
            out[label] = {"status": st, "messages": msgs, "unchanged": same,
                          "after": self.raw(label + ".after", after)}

        s, self.d, self.c, o = self.fresh("cases")
        d, c = self.d, self.c
        vr1 = (c_uint * 1)(self.vr[inp])
        step = (lambda: d.fmi2DoStep(c, 0.05, 0.05, 1))
        case("setReal/OverflowError", o, "check_inputs", raiser(OverflowError(34, "range")),
             lambda: d.fmi2SetReal(c, vr1, 1, (c_double * 1)(2.0)), step)
        case("setReal/surrogate", o, "check_inputs", raiser(ValueError("bad \udcff byte")),
             lambda: d.fmi2SetReal(c, vr1, 1, (c_double * 1)(2.0)),
             lambda: d.fmi2DoStep(c, 0.1, 0.05, 1))
        def python_path():
            # the Python path of doStep and getReal (the native one has no Python to interrupt):
            # its handle unarmed until the next call that changes something re-arms it
            if o._fast is not None:
                o._fast.ready = 0

        o._cache = None
        vals = (c_double * len(self.outputs))()
        vrs = (c_uint * len(self.outputs))(*(self.vr[n] for n in self.outputs))
        case("getReal/SystemExit", o, "outputs", raiser(SystemExit(2)),
             lambda: (python_path(), d.fmi2GetReal(c, vrs, len(self.outputs), vals))[1],
             lambda: d.fmi2GetReal(c, vrs, len(self.outputs), vals))
        def python_step(t):
            python_path()
            return d.fmi2DoStep(c, t, 0.05, 1)

        case("doStep/KeyboardInterrupt", o._core, "checkpoint", raiser(KeyboardInterrupt()),
             lambda: python_step(0.15), lambda: python_step(0.15), kind="doStep")
        case("doStep/KeyboardInterrupt in the core", o, "advance", raiser(KeyboardInterrupt()),
             lambda: python_step(0.2), lambda: python_step(0.2), kind="doStep")
        h = c_void_p()
        case("getFMUstate/MemoryError", o, "core_state", raiser(MemoryError()),
             lambda: d.fmi2GetFMUstate(c, byref(h)), lambda: d.fmi2GetFMUstate(c, byref(h)))
        case("setFMUstate/KeyboardInterrupt", o, "restore_core", raiser(KeyboardInterrupt()),
             lambda: d.fmi2SetFMUstate(c, h), lambda: d.fmi2SetFMUstate(c, h))
        d.fmi2FreeFMUstate(c, byref(h))
        d.fmi2FreeInstance(c)

        s, self.d, self.c, o = self.fresh("init", initialize=False)
        d, c = self.d, self.c
        case("exitInit/MemoryError", o, "make_core", raiser(MemoryError()),
             lambda: d.fmi2ExitInitializationMode(c), lambda: d.fmi2ExitInitializationMode(c))
        # fmi2Reset builds a new instance: its __init__ fails; every call then says why
        base = type(o).__mro__[1]  # fmi.slave.Slave
        real = base.__dict__["__init__"]
        base.__init__ = raiser(MemoryError())
        try:
            st_reset = self.raw("reset", d.fmi2Reset, c)
            st_setup = self.raw("setup", d.fmi2SetupExperiment, c, 0, 0.0, 0.0, 0, 0.0)
            msgs = [m for _, m in self.messages]
        finally:
            base.__init__ = real
        out["reset/MemoryError in __init__"] = {
            "status": st_setup, "reset": st_reset, "messages": msgs, "unchanged": True,
            "after": self.raw("reset again", d.fmi2Reset, c) or
            d.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) or d.fmi2EnterInitializationMode(c)
            or d.fmi2ExitInitializationMode(c) or d.fmi2DoStep(c, 0.0, 0.05, 1)}
        d.fmi2FreeInstance(c)

        if self.model == "FrogSlider":  # its setup_experiment reads the lean scene
            s = self.new_slave("setup")
            self.d, self.c, o = s.dll, s.component, self.slave_object("setup")
            d, c = self.d, self.c
            case("setupExperiment/SystemExit", o, "scene", BadScene(),
                 lambda: d.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
                 lambda: d.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0))
            d.fmi2FreeInstance(c)
        return out


def main():
    res = Cases(sys.argv[1]).run()
    sys.stdout.write("NEVER-RAISE " + json.dumps(res) + "\n")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
