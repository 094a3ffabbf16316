"""The numpy reference of the stepper: the same method, steps and events as the C stepper, in
Python and numpy (the tests hold the two together to round-off; the benchmark times both).

It is the stepping loop that preceded the compiled one, kept as an independent reading of the
method (statement for statement what csrc/ does), not as a runtime path of the product:
``NumpyFrogSlider`` is a ``FrogSlider`` whose intervals and outputs are computed here.
- stuck: the closed form of the modes and the break-away located on it (``_advance_stuck``);
- slip: exponential Radau IIA collocation (``solve_step``: Newton on (u_j, g_j), or (ln u_j, g_j)
  in a take-off, ``takeoff_rate``) with step doubling and the stop located by Newton on the step
  length (``_advance_slip``, ``_locate_stop``).
"""
from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..model.friction import Stribeck
from ..model.stickslip import holds_stick, slip_direction
from ..model.thermal_modes import ThermalModes, phi_functions
from ..solver.collocation import K, method_constants
from ..solver.cstepper import FsState
from ..model.parameters import OUTPUTS
from ..model.validation import check_finite
from ..solver.stepper import H_MAX, LTOL_FACTOR, FrogSlider, SolverError, quantize_step


class _StepCollapse(ArithmeticError):
    """The slip step size underflowed: refine the modes, or report it as a SolverError."""


@dataclass
class StepCoefficients:
    E_nodes: np.ndarray   # (K, M) exp(-lam c_j h)
    WpE: np.ndarray       # (K, M) w_p * E_nodes: free response of p at the nodes
    B: np.ndarray         # (K, K) p_j = WpE_j . a0 + B_j . g   (quasi-static tail on the diagonal)
    CW_end: np.ndarray    # (M, K) a(h) = E_end a0 + CW_end @ g
    E_end: np.ndarray


class ExpRadau:
    """One collocation step of length h from (a0, z0, u0) with held inputs."""

    def __init__(self, modes: ThermalModes, K: int = 4, cache_size: int = 24):
        self.modes = modes
        self.K = K
        self.c, self.A, self.L, self._fact, self.samples, self.dense = method_constants(K)
        self.order = 2 * K - 1
        self.eye = np.eye(K)
        self._cache: OrderedDict = OrderedDict()
        self._cache_size = cache_size
        self.n_solves = 0

    def flux_weights(self, x: np.ndarray, h: float):
        """z = -lam x h and W[j, i, m] = h sum_k L[i, k] k! x_j^(k+1) phi_{k+1}(z[j, m]): the
        modes' response at the fractions x of a step of length h to the flux polynomial's
        node values, a(x_j h) = exp(z_j) a0 + c W_j . G (at the nodes x = c: the step itself)."""
        K = self.K
        z = -np.outer(x * h, self.modes.lam)            # (len(x), M)
        phis = phi_functions(z, order=K)                 # phi_1..phi_K, each (len(x), M)
        P = np.stack(phis, axis=1)                       # (len(x), K_orders, M)
        scale = (self._fact[None, :] * x[:, None] ** np.arange(1, K + 1)[None, :])
        return z, h * np.einsum("ik,jk,jkm->jim", self.L, scale, P)

    def coefficients(self, h: float) -> StepCoefficients:
        co = self._cache.get(h)
        if co is not None:
            self._cache.move_to_end(h)
            return co
        m, K = self.modes, self.K
        z, W = self.flux_weights(self.c, h)
        E_nodes = np.exp(z)
        B = np.einsum("m,jim->ji", m.w_p * m.c, W) + m.tail_p * np.eye(K)
        co = StepCoefficients(E_nodes, m.w_p * E_nodes, B, (m.c[None, :] * W[-1]).T,
                              E_nodes[-1])
        self._cache[h] = co
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return co


@dataclass(frozen=True)
class SlipProblem:
    """Held inputs and constants of one slip phase: u' = eps1 (drive - f(u) p), eq. (12)."""

    eps1: float
    gamma: float
    Bi: float
    drive: float        # d * m0 * h_F, the drive along the slip direction d
    h_T: float
    direction: float
    law: object         # FrictionLaw: smooth(u), derivative(u)


class CollocationFailure(ArithmeticError):
    pass


class HeatBeyondResolution(ArithmeticError):
    """The friction heat gain gamma F(u) u is no longer small against the truncated modes'
    rates: the quasi-static tail closure (B's diagonal) stops being valid. A runaway."""

    def __init__(self, heat_gain: float):
        super().__init__(heat_gain)
        self.heat_gain = heat_gain


# Newton iterations before a solve fails (and the step is retried shorter): one that has not
# converged by then cycles or diverges (Hairer-Wanner's Radau5 stops at 7); csrc/fs_newton.c
NEWTON_MAX_ITER = 10


