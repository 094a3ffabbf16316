"""One random FMI 2.0 call sequence against a FrogSlider FMU (FrogSlider or FrogSliderSI: the
model description says which), in a process of its own.

    python tests/fmu/fuzz_child.py FMU SEED N_CALLS

FMU is the .fmu or the folder it was extracted to. Prints one JSON line (prefix ``FUZZ-RESULT ``):
the counts of the calls by kind and status and every oracle violation seen. The calls go to the
raw C functions (``FMU2Slave.dll``, whose prototypes fmpy sets), so every status is seen as the
FMU returns it. A watchdog thread enforces 10 s per call: it prints the result so far with the
hung call and leaves with ``os._exit(3)``.

The oracles checked here (tests/fmu/test_fuzz_fmi.py asserts them over all sequences):
- fatal: no call returns fmi2Fatal;
- nonfinite_ok: no fmi2GetReal/fmi2GetRealStatus returns fmi2OK/fmi2Warning with a non-finite value;
- state_changed_after_error: the instance's serialized FMU state (taken before every call on an
  instance) is the same after a call that returned fmi2Error. Excluded: bytes 24..31 of the shim
  header (the status of the last fmi2DoStep, which fmi2GetStatus(fmi2DoStepStatus) must report,
  so a failed doStep that reached the model legitimately sets it to fmi2Error, and the checksum
  over it) -- only when the call was an fmi2DoStep;
- unusable_after_error: after an fmi2Error, in step mode, fmi2DoStep(lastSuccessfulTime, 0.01)
  with the usual inputs (h_F = h_T = 1; F = 9.31e4 N, T_amb = 298.15 K) works (fmi2OK; for an
  instance that accepted extreme values or a damaged state, an error from the model is accepted,
  a rejection by the state machine or the time check never); the state is then put back with fmi2SetFMUstate and must serialize to the same bytes;
- illegal_call_ok / legal_call_rejected: the FMI 2.0 co-simulation call order, as tracked here;
- time_mismatch: fmi2GetRealStatus(fmi2LastSuccessfulTime) is the tracked last successful time;
- param_after_init_ok: a parameter set in step mode is fmi2Error;
- damaged_accepted: truncated, empty, random, wrong-typed or foreign bytes are fmi2Error on
  fmi2DeSerializeFMUstate (a flipped bit may give another valid state: counted, not a violation).
"""
from __future__ import annotations

import json
import math
import os
import random
import struct
import sys
import threading
import time
from ctypes import byref, c_char, c_double, c_int, c_size_t, c_uint, c_void_p

# a call running longer is a hang (the parent passes 10 s, longer under the sanitizers)
CALL_TIMEOUT = float(os.environ.get("FUZZ_CALL_TIMEOUT", "10"))
TRACE = os.environ.get("FUZZ_TRACE") == "1"   # every call and its status on stderr
RESULT_PREFIX = "FUZZ-RESULT "
MAX_INSTANCES = 4
HEADER = 32
LAST_DOSTEP = slice(24, 28)   # shim header: the status of the last fmi2DoStep
QUARANTINE_SAFE = 200         # the shim keeps 256 freed handles unrecycled

# the FMI 2.0 co-simulation masks (fmi2_status_shim.c), on the tracked mode
INST, INIT, STEP, TERM, FATAL = "instantiated", "initializationMode", "stepComplete", \
    "terminated", "fatal"
HEADER_MODE = {1: INST, 2: INIT, 4: STEP, 8: TERM}
ANY = {INST, INIT, STEP, TERM}
MASK = {
    "setupExperiment": {INST}, "enterInit": {INST}, "exitInit": {INIT}, "terminate": {STEP},
    "reset": ANY, "getReal": {INIT, STEP, TERM}, "getBoolean": {INIT, STEP, TERM},
    "setReal": {INST, INIT, STEP}, "doStep": {STEP}, "getRealStatus": {STEP, TERM},
    "getStatus": {STEP, TERM}, "getFMUstate": ANY, "setFMUstate": ANY, "freeFMUstate": ANY,
    "serialize": ANY, "deserialize": ANY,
}
# per model: the sane values of the parameters and the inputs (the first of each input is what
# the usability check sets); any other value drawn is "exotic"
SANE_TAU_INPUT = [1.0, 0.5, 0.0, -1.0, 2.0, 5e-324, 1.5]
SANE = {
    "FrogSlider": {
        "Bi": [5.0, 1.0, 20.0], "gamma": [1.87, 0.0, 3.0], "eps1": [800.0, 400.0, 586.5, 0.0],
        "m0": [0.14, 0.2, -0.14], "f_c": [0.045384, 0.0], "f_s": [0.046685, 0.0],
        "v_s": [20.0, 5.0], "f_v": [0.0, 0.1], "z0": [0.0, 1.0, -3.0],
        "h_F": SANE_TAU_INPUT, "h_T": SANE_TAU_INPUT},
    "FrogSliderSI": {  # the default steel plate, the paper's mass, a few other plates
        "L": [0.01, 0.02, 0.005], "E": [1.9e11, 2.1e11, 7e10], "nu": [0.3, 0.0, 0.25],
        "alpha_th": [1.4e-5, 1.2e-5, 2.3e-5], "k_th": [21.0, 50.0, 15.0],
        "a_th": [5.9e-6, 1.2e-5, 9.7e-5], "h_c": [10500.0, 1000.0, 5e4],
        "M": [1.57, 2.388e7, 10.0], "A": [0.01, 0.02], "T_ref": [293.15, 300.0, 350.0],
        "f_c": [0.045384, 0.0], "f_s": [0.046685, 0.0], "v_s": [0.0118, 0.003],
        "f_v": [0.0, 170.0], "x0": [0.0, 0.01, -0.03],
        "F": [9.31e4, 5e4, 0.0, -9.31e4, 1.2e5], "T_amb": [298.15, 293.15, 290.0, 310.0]},
}
EXTREME = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 0.0, -1.0, -5e-324, 1e300,
           -1e300, 1e6, -1e6, 1e-300]
