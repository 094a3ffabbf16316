"""The FMU part of the benchmark: building the FMUs (FrogSlider and a trivial pythonfmu FMU),
whole runs under fmpy, their phases and the per-doStep costs, in a child process.
"""
from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from ...scene import Scene, output_grid
from ..fmu_run import FmuSlave
from .common import SIGNALS, ROOT, Config, pin_blas_threads, timed, Log, _jsonable

TRIVIAL_FMU = Path(__file__).with_name("TrivialCopy.py")  # the toolchain's floor


# ------------------------------------------------------------------------------ FMU helpers
def build_frogslider_fmu(dest: Path) -> Path:
    script = ROOT / "build_fmu.py"
    if not script.is_file():
        raise FileNotFoundError(f"{script} not found (the benchmark runs from the source tree)")
    subprocess.run([sys.executable, str(script), "--out", str(dest)], check=True,
                   capture_output=True)
    fmu = dest / "FrogSlider.fmu"
    if not fmu.is_file():
        raise FileNotFoundError(f"build_fmu.py did not produce {fmu}")
    return fmu


def build_trivial_fmu(dest: Path) -> Path:
    from pythonfmu.builder import FmuBuilder
    src = dest / "src"
    src.mkdir(parents=True, exist_ok=True)
    script = src / "TrivialCopy.py"
    script.write_text(TRIVIAL_FMU.read_text())
    return Path(FmuBuilder.build_FMU(script, dest=dest))


def python_layer(unzipped: Path, scene: Scene, cfg: Config) -> dict:
    """The FMU's Python slave in-process, without the FMI, fmpy and pythonfmu layers: its
    do_step paired step by step with the same step on a core alone (``py_overhead``), the trivial
    FMU's do_step (``py_trivial``) and the core's checkpoint (``py_checkpoint``), each a list of
    per-call wall times (perf_counter)."""
    import importlib.util
    resources = unzipped / "resources"
    spec = importlib.util.spec_from_file_location("_bench_frogslider_entry",
                                                  resources / "FrogSlider.py")
    entry = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(entry)
    m = entry.FrogSlider(instance_name="bench-python-layer", resources=str(resources))
    m.setup_experiment(0.0, None, scene.tol)
    m.enter_initialization_mode()
    m.exit_initialization_mode()
    spec = importlib.util.spec_from_file_location("_bench_trivial", TRIVIAL_FMU)
    triv = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(triv)
    tr = triv.TrivialCopy(instance_name="bench-python-trivial", resources=None)
    core, fmu_core = scene.make_slider(), m._core
    pc, dt, t = time.perf_counter, cfg.step_dt, 0.0
    out = {"py_overhead": [], "py_trivial": [], "py_checkpoint": []}
    for _ in range(cfg.step_rounds * cfg.step_n):
        t0 = pc()
        m.do_step(t, dt)
        t1 = pc()
        core.advance(dt, 1.0, 1.0)
        t2 = pc()
        tr.do_step(t, dt)
        t3 = pc()
        fmu_core.checkpoint()
        t4 = pc()
        t += dt
        out["py_overhead"].append((t1 - t0) - (t2 - t1))
        out["py_trivial"].append(t3 - t2)
        out["py_checkpoint"].append(t4 - t3)
    return out


class CStep:
    """The core's compiled step alone on a twin of the FMU's core: what the FMU's native doStep
    calls (fs_fast_step), through ctypes with nothing converted. ``call()`` takes one step;
    ``noop()`` is the same call on a handle that declines at once (ctypes' own cost, subtracted
    from a step's time to leave the C work)."""

    def __init__(self, scene: Scene):
        import ctypes
        from ...solver import cstepper
        self.core = scene.make_slider()
        self.fast, self.off = cstepper.FsFast(dt_unit=1.0, h_F=1.0, h_T=1.0), cstepper.FsFast()
        if not self.core.fill_fast(self.fast):
            raise RuntimeError("the scene's core has no compiled step (a law in Python)")
        self.fast.ready = 1
        raw = cstepper.unconverted(cstepper.load().fs_fast_step, ctypes.c_int)
        self._raw, self._h = raw, ctypes.c_void_p(ctypes.addressof(self.fast))
        self._off = ctypes.c_void_p(ctypes.addressof(self.off))
        self._ctypes = ctypes

    def call(self, dt: float) -> None:
        if self._raw(self._h, self._ctypes.c_double(dt)) != 0:  # its buffers stay then
            raise RuntimeError("the twin core's compiled step declined")

    def noop(self, dt: float) -> None:
        self._raw(self._off, self._ctypes.c_double(dt))


