"""Random FMI 2.0 call sequences against the real FMU (status shim + Python slave), each in a
child process (tests/fmu/fuzz_child.py: the calls, the per-call watchdog and the oracles).

Both FMUs are fuzzed (FrogSlider with the tau parameters, FrogSliderSI with the SI ones: sane and
extreme values, see fuzz_child.SANE). Sequence i is drawn from seed BASE_SEED + i, so a failure
names its model and seed and can be replayed:
    .venv/bin/python tests/fmu/fuzz_child.py FrogSlider.fmu SEED 40

Asserted over all sequences: no crash (a child killed by a signal, or leaving non-zero without a
result), no hang (a call > 10 s), no fmi2Fatal, no fmi2OK/fmi2Warning with a non-finite value
read, the serialized FMU state unchanged by every fmi2Error (except the shim header's last-doStep
status after a failed doStep, see fuzz_child.py), the instance usable after every fmi2Error, and
the call-order, time, handle and damaged-state checks of fuzz_child.py.

The product bugs this fuzz run found (KNOWN; each fixed, and reproduced on its own by a
regression test below) are classified by name, so that a regression says which one is back.
"""
from __future__ import annotations

import collections
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from ctypes import byref, c_char, c_size_t, c_void_p
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from frogslider_core.tools import sanitizers

