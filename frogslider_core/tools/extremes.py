"""Extreme cases of the core: where does the solver bend or break?

Each ``Case`` is a run of the core: parameters, input histories (constants, piecewise-constant
tables [[tau_i, v_i], ...] or callables of (step index k, step start tau)), held over each
communication step as a co-simulation master does, a communication step, an end time and a
tolerance.
``run_case(case, tol)`` runs it and measures the work (run time, internal steps, events), the error
against a tight-tolerance run of the same case, finiteness, p_min, zdot_min (under forward drive),
and the heat identity of SPEC §3,

    p(t2) - p(t1) = int_{t1}^{t2} Q - Bi (theta(1) - h_T) dtau,   Q = gamma |friction * zdot|,

checked on a few probe windows: a copy of the slider is advanced through one communication interval
(at most one tau long) on a graded grid of sub-steps with the same held inputs, and the integral is
taken by Simpson's rule on the sampled outputs (windows where the contact is open, p = 0, are left
out: there p = max(0, int theta) and the identity does not hold for p). The end of a probe window
that spans a whole communication interval is also compared with the main run: held inputs, so the
two must agree (communication-step independence).

``frogslider extremes [--out DIR] [--quick]`` runs every case and writes DIR/extremes.md.
"""
from __future__ import annotations

import math
import resource
import signal
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..model.friction import make_law
from ..model.parameters import Parameters
from ..model.si import PlateSI
from ..solver.stepper import FrogSlider, SolverError

SIGNALS = ("z", "zdot", "p", "theta", "theta_center")
# Simpson on 512 graded sub-steps leaves ~1e-5 at the kinks of Q (stick/slip) in a window of 1
IDENTITY_LIMIT = 1e-4
SUBSTEP_LIMIT = 1e-5


# ------------------------------------------------------------------ inputs
class RandomSteps:
    """A new uniform random value in [lo, hi) at every communication step (seeded per step)."""

    def __init__(self, lo: float, hi: float, seed: int):
        self.lo, self.hi, self.seed = float(lo), float(hi), int(seed)
        self._cache: dict[int, float] = {}

    def __call__(self, k: int, t: float) -> float:
        v = self._cache.get(k)
        if v is None:
            v = float(np.random.default_rng([self.seed, k]).uniform(self.lo, self.hi))
            self._cache[k] = v
        return v

    def __repr__(self):
        return f"uniform[{self.lo:g}, {self.hi:g}) per step, seed {self.seed}"


class Square:
    """a on [0, half), b on [half, period), repeated (a square wave in tau)."""

    def __init__(self, a: float, b: float, period: float):
        self.a, self.b, self.period = float(a), float(b), float(period)

    def __call__(self, k: int, t: float) -> float:
        phase = (t / self.period) % 1.0
        if phase > 1.0 - 1e-9:  # t on a period boundary up to rounding
            phase = 0.0
        return self.a if phase < 0.5 - 1e-9 else self.b

    def __repr__(self):
        return f"square {self.a:g}/{self.b:g}, period {self.period:g}"


class Sine:
    """mean + amp sin(2 pi tau / period), sampled at the start of each step."""

    def __init__(self, mean: float, amp: float, period: float):
        self.mean, self.amp, self.period = float(mean), float(amp), float(period)

    def __call__(self, k: int, t: float) -> float:
        return self.mean + self.amp * math.sin(2.0 * math.pi * t / self.period)

    def __repr__(self):
        return f"{self.mean:g} + {self.amp:g} sin(2 pi tau/{self.period:g})"


class Alternate:
    """a at even steps, b at odd steps (jumps at every communication point)."""

    def __init__(self, a: float, b: float):
        self.a, self.b = float(a), float(b)

    def __call__(self, k: int, t: float) -> float:
        return self.a if k % 2 == 0 else self.b

    def __repr__(self):
        return f"{self.a:g}/{self.b:g} alternating every step"


def input_value(spec, k: int, t: float) -> float:
    """The value held over step k, which starts at tau = t."""
    if callable(spec):
        return float(spec(k, t))
    if isinstance(spec, (int, float)):
        return float(spec)
    table = np.asarray(spec, dtype=float)  # [[tau_i, v_i], ...], v_i from tau_i on, 0 before
    i = int(np.searchsorted(table[:, 0], t + 1e-12 * max(1.0, abs(t)), side="right")) - 1
    return float(table[i, 1]) if i >= 0 else 0.0