def per_step_costs(frog_fmu: Path, trivial_fmu: Path, scene: Scene, cfg: Config, log) -> dict:
    """CPU time per step at dt = cfg.step_dt, from tau = 0 on fresh instances, medians of rounds.

    The FMU runs the code it carries (fmu_src/fmi/entry.py), so the core's share of a doStep is
    measured beside it, not inside it: the same steps on the core (``core_advance``; with the
    outputs: ``core_step``), in the same round. ``overhead_direct`` = FMU doStep - core advance,
    ``overhead_step_direct`` = a master's whole FMU step (set 2 inputs, doStep, get 6 reals and
    a Boolean) - core advance + outputs: what the FMI, fmpy, pythonfmu and adapter layers add.
    The trivial FMU (a numpy-importing pythonfmu FMU, one input copied to one output):
    ``trivial_dostep``, ``trivial_step`` (set 1, doStep, get 1) and ``trivial_dostep_with_core``
    (its doStep timed alone while the core's advance runs between the doSteps: the cold caches
    the FrogSlider doStep sees); ``fmu_dostep_dt0``: the FrogSlider doStep with dt = 0."""
    from fmpy import extract
    dt, n = cfg.step_dt, cfg.step_n
    fz = extract(str(frog_fmu))
    tz = extract(str(trivial_fmu))
    params = scene.params.to_dict()
    res: dict[str, list] = {}
    put = lambda k, v: res.setdefault(k, []).append(v)
    clock = time.process_time

    def frog_loop(name, master: bool):
        sl = FmuSlave(frog_fmu, name, fz, params, scene.tol)
        vr = sl.vr
        reals = [vr[k] for k in ("z", "zdot", "p", "theta", "theta_center", "friction")]
        inp, stuck = [vr["h_F"], vr["h_T"]], [vr["stuck"]]
        s, t = sl.s, 0.0
        try:
            c0 = clock()
            if master:
                for _ in range(n):
                    s.setReal(inp, [1.0, 1.0])
                    s.doStep(t, dt)
                    t += dt
                    s.getReal(reals)
                    s.getBoolean(stuck)
            else:
                for _ in range(n):
                    s.doStep(t, dt)
                    t += dt
            total = clock() - c0
            c0 = clock()
            for _ in range(n):              # the adapter's own path: doStep with dt = 0
                s.doStep(t, 0.0)
            dt0 = clock() - c0
        finally:
            sl.free()
        return total / n, dt0 / n

    try:
        for r in range(cfg.step_rounds):
            tot, d0 = frog_loop(f"frog{r}a", master=False)
            put("fmu_dostep", tot)
            put("fmu_dostep_dt0", d0)
            tot, _ = frog_loop(f"frog{r}c", master=True)
            put("fmu_step", tot)
            for key in ("core_advance", "core_step"):
                core = scene.make_slider()
                c0 = clock()
                for _ in range(n):
                    core.advance(dt, 1.0, 1.0)
                    if key == "core_step":
                        core.outputs(h_F=1.0)
                put(key, (clock() - c0) / n)
            # the compiled step alone (what the native doStep runs), ctypes' cost apart
            cs = CStep(scene)
            c0 = clock()
            for _ in range(n):
                cs.call(dt)
            put("c_step_call", (clock() - c0) / n)
            c0 = clock()
            for _ in range(n):
                cs.noop(dt)
            put("c_noop", (clock() - c0) / n)
            for _ in range(n):
                cs.core.outputs(h_F=1.0)
            c0 = clock()
            for _ in range(n):
                cs.core.outputs(h_F=1.0)
            put("core_outputs", (clock() - c0) / n)
            # the trivial FMU's doStep alone, with the core's work between its doSteps
            sl = FmuSlave(trivial_fmu, f"triv{r}polluted", tz)
            s, t, core, inside = sl.s, 0.0, scene.make_slider(), 0.0
            for _ in range(n):
                core.advance(dt, 1.0, 1.0)
                c0 = clock()
                s.doStep(t, dt)
                inside += clock() - c0
                t += dt
            put("trivial_dostep_with_core", inside / n)
            sl.free()
            for key in ("trivial_dostep", "trivial_step"):
                sl = FmuSlave(trivial_fmu, f"triv{r}{key}", tz)
                s, t, u, y = sl.s, 0.0, [sl.vr["u"]], [sl.vr["y"]]
                c0 = clock()
                if key == "trivial_dostep":
                    for _ in range(n):
                        s.doStep(t, dt)
                        t += dt
                else:
                    for _ in range(n):
                        s.setReal(u, [1.0])
                        s.doStep(t, dt)
                        t += dt
                        s.getReal(y)
                put(key, (clock() - c0) / n)
                sl.free()
            # paired, step by step: each FMU doStep and the same step on a core alone, one after
            # the other, timed call by call; their difference is the overhead at that step (the
            # same physics, the same cache state), and the trivial FMU's doStep is timed the same
            # way with the core's advance between its calls
            # (the FMU's doStep runs the compiled step natively: the same step on a twin core's
            # compiled step is the work to subtract, less ctypes' cost of calling it, the
            # declined call's, timed the same way beside it)
            sl = FmuSlave(frog_fmu, f"frog{r}paired", fz, params, scene.tol)
            s, t, cs = sl.s, 0.0, CStep(scene)
            pc = time.perf_counter
            for _ in range(n):
                t0 = pc()
                s.doStep(t, dt)
                t1 = pc()
                cs.call(dt)
                t2 = pc()
                cs.noop(dt)
                t3 = pc()
                t += dt
                put("paired_overhead", (t1 - t0) - ((t2 - t1) - (t3 - t2)))
                put("paired_c_step", (t2 - t1) - (t3 - t2))
            sl.free()
            sl = FmuSlave(trivial_fmu, f"triv{r}paired", tz)
            s, t, core = sl.s, 0.0, scene.make_slider()
            for _ in range(n):
                core.advance(dt, 1.0, 1.0)
                t0 = pc()
                s.doStep(t, dt)
                put("paired_trivial", pc() - t0)
                t += dt
            sl.free()
            log(f"per-step round {r + 1}/{cfg.step_rounds}")
        res.update(python_layer(Path(fz), scene, cfg))
    finally:
        shutil.rmtree(fz, ignore_errors=True)
        shutil.rmtree(tz, ignore_errors=True)
    med = {k: statistics.median(v) for k, v in res.items()}
    # the paired estimate per round, and over all steps of all rounds
    med["paired_ratio_rounds"] = sorted(
        statistics.median(res["paired_overhead"][k * n:(k + 1) * n])
        / statistics.median(res["paired_trivial"][k * n:(k + 1) * n])
        for k in range(cfg.step_rounds))
    med["paired_ratio"] = med["paired_overhead"] / med["paired_trivial"]
    # what the FMU adds to the compiled step it runs (ctypes' cost of calling that apart)
    med["c_step"] = med["c_step_call"] - med["c_noop"]
    med["overhead_direct"] = med["overhead_difference"] = med["fmu_dostep"] - med["c_step"]
    med["overhead_step_direct"] = med["overhead_step_difference"] = \
        med["fmu_step"] - med["c_step"] - med["core_outputs"]
    # the same ratio within each round (the spread the target's one number hides)
    med["overhead_ratio_rounds"] = sorted(
        (f - (c - z)) / t for f, c, z, t in zip(res["fmu_dostep"], res["c_step_call"],
                                                res["c_noop"], res["trivial_dostep_with_core"]))
    med["n"] = n
    med["rounds"] = cfg.step_rounds
    med["dt"] = dt
    return med