CHILD = Path(__file__).resolve().parent / "fuzz_child.py"
BASE_SEED = 20260000
N_SEQUENCES = int(os.environ.get("FROGSLIDER_FUZZ_SEQUENCES", "300"))  # tau; SI: half as many
SEQUENCES = {"FrogSlider": N_SEQUENCES, "FrogSliderSI": max(1, N_SEQUENCES // 2)}
N_CALLS = 40
WORKERS = 2
# a child's own watchdog stops a call after CALL_TIMEOUT (10 s; the sanitized build, 2-3 times
# slower, gets sanitizers.time_scale() times as long)
CALL_TIMEOUT = 10.0 * sanitizers.time_scale()
CHILD_TIMEOUT = 90.0
OVERALL_TIMEOUT = 900.0   # the whole fuzz run
RESULT_PREFIX = "FUZZ-RESULT "


class KnownProductBugs(Exception):
    """The fuzz run found one of the product bugs it found before (see KNOWN): a regression."""


KNOWN = {
    "huge_step_hang": "fmi2DoStep(0, 1e6) at the default parameters runs ~36 s before a work "
                      "cap (SolverOptions.max_events = 100000 stick/slip events in one advance, "
                      "'Zeno-like chattering') gives fmi2Error: a call > 10 s "
                      "(test_known_huge_step_finishes_within_10s)",
    "deep_json_fatal": "fmi2DeSerializeFMUstate of a valid shim header + magic + build + a "
                       "deeply nested JSON array returns fmi2Fatal: RecursionError escapes "
                       "decode_state (fmu_src/fmi/slave.py) and kills the instance "
                       "(test_known_deep_json_state_is_an_error_not_fatal)",
    "header_time_not_checked": "a state whose shim header time (or start time) disagrees with "
                               "its Python payload is accepted by fmi2DeSerializeFMUstate and "
                               "fmi2SetFMUstate; afterwards every doStep is refused, by the shim "
                               "or by the slave (test_known_header_time_mismatch_is_rejected)",
    "time_reference_drift": "the shim keeps the master's t + h as the last successful time, the "
                            "slave its own t0 + core.time, each checked with 1e-9 * max(1, |t|): "
                            "with negative times an accepted offset (|t| = 1.5: 1.35e-9) exceeds "
                            "the tolerance once |t| <= 1, and the shim and the slave then refuse "
                            "each other's time: no doStep is accepted any more "
                            "(test_known_negative_time_offset_does_not_wedge_the_instance)",
}


def classify(v: dict) -> str | None:
    """The known bug a violation is an instance of, or None."""
    call = v.get("call", "")
    if v["what"] == "fatal" and call.startswith("deserialize(deep_nesting"):
        return "deep_json_fatal"
    if v["what"] == "damaged_applied" and v.get("variant") == "header_time_other":
        return "header_time_not_checked"
    if v["what"] == "unusable_after_error" and v.get("damaged"):
        msgs = " ".join(v.get("messages", [])) + " " + v.get("problem", "")
        if "ommunicationPoint" in msgs or "the FMU is at t" in msgs:
            return "header_time_not_checked"
    if v["what"] == "unusable_after_error" and not v.get("damaged"):
        t = v.get("probe_time")
        if "but the FMU is at t" in v.get("problem", "") and t is not None and t < 0:
            return "time_reference_drift"
    return None


def classify_hang(h: dict) -> str | None:
    call = h.get("call", "")
    if call.startswith("doStep(") and call.rstrip(")").endswith(", 1000000.0"):
        return "huge_step_hang"
    return None


@pytest.fixture(scope="module")
def unzipdir(fmu_path, tmp_path_factory):
    return extract(str(fmu_path), str(tmp_path_factory.mktemp("fuzz_unzip")))


@pytest.fixture(scope="module")
def unzipdirs(unzipdir, si_fmu_path, tmp_path_factory):
    return {"FrogSlider": unzipdir,
            "FrogSliderSI": extract(str(si_fmu_path), str(tmp_path_factory.mktemp("fuzz_si")))}


def run_child(unzipdir: str, seed: int) -> dict:
    """One sequence: the child's result, with rc, or what went wrong."""
    t0 = time.perf_counter()
    try:
        r = subprocess.run([sys.executable, str(CHILD), unzipdir, str(seed), str(N_CALLS)],
                           capture_output=True, text=True, timeout=CHILD_TIMEOUT,
                           env={**os.environ, "FUZZ_CALL_TIMEOUT": str(CALL_TIMEOUT)})
    except subprocess.TimeoutExpired as e:
        return {"seed": seed, "outcome": "parent_timeout", "seconds": time.perf_counter() - t0,
                "stderr": (e.stderr or b"")[-2000:] if isinstance(e.stderr, bytes) else
                str(e.stderr)[-2000:]}
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith(RESULT_PREFIX)]
    res = json.loads(lines[-1][len(RESULT_PREFIX):]) if lines else {"seed": seed}
    res["rc"] = r.returncode
    res["seconds"] = time.perf_counter() - t0
    if r.returncode < 0:
        res["outcome"] = f"signal {-r.returncode}"
    elif r.returncode == 3 and res.get("hang"):
        res["outcome"] = "hang"
    elif r.returncode != 0 or not lines:
        res["outcome"] = "crash"
    else:
        res["outcome"] = "ok"
    if res["outcome"] != "ok":
        res["stderr"] = r.stderr[-2000:]
    return res


def summarize(results: list[dict], wall: float, model: str = "FrogSlider") -> tuple[str, dict,
                                                                                 list]:
    calls = errors = fatal = nonfinite = error_checks = usable = 0
    by_kind = collections.defaultdict(lambda: collections.Counter())
    outcomes = collections.Counter()
    violations = collections.Counter()
    acc, rej, applied, rej_set = (collections.Counter() for _ in range(4))
    known = collections.Counter()
    unknown = []
    max_call = (0.0, "", None)
    for r in results:
        outcomes[r["outcome"]] += 1
        c = r.get("counts", {})
        calls += c.get("calls", 0)
        errors += c.get("errors", 0)
        fatal += c.get("fatal", 0)
        nonfinite += c.get("nonfinite_ok", 0)
        error_checks += c.get("error_checks", 0)
        usable += c.get("usable_checks", 0)
        for name, counter in (("damaged_accepted", acc), ("damaged_rejected", rej),
                              ("damaged_applied", applied),
                              ("damaged_rejected_by_set", rej_set)):
            counter.update(c.get(name, {}))
        for kind, k in r.get("by_kind", {}).items():
            by_kind[kind].update(k)
        mc = r.get("max_call")
        if mc and mc[0] > max_call[0]:
            max_call = (mc[0], mc[1], r["seed"])
        for v in r.get("violations", []):
            violations[v["what"]] += 1
            bug = classify(v)
            if bug:
                known[bug] += 1
            else:
                unknown.append(v)
        if r["outcome"] == "hang":
            bug = classify_hang(r["hang"])
            if bug:
                known[bug] += 1
            else:
                unknown.append({"what": "hang", "seed": r["seed"], **r["hang"]})
        elif r["outcome"] != "ok":
            unknown.append({"what": r["outcome"], "seed": r["seed"], "rc": r.get("rc"),
                            "stderr": r.get("stderr", "")[-800:]})
    lines = [f"fuzz {model}: {len(results)} sequences of {N_CALLS} calls (seeds {BASE_SEED}.."
             f"{BASE_SEED + len(results) - 1}), {calls} calls, {errors} fmi2Error, wall "
             f"{wall:.1f} s on {WORKERS} workers",
             f"  outcomes: {dict(outcomes)}  (crashes {outcomes['crash'] + sum(n for o, n in outcomes.items() if o.startswith('signal'))}, "
             f"hangs {outcomes['hang'] + outcomes['parent_timeout']})",
             f"  fatal {fatal}, non-finite OK {nonfinite}, error checks (state compared) "
             f"{error_checks}, usability checks {usable}",
             f"  slowest call {max_call[0]:.3f} s: {max_call[1]} (seed {max_call[2]})",
             "  by call kind (n / ok / error / discard / fatal):"]
    for kind in sorted(by_kind):
        k = by_kind[kind]
        lines.append(f"    {kind:16s} {k['n']:6d} {k['ok']:6d} {k['error']:6d} {k['discard']:5d} "
                     f"{k['fatal']:3d}")
    lines.append(f"  damaged states rejected by fmi2DeSerializeFMUstate: {dict(sorted(rej.items()))}")
    lines.append(f"  damaged states accepted by fmi2DeSerializeFMUstate: {dict(sorted(acc.items()))}")
    lines.append(f"    of those, rejected by fmi2SetFMUstate: {dict(sorted(rej_set.items()))}")
    lines.append(f"    of those, applied by fmi2SetFMUstate: {dict(sorted(applied.items()))}")
    lines.append(f"  violations: {dict(violations)}")
    lines.append(f"  known product bugs seen: {dict(known)}")
    lines.append(f"  other findings: {len(unknown)}")
    for v in unknown[:15]:
        lines.append("    " + json.dumps(v, default=str)[:700])
    return "\n".join(lines), dict(known), unknown


@pytest.mark.parametrize("model", sorted(SEQUENCES))
def test_fmi_call_sequences_fuzz(unzipdirs, model):
    t0 = time.perf_counter()
    n = SEQUENCES[model]
    seeds = [BASE_SEED + i for i in range(n)]
    results = []
    with ThreadPoolExecutor(WORKERS) as pool:
        futures = [pool.submit(run_child, str(unzipdirs[model]), s) for s in seeds]
        for f in futures:
            left = OVERALL_TIMEOUT - (time.perf_counter() - t0)
            try:
                results.append(f.result(timeout=max(left, 1.0)))
            except TimeoutError:
                for g in futures:
                    g.cancel()
                pytest.fail(f"the fuzz run exceeded {OVERALL_TIMEOUT} s "
                            f"({len(results)} sequences done)")
    wall = time.perf_counter() - t0
    text, known, unknown = summarize(results, wall, model)
    print("\n" + text)
    assert len(results) == n
    assert sum(r.get("counts", {}).get("calls", 0) for r in results) >= n * N_CALLS * 0.9
    assert not unknown, text
    if known:
        raise KnownProductBugs(text)


# ------------------------------------------ the bugs the fuzz run found, one by one (fixed)
def _instance(unzipdir, name="k"):
    md = read_model_description(str(unzipdir))
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir), modelIdentifier="FrogSlider",
                  instanceName=name)
    s.instantiate()
    d, c = s.dll, s.component
    assert d.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0
    assert d.fmi2EnterInitializationMode(c) == 0
    assert d.fmi2ExitInitializationMode(c) == 0
    return s, d, c