def describe_input(spec) -> str:
    if isinstance(spec, (int, float)):
        return f"{spec:g}"
    if callable(spec):
        return repr(spec)
    return "table " + ", ".join(f"{v:g} from {t:g}" for t, v in spec)


# ------------------------------------------------------------------ cases
@dataclass(frozen=True, eq=False)
class Case:
    """One extreme run. ``expect``: "ok" (finishes, finite, physical), "solver_error" (must stop
    with the documented SolverError, state unchanged), "ok_or_solver_error" (either)."""

    name: str
    description: str
    params: dict = field(default_factory=dict)
    h_F: object = 1.0
    h_T: object = 1.0
    dt: float = 0.05
    t_end: float = 20.0
    tol: float = 1e-6
    tight_tol: float = 1e-10
    quick_t_end: float | None = None    # shorter run for --quick and the tests
    options: dict = field(default_factory=dict)  # extra SolverOptions (max_steps, max_events, ...)
    friction: dict | None = None         # friction law spec (make_law); None: Stribeck of params
    expect: str = "ok"
    budget: float = 60.0                 # seconds of wall time before the case counts as a hang
    probes: int = 3                      # identity probe windows
    memory: bool = False                 # measure the RSS growth from 10 % of the run to its end
    fmu: bool = False                    # a master can produce it (test it through the FMU too)
    max_error: float | None = None       # the error vs the tight run must stay below this
    note: str = ""

    def shortened(self, quick: bool) -> "Case":
        if quick and self.quick_t_end is not None:
            return replace(self, t_end=self.quick_t_end)
        return self

    @property
    def n_steps(self) -> int:
        return max(1, int(round(self.t_end / self.dt)))


class After:
    """0 before tau = t_on, then ``then`` (a callable of (k, tau))."""

    def __init__(self, t_on: float, then):
        self.t_on, self.then = float(t_on), then

    def __call__(self, k: int, t: float) -> float:
        return 0.0 if t < self.t_on - 1e-9 else self.then(k, t)

    def __repr__(self):
        return f"0 until tau = {self.t_on:g}, then {self.then!r}"