def newton_converged(worst: float, previous: float, iteration: int) -> bool:
    """Converged to 1e-13, or stagnating at round-off (ill-conditioned Jacobian, e.g. huge gamma)."""
    return worst <= 1e-13 or (iteration >= 3 and worst <= 1e-10 and worst > 0.25 * previous)


def newton_diverging(worst: float, previous: float, iteration: int) -> bool:
    """From the third update on, one that did not shrink while above 1e-3 (scaled): a light
    plate's step past its stop otherwise ran all its iterations. The second update may grow on
    the way to convergence (full Newton from a far guess); csrc's fs_newton_diverging."""
    return iteration >= 2 and worst >= previous and worst > 1e-3


class StepResult(NamedTuple):
    a_end: np.ndarray   # modal amplitudes at the step end
    z_end: float
    U: np.ndarray       # u at the nodes (U[-1] is the end value)
    G: np.ndarray       # boundary flux g at the nodes
    P: np.ndarray       # pressure at the nodes
    F: np.ndarray       # u' at the nodes


def approach_cap(u0: float, du0: float, v_s: float, t: float) -> float:
    """The step a decelerating slip (u' = du0 < 0 at u0 > 0) may take once a step past its stop
    failed (csrc/fs_slip.c approach_cap): past the stop u < 0, where the Stribeck law's
    e^(-u/v_s) explodes and Newton fails, and the steps after such a failure would otherwise
    grow back past it (a failure every other step). From higher up the step goes to
    u = max(8 v_s, u0 / 10) on the linear fall u0 + du0 t; below 16 v_s it may take twice the
    linear time to the stop. Above 1e6 v_s no cap: at most ~5 steps of u0 / 10 to the stop
    (a v_s ~ 0 would creep up on it); none within 100x of the step-size collapse limit at t
    either (a cap must not stall the slip, nor leave an h_next a state may not hold)."""
    if u0 > 1e6 * v_s:
        return math.inf
    if u0 > 16.0 * v_s:
        hc = (u0 - max(8.0 * v_s, 0.1 * u0)) / -du0
    else:
        hc = 2.0 * u0 / -du0
    return hc if hc > 1e-12 * max(1.0, t) else math.inf


# A flash from rest (takeoff_rate >= TAKEOFF_FLASH, in 1/tau: the paper's is ~5) starts with a
# step of TAKEOFF_EFOLDS / takeoff_rate (csrc/fs_slip.c)
TAKEOFF_EFOLDS = 4.0
TAKEOFF_FLASH = 1e3


def takeoff_rate(law, eps1: float, u0: float, p0: float, du0: float) -> float:
    """lam = -eps1 F'(u0) p0 of a speeding-up slip (u' = du0 > 0 at u0 >= 0), else 0
    (csrc/fs_slip.c takeoff_rate, whose comment has the why). Where the law falls with speed
    (the Stribeck drop), u grows like e^(lam t) until it nears v_s (lam ~ 4e7 on a light
    plate): u's collocation polynomial follows ~1.5 e-folds of that per step at tol, while
    w = ln u is a straight line, so a step with lam h >= 1 and du0 <= 2 lam u0 collocates w
    (``solve_step(ln_u=True)``). The law's error propagates, as in a solve."""
    if not (u0 >= 0.0 and du0 > 0.0):
        return 0.0
    lam = -eps1 * float(law.derivative(np.array([u0]))[0]) * p0
    return lam if lam > 0.0 else 0.0


def guess_from(col: ExpRadau, full: StepResult, u0: float, g0: float, y,
               ln_u: bool = False) -> np.ndarray:
    """Newton's first guess (U, G) at the fractions ``y`` of a solved step ``full`` (start u0,
    g0): its collocation polynomials through 0 and the nodes (csrc/fs_slip.c, guess_from); with
    ln_u, of w = ln u (U is then the guess of w)."""
    x = np.concatenate([[0.0], col.c])
    out = np.empty(2 * col.K)
    for j, yj in enumerate(y):
        su, sg = 0.0, 0.0
        for i in range(col.K + 1):
            w = 1.0
            for m in range(col.K + 1):
                if m != i:
                    w *= (yj - x[m]) / (x[i] - x[m])
            u = u0 if i == 0 else float(full.U[i - 1])
            su += w * ((math.log(u) if u > 0.0 else -math.inf) if ln_u else u)
            sg += w * (g0 if i == 0 else float(full.G[i - 1]))
        out[j], out[col.K + j] = su, sg
    return out