NORMAL_STEPS = [0.05, 0.05, 0.01, 1e-4, 0.5, 2.0, 10.0, 0.0]
BAD_STEPS = [-0.1, -5e-324, math.nan, math.inf, -math.inf]
HUGE_STEP = 1e6
# damaged bytes: rejected by fmi2DeSerializeFMUstate (the format: shim header, magic, build, JSON
# object of this model and build) ...
REJECT_AT_DESERIALIZE = {
    "truncated", "empty", "random", "random_after_header", "random_after_magic", "foreign_build",
    "build_other", "model_other", "json_not_object", "payload_type", "deep_nesting",
    "header_time_nan", "header_state_zero", "header_state_two_bits", "header_last_status"}
# ... or, well-formed but wrong contents, rejected at the latest by fmi2SetFMUstate (the slave
# validates a state's contents before it is applied); a flipped bit may give another valid state
REJECT_AT_SET = {
    "core_number", "core_string", "core_list", "values_list", "value_string", "value_nan",
    "value_missing", "t0_nan", "t0_string", "tolerance_zero", "tolerance_big", "counter_inf",
    "counter_negative", "counter_float", "h_next_zero", "core_t_nan", "core_a_nan",
    "core_a_short", "core_n_modes", "core_stuck_int", "core_direction_zero",
    "core_u_while_stuck", "core_extra_field", "core_format"}
# a re-signed header whose clock differs from the payload's is a state the master made: it may be
# applied (the shim's clock is the communication points'), and the instance must stay usable
MUST_REJECT = REJECT_AT_DESERIALIZE | REJECT_AT_SET


def slave_object(name):
    """The Python slave of the instance ``name`` of an FMU loaded in this process."""
    import gc
    gc.collect()
    found = [o for o in gc.get_objects() if not isinstance(o, type)
             and any(c.__name__ == "Fmi2Slave" for c in type(o).__mro__[1:])
             and getattr(o, "instance_name", None) == name]
    assert len(found) == 1, found
    return found[0]


def finite(x):
    return isinstance(x, float) and math.isfinite(x)


class Instance:
    def __init__(self, slave, name):
        self.slave, self.dll, self.c, self.name = slave, slave.dll, slave.component, name
        self.mode = INST
        self.start = 0.0
        self.time = 0.0
        self.exotic = False    # extreme values or a damaged state accepted: the model may fail
        self.damaged = False   # a damaged (bit-flipped) state accepted
        self.pending_params_exotic = False


class Handle:
    def __init__(self, value, mode, time_, start, exotic, damaged, origin, poison=None):
        self.value, self.mode, self.time, self.start = value, mode, time_, start
        self.exotic, self.damaged, self.origin = exotic, damaged, origin
        self.poison = poison   # the damage variant, when fmi2SetFMUstate must reject it


class Harness:
    """An FMU driven through its raw C functions (``FMU2Slave.dll``, whose prototypes fmpy sets):
    the model description, a logger that keeps the running call's messages, a watchdog thread
    (a call > CALL_TIMEOUT: it prints ``result()`` with the hung call after RESULT_PREFIX and
    leaves with ``os._exit(3)``), timed calls and serialized FMU states. The Fuzzer here and
    tests/fmu/param_child.py build on it."""

    def __init__(self, fmu):
        from fmpy import extract, read_model_description
        if os.path.isdir(fmu):
            self.unzipdir = fmu
        else:
            import tempfile
            self.unzipdir = extract(fmu, tempfile.mkdtemp(prefix="fuzz_"))
        self.md = read_model_description(self.unzipdir)
        self.model = self.md.coSimulation.modelIdentifier
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.type = {v.name: v.type for v in self.md.modelVariables}
        self.caus = {v.name: v.causality for v in self.md.modelVariables}
        self.params = [n for n, c in self.caus.items() if c == "parameter"]
        self.inputs = [n for n, c in self.caus.items() if c == "input"]
        self.reals = [n for n, t in self.type.items() if t == "Real"]
        self.outputs = [n for n, c in self.caus.items() if c == "output" and self.type[n] == "Real"]
        # strictly positive parameters (FMI's min is inclusive: the description says "(> 0)")
        self.positive = [v.name for v in self.md.modelVariables if v.causality == "parameter"
                         and "(> 0)" in (v.description or "")]
        self.max_call = (0.0, "")
        self.messages: list[tuple[int, str]] = []
        self.current = None     # (start, description) of the running call
        self.callbacks = self._callbacks()
        self.call_index = 0
        self.hang = None

    def result(self) -> dict:
        raise NotImplementedError

    # ------------------------------------------------------------------ plumbing
    def _callbacks(self):
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy.logging import addLoggerProxy

        def logger(env, inst, status, cat, message):
            self.messages.append((status, message.decode("utf-8", "replace")[:300]))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        self._keep = cb
        return cb

    def start_watchdog(self):
        threading.Thread(target=self.watchdog, daemon=True).start()

    def watchdog(self):
        while True:
            time.sleep(0.05)
            cur = self.current
            if cur is not None and time.perf_counter() - cur[0] > CALL_TIMEOUT:
                self.hang = {"call": cur[1], "seconds": round(time.perf_counter() - cur[0], 2),
                             "index": self.call_index}
                os.write(1, (RESULT_PREFIX + json.dumps(self.result(), default=str)
                             + "\n").encode())
                os._exit(3)

    def raw(self, desc, fn, *args):
        """One C call, timed under the watchdog."""
        self.messages = []
        t0 = time.perf_counter()
        self.current = (t0, desc)
        try:
            res = fn(*args)
        finally:
            self.current = None
        dt = time.perf_counter() - t0
        if dt > self.max_call[0]:
            self.max_call = (dt, desc)
        return res

    def new_slave(self, name, logging_on=False):
        """An fmpy FMU2Slave of this FMU, instantiated with the harness's callbacks (fmpy raises
        when fmi2Instantiate gives NULL)."""
        from fmpy.fmi2 import FMU2Slave
        s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                      modelIdentifier=self.model, instanceName=name)
        s.instantiate(loggingOn=logging_on, callbacks=self.callbacks)
        return s

    def serialized(self, d, c):
        """(bytes, None) of the instance's FMU state now, or (None, (failed call, status))."""
        h = c_void_p()
        if self.raw("snapshot.get", d.fmi2GetFMUstate, c, byref(h)) != 0:
            return None, ("fmi2GetFMUstate", -1)
        n = c_size_t()
        st = self.raw("snapshot.size", d.fmi2SerializedFMUstateSize, c, h, byref(n))
        buf = (c_char * max(n.value, 1))()
        st2 = self.raw("snapshot.ser", d.fmi2SerializeFMUstate, c, h, buf, n.value) if st == 0 else 3
        self.raw("snapshot.free", d.fmi2FreeFMUstate, c, byref(h))
        if st or st2:
            return None, ("serialize", max(st, st2))
        return bytes(buf), None


