"""Parameter settings run against a FrogSlider FMU, many in one process of its own.

    python tests/fmu/param_child.py UNZIPDIR < examples.jsonl

UNZIPDIR is the extracted FMU (FrogSlider or FrogSliderSI). Each stdin line is one example, a JSON
object ``{"id", "values": [[name, value], ...], "split", "steps"}`` (values may be NaN/Infinity);
each is answered by one stdout line, ``PARAM-RESULT `` + JSON: ``{"id", "statuses",
"violations", "accepted"}``. The calls go to the raw C functions through the Harness of
fuzz_child.py (its watchdog: a call > 10 s prints ``{"id", "hang"}`` and leaves with rc 3).

One example, on a fresh instance: setupExperiment, enterInitializationMode, fmi2SetReal of the
values (one call with all of them, or with ``split`` one call per value), fmi2GetReal of the
outputs, exitInitializationMode, ``steps`` doSteps of 0.05 in tau (for FrogSliderSI 0.05 L^2/a_th
seconds, from the parameters the instance holds), terminate, free. The violations reported:
- fatal / unexpected_status: a call returned fmi2Fatal / a status other than fmi2OK, fmi2Error;
- changed_by_error: the serialized FMU state after a call that returned fmi2Error differs from
  the one before (for a doStep: bytes 24..31 of the shim header excepted, the last doStep's
  status and the checksum over it), or a parameter reads back otherwise;
- not_applied: fmi2SetReal returned fmi2OK but a value does not read back bit for bit;
- nonfinite_accepted: fmi2SetReal accepted a NaN or an infinity;
- nonfinite_output: fmi2GetReal returned fmi2OK with a non-finite value;
- no_outputs: after an accepted exitInitializationMode or doStep, fmi2GetReal of the outputs is
  not fmi2OK;
- unusable: after a rejected exitInitializationMode, the start values set again and
  exitInitializationMode plus a doStep do not work; after a rejected doStep, the outputs cannot
  be read or fmi2LastSuccessfulTime is not the last accepted communication point.
"""
from __future__ import annotations

import json
import math
import struct
import sys
from ctypes import byref, c_double, c_uint
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fuzz_child import Harness  # noqa: E402

PREFIX = "PARAM-RESULT "
TAU_STEP = 0.05


def bits(x: float) -> bytes:
    return struct.pack("<d", x)


