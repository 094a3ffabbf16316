"""Shared pieces of the benchmark: its configuration, timing, error measures and tables.
"""
from __future__ import annotations

import ctypes
import math
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np



SIGNALS = ("zdot", "p", "theta", "theta_center")


ROOT = Path(__file__).resolve().parents[3]  # the source tree (build_fmu.py)


# ------------------------------------------------------------------------------ configuration
@dataclass
class Config:
    name: str = "full"
    scene: str = "paper_eps800"
    t_end: float = 20.0
    err_from: float = 1.0                 # error window [err_from, t_end]
    ref_tol: float = 1e-11
    ref_modes: int | None = None          # None: the core's default for ref_tol (and its tail)
    ref_mol: dict = field(default_factory=lambda: dict(method="Radau", scheme="chebyshev", N=32,
                                                       rtol=1e-12, atol=1e-14))
    core_tols: tuple = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
    coarse_dt: float = 1.0                # the core with outputs this far apart (slope diagnosis)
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
    step_rounds: int = 9
    cold_repeats: int = 5                 # alternating fresh processes per FMU (cold start)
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
                   cold_repeats=2, repeats=1, cap=20.0)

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


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    return x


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


def _kernel_state() -> str:
    """Which stepper the core runs: the C library it loaded."""
    from ...solver import cstepper
    return f"C stepper {cstepper.load()._name}"


# ------------------------------------------------------------------------------ analysis
def mol_family(method: str, scheme: str, grid_kw: dict) -> str:
    if scheme.startswith("cheb"):
        return f"MOL {method} Chebyshev N={grid_kw['N']}"
    return f"MOL {method} FV {grid_kw['n_cells']} cells"


def _family(R, name):
    return [r for r in R["rows"] if r["family"] == name and math.isfinite(r.get("cpu", math.nan))]


def _neg(x):
    return None if x is None else -x