def _serialize(d, c):
    h = c_void_p()
    assert d.fmi2GetFMUstate(c, byref(h)) == 0
    n = c_size_t()
    assert d.fmi2SerializedFMUstateSize(c, h, byref(n)) == 0
    buf = (c_char * n.value)()
    assert d.fmi2SerializeFMUstate(c, h, buf, n.value) == 0
    assert d.fmi2FreeFMUstate(c, byref(h)) == 0
    return bytes(buf)


def _deserialize(d, c, data):
    buf = (c_char * len(data)).from_buffer_copy(data)
    h = c_void_p()
    return d.fmi2DeSerializeFMUstate(c, buf, len(data), byref(h)), h


def test_known_huge_step_finishes_within_10s(unzipdir):
    code = f"""
import time
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
md = read_model_description({str(unzipdir)!r})
s = FMU2Slave(guid=md.guid, unzipDirectory={str(unzipdir)!r}, modelIdentifier="FrogSlider",
              instanceName="huge")
s.instantiate()
d, c = s.dll, s.component
d.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
d.fmi2EnterInitializationMode(c)
d.fmi2ExitInitializationMode(c)
t = time.perf_counter()
st = d.fmi2DoStep(c, 0.0, 1e6, 1)   # from rest: ~36 s
print(st, time.perf_counter() - t)
"""
    try:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=CALL_TIMEOUT)
    except subprocess.TimeoutExpired:
        pytest.fail(f"fmi2DoStep(0.0, 1e6) did not return within {CALL_TIMEOUT:g} s")
    st, seconds = r.stdout.split()[-2:]
    assert int(st) in (0, 3) and float(seconds) <= CALL_TIMEOUT