CASES: list[Case] = [
    # --- Biot number over eight decades
    *[Case(f"Bi_{s}", f"Bi = {Bi:g}, paper case otherwise (eps1 = 800, m0 = 0.14, h_F = h_T = 1)",
           params={"Bi": Bi}) for s, Bi in
      [("1e-4", 1e-4), ("1e-2", 1e-2), ("1", 1.0), ("100", 100.0), ("1e4", 1e4)]],
    # --- inertia
    *[Case(f"eps1_{s}", f"eps1 = {e:g} (paper case otherwise)", params={"eps1": e})
      for s, e in [("1", 1.0), ("1e3", 1e3), ("1e6", 1e6)]],
    Case("eps1_0", "eps1 = 0 (accepted by the validator: infinitely heavy plate, never moves)",
         params={"eps1": 0.0}, t_end=5.0, probes=0, budget=30.0,
         note="u' = 0: the plate 'slips' at zdot = 0 for good (stuck = False, friction = "
         "F_static p < m0 h_F, no heat), no chatter"),
    # --- drive
    Case("m0_1e-3", "m0 = 1e-3: p passes m0/F_static = 0.011 at once, sticks for good",
         params={"m0": 1e-3}),
    Case("m0_10", "m0 = 10: F_static p < m0 h_F up to p = 108, meant never to stick",
         params={"m0": 10.0}, note="It does stick: the friction heat drives p past 108 (to "
         "~1.5e3), stick-slip at p ~ 1e2-1e3"),
    # --- strong heating: nu >= 1 at the speeds reached?
    *[Case(f"gamma_{s}", f"gamma = {g:g}: strong friction heating (runaway?)",
           params={"gamma": g}, note="bounded: the plate sticks as p grows") for s, g in
      [("100", 100.0), ("1e4", 1e4), ("1e6", 1e6)]],
    Case("runaway_hF", "h_F = 1e6 (drive 1.4e5): p would settle near m0 h_F/f_c ~ 3e6 > p_max",
         h_F=1e6, t_end=1.0, expect="solver_error", probes=0, fmu=True),
    # --- communication steps
    Case("dt_1e-4", "communication step 1e-4 (short run)", dt=1e-4, t_end=0.5, quick_t_end=0.2,
         fmu=True),
    Case("dt_10", "communication step 10", dt=10.0, t_end=100.0, quick_t_end=40.0, fmu=True,
         probes=2),
    # --- inputs that jump
    Case("random_inputs", "h_F, h_T jump at every step: uniform in [0, 2)", dt=0.01, t_end=5.0,
         h_F=RandomSteps(0.0, 2.0, 1), h_T=RandomSteps(0.0, 2.0, 2), fmu=True),
    Case("random_inputs_hT_neg", "h_F in [0, 2), h_T in [-1, 2) per step (the contact opens)",
         dt=0.01, t_end=5.0, h_F=RandomSteps(0.0, 2.0, 3), h_T=RandomSteps(-1.0, 2.0, 4),
         fmu=True),
    Case("hF_reversing", "h_F = +1/-1 square wave, period 4", h_F=Square(1.0, -1.0, 4.0),
         fmu=True),
    Case("hF_reversing_fast", "h_F = +-1.5 sine, period 0.5 (reversal in every half period)",
         h_F=Sine(0.0, 1.5, 0.5), dt=0.01, t_end=5.0, fmu=True),
    Case("hT_fast", "h_T = 1 + 0.5 sin(2 pi tau/0.01), comm step 0.001 (thermal scale is 1)",
         h_T=Sine(1.0, 0.5, 0.01), dt=1e-3, t_end=2.0, quick_t_end=1.0, fmu=True),
    # --- input jumps at tight tolerance: theta(1) moves like sqrt(tau - tau_jump) after each
    # jump, and the outputs are read 1e-3 after it (the truncated modes' transient still alive)
    Case("hT_jumps_tight", "h_T jumps 1 -> 2 -> 0.5 -> 1.5 -> 1 every tau 1, comm step 1e-3, "
         "tol 1e-9: err <= tol right after the jumps", h_T=[[0.0, 1.0], [1.0, 2.0], [2.0, 0.5],
                                                              [3.0, 1.5], [4.0, 1.0]],
         dt=1e-3, t_end=5.0, quick_t_end=2.5, tol=1e-9, tight_tol=1e-11, probes=2,
         max_error=1e-9),
    Case("random_inputs_tight", "h_F, h_T jump at every step of 0.01 (uniform in [0, 2)), tol "
         "1e-8: err <= tol", dt=0.01, t_end=3.0, quick_t_end=1.5, h_F=RandomSteps(0.0, 2.0, 5),
         h_T=RandomSteps(0.0, 2.0, 6), tol=1e-8, tight_tol=1e-11, probes=2, max_error=1e-8),
    Case("random_inputs_hT_neg_tight", "h_F in [0, 2), h_T in [-1, 2) at every step of 0.01 (the "
         "contact opens and recloses), tol 1e-8: err <= tol", dt=0.01, t_end=3.0,
         quick_t_end=1.5, h_F=RandomSteps(0.0, 2.0, 3), h_T=RandomSteps(-1.0, 2.0, 4), tol=1e-8,
         tight_tol=1e-11, probes=2, max_error=1e-8),
    # --- long runs
    Case("long_steady", "tau = 1e4 with comm step 1, eps1 = 400 (settles on v_st): no drift",
         params={"eps1": 400.0}, dt=1.0, t_end=1e4, tight_tol=1e-9, memory=True, probes=2,
         budget=120.0),
    Case("long_stickslip", "tau = 1e3 (quick: 200) with comm step 1, eps1 = 800 stick-slip",
         dt=1.0, t_end=1e3, quick_t_end=200.0, tight_tol=1e-9, memory=True, probes=2,
         budget=300.0),
    # --- found by a random search (see the report): friction flash when the contact recloses
    Case("flash_reclose", "h_T = -1 opens the contact, the plate flies free (eps1 = 1e4), then "
         "h_T = 1 recloses it at u = 238 with gamma = 132: a friction flash",
         params={"eps1": 1e4, "gamma": 132.0}, h_T=[[0.0, -1.0], [0.12, 1.0]], dt=0.04,
         t_end=1.0, fmu=True, probes=0),
    Case("flash_reclose_viscous", "as flash_reclose with eps1 = 1e5, f_v = 0.1, open until "
         "tau = 1 (u = 1.75e4 at the reclose)", params={"eps1": 1e5, "gamma": 132.0, "f_v": 0.1},
         h_T=[[0.0, -1.0], [1.0, 1.0]], dt=0.05, t_end=2.0, fmu=True, probes=0),
    Case("open_contact_viscous", "h_T = -1 held from the start: the contact must stay open (p = 0, "
         "theta <= 0, maximum principle) while the plate flies free; eps1 = 1e6, f_v = 1",
         params={"eps1": 1e6, "f_v": 1.0}, h_T=-1.0, dt=0.05, t_end=0.5, fmu=True, probes=0,
         note="a regression case: the quasi-static tail closure p = num/(1 - tail_p gamma F(u) u) "
         "once changed sign when tail_p gamma F(u) u > 1 (p = 0.28, theta = 1e5 at tau = 0.1)"),
    Case("coulomb_m0_10", "Coulomb law (f_s = 0), m0 = 10, gamma = 0.02, comm step 2",
         params={"f_s": 0.0, "m0": 10.0, "gamma": 0.02}, dt=2.0, t_end=10.0, fmu=True),
    # --- event storms
    Case("storm_threshold", "stuck near p = 1 (m0 = 0.05), h_F alternates 0.1 % above/below the "
         "static limit every step of 1e-3", params={"m0": 0.05},
         h_F=After(5.0, Alternate(1.84108 * 1.001, 1.84108 * 0.999)), dt=1e-3, t_end=6.0,
         quick_t_end=5.5, note="F_static p(5)/m0 = 1.84108"),
    Case("storm_coulomb_viscous", "f_s = 0, f_v = 0.01 (friction rises with speed: F > F_static "
         "just after break-away), cooling through the static limit", params={"f_s": 0.0,
         "f_v": 0.01, "m0": 0.05}, h_T=[[0.0, 2.0], [3.0, 1.0]], dt=0.05, t_end=8.0),
    Case("storm_coulomb_exact", "Coulomb law (f_s = 0) with m0 = f_c: the stuck plate cools "
         "towards p = 1, exactly the static limit", params={"f_s": 0.0, "m0": 0.045384}),
    Case("storm_tiny_vs", "eps1 = 1e-2, v_s = 1e-6: friction drops to f_c at once after "
         "break-away, very slow mechanics", params={"eps1": 1e-2, "v_s": 1e-6}),
]


