"""``frogslider bench``: work-precision benchmark of the core against the baselines (issue 4).

One run measures, side by side on the paper's eps1 = 800 scene (Fig. 3, stick-slip):

- the error of zdot, p, theta(1) (max over tau in [1, t_end] of |x - x_ref|, relative to max |x_ref|,
  the largest of the three is "err") against the CPU time (``time.process_time``, median of repeats)
  of: the core over tol (and over the mode count, a separate knob), the FMU under fmpy (comm step
  0.05), scipy ``solve_ivp`` Radau/BDF/LSODA on ``reference_mol`` (Chebyshev N = 24 and a finite-
  volume grid) over rtol, and the paper's Volterra equations by product quadrature over N
  (``volterra``);
- the reference: the core at tol 1e-11 (many modes), cross-checked against ``reference_mol``;
- observed orders, cost against tau_end and against the number of modes, the per-doStep overhead of
  the FMU next to a trivial pythonfmu FMU (one input copied to one output), a cProfile of the core;
- the targets of issue 4 as PASS/FAIL lines.

Writes DIR/bench.md, DIR/work_precision.png, DIR/scaling.png, DIR/profile.txt, DIR/bench.json.
"""
from __future__ import annotations

import cProfile
import ctypes
import io
import json
import math
import os
import platform
import pstats
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..scene import Scene, output_grid, simulate

SIGNALS = ("zdot", "p", "theta")
ROOT = Path(__file__).resolve().parent.parent

TRIVIAL_FMU_SOURCE = '''\
"""The floor of the toolchain: one input copied to one output (built by frogslider bench)."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class TrivialCopy(Fmi2Slave):
    author = "frogslider bench"
    description = "y = u"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = self.u
        return True
'''


# ------------------------------------------------------------------------------ configuration
@dataclass
class Config:
    name: str = "full"
    scene: str = "paper_eps800"
    t_end: float = 20.0
    err_from: float = 1.0                 # error window [err_from, t_end]
    ref_tol: float = 1e-11
    ref_modes: int | None = None          # None: the core's default for ref_tol (many)
    ref_mol: dict = field(default_factory=lambda: dict(method="Radau", scheme="chebyshev", N=32,
                                                       rtol=1e-12, atol=1e-14))
    core_tols: tuple = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
    mode_tol: float = 1e-10               # tol of the mode-count sweep
    mode_counts: tuple = (16, 32, 64, 128, 256, 512, 1024, 2048, 4096)
    fixed_h: tuple = (0.05, 0.025, 0.0125, 0.00625)   # core with capped step (order check)
    fixed_h_modes: int = 4096
    fmu: bool = True
    fmu_tols: tuple = (1e-4, 1e-6, 1e-8)
    mol_methods: tuple = ("Radau", "BDF", "LSODA")
    mol_grids: tuple = (("chebyshev", (("N", 24),)), ("fv", (("n_cells", 800),)))
    mol_rtols: tuple = (1e-4, 1e-6, 1e-8, 1e-10)
    mol_atol_factor: float = 1e-2
    baseline: tuple = ("Radau", 24, 1e-8)    # the speed targets' baseline: Radau, Chebyshev N, rtol
    volterra_N: tuple = (400, 800, 1600, 3200, 6400, 12800, 25600, 51200)
    tau_ends: tuple = (20.0, 40.0, 80.0, 160.0)
    tau_end_volterra_per_tau: int = 320   # Volterra at fixed h = 1/320 in the tau_end sweep
    tau_end_mol: bool = True
    step_dt: float = 1e-3                 # per-doStep overhead measurement
    step_n: int = 1000
    step_rounds: int = 5
    repeats: int = 5                      # timing: at most this many repeats...
    budget: float = 3.0                   # ...while their CPU time stays below this
    cap: float = 60.0                     # a family stops tightening after a run above this
    profile: bool = True

    @classmethod
    def full(cls) -> "Config":
        return cls()

    @classmethod
    def quick(cls) -> "Config":
        return cls(name="quick", ref_tol=1e-9,
                   ref_mol=dict(method="Radau", scheme="chebyshev", N=24, rtol=1e-10, atol=1e-12),
                   core_tols=(1e-3, 1e-5, 1e-7), mode_tol=1e-8, mode_counts=(32, 128, 512),
                   fixed_h=(0.05, 0.025), fixed_h_modes=1024, fmu_tols=(1e-6,),
                   mol_grids=(("chebyshev", (("N", 24),)), ("fv", (("n_cells", 200),))),
                   mol_rtols=(1e-6, 1e-8), volterra_N=(400, 800, 1600, 3200),
                   tau_ends=(20.0, 40.0), tau_end_mol=False, step_n=300, step_rounds=2,
                   repeats=1, cap=20.0)

    @classmethod
    def smoke(cls) -> "Config":
        """Seconds: for the tests (short scene, one point per family, no FMU build)."""
        return cls(name="smoke", t_end=3.0, ref_tol=1e-9,
                   ref_mol=dict(method="Radau", scheme="chebyshev", N=16, rtol=1e-9, atol=1e-11),
                   core_tols=(1e-4, 1e-7), mode_tol=1e-7, mode_counts=(32, 96), fixed_h=(),
                   fmu=False, mol_methods=("Radau", "BDF"),
                   mol_grids=(("chebyshev", (("N", 24),)),), mol_rtols=(1e-6, 1e-8),
                   volterra_N=(60, 120, 240),
                   tau_ends=(1.5, 3.0), tau_end_volterra_per_tau=40, tau_end_mol=False,
                   repeats=1, cap=10.0, profile=True)


# ------------------------------------------------------------------------------ helpers
def pin_blas_threads(n: int = 1) -> list[str]:
    """Limit the OpenBLAS libraries loaded in this process to n threads (ctypes, as threadpoolctl
    does). On a loaded 2-core machine OpenBLAS threads its ddot for n > ~10^4 and a dot product
    then costs 100x more (measured); the benchmark times single-threaded code."""
    done = []
    try:
        with open("/proc/self/maps") as fh:
            libs = sorted({ln.split()[-1] for ln in fh if "openblas" in ln.lower()
                           and ln.split()[-1].startswith("/")})
    except OSError:
        return done
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for sym in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                    "openblas_set_num_threads64_", "openblas_set_num_threads"):
            fn = getattr(lib, sym, None)
            if fn is not None:
                fn(ctypes.c_int(n))
                done.append(Path(path).name)
                break
    return done


def timed(fn, repeats: int, budget: float):
    """Run fn up to ``repeats`` times (fewer once their CPU time exceeds ``budget``).

    Returns (last result, median CPU s, median wall s, number of runs)."""
    cpus, walls, res = [], [], None
    for _ in range(max(1, repeats)):
        w0, c0 = time.perf_counter(), time.process_time()
        res = fn()
        c1, w1 = time.process_time(), time.perf_counter()
        cpus.append(c1 - c0)
        walls.append(w1 - w0)
        if sum(cpus) > budget:
            break
    return res, statistics.median(cpus), statistics.median(walls), len(cpus)