class Probe(Harness):
    def __init__(self, fmu):
        super().__init__(fmu)
        self.start = {v.name: float(v.start) for v in self.md.modelVariables
                      if v.causality == "parameter"}
        self.example_id = None
        self.count = 0

    def result(self) -> dict:  # what the watchdog prints on a hang
        return {"id": self.example_id, "hang": self.hang}

    # ------------------------------------------------------------------ calls
    def get(self, d, c, names):
        out = (c_double * len(names))(*([12345.0] * len(names)))
        st = self.raw(f"getReal({names})", d.fmi2GetReal, c,
                      (c_uint * len(names))(*(self.vr[n] for n in names)), len(names), out)
        return st, list(out)

    def set(self, d, c, pairs):
        vrs = (c_uint * len(pairs))(*(self.vr[n] for n, _ in pairs))
        vals = (c_double * len(pairs))(*(x for _, x in pairs))
        return self.raw(f"setReal({pairs})", d.fmi2SetReal, c, vrs, len(pairs), vals)

    def time_scale(self, d, c) -> float:
        """t* of the parameters the instance holds: 1 in tau; L^2/a_th [s] for FrogSliderSI."""
        if "a_th" not in self.vr:
            return 1.0
        st, (L, a_th) = self.get(d, c, ["L", "a_th"])
        t_star = L * L / a_th if st == 0 and a_th > 0.0 else math.nan
        return t_star if math.isfinite(t_star) and t_star > 0.0 else 1.0

    # ------------------------------------------------------------------ one example
    def example(self, values, split, steps) -> dict:
        self.count += 1
        s = self.new_slave(f"param{self.count}")
        d, c = s.dll, s.component
        statuses, violations = [], []
        accepted = False

        def call(what, st):
            statuses.append([what, st, [m for _, m in self.messages][-2:] if st else []])
            if st not in (0, 3):
                violations.append({"what": "fatal" if st == 4 else "unexpected_status",
                                   "call": what, "status": st,
                                   "messages": [m for _, m in self.messages][-3:]})
            return st

        def violate(what, call_, **extra):
            violations.append({"what": what, "call": call_, **extra})

        def outputs_ok(after):
            st, out = self.get(d, c, self.outputs)
            call(f"getReal(outputs) after {after}", st)
            bad = {n: x for n, x in zip(self.outputs, out) if not math.isfinite(x)}
            if st == 0 and bad:
                violate("nonfinite_output", after, values=repr(bad))
            return st

        def rejected_cleanly(what, before, kind=""):
            after, failed = self.serialized(d, c)
            if failed or before is None:
                return violate("changed_by_error", what, problem=f"no state: {failed}")
            same = (before[:24] == after[:24] and before[32:] == after[32:]) \
                if kind == "doStep" else before == after
            if not same:
                violate("changed_by_error", what)

        call("setupExperiment", self.raw("setupExperiment", d.fmi2SetupExperiment, c, 0, 0.0,
                                         0.0, 0, 0.0))
        call("enterInit", self.raw("enterInit", d.fmi2EnterInitializationMode, c))
        for group in ([[p] for p in values] if split else [values]):
            before, _ = self.serialized(d, c)
            _, held = self.get(d, c, self.params)
            what = f"setReal({group})"
            st = call(what, self.set(d, c, group))
            _, now = self.get(d, c, self.params)
            if st == 3:
                rejected_cleanly(what, before)
                if list(map(bits, now)) != list(map(bits, held)):
                    violate("changed_by_error", what, problem="parameters read back otherwise")
            elif st == 0:
                got = dict(zip(self.params, now))
                if any(not math.isfinite(x) for _, x in group):
                    violate("nonfinite_accepted", what)
                if any(bits(got[n]) != bits(x) for n, x in group):
                    violate("not_applied", what, got=repr({n: got[n] for n, _ in group}))
        outputs_ok("setReal (initialization mode)")  # may be fmi2Error: a bad combination
        before, _ = self.serialized(d, c)
        st = call("exitInit", self.raw("exitInit", d.fmi2ExitInitializationMode, c))
        if st == 3:
            rejected_cleanly("exitInitializationMode", before)
            ok = call("retry setReal(start values)", self.set(d, c, list(self.start.items())))
            ok = ok or call("retry exitInit(start values)",
                            self.raw("exitInit", d.fmi2ExitInitializationMode, c))
            ok = ok or call("retry doStep(start values)",
                            self.raw("doStep", d.fmi2DoStep, c, 0.0,
                                     TAU_STEP * self.time_scale(d, c), 1))
            if ok:
                violate("unusable", "exitInitializationMode", problem=statuses[-1])
        elif st == 0:
            accepted = True
            if outputs_ok("exitInitializationMode"):
                violate("no_outputs", "exitInitializationMode", problem=statuses[-1])
            t, h = 0.0, TAU_STEP * self.time_scale(d, c)
            for _ in range(steps):
                before, _ = self.serialized(d, c)
                what = f"doStep({t!r}, {h!r})"
                st = call(what, self.raw(what, d.fmi2DoStep, c, t, h, 1))
                if st == 0:
                    t += h
                    if outputs_ok(what):
                        violate("no_outputs", what, problem=statuses[-1])
                elif st == 3:
                    rejected_cleanly(what, before, "doStep")
                    lst = c_double()
                    if outputs_ok(what) or self.raw("lst", d.fmi2GetRealStatus, c, 2,
                                                    byref(lst)) or lst.value != t:
                        violate("unusable", what, problem=statuses[-1], last=lst.value)
                    break
            call("terminate", self.raw("terminate", d.fmi2Terminate, c))
        self.raw("freeInstance", d.fmi2FreeInstance, c)
        return {"id": self.example_id, "statuses": statuses, "violations": violations,
                "accepted": accepted}


def main():
    probe = Probe(sys.argv[1])
    probe.start_watchdog()
    for line in sys.stdin:
        ex = json.loads(line)
        probe.example_id = ex["id"]
        res = probe.example([tuple(p) for p in ex["values"]], ex["split"], ex["steps"])
        sys.stdout.write(PREFIX + json.dumps(res, default=str) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