def _child_status(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)


_PRELUDE = """
import struct
import sys
from ctypes import byref, c_char, c_double, c_size_t, c_void_p
sys.path.insert(0, {tests!r})
from test_fuzz_fmi import _instance, _serialize, _deserialize
s, d, c = _instance({unzipdir!r})
assert d.fmi2DoStep(c, 0.0, 0.05, 1) == 0
blob = _serialize(d, c)
"""


def test_known_deep_json_state_is_an_error_not_fatal(unzipdir):
    # header + 'FROGSLIDER-FMU-STATE\n<build>\n' kept, the JSON replaced by [[[[...]]]]
    code = _PRELUDE.format(tests=str(Path(__file__).parent), unzipdir=str(unzipdir)) + """
head = blob[:32] + b"\\n".join(blob[32:].split(b"\\n", 2)[:2]) + b"\\n"
st, h = _deserialize(d, c, head + b"[" * 100000 + b"]" * 100000)
t = c_double()
print(st, d.fmi2GetRealStatus(c, 2, byref(t)), d.fmi2DoStep(c, 0.05, 0.05, 1))
"""
    r = _child_status(code)
    assert r.returncode == 0, r.stderr[-2000:]
    deser, lst, step = map(int, r.stdout.split()[-3:])
    assert (deser, lst, step) == (3, 0, 0), (deser, lst, step, r.stdout[-1500:])


def test_known_header_time_mismatch_is_rejected(unzipdir):
    """The shim header says t = 7.05, the payload's core is at t = 0.05: either layer must
    refuse it, or the instance must stay steppable at fmi2LastSuccessfulTime."""
    code = _PRELUDE.format(tests=str(Path(__file__).parent), unzipdir=str(unzipdir)) + """
bad = blob[:16] + struct.pack("<d", 7.05) + blob[24:]
st, h = _deserialize(d, c, bad)
sst = d.fmi2SetFMUstate(c, h) if st == 0 else -1
t = c_double()
d.fmi2GetRealStatus(c, 2, byref(t))
print(st, sst, d.fmi2DoStep(c, t.value, 0.05, 1))
"""
    r = _child_status(code)
    assert r.returncode == 0, r.stderr[-2000:]
    deser, setst, step = map(int, r.stdout.split()[-3:])
    # rejected by fmi2DeSerializeFMUstate or fmi2SetFMUstate, or applied and usable
    assert deser == 3 or setst == 3 or step == 0, (deser, setst, step, r.stdout[-1500:])


def test_known_negative_time_offset_does_not_wedge_the_instance(unzipdir):
    """startTime = -2; doStep(-2, 0.5); doStep(-1.5 + 1.35e-9, 0.5): both accepted (the offset is
    within 1e-9 * 1.5). Then fmi2LastSuccessfulTime is -1 + 1.35e-9 but the slave is at -1.0:
    a doStep from either time is refused."""
    code = f"""
from ctypes import byref, c_double
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
md = read_model_description({str(unzipdir)!r})
s = FMU2Slave(guid=md.guid, unzipDirectory={str(unzipdir)!r}, modelIdentifier="FrogSlider",
              instanceName="drift")
s.instantiate()
d, c = s.dll, s.component
assert d.fmi2SetupExperiment(c, 0, 0.0, -2.0, 0, 0.0) == 0
assert d.fmi2EnterInitializationMode(c) == 0 and d.fmi2ExitInitializationMode(c) == 0
assert d.fmi2DoStep(c, -2.0, 0.5, 1) == 0
assert d.fmi2DoStep(c, -1.5 + 1.35e-9, 0.5, 1) == 0
t = c_double()
assert d.fmi2GetRealStatus(c, 2, byref(t)) == 0
print(t.value, d.fmi2DoStep(c, t.value, 0.05, 1), d.fmi2DoStep(c, -1.0, 0.05, 1))
"""
    r = _child_status(code)
    assert r.returncode == 0, r.stderr[-2000:]
    lst, at_lst, at_model = r.stdout.split()[-3:]
    assert at_lst == "0" or at_model == "0", (lst, at_lst, at_model, r.stdout[-1500:])