def rel_errors(values: dict, ref: dict, mask: np.ndarray) -> dict:
    """max |x - x_ref| / max |x_ref| over the window, per signal, and their max as 'err'."""
    out = {}
    present = [k for k in SIGNALS if k in values]  # a lean scene computes only what it asks for
    for k in present:
        a = np.asarray(values[k], dtype=float)[mask]
        b = np.asarray(ref[k], dtype=float)[mask]
        d = np.abs(a - b)
        out[k] = float(d.max() / np.abs(b).max()) if np.all(np.isfinite(d)) else math.inf
    out["err"] = max(out[k] for k in present)
    return out


def slope(x, y) -> float | None:
    """Least-squares slope of log y against log x (finite, positive points only)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 2:
        return None
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


def fmt(x, nd=3) -> str:
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if not math.isfinite(x):
        return "inf" if x > 0 else "nan"
    return f"{x:.{nd}g}"


def md_table(rows: list[dict], cols: list[tuple[str, str]]) -> str:
    head = "| " + " | ".join(h for _, h in cols) + " |"
    sep = "|" + "|".join("---" for _ in cols) + "|"
    body = ["| " + " | ".join(fmt(r.get(k)) for k, _ in cols) + " |" for r in rows]
    return "\n".join([head, sep, *body])


def text_table(rows: list[dict], cols: list[tuple[str, str]]) -> str:
    cells = [[fmt(r.get(k)) for k, _ in cols] for r in rows]
    width = [max([len(h)] + [len(c[i]) for c in cells]) for i, (_, h) in enumerate(cols)]
    lines = ["  ".join(h.rjust(w) for (_, h), w in zip(cols, width))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(c, width)) for c in cells]
    return "\n".join(lines)


class Log:
    def __init__(self, verbose: bool):
        self.verbose = verbose
        self.t0 = time.perf_counter()

    def __call__(self, msg: str):
        if self.verbose:
            print(f"[{time.perf_counter() - self.t0:7.1f} s] {msg}", file=sys.stderr, flush=True)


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
    script.write_text(TRIVIAL_FMU_SOURCE)
    return Path(FmuBuilder.build_FMU(script, dest=dest))


class _Slave:
    """An fmpy FMU2Slave on an extracted FMU, initialised at tau = 0."""

    def __init__(self, fmu: Path, unzipdir: str, name: str, params: dict | None = None,
                 tol: float | None = None):
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave
        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.s.instantiate()
        self.s.setupExperiment(tolerance=tol, startTime=0.0)
        self.s.enterInitializationMode()
        if params:
            self.s.setReal([self.vr[k] for k in params], list(params.values()))
        self.s.exitInitializationMode()

    def free(self):
        self.s.terminate()
        self.s.freeInstance()


class _Instrument:
    """Accumulate the CPU time spent inside FrogSlider.advance / .outputs (the physics) while
    an FMU runs in this process: pythonfmu runs the FMU's Python in the host's interpreter, so
    the FMU's core is this module's class. What a doStep costs beyond it is the overhead."""

    def __init__(self):
        from ..solver.stepper import FrogSlider
        self.cls = FrogSlider
        self.orig = {name: getattr(FrogSlider, name) for name in ("advance", "outputs")}
        self.inside = 0.0
        self.calls = 0

    def __enter__(self):
        clock = time.process_time
        for name, fn in self.orig.items():
            def wrapped(*a, _fn=fn, **k):
                t0 = clock()
                try:
                    return _fn(*a, **k)
                finally:
                    self.inside += clock() - t0
                    self.calls += 1
            setattr(self.cls, name, wrapped)
        return self

    def __exit__(self, *exc):
        for name, fn in self.orig.items():
            setattr(self.cls, name, fn)

    @staticmethod
    def cost(n: int = 20000) -> float:
        """CPU s that one wrapped call adds outside its timed region (frame + clock calls)."""
        clock = time.process_time
        acc = [0.0]

        def noop():
            return None

        def wrapped():
            t0 = clock()
            try:
                return noop()
            finally:
                acc[0] += clock() - t0
        c0 = clock()
        for _ in range(n):
            noop()
        direct = clock() - c0
        c0 = clock()
        for _ in range(n):
            wrapped()
        total = clock() - c0
        return max(0.0, (total - acc[0] - direct) / n)


def per_step_costs(frog_fmu: Path, trivial_fmu: Path, scene: Scene, cfg: Config, log) -> dict:
    """CPU time per step at dt = cfg.step_dt, from tau = 0 on fresh instances, medians of rounds.

    - ``direct``: the FrogSlider FMU's doStep with the time inside the core's advance/outputs
      subtracted (measured in the same run, see _Instrument), i.e. the FMI + fmpy + pythonfmu +
      adapter cost per doStep; ``master`` the same for a master's whole step (set 2 inputs,
      doStep, get 6 reals and a Boolean);
    - ``difference``: FMU doStep (uninstrumented) minus the core's advance alone (noisy: two
      large numbers);
    - the trivial FMU (one input copied to one output): doStep alone and a whole step (set 1, get 1),
      and its doStep when the master runs the core's advance between the doSteps
      (``trivial_dostep_with_core``: the same cold caches as the FrogSlider doStep sees);
    - the FrogSlider doStep with dt = 0 (the adapter's path without physics)."""
    from fmpy import extract
    dt, n = cfg.step_dt, cfg.step_n
    fz = extract(str(frog_fmu))
    tz = extract(str(trivial_fmu))
    params = scene.params.to_dict()
    res: dict[str, list] = {}
    put = lambda k, v: res.setdefault(k, []).append(v)
    wcost = _Instrument.cost()

    def frog_loop(name, master: bool, instrument: bool):
        sl = _Slave(frog_fmu, fz, name, params, scene.tol)
        vr = sl.vr
        reals = [vr[k] for k in ("z", "zdot", "p", "theta", "theta_center", "friction")]
        inp, stuck = [vr["h_F"], vr["h_T"]], [vr["stuck"]]
        s, t = sl.s, 0.0
        ins = _Instrument() if instrument else None
        if ins:
            ins.__enter__()
        try:
            c0 = time.process_time()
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
            total = time.process_time() - c0
            c0 = time.process_time()
            for _ in range(n):              # the adapter's own path: doStep with dt = 0
                s.doStep(t, 0.0)
            dt0 = time.process_time() - c0
        finally:
            if ins:
                ins.__exit__()
            sl.free()
        if ins:
            return total / n, (total - ins.inside) / n - wcost * ins.calls / n, dt0 / n, \
                ins.calls / n
        return total / n, None, dt0 / n, None

    try:
        for r in range(cfg.step_rounds):
            tot, _, d0, _ = frog_loop(f"frog{r}a", master=False, instrument=False)
            put("fmu_dostep", tot)
            put("fmu_dostep_dt0", d0)
            tot, direct, _, calls = frog_loop(f"frog{r}b", master=False, instrument=True)
            put("fmu_dostep_instrumented", tot)
            put("overhead_direct", direct)
            put("core_calls_per_dostep", calls)
            tot, _, _, _ = frog_loop(f"frog{r}c", master=True, instrument=False)
            put("fmu_step", tot)
            tot, direct, _, _ = frog_loop(f"frog{r}d", master=True, instrument=True)
            put("overhead_step_direct", direct)
            for key in ("core_advance", "core_step"):
                core = scene.make_slider()
                c0 = time.process_time()
                if key == "core_advance":
                    for _ in range(n):
                        core.advance(dt, 1.0, 1.0)
                else:
                    for _ in range(n):
                        core.advance(dt, 1.0, 1.0)
                        core.outputs(h_F=1.0)
                put(key, (time.process_time() - c0) / n)
            # trivial FMU with the core's work between its doSteps (cold caches, like for like)
            sl = _Slave(trivial_fmu, tz, f"triv{r}polluted")
            s, t, core = sl.s, 0.0, scene.make_slider()
            with _Instrument() as ins:
                c0 = time.process_time()
                for _ in range(n):
                    core.advance(dt, 1.0, 1.0)
                    s.doStep(t, dt)
                    t += dt
                tot = time.process_time() - c0
            put("trivial_dostep_with_core", (tot - ins.inside) / n - wcost * ins.calls / n)
            sl.free()
            for key in ("trivial_dostep", "trivial_step"):
                sl = _Slave(trivial_fmu, tz, f"triv{r}{key}")
                s, t, u, y = sl.s, 0.0, [sl.vr["u"]], [sl.vr["y"]]
                c0 = time.process_time()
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
                put(key, (time.process_time() - c0) / n)
                sl.free()
            log(f"per-step round {r + 1}/{cfg.step_rounds}")
    finally:
        shutil.rmtree(fz, ignore_errors=True)
        shutil.rmtree(tz, ignore_errors=True)
    med = {k: statistics.median(v) for k, v in res.items()}
    med["overhead_difference"] = med["fmu_dostep"] - med["core_advance"]
    med["overhead_step_difference"] = med["fmu_step"] - med["core_step"]
    med["wrapper_cost"] = wcost
    med["n"] = n
    med["rounds"] = cfg.step_rounds
    med["dt"] = dt
    return med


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
        from .fmu_run import simulate_fmu_scene
        pin_blas_threads(1)
        scene = replace(Scene.builtin(cfg.scene), t_end=cfg.t_end)
        tmp = Path(tempfile.mkdtemp(prefix="frogslider_bench_fmu_"))
        try:
            log("building FrogSlider.fmu (build_fmu.py) and the trivial FMU")
            w0 = time.perf_counter()
            fmu = build_frogslider_fmu(tmp / "frog")
            out["build_wall"] = time.perf_counter() - w0
            trivial = build_trivial_fmu(tmp / "trivial")
            # the first run in this process pays one-off costs (e.g. loading the compiled kernel)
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
        code = f"from {__package__}.bench import fmu_child; fmu_child({str(spec)!r}, {str(res)!r})"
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


# ------------------------------------------------------------------------------ profile
def profile_core(scene: Scene, out_dir: Path) -> dict:
    """cProfile of one run of the scene on the core's numpy reference path (the compiled
    stepper is one opaque call to cProfile); writes profile.txt, returns a summary."""
    from ..baselines.numpy_stepper import NumpyFrogSlider
    slider = scene.make_slider(cls=NumpyFrogSlider)
    pr = cProfile.Profile()
    c0 = time.process_time()
    pr.enable()
    res = simulate(scene, slider=slider)
    pr.disable()
    cpu_plain_est = time.process_time() - c0
    st = pstats.Stats(pr)
    total = st.total_tt
    buf = io.StringIO()
    ps = pstats.Stats(pr, stream=buf)
    ps.sort_stats("tottime").print_stats(40)
    ps.sort_stats("cumulative").print_stats(45)
    ps.sort_stats("cumulative").print_callers("solve_step|_newton|coefficients|phi_functions")
    (out_dir / "profile.txt").write_text(buf.getvalue())
    rows = []
    for (fname, line, func), (cc, nc, tt, ct, _callers) in st.stats.items():
        path = Path(fname)
        if "frogslider_core" in path.parts:
            where = f"{path.stem}.{func}"
        elif fname == "~":
            where = func           # built-in (numpy C functions, math, ...)
        else:
            where = f"{path.stem}.{func}"
        rows.append({"function": where, "ncalls": nc, "tottime": tt, "cumtime": ct,
                     "own": "frogslider_core" in path.parts})
    own = sorted([r for r in rows if r["own"]], key=lambda r: -r["cumtime"])
    for r in own + rows:
        r["per_call_us"] = 1e6 * r["cumtime"] / max(1, r["ncalls"])
        r["cum_pct"] = 100.0 * r["cumtime"] / total
        r["tot_pct"] = 100.0 * r["tottime"] / total
    top_tot = sorted(rows, key=lambda r: -r["tottime"])[:15]
    n_steps = res.stats.get("n_steps")
    calls = {}
    for r in own:
        calls[r["function"].split(".")[-1]] = calls.get(r["function"].split(".")[-1], 0) + r["ncalls"]
    derived = []
    if n_steps:
        derived.append(f"{1e6 * total / n_steps:.0f} us per internal step (profiled)")
        if calls.get("solve_step"):
            derived.append(f"{calls['solve_step'] / n_steps:.2f} collocation solves per internal "
                           f"step ({calls['solve_step']} solve_step calls)")
    if calls.get("coefficients") and calls.get("phi_functions") is not None:
        derived.append(f"step-coefficient cache: {calls['coefficients']} look-ups, "
                       f"{calls.get('phi_functions', 0)} phi_functions evaluations")
    if calls.get("advance"):
        derived.append(f"{1e6 * total / calls['advance']:.0f} us per advance() "
                       f"({calls['advance']} calls)")
    return {"total": total, "cpu_with_profiler": cpu_plain_est, "own": own[:20],
            "top_tottime": top_tot, "n_steps": n_steps, "n_modes": res.stats.get("n_modes"),
            "n_events": res.stats.get("n_events"), "n_outputs": res.time.size - 1,
            "derived": derived}


# ------------------------------------------------------------------------------ the run
def run(out_dir, cfg: Config | None = None, verbose: bool = True) -> dict:
    """Run the benchmark described by ``cfg``; write the report files into ``out_dir``."""
    from ..baselines import mol
    from ..baselines.volterra import simulate_volterra
    cfg = cfg or Config.full()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    log = Log(verbose)
    pinned = pin_blas_threads(1)
    load0 = os.getloadavg() if hasattr(os, "getloadavg") else None
    wall0, cpu0 = time.perf_counter(), time.process_time()

    scene = replace(Scene.builtin(cfg.scene), t_end=cfg.t_end)
    grid = output_grid(scene.t_end, scene.dt)
    mask = grid >= cfg.err_from - 1e-12
    pdict = scene.params.to_dict()
    R = dict(config=cfg.name, rows=[], notes=[])
    rows = R["rows"]

    def add(family, knob, value, vals, cpu, wall, nrep, **extra):
        e = rel_errors(vals, ref, mask) if ref is not None else {}
        row = dict(family=family, knob=knob, value=value, cpu=cpu, wall=wall, repeats=nrep,
                   **e, **extra)
        rows.append(row)
        log(f"{family:<24} {knob}={fmt(value)}: err {fmt(row.get('err'))}, cpu {cpu:.3g} s")
        return row

    # --- reference ------------------------------------------------------------------------
    ref = None
    sref = replace(scene, tol=cfg.ref_tol)
    log(f"reference: core at tol {cfg.ref_tol:g}")
    c0, w0 = time.process_time(), time.perf_counter()
    ref_slider = sref.make_slider(**({} if cfg.ref_modes is None else {"n_modes": cfg.ref_modes}))
    ref_res = simulate(sref, slider=ref_slider)
    ref_cpu, ref_wall = time.process_time() - c0, time.perf_counter() - w0
    ref = ref_res.values
    kw = dict(cfg.ref_mol)
    log(f"cross-check: reference_mol {kw}")
    (mol_ref, mol_cpu, mol_wall, _) = timed(
        lambda: mol.simulate_mol(pdict, grid, h_F=scene.h_F, h_T=scene.h_T, **kw), 1, 0)
    cross = rel_errors(mol_ref, ref, mask)
    R["reference"] = dict(tol=cfg.ref_tol, n_modes=ref_res.stats.get("n_modes"),
                          n_steps=ref_res.stats.get("n_steps"), cpu=ref_cpu, wall=ref_wall,
                          mol=kw, mol_cpu=mol_cpu, mol_nfev=mol_ref.get("nfev"), cross=cross)
    log(f"reference vs reference_mol: {fmt(cross['err'])}")

    def measure(family, knob, value, fn, values, extra=lambda r: {}, repeats=None):
        """Time fn (skipped once the family had a run above cfg.cap; failures are rows)."""
        if any(r_["family"] == family and r_.get("cpu", 0.0) > cfg.cap for r_ in rows):
            R["notes"].append(f"{family} {knob} = {fmt(value)} skipped: an easier run took "
                              f"> {cfg.cap:g} s CPU")
            return None
        try:
            r, cpu, wall, nrep = timed(fn, cfg.repeats if repeats is None else repeats,
                                       cfg.budget)
        except Exception as e:  # a run that fails is reported, not fatal
            rows.append(dict(family=family, knob=knob, value=value, err=math.inf, cpu=math.nan,
                             note=f"failed: {type(e).__name__}: {e}"))
            R["notes"].append(f"{family} {knob} = {fmt(value)} failed: {type(e).__name__}: {e}")
            log(f"{family} {knob}={fmt(value)} failed: {e}")
            return None
        return add(family, knob, value, values(r), cpu, wall, nrep, **extra(r))

    core_stats = lambda r: {"n_steps": r.stats.get("n_steps"), "n_modes": r.stats.get("n_modes")}

    # --- the core over tol ------------------------------------------------------------------
    for tol in cfg.core_tols:
        sc = replace(scene, tol=tol)
        measure("core", "tol", tol, lambda: simulate(sc), lambda r: r.values, core_stats)

    # --- the same on the numpy reference of the stepper (baselines.numpy_stepper) ---------------
    from ..baselines.numpy_stepper import NumpyFrogSlider

    def reference_path(sc):
        return simulate(sc, slider=sc.make_slider(cls=NumpyFrogSlider))
    for tol in cfg.core_tols:
        sc = replace(scene, tol=tol)
        measure("core, numpy reference", "tol", tol, lambda: reference_path(sc),
                lambda r: r.values, core_stats)

    # --- a lean scene: only zdot and p asked for (build_fmu.py --scene); the mode count and the
    # error control then serve p alone -------------------------------------------------------
    for tol in cfg.core_tols:
        sc = replace(scene, tol=tol, outputs=("zdot", "p"))
        measure("core lean (zdot, p only)", "tol", tol, lambda: simulate(sc), lambda r: r.values,
                core_stats)

    # --- the core over the mode count (tol fixed) -------------------------------------------
    sc_m = replace(scene, tol=cfg.mode_tol)
    for M in cfg.mode_counts:
        measure(f"core modes (tol {cfg.mode_tol:g})", "n_modes", M,
                lambda: simulate(sc_m, slider=sc_m.make_slider(n_modes=M)), lambda r: r.values,
                core_stats)

    # --- the core with a capped internal step (observed order) ------------------------------
    sc_h = replace(scene, tol=1e-2)
    for H in cfg.fixed_h:
        sl = sc_h.make_slider(n_modes=cfg.fixed_h_modes)
        if not hasattr(sl, "_h_max"):
            R["notes"].append("fixed-step order check skipped: FrogSlider has no _h_max")
            break

        def go(H=H):
            sl = sc_h.make_slider(n_modes=cfg.fixed_h_modes)
            sl._h_max = H          # private: the largest internal step
            return simulate(sc_h, slider=sl)
        measure(f"core h_max (tol 1e-2, {cfg.fixed_h_modes} modes)", "h", H, go,
                lambda r: r.values, core_stats, repeats=1)

    # --- the FMU (in a child process) -------------------------------------------------------
    if cfg.fmu:
        log("FMU part: child process")
        fr = run_fmu_child(cfg, verbose)
        if "error" in fr:
            R["notes"].append(f"FMU part failed: {fr['error']}")
        R["notes"] += fr.get("notes", [])
        R["fmu_build_wall"] = fr.get("build_wall")
        for run_ in fr.get("runs", []):
            vals = {k: np.asarray(v) for k, v in run_["values"].items()}
            add("FMU (fmpy, comm 0.05)", "tol", run_["tol"], vals, run_["cpu"], run_["wall"],
                run_["repeats"], n_doStep=run_["n_doStep"])
        if "per_step" in fr:
            R["per_step"] = fr["per_step"]
        if "cold" in fr:
            R["fmu_cold"] = fr["cold"]
        if "phases" in fr:
            R["fmu_phases"] = fr["phases"]
            R["fmu_phase_tol"] = scene.tol
            R["fmu_phase_steps"] = grid.size - 1

    # --- method of lines under solve_ivp ----------------------------------------------------
    for scheme, grid_kw in cfg.mol_grids:
        grid_kw = dict(grid_kw)
        for method in cfg.mol_methods:
            for rtol in cfg.mol_rtols:
                measure(mol_family(method, scheme, grid_kw), "rtol", rtol,
                        lambda: mol.simulate_mol(
                            pdict, grid, h_F=scene.h_F, h_T=scene.h_T, method=method,
                            scheme=scheme, rtol=rtol, atol=rtol * cfg.mol_atol_factor, **grid_kw),
                        lambda r: r, lambda r: {"nfev": r.get("nfev")})

    # --- Volterra product quadrature --------------------------------------------------------
    for N in cfg.volterra_N:
        measure("Volterra (product trapezoid)", "N", N,
                lambda: simulate_volterra(scene.params, scene.t_end, N, h_F=scene.h_F,
                                          h_T=scene.h_T, t_eval=grid),
                lambda r: r, lambda r: {"h": r["h"]})

    # --- cost against tau_end -----------------------------------------------------------
    R["tau_end"] = []
    for T in cfg.tau_ends:
        row = {"tau_end": T}
        sc = replace(scene, t_end=T)
        _, row["core"], _, _ = timed(lambda: simulate(sc), min(cfg.repeats, 3), cfg.budget)
        if cfg.tau_end_mol:
            m, nb, tol_ = cfg.baseline
            g = output_grid(T, scene.dt)
            _, row["mol"], _, _ = timed(lambda: mol.simulate_mol(
                pdict, g, method=m, scheme="chebyshev", N=nb, rtol=tol_,
                atol=tol_ * cfg.mol_atol_factor), 1, 0)
        NV = int(round(cfg.tau_end_volterra_per_tau * T))
        _, row["volterra"], _, _ = timed(
            lambda: simulate_volterra(scene.params, T, NV), 1, 0)
        row["volterra_N"] = NV
        R["tau_end"].append(row)
        log(f"tau_end {T:g}: core {row['core']:.3g} s, volterra(N={NV}) {row['volterra']:.3g} s")

    # --- profile ------------------------------------------------------------------------
    if cfg.profile:
        log("profiling the core")
        R["profile"] = profile_core(scene, out_dir)

    R["machine"] = dict(python=platform.python_version(), numpy=np.__version__,
                        platform=platform.platform(), cpus=os.cpu_count(), load_start=load0,
                        load_end=os.getloadavg() if hasattr(os, "getloadavg") else None,
                        blas_pinned=pinned, git=_git_state(), kernel=_kernel_state())
    R["elapsed_wall"] = time.perf_counter() - wall0
    R["elapsed_cpu"] = time.process_time() - cpu0
    analyse(R, cfg)
    write_report(R, cfg, out_dir)
    return R


def _kernel_state() -> str:
    """Which stepper the core runs: the C library it loaded."""
    from ..solver import cstepper
    return f"C stepper {cstepper.load()._name}"


def _git_state() -> str:
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain",
                                "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.split("\n")
        dirty = [ln[3:] for ln in dirty if ln.strip()]
        return head + (f" + uncommitted changes in {', '.join(dirty)}" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


# ------------------------------------------------------------------------------ analysis
def mol_family(method: str, scheme: str, grid_kw: dict) -> str:
    if scheme.startswith("cheb"):
        return f"MOL {method} Chebyshev N={grid_kw['N']}"
    return f"MOL {method} FV {grid_kw['n_cells']} cells"


def _family(R, name):
    return [r for r in R["rows"] if r["family"] == name and math.isfinite(r.get("cpu", math.nan))]


def analyse(R: dict, cfg: Config) -> None:
    rows = R["rows"]
    orders = []
    for fam in dict.fromkeys(r["family"] for r in rows):
        fr = [r for r in _family(R, fam) if math.isfinite(r.get("err", math.inf))]
        if len(fr) < 2:
            continue
        knob = fr[0]["knob"]
        o = {"family": fam, "knob": knob,
             "err_vs_cpu": slope([r["cpu"] for r in fr], [r["err"] for r in fr])}
        if knob in ("tol", "rtol"):
            o["err_vs_tol"] = slope([r["value"] for r in fr], [r["err"] for r in fr])
            if "nfev" in fr[0]:
                o["order_vs_nfev"] = _neg(slope([r["nfev"] for r in fr], [r["err"] for r in fr]))
        elif knob in ("N", "h"):
            hs = [r["h"] if knob == "N" else r["value"] for r in fr]
            o["order"] = slope(hs, [r["err"] for r in fr])
            o["pairwise"] = [math.log(a["err"] / b["err"]) / math.log(ha / hb)
                             if a["err"] > 0 and b["err"] > 0 else None
                             for a, b, ha, hb in zip(fr, fr[1:], hs, hs[1:])]
        elif knob == "n_modes":
            o["err_vs_modes"] = slope([r["value"] for r in fr], [r["err"] for r in fr])
            o["cpu_vs_modes"] = slope([r["value"] for r in fr], [r["cpu"] for r in fr])
        orders.append(o)
    R["orders"] = orders
    if R.get("tau_end"):
        te = R["tau_end"]
        R["tau_end_slopes"] = {k: slope([r["tau_end"] for r in te], [r[k] for r in te])
                               for k in ("core", "mol", "volterra") if k in te[0]}

    # targets
    T = []
    m, nb, rt = cfg.baseline
    gname = f"Chebyshev N={nb}"
    base = [r for r in _family(R, mol_family(m, "chebyshev", {"N": nb})) if r["value"] == rt]
    base = base[0] if base else None
    def cheapest(rows, level=1e-6):
        """The cheapest run that reached ``level`` (both speed targets compare at 1e-6)."""
        ok = [r for r in rows if r.get("err", math.inf) <= level]
        return min(ok, key=lambda r: r["cpu"]) if ok else None

    core_best = cheapest(_family(R, "core"))
    if base and core_best:
        ratio = base["cpu"] / core_best["cpu"]
        T.append(dict(name=f"core >= 50x faster than {m} on {gname} at rtol {rt:g}, "
                           f"at <= 1e-6 error",
                      ok=ratio >= 50, ratio=ratio,
                      detail=f"core tol {core_best['value']:g}: {core_best['cpu']:.3g} s, err "
                             f"{core_best['err']:.2g}; baseline {base['cpu']:.3g} s, err "
                             f"{base['err']:.2g}"))
    else:
        T.append(dict(name="core >= 50x faster than the baseline at <= 1e-6 error", ok=None,
                      detail="no core run reached 1e-6" if base else "baseline not run"))
    fmu_rows = _family(R, "FMU (fmpy, comm 0.05)")
    # as for the core; when no FMU run reached 1e-6, the default tol's run is reported
    f = cheapest(fmu_rows) or next((r for r in fmu_rows if r["value"] == 1e-6), None)
    if base and f:
        ratio = base["cpu"] / f["cpu"]
        cold = (f"; the process's first run {R['fmu_cold']['cpu']:.3g} s"
                if R.get("fmu_cold") else "")
        T.append(dict(name=f"whole FMU run under fmpy (400 doSteps of 0.05) >= 25x faster than "
                           f"the baseline, at <= 1e-6 error",
                      ok=ratio >= 25, ratio=ratio,
                      detail=f"FMU tol {f['value']:g}: {f['cpu']:.3g} s (err {f['err']:.2g}, "
                             f"incl. extract + instantiate{cold}); baseline {base['cpu']:.3g} s",
                      fmu=True))
    else:
        T.append(dict(name="whole FMU run >= 25x faster than the baseline", ok=None,
                      detail="FMU not run"))
    ps = R.get("per_step")
    if ps:
        floor = ps["trivial_dostep_with_core"]
        ratio = ps["overhead_direct"] / floor
        T.append(dict(name=f"per-doStep overhead (dt = {ps['dt']:g}) within 2x of the trivial "
                           f"FMU's doStep", ok=ratio <= 2.0, ratio=ratio,
                      detail=f"FrogSlider doStep minus the time inside the core "
                             f"{1e6 * ps['overhead_direct']:.2f} us vs trivial doStep with the "
                             f"core's work between steps {1e6 * floor:.2f} us; hot loops: "
                             f"FrogSlider doStep(dt=0) {1e6 * ps['fmu_dostep_dt0']:.2f} us vs "
                             f"trivial {1e6 * ps['trivial_dostep']:.2f} us (ratio "
                             f"{ps['fmu_dostep_dt0'] / ps['trivial_dostep']:.2f}); master's whole "
                             f"step {1e6 * ps['overhead_step_direct']:.2f} us vs trivial "
                             f"{1e6 * ps['trivial_step']:.2f} us; difference method "
                             f"{1e6 * ps['overhead_difference']:.1f} us"))
    else:
        T.append(dict(name="per-doStep overhead within 2x of the trivial FMU's", ok=None,
                      detail="FMU not run"))
    core_rows = _family(R, "core")
    if core_rows:
        best = min(core_rows, key=lambda r: r.get("err", math.inf))
        resolvable = R["reference"]["tol"] <= 1e-11
        T.append(dict(name="errors down to 1e-10 reachable by tightening tol",
                      ok=(best["err"] <= 1e-10) if resolvable else None, ratio=best["err"] / 1e-10,
                      detail=f"smallest error {best['err']:.2g} at tol {best['value']:g} "
                             f"({best['cpu']:.3g} s); reference tol {R['reference']['tol']:g}, "
                             f"reference vs reference_mol {R['reference']['cross']['err']:.2g}"
                             + ("" if resolvable else " (reference too loose to judge)")))
    R["targets"] = T
    # the cheapest run of each family that reaches each accuracy
    levels = (1e-4, 1e-6, 1e-8, 1e-10)
    eq = []
    for fam in dict.fromkeys(r["family"] for r in rows):
        row = {"family": fam}
        for lv in levels:
            ok = [r for r in _family(R, fam) if r.get("err", math.inf) <= lv]
            if ok:
                b = min(ok, key=lambda r: r["cpu"])
                row[lv] = f"{b['cpu']:.3g} s ({b['knob']} {fmt(b['value'], 2)})"
                row[f"cpu{lv}"] = b["cpu"]
        eq.append(row)
    for lv in levels:
        core = [r[f"cpu{lv}"] for r in eq if r["family"] == "core" and f"cpu{lv}" in r]
        others = [r[f"cpu{lv}"] for r in eq if f"cpu{lv}" in r and not r["family"].startswith(
            ("core", "FMU"))]
        if core and others:
            R.setdefault("equal_accuracy_speedup", {})[lv] = min(others) / core[0]
    R["equal_accuracy"] = {"levels": levels, "rows": eq}
    # the FMU run with a free core: fixed phases + the master's per-step overhead
    ph, ps = R.get("fmu_phases"), R.get("per_step")
    if ph and ps:
        fixed = sum(v for k, v in ph["median"].items() if k not in ("steps", "total"))
        n = R.get("fmu_phase_steps", 400)
        floor = fixed + n * (ps["overhead_step_direct"])
        R["fmu_floor"] = {"fixed": fixed, "per_step": ps["overhead_step_direct"], "n": n,
                          "floor": floor}
        if base:
            R["fmu_floor"]["max_ratio"] = base["cpu"] / floor


def _neg(x):
    return None if x is None else -x


# ------------------------------------------------------------------------------ report
MAIN_COLS = [("family", "method"), ("knob", "knob"), ("value", "value"), ("err", "err"),
             ("zdot", "err zdot"), ("p", "err p"), ("theta", "err theta"), ("cpu", "CPU s"),
             ("wall", "wall s"), ("repeats", "runs"), ("n_steps", "steps"),
             ("n_modes", "modes"), ("nfev", "nfev")]


def _status(ok):
    return "n/a " if ok is None else ("PASS" if ok else "FAIL")


def target_lines(R) -> list[str]:
    out = []
    fl = R.get("fmu_floor")
    for t in R["targets"]:
        ratio = f" (ratio {t['ratio']:.3g})" if t.get("ratio") is not None else ""
        extra = ""
        if t.get("fmu") and fl and "max_ratio" in fl:
            extra = (f"; with a zero-cost core the run would take {fl['floor']:.3g} s (fixed "
                     f"{fl['fixed']:.3g} s + {fl['n']} x {1e6 * fl['per_step']:.1f} us master "
                     f"overhead): at most {fl['max_ratio']:.3g}x")
        out.append(f"{_status(t['ok'])}: {t['name']}{ratio}: {t['detail']}{extra}")
    return out


def write_report(R: dict, cfg: Config, out_dir: Path) -> None:
    plot_work_precision(R, out_dir / "work_precision.png")
    plot_scaling(R, out_dir / "scaling.png")
    rows = R["rows"]
    ref = R["reference"]
    L = [f"# FrogSlider benchmark ({cfg.name})", ""]
    L += [f"Scene `{cfg.scene}` (eps1 = 800, stick-slip), tau in [0, {cfg.t_end:g}], outputs every "
          f"0.05. Error = max over tau in [{cfg.err_from:g}, {cfg.t_end:g}] of |x - x_ref| / "
          f"max |x_ref| for x = zdot, p, theta(1) (column `err` = the largest of the three). "
          f"Times: CPU seconds (`time.process_time`), median of `runs` repeats; wall time beside "
          f"it (the machine is shared: wall > CPU means other load).", ""]
    m = R["machine"]
    L += [f"Machine: {m['platform']}, {m['cpus']} CPUs, Python {m['python']}, numpy "
          f"{m['numpy']}; load average at start {fmt(m['load_start'] and m['load_start'][0])}, at"
          f" end {fmt(m['load_end'] and m['load_end'][0])}. OpenBLAS pinned to 1 thread in: "
          f"{', '.join(m['blas_pinned']) or 'none found'}. Core: {m.get('kernel')}. "
          f"Code: {m['git']}. Benchmark took "
          f"{R['elapsed_wall']:.0f} s wall ({R['elapsed_cpu']:.0f} s CPU).", ""]
    L += ["## Reference", "",
          f"The core at tol {ref['tol']:g} with {ref['n_modes']} modes ({ref['n_steps']} internal "
          f"steps, {ref['cpu']:.3g} s CPU). Cross-check: `reference_mol` "
          f"({', '.join(f'{k}={v}' for k, v in ref['mol'].items())}; {ref['mol_cpu']:.3g} s, "
          f"nfev {ref['mol_nfev']}) differs from it by "
          f"{fmt(ref['cross']['err'])} (zdot {fmt(ref['cross']['zdot'])}, p "
          f"{fmt(ref['cross']['p'])}, theta {fmt(ref['cross']['theta'])}): errors below that "
          f"are not resolved.", ""]
    L += ["## Targets", "", "```", *target_lines(R), "```", ""]
    L += ["## Error and cost", "", "![work-precision](work_precision.png)", "",
          md_table(rows, MAIN_COLS), ""]
    eq = R.get("equal_accuracy")
    if eq:
        L += ["### Equal accuracy", "",
              "The cheapest run of each method that reaches each error level (CPU s, and the "
              "knob's value that did it); `-`: not reached in this sweep.", "",
              md_table(eq["rows"], [("family", "method")] + [(lv, f"err <= {lv:g}")
                                                            for lv in eq["levels"]]), ""]
        sp = R.get("equal_accuracy_speedup")
        if sp:
            L += ["Speed-up of the core over the fastest baseline (solve_ivp or Volterra) at equal"
                  " accuracy: " + ", ".join(f"{v:.3g}x at {lv:g}" for lv, v in sp.items()) + ".",
                  ""]
    if R["notes"]:
        L += ["Notes:", "", *[f"- {n}" for n in R["notes"]], ""]
    L += ["## Observed orders", "",
          "`order` (fixed-step families): slope of log err against log h, least squares, and the "
          "pairwise values. Adaptive families: `err~tol` is the slope of log err against log tol "
          "(tolerance proportionality, 1 is ideal), `order(nfev)` the slope of -log err against "
          "log nfev, `err~cpu` the work-precision slope; mode sweep: slopes of log err and log "
          "CPU against log n_modes.", ""]
    orows = []
    for o in R["orders"]:
        orows.append(dict(family=o["family"], order=o.get("order"), err_vs_tol=o.get("err_vs_tol"),
                          onf=o.get("order_vs_nfev"),
                          evc=o.get("err_vs_cpu"), evm=o.get("err_vs_modes"),
                          cvm=o.get("cpu_vs_modes"),
                          pw=", ".join(fmt(x, 2) for x in o.get("pairwise", [])) or None))
    L += [md_table(orows, [("family", "method"), ("order", "order"), ("pw", "pairwise"),
                           ("err_vs_tol", "err~tol"),
                           ("onf", "order(nfev)"), ("evc", "err~cpu"), ("evm", "err~modes"),
                           ("cvm", "cpu~modes")]), ""]
    if R.get("tau_end"):
        L += ["## Cost against tau_end", "",
              "CPU s of one run of the scene lengthened to tau_end (core at its scene tol 1e-6; "
              f"baseline {cfg.baseline[0]} on Chebyshev N={cfg.baseline[1]} at rtol "
              f"{cfg.baseline[2]:g}; Volterra at fixed "
              f"h = 1/{cfg.tau_end_volterra_per_tau}). Slope of log cost against log tau_end: "
              + ", ".join(f"{k} {fmt(v, 3)}" for k, v in R["tau_end_slopes"].items())
              + " (1 = linear, 2 = quadratic).", "",
              md_table(R["tau_end"], [("tau_end", "tau_end"), ("core", "core s"),
                                      ("mol", "baseline s"), ("volterra_N", "Volterra N"),
                                      ("volterra", "Volterra s")]), "",
              "![scaling](scaling.png)", ""]
    ps = R.get("per_step")
    if ps:
        us = lambda k: f"{1e6 * ps[k]:.2f}"
        L += ["## Per-doStep overhead of the FMU", "",
              f"{ps['n']} steps of dt = {ps['dt']:g} from tau = 0 (the slip start of the scene), "
              f"median of {ps['rounds']} rounds on fresh instances, CPU microseconds per step. "
              "`inside core` is the CPU time spent in FrogSlider.advance/outputs during the same "
              "FMU run (pythonfmu runs the FMU's Python in the host interpreter, so the methods "
              f"can be timed there; the timing wrapper's own {1e6 * ps['wrapper_cost']:.2f} us "
              "per call is subtracted); `overhead` = FMU - inside core.", "",
              "| | FrogSlider FMU | inside core | overhead | core alone | trivial FMU |",
              "|---|---|---|---|---|---|",
              f"| doStep only | {us('fmu_dostep')} | | {us('overhead_direct')} | "
              f"{us('core_advance')} (advance) | {us('trivial_dostep')} |",
              f"| master's step (set inputs, doStep, get all outputs) | {us('fmu_step')} | | "
              f"{us('overhead_step_direct')} | {us('core_step')} (advance + outputs) | "
              f"{us('trivial_step')} (set 1, get 1) |",
              f"| doStep with dt = 0 (adapter path, no physics, hot caches) | "
              f"{us('fmu_dostep_dt0')} | | | | {us('trivial_dostep')} |",
              f"| doStep with the core's advance run between doSteps (cold caches) | | | "
              f"{us('overhead_direct')} | | {us('trivial_dostep_with_core')} |",
              "", "A doStep that follows real physics costs more than the same call in a hot "
              "loop (the FMI/fmpy/pythonfmu path is evicted from the caches by the core's work); "
              "the like-for-like floor is the trivial FMU's doStep with the core's advance run "
              "between its doSteps by the master.", "",
              f"Difference method (uninstrumented FMU doStep - core.advance alone): "
              f"{us('overhead_difference')} us per doStep, {us('overhead_step_difference')} us per "
              "master step: the difference of two large noisy numbers, for comparison only.", ""]
    ph = R.get("fmu_phases")
    if ph:
        keys = ("model_description", "extract", "instantiate", "initialise", "steps", "free",
                "total")
        L += ["## Where a whole FMU run goes", "",
              f"The phases of `fmu_run.simulate_fmu_scene` on the scene (tol {R['fmu_phase_tol']:g},"
              f" {R['fmu_phase_steps']} doSteps with the master's set/get calls), CPU s; the first "
              f"run of the process and the median of {ph['runs']}:", "",
              "| phase | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys),
              "| first | " + " | ".join(fmt(ph["first"][k]) for k in keys) + " |",
              "| median | " + " | ".join(fmt(ph["median"][k]) for k in keys) + " |", ""]
        cold = R.get("fmu_cold")
        if cold:
            L += [f"The first whole run in a fresh process (the benchmark's FMU child, numpy, "
                  f"scipy and frogslider_core already imported) took {cold['cpu']:.3g} s CPU: "
                  f"one-off costs such as loading the compiled Newton kernel; the table's and "
                  f"the targets' runs are the later ones.", ""]
        fl = R.get("fmu_floor")
        if fl:
            L += [f"With a core that cost nothing, a whole run would still take "
                  f"{fl['floor']:.3g} s: the fixed phases {fl['fixed']:.3g} s plus {fl['n']} "
                  f"master steps x {1e6 * fl['per_step']:.1f} us of FMI/fmpy/pythonfmu/adapter "
                  f"overhead" + (f", i.e. at most {fl['max_ratio']:.3g}x faster than the baseline."
                                 if "max_ratio" in fl else "."), ""]
    pr = R.get("profile")
    if pr:
        plain = [r for r in _family(R, "core, numpy reference") if r["value"] == 1e-6]
        L += profile_section(pr, plain[0]["cpu"] if plain else None)
    (out_dir / "bench.md").write_text("\n".join(L) + "\n")
    (out_dir / "bench.json").write_text(json.dumps(_jsonable(R), indent=1, allow_nan=True))


def profile_section(pr, plain=None) -> list[str]:
    un = f", {plain:.3g} s without it" if plain else ""
    L = ["## Profile of the core's numpy path (cProfile, scene at default tol)", "",
         "The profile that led to the compiled stepper (solver/csrc): on the numpy reference "
         "nearly all time is Python and small-array numpy glue around the collocation solves. "
         "The compiled stepper runs the same steps in one call (see `core` against `core, numpy "
         "path` in the table above).", "",
         f"One run: {pr['n_outputs']} output steps, {pr['n_steps']} internal steps, "
         f"{pr['n_events']} events, {pr['n_modes']} modes; {pr['total']:.3g} s under the profiler"
         f"{un} (cProfile inflates the cost of each Python call, so many-call functions weigh "
         f"more here than in a plain run). Full listing: `profile.txt`.", "",
         *[f"- {d}" for d in pr.get("derived", [])], "",
         "Own functions by cumulative time:", ""]
    L += [md_table(pr["own"][:16], [("function", "function"), ("ncalls", "calls"),
                                    ("cumtime", "cum s"), ("cum_pct", "cum %"),
                                    ("tottime", "own s"), ("tot_pct", "own %"),
                                    ("per_call_us", "us/call")]), ""]
    L += ["Top functions by own time (numpy built-ins included):", ""]
    L += [md_table(pr["top_tottime"][:12], [("function", "function"), ("ncalls", "calls"),
                                            ("tottime", "own s"), ("tot_pct", "own %")]), ""]
    return L


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    return x


# ------------------------------------------------------------------------------ plots
_STYLE = {"core": ("C0", "o", "-"), "FMU": ("C1", "*", "none"), "MOL Radau": ("C2", "s", "-"),
          "MOL BDF": ("C3", "^", "-"), "MOL LSODA": ("C4", "v", "-"), "Volterra": ("C5", "D", "-")}


def _style(fam):
    for k, v in _STYLE.items():
        if fam.startswith(k):
            c, mk, ls = v
            if "FV" in fam:
                ls = "--"
                mk = mk
            if fam.startswith("core modes"):
                c, mk, ls = "C7", "x", ":"
            if fam.startswith("core h_max"):
                c, mk, ls = "C9", "+", ":"
            if fam.startswith("core lean"):
                c, mk, ls = "C8", "o", "--"
            return c, mk, ls
    return "k", ".", "-"


def plot_work_precision(R: dict, path: Path) -> None:
    from ..analysis.plotting import plt
    fig, ax = plt.subplots(figsize=(9, 6.5))
    floor = R["reference"]["cross"]["err"]
    for fam in dict.fromkeys(r["family"] for r in R["rows"]):
        fr = [r for r in _family(R, fam) if math.isfinite(r.get("err", math.inf))]
        if not fr:
            continue
        c, mk, ls = _style(fam)
        ax.plot([r["cpu"] for r in fr], [max(r["err"], 1e-16) for r in fr], color=c, marker=mk,
                ls=ls, label=fam, ms=8 if mk == "*" else 5)
        if fam in ("core", "Volterra (product trapezoid)") or fam.startswith("MOL Radau Cheb"):
            for r in fr:
                ax.annotate(fmt(r["value"], 2), (r["cpu"], max(r["err"], 1e-16)), fontsize=6,
                            xytext=(3, 3), textcoords="offset points", color=c)
    ax.axhline(1e-6, color="0.5", lw=0.8, ls="--")
    if floor and floor > 0:
        ax.axhline(floor, color="0.3", lw=0.8, ls=":", label="reference vs reference_mol")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("CPU time [s] (median)")
    ax.set_ylabel("max relative error of zdot, p, theta(1) on tau in [1, 20]")
    ax.set_title("work-precision, eps1 = 800 stick-slip scene")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_scaling(R: dict, path: Path) -> None:
    from ..analysis.plotting import plt
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    ax = axes[0]
    for fam in dict.fromkeys(r["family"] for r in R["rows"]):
        fr = [r for r in _family(R, fam) if r.get("knob") in ("tol", "rtol")
              and math.isfinite(r.get("err", math.inf))]
        if fr:
            c, mk, ls = _style(fam)
            ax.plot([r["value"] for r in fr], [max(r["err"], 1e-16) for r in fr], color=c,
                    marker=mk, ls=ls, label=fam)
    t = np.logspace(-12, -2, 3)
    ax.plot(t, t, color="0.6", lw=0.8, ls=":", label="err = tol")
    ax.set(xscale="log", yscale="log", xlabel="tol / rtol", ylabel="error",
           title="error against tolerance")
    ax.legend(fontsize=6)
    ax.grid(alpha=0.3, which="both")
    ax = axes[1]
    te = R.get("tau_end") or []
    if te:
        x = [r["tau_end"] for r in te]
        for k, lab in (("core", "core"), ("mol", "Radau Cheb N=24 rtol 1e-8"),
                       ("volterra", "Volterra fixed h")):
            if k in te[0]:
                ax.plot(x, [r[k] for r in te], marker="o", label=lab)
        ax.set(xscale="log", yscale="log", xlabel="tau_end", ylabel="CPU s",
               title="cost against tau_end")
        ax.set_xticks(x, [f"{v:g}" for v in x])
        ax.minorticks_off()
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
    ax = axes[2]
    fr = [r for r in R["rows"] if r["family"].startswith("core modes")]
    if fr:
        ax.plot([r["value"] for r in fr], [r["cpu"] for r in fr], "o-", color="C0", label="CPU s")
        ax.set(xscale="log", yscale="log", xlabel="n_modes", ylabel="CPU s",
               title=f"{fr[0]['family']}")
        ax2 = ax.twinx()
        ax2.plot([r["value"] for r in fr], [max(r["err"], 1e-16) for r in fr], "x:", color="C3",
                 label="error")
        ax2.set_yscale("log")
        ax2.set_ylabel("error", color="C3")
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------ CLI
def print_summary(R: dict) -> None:
    cols = [c for c in MAIN_COLS if c[0] not in ("zdot", "p", "theta")]
    print(text_table(R["rows"], cols))
    ref = R["reference"]
    print(f"\nreference: core tol {ref['tol']:g} ({ref['n_modes']} modes); vs reference_mol "
          f"{fmt(ref['cross']['err'])}")
    ps = R.get("per_step")
    if ps:
        print(f"per-step (dt {ps['dt']:g}, us): FMU doStep {1e6 * ps['fmu_dostep']:.1f}, core "
              f"advance {1e6 * ps['core_advance']:.1f}, overhead {1e6 * ps['overhead_direct']:.2f} "
              f"(difference method {1e6 * ps['overhead_difference']:.1f}), trivial doStep "
              f"{1e6 * ps['trivial_dostep']:.2f} (after core work "
              f"{1e6 * ps['trivial_dostep_with_core']:.2f}), FMU doStep(dt=0) "
              f"{1e6 * ps['fmu_dostep_dt0']:.2f}")
    for o in R["orders"]:
        bits = [f"{k}={fmt(o[k], 3)}" for k in ("order", "err_vs_tol", "order_vs_nfev",
                                                 "err_vs_cpu", "err_vs_modes", "cpu_vs_modes")
                if o.get(k) is not None]
        print(f"order: {o['family']}: {', '.join(bits)}")
    if R.get("tau_end_slopes"):
        print("cost ~ tau_end^k: " + ", ".join(f"{k} {fmt(v, 3)}"
                                               for k, v in R["tau_end_slopes"].items()))
    print()
    for line in target_lines(R):
        print(line)


def cmd_bench(args) -> int:
    cfg = Config.quick() if args.quick else Config.full()
    if args.no_fmu:
        cfg.fmu = False
    R = run(Path(args.out), cfg, verbose=not args.silent)
    print_summary(R)
    out = Path(args.out)
    print(f"\nwrote {out / 'bench.md'}\nwrote {out / 'work_precision.png'}")
    return 0