class Fuzzer(Harness):
    def __init__(self, fmu, seed, n_calls):
        super().__init__(fmu)
        self.seed, self.n_calls = seed, n_calls
        self.rng = random.Random(seed)
        self.sane = SANE[self.model]
        self.instances: list[Instance] = []
        self.handles: list[Handle] = []
        self.freed: list[tuple[int, int]] = []   # (pointer value, free counter when freed)
        self.frees = 0
        self.blobs: list[tuple[bytes, dict]] = []
        self.by_kind: dict = {}
        self.status_hist = {str(k): 0 for k in range(6)}
        self.violations: list[dict] = []
        self.counts = {"calls": 0, "errors": 0, "fatal": 0, "nonfinite_ok": 0,
                       "error_checks": 0, "usable_checks": 0, "usable_model_errors": 0,
                       "damaged_accepted": {}, "damaged_rejected": {}, "damaged_applied": {},
                       "damaged_rejected_by_set": {}, "snapshots": 0}

    def call(self, inst, kind, desc, fn, *args, check_order=True):
        """A counted fuzz call on an instance: status, counts, order oracle."""
        st = self.raw(desc, fn, *args)
        if TRACE:
            print(f"{self.call_index:3d} {inst.name if inst else '-':10s} "
                  f"{inst.mode if inst else '':20s} {desc} -> {st} {self.messages[-1:]}",
                  file=sys.stderr)
        self.counts["calls"] += 1
        k = self.by_kind.setdefault(kind, {"n": 0, "ok": 0, "warning": 0, "discard": 0,
                                           "error": 0, "fatal": 0})
        k["n"] += 1
        k[{0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal"}.get(st, "fatal")] += 1
        self.status_hist[str(st)] = self.status_hist.get(str(st), 0) + 1
        if st == 3:
            self.counts["errors"] += 1
        if st == 4:
            self.counts["fatal"] += 1
            self.violate("fatal", inst, desc, st)
            if inst is not None:
                inst.mode = FATAL
        if check_order and inst is not None and kind in MASK and inst.mode != FATAL:
            legal = inst.mode in MASK[kind]
            if not legal and st in (0, 1):
                self.violate("illegal_call_ok", inst, desc, st, mode=inst.mode)
            if legal and st == 3 and any("must not be called in state" in m
                                         for _, m in self.messages):
                self.violate("legal_call_rejected", inst, desc, st, mode=inst.mode)
        return st

    def violate(self, what, inst, desc, st, **extra):
        v = {"what": what, "seed": self.seed, "index": self.call_index, "call": desc,
             "status": st, "messages": [m for _, m in self.messages][-3:]}
        if inst is not None:
            v.update(instance=inst.name, damaged=inst.damaged, exotic=inst.exotic)
        v.update(extra)
        self.violations.append(v)

    # ------------------------------------------------------------------ FMU-state helpers
    def snapshot(self, inst):
        """The instance's serialized state (bytes), or None (fatal)."""
        if inst.mode == FATAL:
            return None
        self.counts["snapshots"] += 1
        blob, failed = self.serialized(inst.dll, inst.c)
        if failed is None or failed[0] != "fmi2GetFMUstate":
            self.frees += 1
        if failed:
            self.violate("snapshot_failed", inst, *failed)
            return None
        if self.rng.random() < 0.2:  # a pool of valid serialized states to deserialize (damaged)
            self.blobs.append((blob, {"mode": inst.mode, "time": inst.time, "start": inst.start,
                                      "exotic": inst.exotic, "damaged": inst.damaged}))
            del self.blobs[:-20]
        return blob

    @staticmethod
    def same(a, b, kind):
        if a is None or b is None:
            return True
        if kind == "doStep":  # the last doStep status may legitimately become fmi2Error
            # the last doStep's status and the checksum over it may change; nothing else
            return a[:24] == b[:24] and a[32:] == b[32:]
        return a == b

    def usable_check(self, inst, desc):
        """After an fmi2Error in step mode: a normal doStep from the last successful time."""
        if inst.mode != STEP:
            return
        d, c = inst.dll, inst.c
        self.counts["usable_checks"] += 1
        before = self.snapshot(inst)
        h = c_void_p()
        if self.raw("usable.get", d.fmi2GetFMUstate, c, byref(h)) != 0:
            return self.violate("unusable_after_error", inst, desc, -1, step="getFMUstate")
        t = c_double()
        st = self.raw("usable.lst", d.fmi2GetRealStatus, c, 2, byref(t))
        problem = None
        if st != 0:
            problem = f"fmi2GetRealStatus -> {st}"
        else:
            usual = {n: self.sane[n][0] for n in self.inputs}
            vr = (c_uint * len(usual))(*(self.vr[n] for n in usual))
            st = self.raw("usable.set", d.fmi2SetReal, c, vr, len(usual),
                          (c_double * len(usual))(*usual.values()))
            if st != 0:
                problem = f"fmi2SetReal({usual}) -> {st}"
            else:
                st = self.raw(f"usable.doStep({t.value!r}, 0.01)", d.fmi2DoStep, c, t.value,
                              0.01, 1)
                msgs = [m for _, m in self.messages]
                if st != 0:
                    rejected = any("must not be called" in m or "ommunicationPoint" in m
                                   for m in msgs)
                    if rejected or not (inst.exotic or inst.damaged) or st == 4:
                        problem = f"fmi2DoStep({t.value!r}, 0.01) -> {st}: {msgs[-2:]}"
                    else:
                        self.counts["usable_model_errors"] += 1
        if problem:
            self.violate("unusable_after_error", inst, desc, st, problem=problem,
                         probe_time=t.value)
        st = self.raw("usable.restore", d.fmi2SetFMUstate, c, h)
        self.raw("usable.free", d.fmi2FreeFMUstate, c, byref(h))
        self.frees += 1
        if st != 0:
            return self.violate("restore_failed", inst, desc, st)
        after = self.snapshot(inst)
        if before is not None and after is not None and before != after:
            self.violate("restore_mismatch", inst, desc, st, first_diff=first_diff(before, after))

    # ------------------------------------------------------------------ drawing
    def pick_instance(self):
        return self.rng.choice(self.instances) if self.instances else None

    def value(self, name, bad_ok=True):
        r = self.rng.random()
        if bad_ok and r < 0.35:
            return self.rng.choice(EXTREME)
        return self.rng.choice(self.sane[name])

    def handle_arg(self, inst):
        """(pointer value, Handle or None, description) for a state call."""
        r = self.rng.random()
        live = [h for h in self.handles]
        fresh_freed = [p for p, k in self.freed if self.frees - k < QUARANTINE_SAFE]
        if live and r < 0.6:
            h = self.rng.choice(live)
            return h.value, h, "live" + ("" if h.origin == inst.name else "-other")
        if r < 0.75:
            return None, None, "NULL"
        if fresh_freed and r < 0.9:
            return self.rng.choice(fresh_freed), None, "freed"
        return self.rng.choice([0xDEADBEEF, 0x10, id(self) & ~0xF]), None, "unknown"

    # ------------------------------------------------------------------ the calls
    def do_instantiate(self):
        name = self.rng.choice(["a", "b", "a", "inst-%d" % len(self.instances)])
        desc = f"instantiate({name!r})"
        self.messages = []
        t0 = time.perf_counter()
        self.current = (t0, desc)
        try:
            s = self.new_slave(name, logging_on=self.rng.random() < 0.2)
        except Exception as e:  # noqa: BLE001 - fmpy raises when fmi2Instantiate gives NULL
            self.current = None
            self.violate("instantiate_failed", None, desc, -1, error=str(e))
            return
        self.current = None
        self.counts["calls"] += 1
        k = self.by_kind.setdefault("instantiate", {"n": 0, "ok": 0, "warning": 0,
                                                    "discard": 0, "error": 0, "fatal": 0})
        k["n"] += 1
        k["ok"] += 1
        self.instances.append(Instance(s, f"{name}#{self.call_index}"))

    def do_free_instance(self, inst):
        self.raw("freeInstance", inst.dll.fmi2FreeInstance, inst.c)
        self.counts["calls"] += 1
        k = self.by_kind.setdefault("freeInstance", {"n": 0, "ok": 0, "warning": 0,
                                                     "discard": 0, "error": 0, "fatal": 0})
        k["n"] += 1
        k["ok"] += 1
        self.instances.remove(inst)

    def step(self):
        rng = self.rng
        inst = self.pick_instance()
        if inst is None or (len(self.instances) < MAX_INSTANCES and rng.random() < 0.04):
            return self.do_instantiate()
        if inst.mode == FATAL:
            return self.do_free_instance(inst)
        kinds = [("setupExperiment", 5), ("enterInit", 6), ("exitInit", 6), ("setReal", 14),
                 ("getReal", 8), ("getBoolean", 3), ("doStep", 20), ("getFMUstate", 6),
                 ("setFMUstate", 7), ("freeFMUstate", 4), ("serialize", 4), ("deserialize", 8),
                 ("terminate", 2), ("reset", 1.5), ("getRealStatus", 3), ("getStatus", 1),
                 ("freeInstance", 0.7)]
        kind = rng.choices([k for k, _ in kinds], [w for _, w in kinds])[0]
        if rng.random() < 0.3:  # the life cycle's next call, so that every mode is reached
            kind = {INST: rng.choice(["setupExperiment", "enterInit", "enterInit"]),
                    INIT: rng.choice(["exitInit", "exitInit", "setReal"]),
                    STEP: "doStep", TERM: rng.choice(["reset", "getReal"])}[inst.mode]
        if kind == "freeInstance":
            return self.do_free_instance(inst)
        before = self.snapshot(inst)
        st, desc, info = getattr(self, "c_" + kind)(inst)
        if st == 3 and inst.mode != FATAL:
            self.counts["error_checks"] += 1
            after = self.snapshot(inst)
            if not self.same(before, after, kind):
                self.violate("state_changed_after_error", inst, desc, st,
                             first_diff=first_diff(before, after), **info)
            self.usable_check(inst, desc)

    def c_setupExperiment(self, inst):
        rng = self.rng
        variant = rng.choice(["normal", "normal", "normal", "start_nan", "start_inf", "tol_nan",
                              "tol_zero", "tol_negative", "stop_before_start", "stop_nan",
                              "tol_huge"])
        tol_def, tol, t0, stop_def, t1 = rng.random() < 0.5, rng.choice([1e-6, 1e-4, 1e-8]), \
            rng.choice([0.0, 0.0, 1.5, -2.0]), rng.random() < 0.3, 100.0
        if variant == "start_nan":
            t0 = math.nan
        elif variant == "start_inf":
            t0 = rng.choice([math.inf, -math.inf])
        elif variant == "tol_nan":
            tol_def, tol = True, math.nan
        elif variant == "tol_zero":
            tol_def, tol = True, 0.0
        elif variant == "tol_negative":
            tol_def, tol = True, -1e-6
        elif variant == "tol_huge":
            tol_def, tol = True, 1e308
        elif variant == "stop_before_start":
            stop_def, t1 = True, t0 - 1.0
        elif variant == "stop_nan":
            stop_def, t1 = True, math.nan
        desc = f"setupExperiment({variant}, tol={tol if tol_def else None}, t0={t0}, " \
               f"stop={t1 if stop_def else None})"
        st = self.call(inst, "setupExperiment", desc, inst.dll.fmi2SetupExperiment, inst.c,
                       int(tol_def), tol, t0, int(stop_def), t1)
        if st in (0, 1):
            inst.start = inst.time = t0
            if tol_def and tol > 1e-2:
                inst.exotic = True
        return st, desc, {}

    def c_enterInit(self, inst):
        st = self.call(inst, "enterInit", "enterInitializationMode",
                       inst.dll.fmi2EnterInitializationMode, inst.c)
        if st in (0, 1):
            inst.mode = INIT
        return st, "enterInitializationMode", {}

    def c_exitInit(self, inst):
        st = self.call(inst, "exitInit", "exitInitializationMode",
                       inst.dll.fmi2ExitInitializationMode, inst.c)
        if st in (0, 1):
            inst.mode = STEP
            inst.time = inst.start
            inst.exotic = inst.exotic or inst.pending_params_exotic
        return st, "exitInitializationMode", {}

    def c_terminate(self, inst):
        st = self.call(inst, "terminate", "terminate", inst.dll.fmi2Terminate, inst.c)
        if st in (0, 1):
            inst.mode = TERM
        return st, "terminate", {}

    def c_reset(self, inst):
        st = self.call(inst, "reset", "reset", inst.dll.fmi2Reset, inst.c)
        if st in (0, 1):
            inst.mode, inst.start, inst.time = INST, 0.0, 0.0
            inst.exotic = inst.damaged = inst.pending_params_exotic = False
        return st, "reset", {}

    def c_setReal(self, inst):
        rng = self.rng
        pool = self.inputs + self.params
        names = rng.sample(pool, rng.choice([1, 1, 2, 3]))
        vals = [self.value(n) for n in names]
        vrs = [self.vr[n] for n in names]
        r = rng.random()
        if r < 0.08:  # a non-writable or unknown value reference among them
            bad = rng.choice([self.vr["stuck"], 9999, self.vr[rng.choice(self.outputs)]])
            vrs.insert(rng.randrange(len(vrs) + 1), bad)
            vals.insert(vrs.index(bad), 1.0)
            names.insert(vrs.index(bad), f"#{bad}")
        elif r < 0.2 and len(names) > 1:  # one bad value among good ones
            i = rng.randrange(len(names))
            vals = [self.value(n, bad_ok=False) for n in names]
            vals[i] = rng.choice([math.nan, math.inf, -math.inf] +
                                 ([-1.0, 0.0] if names[i] in self.positive else []))
        desc = f"setReal({dict(zip(names, vals))})"
        st = self.call(inst, "setReal", desc, inst.dll.fmi2SetReal, inst.c,
                       (c_uint * len(vrs))(*vrs), len(vrs), (c_double * len(vals))(*vals))
        any_param = any(n in self.params for n in names)
        if st in (0, 1):
            if any_param and inst.mode == STEP and not inst.damaged:
                self.violate("param_after_init_ok", inst, desc, st)
            bad_vals = [(n, v) for n, v in zip(names, vals) if not math.isfinite(v)]
            if bad_vals:
                self.violate("nonfinite_value_accepted", inst, desc, st, values=str(bad_vals))
            extreme = any(v not in self.sane[n] for n, v in zip(names, vals))
            if extreme:
                if any(n in self.inputs for n, v in zip(names, vals) if v not in self.sane[n]):
                    inst.exotic = True
                if any(n in self.params for n, v in zip(names, vals) if v not in self.sane[n]):
                    inst.pending_params_exotic = True
                    if inst.mode == STEP:
                        inst.exotic = True
        return st, desc, {}

    def c_getReal(self, inst):
        rng = self.rng
        names = rng.sample(self.reals, rng.randint(1, 6))
        vrs = [self.vr[n] for n in names]
        if rng.random() < 0.15:
            bad = rng.choice([self.vr["stuck"], 9999, 2 ** 32 - 1])
            vrs.insert(rng.randrange(len(vrs) + 1), bad)
            names.insert(vrs.index(bad), f"#{bad}")
        out = (c_double * len(vrs))(*([12345.0] * len(vrs)))
        desc = f"getReal({names})"
        st = self.call(inst, "getReal", desc, inst.dll.fmi2GetReal, inst.c,
                       (c_uint * len(vrs))(*vrs), len(vrs), out)
        if st in (0, 1):
            bad = {n: out[i] for i, n in enumerate(names) if not math.isfinite(out[i])}
            if bad:
                self.counts["nonfinite_ok"] += 1
                self.violate("nonfinite_ok", inst, desc, st, values=str(bad))
        return st, desc, {}

    def c_getBoolean(self, inst):
        rng = self.rng
        vrs = [self.vr["stuck"]]
        if rng.random() < 0.3:
            vrs.append(rng.choice([self.vr[self.outputs[1]], self.vr[self.inputs[0]], 9999]))
            rng.shuffle(vrs)
        out = (c_int * len(vrs))()
        desc = f"getBoolean({vrs})"
        st = self.call(inst, "getBoolean", desc, inst.dll.fmi2GetBoolean, inst.c,
                       (c_uint * len(vrs))(*vrs), len(vrs), out)
        if st in (0, 1) and any(x not in (0, 1) for x in out):
            self.violate("boolean_not_0_or_1", inst, desc, st, values=list(out))
        return st, desc, {}

    def c_doStep(self, inst):
        rng = self.rng
        r = rng.random()
        if r < 0.0012:  # rare: each forwarded one runs into the 10 s watchdog (known bug)
            h = HUGE_STEP
        elif r < 0.12:
            h = rng.choice(BAD_STEPS)
        else:
            h = rng.choice(NORMAL_STEPS)
        r = rng.random()
        if r < 0.8:
            t, tdesc = inst.time, "t"
        elif r < 0.85:
            dt_ = rng.choice([1e-12, 9e-10, -9e-10])
            t, tdesc = inst.time + dt_ * max(1.0, abs(inst.time)), f"t{dt_:+g}"
        else:
            t, tdesc = rng.choice([(inst.time + 1.0, "t+1"), (inst.time - 0.05, "t-0.05"),
                                   (math.nan, "nan"), (math.inf, "inf"), (-math.inf, "-inf"),
                                   (1e308, "1e308")])
        desc = f"doStep({tdesc}={t!r}, {h!r})"
        st = self.call(inst, "doStep", desc, inst.dll.fmi2DoStep, inst.c, t, h,
                       rng.choice([0, 1]))
        if st in (0, 1):
            inst.time = t + h
        return st, desc, {"h": h}

    def c_getRealStatus(self, inst):
        rng = self.rng
        kind = rng.choice([2, 2, 2, 0, 1, 3])
        v = c_double(12345.0)
        null = rng.random() < 0.1
        desc = f"getRealStatus({kind}{', NULL' if null else ''})"
        st = self.call(inst, "getRealStatus", desc, inst.dll.fmi2GetRealStatus, inst.c, kind,
                       None if null else byref(v))
        if st in (0, 1):
            if null:
                self.violate("null_accepted", inst, desc, st)
            elif not math.isfinite(v.value):
                self.counts["nonfinite_ok"] += 1
                self.violate("nonfinite_ok", inst, desc, st, value=v.value)
            elif kind == 2 and not inst.damaged and v.value != inst.time:
                self.violate("time_mismatch", inst, desc, st, shim=v.value, tracked=inst.time)
        return st, desc, {}

    def c_getStatus(self, inst):
        v = c_int(77)
        kind = self.rng.choice([0, 1, 2, 3])
        desc = f"getStatus({kind})"
        st = self.call(inst, "getStatus", desc, inst.dll.fmi2GetStatus, inst.c, kind, byref(v))
        return st, desc, {}

    def c_getFMUstate(self, inst):
        rng = self.rng
        if rng.random() < 0.05:
            desc = "getFMUstate(NULL pointer)"
            return self.call(inst, "getFMUstate", desc, inst.dll.fmi2GetFMUstate, inst.c,
                             None), desc, {}
        reuse = self.rng.choice(self.handles) if self.handles and rng.random() < 0.2 else None
        h = c_void_p(reuse.value if reuse else None)
        desc = f"getFMUstate({'reuse' if reuse else 'new'})"
        st = self.call(inst, "getFMUstate", desc, inst.dll.fmi2GetFMUstate, inst.c, byref(h))
        if st in (0, 1):
            if reuse is not None and h.value != reuse.value:
                self.violate("handle_not_reused", inst, desc, st)
            if reuse is not None:
                self.handles.remove(reuse)
            self.handles.append(Handle(h.value, inst.mode, inst.time, inst.start, inst.exotic,
                                       inst.damaged, inst.name))
            if reuse is not None and reuse.poison:
                pass  # the reused handle now holds this instance's (valid) state
        return st, desc, {}

    def c_setFMUstate(self, inst):
        value, handle, what = self.handle_arg(inst)
        desc = f"setFMUstate({what})"
        st = self.call(inst, "setFMUstate", desc, inst.dll.fmi2SetFMUstate, inst.c,
                       c_void_p(value))
        if st in (0, 1):
            if handle is None:
                self.violate("bad_handle_accepted", inst, desc, st)
            else:
                if handle.poison:
                    self.counts["damaged_applied"][handle.poison] = \
                        self.counts["damaged_applied"].get(handle.poison, 0) + 1
                    self.violate("damaged_applied", inst, desc, st, variant=handle.poison)
                inst.mode, inst.time, inst.start = handle.mode, handle.time, handle.start
                inst.exotic, inst.damaged = handle.exotic, handle.damaged
                inst.pending_params_exotic = handle.exotic
        elif handle is not None and handle.poison:
            self.counts["damaged_rejected_by_set"][handle.poison] = \
                self.counts["damaged_rejected_by_set"].get(handle.poison, 0) + 1
        return st, desc, {}

    def c_freeFMUstate(self, inst):
        rng = self.rng
        if rng.random() < 0.05:
            desc = "freeFMUstate(NULL pointer)"
            return self.call(inst, "freeFMUstate", desc, inst.dll.fmi2FreeFMUstate, inst.c,
                             None), desc, {}
        value, handle, what = self.handle_arg(inst)
        h = c_void_p(value)
        desc = f"freeFMUstate({what})"
        st = self.call(inst, "freeFMUstate", desc, inst.dll.fmi2FreeFMUstate, inst.c, byref(h))
        if handle is not None:
            self.frees += 1
            self.handles.remove(handle)
            self.freed.append((value, self.frees))
            if st not in (0, 1):
                self.violate("live_free_failed", inst, desc, st)
        elif what == "NULL":
            if st != 0:
                self.violate("null_free_not_ignored", inst, desc, st)
        elif st in (0, 1):
            self.violate("bad_handle_accepted", inst, desc, st)
        if st in (0, 1) and h.value:
            self.violate("free_did_not_null", inst, desc, st)
        return st, desc, {}

    def c_serialize(self, inst):
        rng = self.rng
        value, handle, what = self.handle_arg(inst)
        d, c = inst.dll, inst.c
        n = c_size_t(0)
        desc = f"serializedSize({what})"
        st = self.call(inst, "serialize", desc, d.fmi2SerializedFMUstateSize, c, c_void_p(value),
                       byref(n))
        if st not in (0, 1):
            if handle is not None:
                self.violate("live_serialize_failed", inst, desc, st)
            return st, desc, {}
        if handle is None:
            self.violate("bad_handle_accepted", inst, desc, st)
            return st, desc, {}
        variant = rng.choice(["ok"] * 8 + ["short", "null"])
        size = n.value - rng.randint(1, 40) if variant == "short" else n.value
        buf = (c_char * max(n.value, 1))()
        desc = f"serialize({what}, {variant})"
        st = self.call(inst, "serialize", desc, d.fmi2SerializeFMUstate, c, c_void_p(value),
                       None if variant == "null" else buf, size)
        if variant == "ok":
            if st != 0:
                self.violate("live_serialize_failed", inst, desc, st)
            else:
                blob = bytes(buf)
                self.blobs.append((blob, {"mode": handle.mode, "time": handle.time,
                                          "start": handle.start, "exotic": handle.exotic,
                                          "damaged": handle.damaged,
                                          "poison": handle.poison}))
        elif st in (0, 1):
            self.violate("bad_buffer_accepted", inst, desc, st)
        return st, desc, {}

    def c_deserialize(self, inst):
        rng = self.rng
        if self.blobs:
            blob, meta = rng.choice(self.blobs)
            variant = rng.choice(["intact"] * 6 + ["bitflip"] * 6 + ["header_bitflip"] * 2 +
                                 sorted(MUST_REJECT))
        else:
            blob, meta, variant = b"", {}, rng.choice(["random", "empty"])
        data, tag = damage(blob, variant, rng)
        reuse = self.rng.choice(self.handles) if self.handles and rng.random() < 0.2 else None
        h = c_void_p(reuse.value if reuse else None)
        null_state = rng.random() < 0.03
        buf = (c_char * max(len(data), 1)).from_buffer_copy(data or b"\0")
        desc = f"deserialize({variant}{'/' + tag if tag else ''}, {len(data)} bytes" \
               f"{', reuse' if reuse else ''}{', NULL state pointer' if null_state else ''})"
        st = self.call(inst, "deserialize", desc, inst.dll.fmi2DeSerializeFMUstate, inst.c, buf,
                       len(data), None if null_state else byref(h))
        base = variant.split("/")[0]
        book = self.counts["damaged_accepted" if st in (0, 1) else "damaged_rejected"]
        if variant != "intact":
            book[base] = book.get(base, 0) + 1
        if st in (0, 1):
            if null_state:
                self.violate("null_accepted", inst, desc, st)
                return st, desc, {}
            if base in REJECT_AT_DESERIALIZE:
                self.violate("damaged_accepted", inst, desc, st, variant=variant)
            mode = HEADER_MODE.get(struct.unpack("<i", data[4:8])[0], INST)
            start, t = struct.unpack("<dd", data[8:24])
            damaged = variant != "intact" or meta.get("damaged", False)
            if reuse is not None:
                self.handles.remove(reuse)
            poison = variant if base in REJECT_AT_SET else meta.get("poison")
            self.handles.append(Handle(h.value, mode, t, start,
                                       meta.get("exotic", False) or damaged, damaged,
                                       f"blob:{variant}", poison))
        elif variant == "intact" and not null_state:
            self.violate("intact_rejected", inst, desc, st)
        return st, desc, {"variant": variant}

    # ------------------------------------------------------------------ run
    def run(self):
        self.start_watchdog()
        for i in range(self.n_calls):
            self.call_index = i
            self.step()
        for inst in list(self.instances):
            self.raw("final.freeInstance", inst.dll.fmi2FreeInstance, inst.c)
        return self.result()

    def result(self):
        return {"seed": self.seed, "n_calls": self.n_calls, "counts": self.counts,
                "by_kind": self.by_kind, "status": self.status_hist,
                "violations": self.violations, "hang": self.hang,
                "max_call": [round(self.max_call[0], 4), self.max_call[1]]}


def first_diff(a, b):
    if a is None or b is None:
        return None
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return {"offset": i, "len_a": len(a), "len_b": len(b),
                    "a": a[max(0, i - 40):i + 40].decode("latin-1"),
                    "b": b[max(0, i - 40):i + 40].decode("latin-1")}
    return {"offset": min(len(a), len(b)), "len_a": len(a), "len_b": len(b)}


def split_blob(blob):
    """shim header, magic line, build line, JSON payload (dict)."""
    hdr, py = blob[:HEADER], blob[HEADER:]
    magic, build, js = py.split(b"\n", 2)
    return hdr, magic + b"\n", build, json.loads(js)


def sign(blob):
    """The shim header's checksum (32-bit FNV-1a over bytes 0..27 and 32..) for a crafted state:
    the semantic damage variants must get past it to reach the header and payload checks; the
    random ones (bit flips, truncation) are left unsigned and the checksum must catch them."""
    if len(blob) < HEADER:
        return blob
    x = 2166136261
    for b in blob[:28] + blob[HEADER:]:
        x = ((x ^ b) * 16777619) & 0xFFFFFFFF
    return blob[:28] + struct.pack("<I", x) + blob[HEADER:]


def join_blob(hdr, magic, build, payload, allow_nan=True):
    js = payload if isinstance(payload, bytes) else json.dumps(
        payload, separators=(",", ":"), allow_nan=allow_nan).encode()
    return sign(hdr + magic + build + b"\n" + js)


def damage(blob, variant, rng):
    """(bytes, tag) for a damage variant of a serialized state."""
    if variant == "intact":
        return blob, ""
    if variant == "empty":
        return b"", ""
    if variant == "random":
        return bytes(rng.getrandbits(8) for _ in range(rng.choice([1, 7, 31, 32, 33, 500]))), ""
    if variant == "truncated":
        n = rng.randrange(1, len(blob))
        return blob[:n], f"{n}"
    if variant == "bitflip":
        bit = rng.randrange(len(blob) * 8)
    elif variant == "header_bitflip":
        bit = rng.randrange(HEADER * 8)
    else:
        bit = None
    if bit is not None:
        b = bytearray(blob)
        b[bit // 8] ^= 1 << (bit % 8)
        return bytes(b), f"bit {bit}"
    hdr, magic, build, p = split_blob(blob)
    if variant == "random_after_header":
        return hdr + bytes(rng.getrandbits(8) for _ in range(200)), ""
    if variant == "random_after_magic":
        return hdr + magic + bytes(rng.getrandbits(8) for _ in range(200)), ""
    if variant == "foreign_build":
        p["build"] = "00000000deadbeef"
        return join_blob(hdr, magic, b"00000000deadbeef", p), ""
    if variant == "build_other":  # the build line kept, the payload's build changed
        p["build"] = "00000000deadbeef"
        return join_blob(hdr, magic, build, p), ""
    if variant == "model_other":
        p["model"] = "FrogSliderSI" if p["model"] == "FrogSlider" else "FrogSlider"
        return join_blob(hdr, magic, build, p), ""
    if variant == "json_not_object":
        return join_blob(hdr, magic, build, [1, 2, 3]), ""
    if variant == "payload_type":
        return join_blob(hdr, magic, build, b"\"just a string\""), ""
    if variant == "deep_nesting":
        return join_blob(hdr, magic, build, b"[" * 100000 + b"]" * 100000), ""
    core = p.get("core")
    if variant.startswith("core_") or variant in ("counter_inf", "counter_negative",
                                                  "counter_float", "h_next_zero"):
        if core is None:  # taken before initialization: put a bad core in its place
            core = {}
            p["core"] = core
    if variant == "core_number":
        p["core"] = 42
    elif variant == "core_string":
        p["core"] = "state"
    elif variant == "core_list":
        p["core"] = [1.0, 2.0]
    elif variant == "values_list":
        p["values"] = [1.0]
    elif variant == "value_string":
        p["values"]["eps1" if "eps1" in p["values"] else "M"] = "800"
    elif variant == "value_nan":
        p["values"][rng.choice(sorted(p["values"]))] = math.nan
    elif variant == "value_missing":
        p["values"].pop(rng.choice(sorted(p["values"])))
    elif variant == "t0_nan":
        p["t0"] = math.nan
    elif variant == "t0_string":
        p["t0"] = "0"
    elif variant == "tolerance_zero":
        p["tolerance"] = 0
    elif variant == "tolerance_big":
        p["tolerance"] = 1.0
    elif variant == "counter_inf":
        core["n_steps"] = math.inf
    elif variant == "counter_negative":
        core["n_events"] = -1
    elif variant == "counter_float":
        core["n_steps"] = 3.5
    elif variant == "h_next_zero":
        core["h_next"] = 0
    elif variant == "core_t_nan":
        core["t"] = math.nan
    elif variant == "core_a_nan":
        core["a"] = [math.nan] * len(core.get("a", [0.0]))
    elif variant == "core_a_short":
        core["a"] = core.get("a", [0.0, 0.0])[:-1]
    elif variant == "core_n_modes":
        core["n_modes"] = 20001
    elif variant == "core_stuck_int":
        core["stuck"] = 1
    elif variant == "core_direction_zero":
        core["direction"] = 0
    elif variant == "core_u_while_stuck":
        core["stuck"], core["u"] = True, 1.0
    elif variant == "core_extra_field":
        core["extra"] = 1
    elif variant == "core_format":
        core["format"] = "other"
    elif variant == "header_time_nan":
        return sign(hdr[:16] + struct.pack("<d", math.nan) + hdr[24:] + blob[HEADER:]), ""
    elif variant == "header_time_other":  # finite, but not the payload's time
        return sign(hdr[:16] + struct.pack("<d", struct.unpack("<d", hdr[16:24])[0] + 7.0)
                    + hdr[24:] + blob[HEADER:]), ""
    elif variant == "header_state_zero":
        return sign(hdr[:4] + struct.pack("<i", 0) + hdr[8:] + blob[HEADER:]), ""
    elif variant == "header_state_two_bits":
        return sign(hdr[:4] + struct.pack("<i", 6) + hdr[8:] + blob[HEADER:]), ""
    elif variant == "header_last_status":
        return sign(hdr[:24] + struct.pack("<i", 9) + hdr[28:] + blob[HEADER:]), ""
    else:
        raise ValueError(variant)
    return join_blob(hdr, magic, build, p), ""


def main():
    fmu, seed, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    fz = Fuzzer(fmu, seed, n)
    res = fz.run()
    sys.stdout.write(RESULT_PREFIX + json.dumps(res, default=str) + "\n")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