def _si_default_case() -> Case:
    """The SI FMU's defaults (SPEC §10: the 1.57 kg steel plate, F = 9.31e4 N, T_amb = T_ref + 5 K)
    mapped to tau by ``PlateSI`` (T0 = 5 K): Bi = 5, gamma = 1.868, eps1 = 1.217e10, m0 = 1,
    h_F = 0.14, h_T = 1."""
    plate = PlateSI()
    par = plate.parameters().to_dict()
    params = {k: par[k] for k in ("Bi", "gamma", "eps1", "m0")}
    return Case("si_default_plate", "the SI FMU's default plate (SPEC §10) mapped to tau: "
                f"eps1 = {plate.eps1:.4g}, gamma = {plate.gamma:.4g}, m0 h_F = 0.14",
                params=params, h_F=plate.h_F(9.31e4), h_T=plate.h_T(plate.T_ref + 5.0),
                note="a light plate: inertia is tiny on the thermal time scale")


# --- light plates (SPEC §10: a real plate has eps1 ~ 1e10)
CASES += [
    *[Case(f"eps1_{s}", f"eps1 = {e:g}: a light plate (paper case otherwise)", params={"eps1": e})
      for s, e in [("1e8", 1e8), ("1e9", 1e9), ("1e10", 1e10), ("1e11", 1e11), ("1e12", 1e12)]],
    _si_default_case(),
]

CASES_BY_NAME = {c.name: c for c in CASES}


# ------------------------------------------------------------------ running
class CaseTimeout(Exception):
    pass