def si_experiment(tau_fmu: Path, si_fmu: Path, repeats: int) -> dict:
    """CPU s of fmpy's simulate_fmu on each FMU's DefaultExperiment: the SI FMU's default plate
    (tau 0..20 in seconds, 400 steps) against the tau FMU's paper scene (eps1 = 800), medians."""
    from fmpy import simulate_fmu
    res = {}
    for key, f in (("tau", tau_fmu), ("si", si_fmu)):
        ts = []
        for _ in range(max(3, repeats)):
            c0 = time.process_time()
            simulate_fmu(str(f))
            ts.append(time.process_time() - c0)
        res[key] = statistics.median(ts)
    res["ratio"] = res["si"] / res["tau"]
    return res


def fmu_phases(fmu: Path, scene: Scene, repeats: int) -> dict:
    """Where a whole FMU run's CPU time goes: the phases of ``fmu_run.simulate_fmu_scene``
    (read the model description, extract, load + instantiate, initialise, the doStep loop with
    the master's set/get calls, terminate + free), first run and median of the runs."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    grid = output_grid(scene.t_end, scene.dt)
    names = ("model_description", "extract", "instantiate", "initialise", "steps", "free")
    acc = {k: [] for k in names}
    clock = time.process_time
    for i in range(max(1, repeats)):
        t0 = clock()
        md = read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        t1 = clock()
        unz = extract(str(fmu))
        t2 = clock()
        s = FMU2Slave(guid=md.guid, unzipDirectory=unz,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"ph{i}")
        s.instantiate()
        t3 = clock()
        s.setupExperiment(tolerance=scene.tol, startTime=0.0)
        s.enterInitializationMode()
        params = scene.params.to_dict()
        s.setReal([vr[k] for k in params], list(params.values()))
        s.exitInitializationMode()
        t4 = clock()
        reals = [vr[k] for k in ("z", "zdot", "p", "theta", "theta_center", "friction")]
        inp, stuck = [vr["h_F"], vr["h_T"]], [vr["stuck"]]
        s.setReal(inp, [1.0, 1.0])
        s.getReal(reals)
        for k in range(1, grid.size):
            s.setReal(inp, [1.0, 1.0])
            s.doStep(currentCommunicationPoint=grid[k - 1],
                     communicationStepSize=grid[k] - grid[k - 1])
            s.setReal(inp, [1.0, 1.0])
            s.getReal(reals)
            s.getBoolean(stuck)
        t5 = clock()
        s.terminate()
        s.freeInstance()
        t6 = clock()
        shutil.rmtree(unz, ignore_errors=True)
        for k, v in zip(names, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5)):
            acc[k].append(v)
    out = {"first": {k: v[0] for k, v in acc.items()},
           "median": {k: statistics.median(v) for k, v in acc.items()}, "runs": len(acc["steps"])}
    out["first"]["total"] = sum(out["first"].values())
    out["median"]["total"] = sum(out["median"].values())
    return out


def fmu_child(spec_path: str, out_path: str) -> None:
    """The FMU part of the benchmark, run in a child process (``run`` starts it): pythonfmu's
    embedded interpreter may crash the host at exit, and the child's CPU time is its own.
    Builds both FMUs into a temp dir, times the scene through fmpy at each tol, measures the
    per-step costs; writes JSON to out_path and leaves with os._exit."""
    spec = json.loads(Path(spec_path).read_text())
    cfg = Config(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in spec["cfg"].items()})
    log = Log(spec.get("verbose", True))
    out = {"notes": []}
    try:
        from ..fmu_run import simulate_fmu_scene
        pin_blas_threads(1)
        scene = replace(Scene.builtin(cfg.scene), t_end=cfg.t_end)
        tmp = Path(tempfile.mkdtemp(prefix="frogslider_bench_fmu_"))
        try:
            log("building FrogSlider.fmu (build_fmu.py) and the trivial FMU")
            w0 = time.perf_counter()
            fmu = build_frogslider_fmu(tmp / "frog")
            out["build_wall"] = time.perf_counter() - w0
            trivial = build_trivial_fmu(tmp / "trivial")
            # the first run in this process pays one-off costs (loading the FMU's code)
            c0, w0 = time.process_time(), time.perf_counter()
            simulate_fmu_scene(scene, fmu)
            out["cold"] = {"cpu": time.process_time() - c0, "wall": time.perf_counter() - w0,
                           "tol": scene.tol}
            log(f"FMU first run in the process: {out['cold']['cpu']:.3g} s CPU")
            out["runs"] = []
            for tol in cfg.fmu_tols:
                sc = replace(scene, tol=tol)
                r, cpu, wall, nrep = timed(lambda: simulate_fmu_scene(sc, fmu), cfg.repeats,
                                           cfg.budget)
                out["runs"].append(dict(tol=tol, cpu=cpu, wall=wall, repeats=nrep,
                                        n_doStep=int(r.time.size - 1),
                                        values={k: r.values[k].tolist() for k in SIGNALS}))
                log(f"FMU tol {tol:g}: {cpu:.3g} s CPU")
            out["phases"] = fmu_phases(fmu, scene, cfg.repeats)
            log(f"per-doStep costs at dt = {cfg.step_dt:g}")
            out["per_step"] = per_step_costs(fmu, trivial, scene, cfg, log)
            si_fmu = fmu.with_name("FrogSliderSI.fmu")
            if si_fmu.is_file():
                log("the SI FMU's default experiment beside the paper scene, through fmpy")
                out["si_experiment"] = si_experiment(fmu, si_fmu, cfg.repeats)
            log("cold start: fresh processes, empty home, instantiate -> free")
            from .coldstart import cold_start
            out["cold_start"] = cold_start(fmu, trivial, cfg.cold_repeats, log=log)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    except Exception as e:  # reported by the parent
        import traceback
        out["error"] = f"{type(e).__name__}: {e}"
        out["traceback"] = traceback.format_exc()
    Path(out_path).write_text(json.dumps(_jsonable(out)))
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def run_fmu_child(cfg: Config, verbose: bool) -> dict:
    with tempfile.TemporaryDirectory(prefix="frogslider_bench_") as d:
        spec, res = Path(d) / "spec.json", Path(d) / "result.json"
        spec.write_text(json.dumps({"cfg": _jsonable(cfg.__dict__), "verbose": verbose}))
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        code = f"from {__package__}.fmus import fmu_child; fmu_child({str(spec)!r}, {str(res)!r})"
        p = subprocess.run([sys.executable, "-c", code], env=env, cwd=str(ROOT),
                           stdout=subprocess.PIPE, stderr=None if verbose else subprocess.PIPE,
                           text=True)
        if not res.is_file():
            return {"error": f"the FMU child process exited with {p.returncode} and no result"
                             + (f": {p.stderr[-2000:]}" if p.stderr else "")}
        out = json.loads(res.read_text())
        if p.returncode:
            out.setdefault("notes", []).append(f"FMU child exit code {p.returncode}")
        return out