def solve_step(col: ExpRadau, prob: SlipProblem, a0, z0: float, u0: float, h: float,
               start=None, guess=None, ln_u: bool = False) -> StepResult:
    """Newton on (u_j, g_j), j = 1..K; ``start`` = (p0, g0, u0') at the step start, for the
    initial guess, or ``guess`` = (U, G) (``guess_from`` a solved step that covers this one).
    ln_u: a take-off step (``takeoff_rate``), collocating w = ln u (u0 > 0; guess in w).
    Raises CollocationFailure when Newton fails (the caller shortens the step)."""
    K = col.K
    co = col.coefficients(h)
    P0 = co.WpE @ a0
    hA = h * col.A
    if start is None:
        f0 = float(prob.law.smooth(u0))
        p0 = max(0.0, P0[0])
        start = (p0, prob.Bi * prob.h_T + prob.gamma * f0 * u0 * p0,
                 prob.eps1 * (prob.drive - f0 * p0))
    with np.errstate(over="ignore", invalid="ignore"):  # a wild iterate is caught inside
        if guess is None and ln_u:
            U = math.log(u0) + col.c * h * start[2] / u0
            G = np.full(K, start[1])
        elif guess is None:
            U = u0 + col.c * h * start[2]
            G = np.full(K, start[1])
        else:
            U, G = guess[:K].copy(), guess[K:].copy()
        return _newton(col, prob, co, P0, a0, z0, u0, hA, U, G, ln_u)


def _contact(P0, co, G):
    """p at the nodes and dp/dg: p = max(0, P0 + B g), with no dependence on g where open."""
    p_raw = P0 + co.B @ G
    if p_raw.min() > 0.0:
        return p_raw, co.B
    open_ = p_raw <= 0.0  # contact open at some node: p = 0 there, and it does not depend on g
    return np.where(open_, 0.0, p_raw), np.where(open_[:, None], 0.0, co.B)


def _newton(col, prob, co, P0, a0, z0, u0, hA, U, G, ln_u: bool = False) -> StepResult:
    """Newton on (U, G); with ln_u, U holds w = ln u and w' = u'/u is collocated
    (csrc/fs_newton.c)."""
    K = col.K
    law, eps1, gamma = prob.law, prob.eps1, prob.gamma
    J = np.empty((2 * K, 2 * K))
    eye = col.eye
    w0 = math.log(u0) if ln_u else u0
    ew = np.exp(U) if ln_u else None  # e^w of the current iterate, once per update
    previous = np.inf
    for it in range(NEWTON_MAX_ITER):
        p, Bm = _contact(P0, co, G)
        u = ew if ln_u else U
        if not np.isfinite(u).all():  # e^w overflowed: the law is never asked at u = inf
            raise CollocationFailure("Newton iterate left the domain")
        f = law.smooth(u)
        fp = law.derivative(u)
        F = eps1 * (prob.drive - f * p)
        if ln_u:
            F = F / u
        fU = f * u
        R = np.concatenate([U - w0 - hA @ F, G - prob.Bi * prob.h_T - gamma * fU * p])
        if not np.isfinite(R).all():
            raise CollocationFailure("Newton iterate left the domain")
        # with ln_u: d(u'/u)/dw = -(eps1 F' p + u'/u), d(u'/u)/dg = -eps1 f B / u, du/dw = u
        J[:K, :K] = eye + hA * (eps1 * fp * p + F if ln_u else eps1 * fp * p)
        J[:K, K:] = eps1 * (hA * (f / u if ln_u else f)) @ Bm
        J[K:, :K] = np.diag(-gamma * (fp * u + f) * p * (u if ln_u else 1.0))
        J[K:, K:] = eye - gamma * fU[:, None] * Bm
        try:
            dX = np.linalg.solve(J, R)
        except np.linalg.LinAlgError:
            raise CollocationFailure("singular Newton matrix") from None
        U = U - dX[:K]
        G = G - dX[K:]
        if not (np.isfinite(U).all() and np.isfinite(G).all()):
            raise CollocationFailure("Newton diverged")
        scaled = np.abs(dX) / (1.0 + np.abs(np.concatenate([U, G])))
        if ln_u:  # u's update in u's own scale, as without ln_u
            ew = np.exp(U)
            scaled[:K] = np.abs(ew - u) / (1.0 + ew)
        worst = float(np.max(scaled))
        if newton_converged(worst, previous, it):
            break
        if newton_diverging(worst, previous, it):
            raise CollocationFailure("Newton diverging (the update did not shrink)")
        previous = worst
    else:
        raise CollocationFailure("Newton did not converge")
    return _finish(col, prob, co, P0, a0, z0, hA, ew if ln_u else U, G)