class _Deadline:
    """SIGALRM-based wall-clock guard (main thread, POSIX; a no-op elsewhere). Nests: an outer
    timer (a test's guard) is restored, less the time spent, on exit."""

    def __init__(self, seconds: float | None):
        self.seconds = seconds
        self.active = (seconds is not None and hasattr(signal, "setitimer")
                       and threading.current_thread() is threading.main_thread())

    def __enter__(self):
        if self.active:
            def handler(signum, frame):
                raise CaseTimeout(f"no result within {self.seconds:g} s")
            self._outer = signal.getitimer(signal.ITIMER_REAL)[0]
            self._t0 = time.monotonic()
            self._old = signal.signal(signal.SIGALRM, handler)
            limit = self.seconds if self._outer <= 0 else min(self.seconds, self._outer)
            signal.setitimer(signal.ITIMER_REAL, max(limit, 1e-3))
        return self

    def __exit__(self, *exc):
        if self.active:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, self._old)
            if self._outer > 0:
                left = self._outer - (time.monotonic() - self._t0)
                signal.setitimer(signal.ITIMER_REAL, max(left, 1e-3))
        return False


def current_rss_kb() -> float:
    """Resident set size now (Linux /proc), else the peak from getrusage, in kB."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * (resource.getpagesize() / 1024.0)
    except OSError:
        return float(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def make_slider(case: Case, tol: float) -> FrogSlider:
    law = make_law(case.friction) if case.friction is not None else None
    return FrogSlider(Parameters.from_dict(dict(case.params)), law=law,
                      options={"tol": tol, **case.options})


@dataclass
class Trace:
    time: np.ndarray
    values: dict
    h_F: np.ndarray          # held over step k (k = 0 .. n-1)
    h_T: np.ndarray
    n_steps: int
    n_events: int
    run_time: float
    error: str | None
    slider: FrogSlider
    snapshots: dict          # step index -> copy of the slider at its start (probe windows)
    memory_kb: float | None


def simulate_case(case: Case, tol: float, probe_at=(), budget: float | None = None) -> Trace:
    """Run ``case`` on the core at ``tol``; record the outputs at every communication point."""
    n = case.n_steps
    s = make_slider(case, tol)
    vals = {k: np.full(n + 1, np.nan) for k in (*SIGNALS, "friction", "stuck")}
    hF = np.full(n, np.nan)
    hT = np.full(n, np.nan)
    times = case.dt * np.arange(n + 1)

    def record(i):
        o = s.outputs()
        for key in vals:
            vals[key][i] = float(o[key])

    record(0)
    snaps = {}
    probe_at = set(probe_at)
    error = None
    done = 0
    mem_start = None
    mem_kb = None
    warm = max(1, n // 10)
    t0 = time.perf_counter()
    try:
        with _Deadline(budget):
            for k in range(n):
                if case.memory and k == warm:
                    mem_start = current_rss_kb()
                t = k * case.dt
                hF[k] = input_value(case.h_F, k, t)
                hT[k] = input_value(case.h_T, k, t)
                if k in probe_at:
                    snaps[k] = s.copy()
                s.advance(case.dt, hF[k], hT[k])
                record(k + 1)
                done = k + 1
    except (SolverError, CaseTimeout, ValueError, ArithmeticError) as e:
        error = f"{type(e).__name__}: {e}"
    if mem_start is not None:
        mem_kb = current_rss_kb() - mem_start
    run_time = time.perf_counter() - t0
    st = s.stats()
    keep = done + 1
    return Trace(times[:keep], {k: v[:keep] for k, v in vals.items()}, hF[:done], hT[:done],
                 st["n_steps"], st["n_events"], run_time, error, s, snaps, mem_kb)


def identity_window(slider: FrogSlider, params: Parameters, width: float, h_F: float,
                    h_T: float, n_sub: int = 512) -> dict | None:
    """Probe the heat identity (SPEC §3) on [t, t + width] with a copy of ``slider``.

    The grid is graded quadratically towards t (theta(1) moves like sqrt(tau - t) after a jump of
    h_T). Returns None where the contact is open somewhere in the window."""
    s = slider.copy()
    x = (np.arange(n_sub + 1) / n_sub) ** 2 * width
    rows = [s.outputs(h_F=h_F)]
    for a, b in zip(x[:-1], x[1:]):
        s.advance(b - a, h_F, h_T)
        rows.append(s.outputs())
    p = np.array([r["p"] for r in rows])
    if np.any(p <= 0.0):
        return None
    from scipy.integrate import simpson
    th = np.array([r["theta"] for r in rows])
    Q = params.gamma * np.abs(np.array([r["friction"] * r["zdot"] for r in rows]))
    rhs = Q - params.Bi * (th - h_T)
    integral = float(simpson(rhs, x=x))
    scale = float(simpson(np.abs(rhs), x=x))
    return {"residual": abs((p[-1] - p[0]) - integral) / (1.0 + scale),
            "end": {k: rows[-1][k] for k in SIGNALS}}


def _rel_diff(a: dict, b: dict, scale: dict) -> float:
    return max(abs(a[k] - b[k]) / scale[k] for k in SIGNALS)


def _scales(values: dict) -> dict:
    """max(1, largest magnitude) of each signal: the solver's own error norm is 1 + |x|."""
    out = {}
    for k in SIGNALS:
        m = float(np.nanmax(np.abs(values[k]))) if values[k].size else 0.0
        out[k] = max(1.0, m) if math.isfinite(m) else 1.0
    return out


def compare(a: Trace, ref: Trace) -> float | None:
    """Largest error of a against ref on the common communication points, each signal relative
    to max(1, its largest magnitude in ref)."""
    n = min(a.time.size, ref.time.size)
    if n < 2:
        return None
    sc = _scales({k: ref.values[k][:n] for k in SIGNALS})
    return float(max(np.max(np.abs(a.values[k][:n] - ref.values[k][:n])) / sc[k]
                     for k in SIGNALS))


_REF_CACHE: dict = {}


def reference(case: Case, tight_tol: float | None = None) -> Trace:
    """The tight-tolerance run of ``case`` (cached per case and tolerance)."""
    tt = tight_tol or case.tight_tol
    key = (case.name, case.t_end, case.dt, tt)
    if key not in _REF_CACHE:
        _REF_CACHE[key] = simulate_case(case, tt, budget=10 * case.budget)
    return _REF_CACHE[key]


def run_case(case: Case, tol: float | None = None, *, with_reference: bool = True,
             tight_tol: float | None = None, probes: int | None = None) -> dict:
    """Run ``case`` at ``tol`` (default the case's) and measure it; see the module docstring."""
    tol = case.tol if tol is None else tol
    n = case.n_steps
    n_probe = case.probes if probes is None else probes
    probe_at = sorted({int(round(j * (n - 1) / max(1, n_probe - 1))) for j in range(n_probe)}
                      if n_probe > 0 else [])
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tr = simulate_case(case, tol, probe_at=probe_at, budget=case.budget)
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    v = tr.values
    finite = all(bool(np.all(np.isfinite(v[k]))) for k in v)
    forward = bool(tr.h_F.size and np.all(tr.h_F >= 0.0))
    res = {
        "case": case.name, "tol": tol, "t_end": case.t_end, "dt": case.dt,
        "t_reached": float(tr.time[-1]),
        "run_time": tr.run_time, "internal_steps": tr.n_steps, "events": tr.n_events,
        "finite": finite,
        "p_min": float(np.nanmin(v["p"])), "p_max": float(np.nanmax(v["p"])),
        "forward": forward,
        "zdot_min": float(np.nanmin(v["zdot"])) if forward else None,
        "z_backstep": (float(min(0.0, np.nanmin(np.diff(v["z"])))) if forward and
                       v["z"].size > 1 else None),
        "nu_max": _nu_max(tr),
        "open_contact_violation": _open_contact_violation(tr),
        "error": tr.error, "max_rel_error": None, "ref_error": None, "ref_run_time": None,
        "identity_residual": None, "substep_mismatch": None,
        "memory_growth_kb": tr.memory_kb, "maxrss_growth_kb": float(rss1 - rss0),
        "final": {k: float(v[k][-1]) for k in v},
    }
    # heat identity and sub-stepping on probe windows
    P = tr.slider.params
    resid, mism = [], []
    for k, snap in tr.snapshots.items():
        if k >= tr.h_F.size:
            continue
        width = min(case.dt, 1.0)
        try:
            w = identity_window(snap, P, width, float(tr.h_F[k]), float(tr.h_T[k]))
        except (SolverError, ValueError, ArithmeticError):
            continue
        if w is None:
            continue
        resid.append(w["residual"])
        if width == case.dt and k + 1 < tr.time.size:
            mism.append(_rel_diff(w["end"], {s: tr.values[s][k + 1] for s in SIGNALS},
                                  _scales(tr.values)))
    res["identity_residual"] = max(resid) if resid else None
    res["substep_mismatch"] = max(mism) if mism else None
    if with_reference:
        ref = reference(case, tight_tol)
        res["ref_run_time"] = ref.run_time
        res["ref_tol"] = tight_tol or case.tight_tol
        res["ref_error"] = ref.error
        if tr.error is None and ref.error is None:
            res["max_rel_error"] = compare(tr, ref)
    res["status"] = status(case, res)
    return res