def _finish(col, prob, co, P0, a0, z0, hA, U, G) -> StepResult:
    col.n_solves += 1
    P_raw = P0 + co.B @ G
    closed = P_raw > 0.0  # where the contact is open there is no heat, and no closure to fail
    if closed.any():
        gain = float(np.max((prob.gamma * prob.law.smooth(U) * U)[closed]))
        if col.modes.tail_p * gain >= 0.5:
            raise HeatBeyondResolution(gain)
    P = np.maximum(P_raw, 0.0)
    F = prob.eps1 * (prob.drive - prob.law.smooth(U) * P)
    a_end = co.E_end * a0 + co.CW_end @ G
    z_end = z0 + prob.direction * float(hA[-1] @ U)
    return StepResult(a_end, z_end, U, G, P, F)


class NumpyFrogSlider(FrogSlider):
    """``FrogSlider`` stepped by the numpy reference (the same steps as the C stepper)."""

    def _set_modes(self, n: int) -> None:
        super()._set_modes(n)
        self._col = ExpRadau(self.modes, K=K)

    # the state as the dict the reference loop works on, and back
    def _dict(self) -> dict:
        st = self._st
        return {"t": st.t, "a": self._a.copy(), "z": st.z, "u": st.u, "direction": st.direction,
                "stuck": bool(st.stuck), "h_F": st.h_F, "h_T": st.h_T, "h_next": st.h_next,
                "trusted_inputs": [st.trusted_hF, st.trusted_hT] if st.trusted else None,
                "n_steps": int(st.n_steps), "n_events": int(st.n_events)}

    def _commit(self, s: dict) -> None:
        ti = s["trusted_inputs"]
        self._hold(FsState(t=s["t"], z=s["z"], u=s["u"], direction=s["direction"],
                           stuck=int(s["stuck"]), h_next=s["h_next"], trusted=int(ti is not None),
                           trusted_hF=ti[0] if ti else 0.0, trusted_hT=ti[1] if ti else 0.0,
                           n_steps=s["n_steps"], n_events=s["n_events"], h_F=s["h_F"],
                           h_T=s["h_T"]), s["a"])

    def outputs(self, h_F: float | None = None, which=OUTPUTS) -> dict:
        s, P, m = self._dict(), self.params, self.modes
        h_F = s["h_F"] if h_F is None else check_finite("h_F", h_F)
        a, u, d = s["a"], s["u"], s["direction"]
        f = self.law.scalar(u)
        heat_gain = 0.0 if s["stuck"] else P.gamma * f * u
        p = self._pressure(a, heat_gain, s["h_T"])
        g = P.Bi * s["h_T"] + heat_gain * p
        out = {}
        if "z" in which:
            out["z"] = s["z"]
        if "zdot" in which:
            out["zdot"] = d * u
        if "p" in which:
            out["p"] = p
        if "theta" in which:
            out["theta"] = float(m.w_face @ a) + m.tail_face * g
        if "theta_center" in which:
            out["theta_center"] = float(m.w_center @ a) + m.tail_center * g
        if "friction" in which or "stuck" in which:
            m0_hF = P.m0 * h_F
            if s["stuck"] and holds_stick(m0_hF, self.F_static, p):
                stuck, friction = True, m0_hF
            elif s["stuck"]:
                stuck, friction = False, slip_direction(m0_hF, d) * self.F_static * p
            else:
                stuck, friction = False, d * f * p
            out["friction"] = friction
            out["stuck"] = stuck
        return out


    def _run(self, dts, hFs, hTs, record, rec_hF, rows, batch: bool = False, ptrs=None) -> None:
        row = 0
        for i in range(dts.size):
            s = self._dict()
            saved, start = self.modes.n_modes, (self._st, self._a)
            try:
                if dts[i] > 0.0:
                    self._run_interval(s, float(dts[i]), float(hFs[i]), float(hTs[i]))
                    s["h_F"], s["h_T"] = float(hFs[i]), float(hTs[i])
            except (SolverError, ValueError) as e:
                if self.modes.n_modes != saved:  # a refinement inside a failed interval is undone,
                    self._set_modes(saved)      # and the state it committed (as csrc does)
                    self._hold(*start)
                if batch:
                    raise type(e)(f"interval {i} (tau = {self.time!r}): {e}") from e
                raise
            keep = self._st, self._a
            self._commit(s)
            if record[i]:
                try:
                    out = self.outputs(h_F=float(rec_hF[i]))
                except SolverError:
                    self._hold(*keep)
                    raise
                rows[row] = [float(out[k]) for k in OUTPUTS]
                row += 1

    def _refine_modes_dict(self, s: dict, h_T: float) -> bool:
        self._commit(s)
        ok = self._refine_modes(h_T)
        s.update(self._dict())
        return ok

    def _stuck_modes(self, a: np.ndarray, s: np.ndarray, h_T: float) -> np.ndarray:
        """Closed-form modal amplitudes after times s while stuck (Q = 0): rows are times."""
        lam = self.modes.lam
        z = -np.outer(s, lam)
        gain = self.params.Bi * h_T * self.modes.c
        return np.exp(z) * a + (s[:, None] * phi_functions(z, order=1)[0]) * gain

    def _run_interval(self, s: dict, dt: float, h_F: float, h_T: float) -> None:
        opts = self.options
        t_end = s["t"] + dt
        # time resolution of events: a few ulps of the clock
        xtol = 8.0 * np.finfo(float).eps * max(1.0, abs(t_end))
        steps = events = 0
        self._forget_slip()
        while s["t"] < t_end:
            remaining = t_end - s["t"]
            if remaining <= xtol:
                s["t"] = t_end
                break
            slip = False
            if s["stuck"]:
                ev, n = self._advance_stuck(s, remaining, h_F, h_T, xtol), 1
            elif self._raw_pressure(s["a"], h_T) <= 0.0:
                ev, n = self._advance_open(s, remaining, h_F, h_T, xtol), 1
            else:
                slip = True
                try:  # jump: the first phase after a jump of h_T (see _error)
                    ev, n = self._advance_slip(s, remaining, h_F, h_T, xtol,
                                               steps == 0 and s["h_T"] != h_T)
                except (_StepCollapse, HeatBeyondResolution) as e:
                    self._forget_slip()  # C resumes the interval afresh
                    if self._refine_modes_dict(s, h_T):
                        continue  # retry this slip step with twice the modes
                    if isinstance(e, HeatBeyondResolution):
                        raise SolverError(self._beyond_resolution(e.heat_gain)
                                          + f" near tau = {s['t']!r}") from None
                    raise SolverError(str(e)) from None
            steps += n
            if ev or not slip:  # not in a slip, or it stopped: its memory goes
                self._forget_slip()
            if ev:
                events += 1
                s["n_events"] += 1
            if steps > opts.max_steps:
                raise SolverError(f"more than max_steps = {opts.max_steps} internal steps in one "
                                  f"advance at tau = {s['t']!r}: the problem is too stiff for tol "
                                  f"= {opts.tol!r}, or raise max_steps")
            if events > opts.max_events:
                raise SolverError(f"more than max_events = {opts.max_events} stick/slip events in "
                                  f"one advance at tau = {s['t']!r} (chattering, or a step too "
                                  f"long for one call: split it)")
        s["t"] = t_end
        s["n_steps"] += steps

    def _forget_slip(self) -> None:
        """A slip's memory (csrc/fs_run.c forget_slip): the last accepted slip step and its
        error (predictive control), whether this slip has failed a step past its stop
        (approach_cap), and whether its step is being retried after a failed sub-step (no start
        step then: takeoff_rate)."""
        self._acc = (0.0, 0.0)
        self._approach = self._retry = False

    def _advance_stuck(self, s, remaining, h_F, h_T, xtol) -> bool:
        """Stuck: exact thermal evolution; returns True if the plate broke away (an event)."""
        P = self.params
        m0_hF = P.m0 * h_F
        a0 = s["a"]
        hold = lambda aa: holds_stick(m0_hF, self.F_static, self._pressure(aa, 0.0, h_T))
        if not hold(a0):
            self._start_slip(s, h_F)
            return True
        # scan the closed form on a grid, then bisect the first crossing
        K = int(min(512, max(4, math.ceil(remaining / 0.005))))
        grid = remaining * np.arange(1, K + 1) / K
        A = self._stuck_modes(a0, grid, h_T)
        pk = np.maximum(0.0, A @ self.modes.w_p + self.modes.tail_p * P.Bi * h_T)
        broke = np.nonzero(np.abs(m0_hF) > self.F_static * pk)[0]
        if broke.size == 0:
            s["a"] = A[-1]
            s["t"] += remaining
            return False
        k = int(broke[0])
        lo = 0.0 if k == 0 else float(grid[k - 1])
        ds = self._locate_crossing(a0, h_T, lo, float(grid[k]), xtol, drive=abs(m0_hF))
        s["a"] = self._stuck_modes(a0, np.array([ds]), h_T)[0]
        s["t"] += ds
        self._start_slip(s, h_F)
        return True

    def _raw_pressure(self, a, h_T) -> float:
        """The mean temperature before the walls' unilateral cut: p = max(0, this)."""
        return float(self.modes.w_p @ a) + self.modes.tail_p * self.params.Bi * h_T

    def _advance_open(self, s, remaining, h_F, h_T, xtol) -> bool:
        """Open contact while slipping (csrc/fs_stick.c, fs_advance_open): the modes in the
        stuck phase's closed form, the plate under the drive alone, until just past the
        reclosing, a stop (an event) or the end of the interval."""
        P = self.params
        d, u0, a0 = s["direction"], s["u"], s["a"]
        acc = P.eps1 * (d * P.m0 * h_F)
        s_stop = u0 / -acc if acc < 0.0 else math.inf
        stop = s_stop <= remaining
        S = s_stop if stop else remaining
        s_end, closed = S, False
        if S > 0.0:
            K = int(min(512, max(4, math.ceil(S / 0.005))))
            grid = S * np.arange(1, K + 1) / K
            raw = self._stuck_modes(a0, grid, h_T) @ self.modes.w_p + \
                self.modes.tail_p * P.Bi * h_T
            up = np.nonzero(raw > 0.0)[0]
            if up.size:
                k = int(up[0])
                lo = 0.0 if k == 0 else float(grid[k - 1])
                s_end, closed = self._locate_crossing(a0, h_T, lo, float(grid[k]), xtol), True
        s["a"] = self._stuck_modes(a0, np.array([s_end]), h_T)[0]
        s["z"] += d * (u0 * s_end + 0.5 * acc * s_end * s_end)
        s["t"] += s_end
        s["trusted_inputs"] = None
        if closed or not stop:
            s["u"] = max(0.0, u0 + acc * s_end)
            return False
        s["u"] = 0.0
        if holds_stick(P.m0 * h_F, self.F_static, self._pressure(s["a"], 0.0, h_T)):
            s["stuck"] = True
        else:
            s["direction"] = slip_direction(P.m0 * h_F, -d)
        return True

    def _locate_crossing(self, a0, h_T, lo, hi, xtol, drive=None) -> float:
        """First s in (lo, hi] where the closed form crosses: the break-away F_static p(s) <
        |m0 h_F| = drive (p = max(0, p_raw)), or, with drive None, the reclosing p_raw(s) > 0.
        Newton on p_raw(s) = target with p_raw' = w_p . (c Bi h_T - lam a), kept in the bracket;
        the bracket's right end is returned: the next phase starts just past the crossing."""
        m, P = self.modes, self.params
        reclose = drive is None
        target = 0.0 if reclose else (drive / self.F_static if self.F_static > 0 else 0.0)
        guess = 0.5 * (lo + hi)
        for _ in range(100):
            a = self._stuck_modes(a0, np.array([guess]), h_T)[0]
            v = self._raw_pressure(a, h_T)
            if (v > 0.0) if reclose else (self.F_static * max(0.0, v) < drive):
                hi = guess
            else:
                lo = guess
            if hi - lo <= xtol:
                break
            val = v if reclose else max(0.0, v)
            dv = float(m.w_p @ (m.c * (P.Bi * h_T) - m.lam * a))
            nxt = guess - (val - target) / dv if dv != 0.0 else 0.5 * (lo + hi)
            if abs(nxt - guess) <= xtol:
                nxt = guess + xtol if hi == guess or guess == lo else nxt
            guess = nxt if lo < nxt < hi else 0.5 * (lo + hi)
        return hi

    def _start_slip(self, s, h_F):
        s["trusted_inputs"] = None  # a new phase: estimate again
        s["stuck"] = False
        s["direction"] = slip_direction(self.params.m0 * h_F, s["direction"])
        s["u"] = 0.0

    def _advance_slip(self, s, remaining, h_F, h_T, xtol, jump=False):
        """Slip: adaptive exponential collocation until the end of the step or the stop u = 0.

        Returns (event, number of attempted steps).
        """
        P, opts, col = self.params, self.options, self._col
        d = s["direction"]
        prob = SlipProblem(P.eps1, P.gamma, P.Bi, d * P.m0 * h_F, h_T, d, self.law)
        a0, z0, u0 = s["a"], s["z"], s["u"]
        f0 = self.law.scalar(u0)
        gain0 = P.gamma * f0 * u0
        if self._raw_pressure(a0, h_T) > 0.0 and 1.0 - self.modes.tail_p * gain0 <= 0.5:
            raise HeatBeyondResolution(gain0)  # the start's heat gain is beyond the modes
        p0 = self._pressure(a0, P.gamma * f0 * u0, h_T)
        start = (p0, P.Bi * h_T + P.gamma * f0 * u0 * p0, P.eps1 * (prob.drive - f0 * p0))
        ltol = opts.tol * LTOL_FACTOR
        h = min(s["h_next"], remaining)
        lam = takeoff_rate(self.law, P.eps1, u0, p0, start[2])
        if u0 == 0.0 and lam >= TAKEOFF_FLASH and not self._retry:  # a flash from rest
            h0 = quantize_step(min(TAKEOFF_EFOLDS / lam, H_MAX))
            if h0 > s["h_next"] and start[2] * h0 <= ltol:  # a break-away, not a reversal
                h = min(h0, remaining)
        if not (u0 > 0.0 and start[2] <= 2.0 * lam * u0):
            lam = 0.0  # ln u needs u0 > 0, and u' ~ lam u
        # a slowing slip, whose step past the stop may fail: once one has, its steps are capped
        decelerating = start[2] < 0.0 and u0 > 0.0 and isinstance(self.law, Stribeck)
        if self._approach and decelerating:
            hc = approach_cap(u0, start[2], self.law.v_s, s["t"])
            if hc < h:
                h = quantize_step(hc)
                self._acc = (0.0, 0.0)
        expo = 1.0 / (col.order + 1)
        # A step cut short by the communication point at <= 1/8 of the step the controller last
        # accepted under the same held inputs: its single-solve error is predicted below
        # (2^order - 1) * 8^-(order+1) ~ 1e-5 of the tolerance, so it is taken without doubling
        # (small communication steps then cost one solve). A new phase or new inputs re-estimate.
        trusted = (h == remaining and 8.0 * h <= s["h_next"]
                   and s["trusted_inputs"] == [h_F, h_T])
        n = 0
        while trusted:
            n += 1
            ln_u = lam * h >= 1.0
            try:
                sol = full = solve_step(col, prob, a0, z0, u0, h, start, ln_u=ln_u)
                break
            except CollocationFailure:
                trusted = False
        while not trusted:
            n += 1
            if n > 200:
                raise SolverError(f"step-size control failed at tau = {s['t']!r} (h = {h!r})")
            ln_u = lam * h >= 1.0  # a take-off step: the full step and its halves alike
            try:  # step doubling: one step of h against two of h/2 (the accepted value)
                # the half steps start Newton from the full step's polynomials (fewer iterations)
                full = solve_step(col, prob, a0, z0, u0, h, start, ln_u=ln_u)
                mid = solve_step(col, prob, a0, z0, u0, 0.5 * h, start,
                                 guess_from(col, full, u0, start[1], 0.5 * col.c, ln_u), ln_u)
                sol = solve_step(col, prob, mid.a_end, mid.z_end, float(mid.U[-1]), 0.5 * h,
                                 (float(mid.P[-1]), float(mid.G[-1]), float(mid.F[-1])),
                                 guess_from(col, full, u0, start[1], 0.5 + 0.5 * col.c, ln_u),
                                 ln_u)
                err = self._error(full, sol, ltol, jump)
            except CollocationFailure:
                err = math.inf
            if err <= 1.0:
                break
            if math.isfinite(err):
                h = quantize_step(h * max(0.1, 0.9 * err ** -expo))
            else:
                h *= 0.25
                if decelerating:  # past the stop (approach_cap)
                    self._approach = True
                    hc = quantize_step(approach_cap(u0, start[2], self.law.v_s, s["t"]))
                    if hc < h:
                        h = hc
                        self._acc = (0.0, 0.0)
            if h < 1e-14 * max(1.0, s["t"]):
                raise _StepCollapse(f"step size underflow at tau = {s['t']!r} (zdot = {d * u0:.6g}, "
                                    f"p = {start[0]:.6g}): the slip is faster than the solver "
                                    f"can follow at tol = {opts.tol!r} even with "
                                    f"{self.modes.n_modes} modes")
        if not trusted:
            fac = 4.0 if err == 0.0 else min(4.0, max(0.2, 0.9 * err ** -expo))
            if h < remaining:
                h_acc, err_acc = self._acc  # Gustafsson's predictive control (csrc/fs_slip.c)
                if h_acc > 0.0 and err > 0.0:
                    q = min(5.0, max(0.25, h_acc / h * (err * err / err_acc) ** expo / 0.9))
                    fac = min(fac, 1.0 / q)
                self._acc = (h, max(1e-2, err))
                s["h_next"] = quantize_step(min(h * fac, H_MAX))
            else:  # cut short by the communication point: it may not shrink the next step, and
                self._acc = (0.0, 0.0)
                # what its error allows lets h_next grow (4x per estimate) past small steps
                allowed = math.inf if err == 0.0 else 0.9 * h * err ** -expo
                s["h_next"] = max(s["h_next"],
                                  quantize_step(min(allowed, 4.0 * s["h_next"], H_MAX)))
            s["trusted_inputs"] = [h_F, h_T]
        a1, z1, u1 = sol.a_end, sol.z_end, float(sol.U[-1])
        event, h_neg = u1 < 0.0, h
        # the stop inside the step: a dip of the collocation polynomial, confirmed by a solve
        # there (a grazing minimum just above 0 must not become a spurious event)
        dense = col.dense @ np.concatenate([[u0], full.U])
        k = int(np.argmin(dense))
        try:  # (u = e^w > 0 across a take-off step: no stop in it)
            if not event and not ln_u and dense[k] < 0.0:
                h_neg = h * col.samples[k]
                event = float(solve_step(col, prob, a0, z0, u0, h_neg, start, guess_from(
                    col, full, u0, start[1], col.samples[k] * col.c)).U[-1]) < 0.0
            if event:
                h, (a1, z1, u1) = self._locate_stop(prob, a0, z0, u0, h_neg, start, full, h,
                                                    xtol)
        except CollocationFailure:  # a sub-step failed: retry this step shorter (no progress yet)
            self._acc = (0.0, 0.0)
            self._retry = True  # and not with the start step again
            s["h_next"] = 0.25 * h
            s["trusted_inputs"] = None
            if s["h_next"] < 1e-14 * max(1.0, s["t"]):
                raise SolverError(f"step size underflow locating a stop at tau = {s['t']!r}")
            return False, n
        s["a"], s["z"], s["u"] = a1, z1, u1
        s["t"] += h
        p = self._pressure(a1, P.gamma * self.law.scalar(u1) * u1, h_T)
        if not p <= opts.p_max:
            raise SolverError(f"thermal runaway: p = {p:.6g} exceeds p_max = {opts.p_max:g} at tau "
                              f"= {s['t']:.6g} (gamma = {P.gamma!r}: no bounded stationary state "
                              f"when nu = gamma F(v) v / Bi >= 1, SPEC §5)")
        if event:
            s["u"] = 0.0
            s["trusted_inputs"] = None
            if holds_stick(P.m0 * h_F, self.F_static, p):
                s["stuck"] = True
            else:
                s["direction"] = slip_direction(P.m0 * h_F, -s["direction"])
        return event, n

    def _locate_stop(self, prob, a0, z0, u0, hi, start, full, h_full, xtol):
        """First h* in (0, hi] with u(h*) = 0, where a solve gave u(hi) < 0 (u(0) >= 0): Newton on
        the step length (u' is known at the end), safeguarded by bisection; returns the point
        just past the stop and the end state there. ``full``: the solved step of length h_full
        >= hi (the first guess of h* and of every solve's Newton)."""
        col = self._col
        lo = 0.0
        sol = full
        dense = col.dense @ np.concatenate([[u0], sol.U])  # first guess from the dense output
        below = np.flatnonzero(dense < 0.0)
        guess = hi * col.samples[below[0]] if below.size else 0.5 * hi
        if not lo < guess < hi:
            guess = 0.5 * (lo + hi)
        for _ in range(200):
            sol = solve_step(col, prob, a0, z0, u0, guess, start,
                             guess_from(col, full, u0, start[1], guess / h_full * col.c))
            u = float(sol.U[-1])
            if u < 0.0:
                hi = guess
            else:
                lo = guess
            if hi - lo <= xtol or u == 0.0:
                break
            du = float(sol.F[-1])
            nxt = guess - u / du if du != 0.0 else 0.5 * (lo + hi)
            if not lo < nxt < hi:
                nxt = 0.5 * (lo + hi)
            if abs(nxt - guess) <= xtol:
                nxt = min(hi, guess + xtol) if u > 0.0 else guess  # settle just past the stop
                sol = solve_step(col, prob, a0, z0, u0, nxt, start,
                                 guess_from(col, full, u0, start[1], nxt / h_full * col.c))
                guess = nxt
                break
            guess = nxt
        return guess, (sol.a_end, sol.z_end, 0.0)

    def _error(self, full, half, ltol, jump=False) -> float:
        """Scaled step-doubling error on u, p and the outputs wanted (z, theta(1), theta(0)).
        jump: the step starts at a jump of h_T, where p and theta move like a power of
        (tau - tau_jump) below the method's order: the raw difference, not the Richardson
        estimate (csrc/fs_slip.c, step_error)."""
        m, want = self.modes, self.options.outputs
        da = half.a_end - full.a_end
        pairs = [(half.U[-1], half.U[-1] - full.U[-1]), (half.P[-1], half.P[-1] - full.P[-1])]
        if "z" in want:
            pairs.append((half.z_end, half.z_end - full.z_end))
        if "theta" in want:
            pairs.append((m.w_face @ half.a_end, m.w_face @ da))
        if "theta_center" in want:
            pairs.append((m.w_center @ half.a_end, m.w_center @ da))
        vals, diffs = np.array(pairs).T
        est = np.abs(diffs) / (1.0 if jump else 2.0 ** self._col.order - 1.0)
        return float(np.max(est / (ltol * (1.0 + np.abs(vals)))))