def _nu_max(tr: Trace) -> float | None:
    """max of nu = gamma F(|zdot|) |zdot| / Bi over the slipping samples (SPEC §5: nu >= 1 is
    the friction heat outgrowing the cooling)."""
    P = tr.slider.params
    v = np.abs(tr.values["zdot"])
    slip = (tr.values["stuck"] == 0.0) & np.isfinite(v)
    if not np.any(slip):
        return None
    return float(np.max(P.gamma * tr.slider.law.magnitude(v[slip]) * v[slip] / P.Bi))


def _open_contact_violation(tr: Trace) -> float | None:
    """With h_T <= 0 throughout (and theta(x, 0) = 0) the slab can never warm: theta <= 0, so
    p = max(0, int theta) = 0 and no friction heat, for good (maximum principle). Returns the
    largest p or theta(1) seen (> 0: wrong physics), None where h_T > 0 somewhere."""
    if not (tr.h_T.size and np.all(tr.h_T <= 0.0)):
        return None
    return float(max(np.nanmax(tr.values["p"]), np.nanmax(tr.values["theta"]), 0.0))


def status(case: Case, r: dict) -> str:
    """"ok", "expected: ..." or "FAIL: ..." from the expectations of ``case``."""
    fails = []
    err = r["error"] or ""
    if "CaseTimeout" in err:
        fails.append(f"hang (> {case.budget:g} s)")
    elif err and not err.startswith("SolverError"):
        fails.append(f"crash {err[:80]}")
    elif err and case.expect == "ok":
        fails.append(err[:100])
    elif not err and case.expect == "solver_error":
        fails.append("no SolverError")
    if not r["finite"]:
        fails.append("non-finite output")
    if r["p_min"] < 0.0:
        fails.append(f"p < 0 ({r['p_min']:.3g})")
    if r["forward"] and r["zdot_min"] is not None and r["zdot_min"] < 0.0:
        fails.append(f"zdot < 0 under forward drive ({r['zdot_min']:.3g})")
    if r["forward"] and r["z_backstep"] is not None and r["z_backstep"] < -1e-12:
        fails.append(f"z decreases under forward drive ({r['z_backstep']:.3g})")
    if r["open_contact_violation"] is not None and r["open_contact_violation"] > 1e-6:
        fails.append(f"h_T <= 0 in every step run, yet p or theta(1) = "
                     f"{r['open_contact_violation']:.3g} > 0 (the contact must stay open)")
    if r["identity_residual"] is not None and r["identity_residual"] > IDENTITY_LIMIT:
        fails.append(f"identity residual {r['identity_residual']:.2g}")
    if r["substep_mismatch"] is not None and r["substep_mismatch"] > SUBSTEP_LIMIT:
        fails.append(f"sub-stepping changes the state by {r['substep_mismatch']:.2g}")
    if r["run_time"] > case.budget:
        fails.append(f"slow ({r['run_time']:.1f} s > {case.budget:g} s)")
    if case.max_error is not None and r.get("max_rel_error") is not None \
            and r["max_rel_error"] > case.max_error:
        fails.append(f"error {r['max_rel_error']:.2g} vs the tight run > {case.max_error:g}")
    if fails:
        return "FAIL: " + "; ".join(fails)
    if err:
        return "expected " + err.split(":")[0] + ": " + err.split(": ", 1)[-1][:60]
    return "ok"


# ------------------------------------------------------------------ report
def _g(x, fmt=".3g") -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return format(x, fmt)
    return str(x)


def report(results: list[dict], cases: list[Case], quick: bool) -> str:
    lines = [f"# FrogSlider extreme cases{' (quick)' if quick else ''}", "",
             "Core runs (tol per case, default 1e-6); error vs tight run: max over z, zdot, p, "
             "theta, theta_center and all communication points, each relative to max(1, its "
             "largest magnitude) (the solver's error norm is 1 + |x|). Status: ok, expected "
             "(the documented SolverError of the case) or FAIL with the reason.", "",
             "| case | run time [s] | internal steps | events | error vs tight run | status |",
             "|---|---:|---:|---:|---:|---|"]
    for r in results:
        lines.append(f"| {r['case']} | {r['run_time']:.2f} | {r['internal_steps']} | "
                     f"{r['events']} | {_g(r['max_rel_error'], '.2e')} "
                     f"(tol {_g(r.get('ref_tol'), 'g')}) | {r['status']} |")
    lines += ["", "## Details", "",
              "| case | tau reached | dt | p min | p max | zdot min (forward) | nu max | identity "
              "residual | sub-step mismatch | RSS growth [kB] | tight run [s] |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        lines.append(f"| {r['case']} | {r['t_reached']:g} | {r['dt']:g} | {_g(r['p_min'])} | "
                     f"{_g(r['p_max'])} | {_g(r['zdot_min'])} | {_g(r['nu_max'])} | "
                     f"{_g(r['identity_residual'], '.1e')} | "
                     f"{_g(r['substep_mismatch'], '.1e')} | {_g(r['memory_growth_kb'], '.1f')} | "
                     f"{_g(r['ref_run_time'], '.2f')} |")
    lines += ["", "## Cases", ""]
    for c in cases:
        par = ", ".join(f"{k} = {v:g}" for k, v in c.params.items()) or "defaults"
        lines.append(f"- **{c.name}**: {c.description}. Parameters: {par}; h_F: "
                     f"{describe_input(c.h_F)}; h_T: {describe_input(c.h_T)}; dt = {c.dt:g}, "
                     f"t_end = {c.t_end:g}, tol = {c.tol:g}; expect {c.expect}."
                     + (f" {c.note}." if c.note else ""))
    errs = [r for r in results if r["error"]]
    if errs:
        lines += ["", "## Errors raised", ""]
        lines += [f"- {r['case']}: `{r['error']}`" for r in errs]
    return "\n".join(lines) + "\n"


def run_all(cases=None, quick: bool = False, progress=None) -> list[dict]:
    out = []
    for c in cases or CASES:
        c = c.shortened(quick)
        r = run_case(c)
        out.append(r)
        if progress:
            progress(r)
    return out


def constant_inputs(case: Case) -> bool:
    return all(isinstance(h, (int, float)) for h in (case.h_F, case.h_T))


def comm_step_difference(case: Case, t_end: float = 20.0, coarse: float = 10.0,
                         fine: float = 0.05, tol: float | None = None) -> dict:
    """State at t_end after communication steps of ``coarse`` against steps of ``fine`` (constant
    inputs held: the two must agree to the tolerance). Relative to max(1, |x|) on the fine run."""
    if not constant_inputs(case):
        raise ValueError(f"{case.name}: the inputs are not constant")
    runs = {}
    for dt in (coarse, fine):
        runs[dt] = simulate_case(replace(case, dt=dt, t_end=t_end), case.tol if tol is None
                                 else tol, budget=case.budget)
    a, b = runs[coarse], runs[fine]
    out = {"coarse_error": a.error, "fine_error": b.error, "difference": None,
           "coarse_steps": a.n_steps, "fine_steps": b.n_steps}
    if a.error is None and b.error is None:
        sc = _scales(b.values)
        out["difference"] = float(max(abs(a.values[k][-1] - b.values[k][-1]) / sc[k]
                                      for k in SIGNALS))
    return out


def cmd_extremes(args) -> int:
    import sys
    cases = CASES
    if args.case:
        unknown = [n for n in args.case if n not in CASES_BY_NAME]
        if unknown:
            raise ValueError(f"unknown case(s) {unknown}; known: {sorted(CASES_BY_NAME)}")
        cases = [CASES_BY_NAME[n] for n in args.case]

    def progress(r):
        print(f"  {r['case']}: {r['run_time']:.2f} s, {r['status']}", file=sys.stderr, flush=True)

    results = run_all(cases, quick=args.quick, progress=progress)
    text = report(results, [c.shortened(args.quick) for c in cases], args.quick)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "extremes.md"
    path.write_text(text)
    print(text)
    print(f"wrote {path}")
    return 0
