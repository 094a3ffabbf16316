"""The frog-slider stepping object: eqs. (7), (11)-(13) with the stick-slip rules of SPEC §3.

``FrogSlider.advance(dt, h_F, h_T)`` holds the inputs constant over the step (zero-order hold, as a
co-simulation master does). Internally:
- while stuck, the thermal modes have a closed-form solution (Q = 0, constant h_T); the break-away
  instant (F_static p = |m0 h_F|) is located on it;
- while slipping, exponential Radau collocation (``collocation``) with step doubling integrates
  modes + (z, u), u = zdot along the slip direction; the stop u = 0 is located by Newton on the
  step length with the same integrator.
The state (``get_state``/``set_state``) is plain JSON and restores bit-for-bit.
"""
from __future__ import annotations

import copy
import math

import numpy as np

from . import kernel
from . import stepper_kernel as layout  # the compiled stepper's array layouts (ST_*, P_*)
from ..model.friction import Coulomb, FrictionLaw, Stribeck
from .collocation import (CollocationFailure, ExpRadau, HeatBeyondResolution, SlipProblem,
                          solve_step)
from ..model.parameters import OUTPUTS, Parameters
from .options import SolverOptions
from ..model.stickslip import holds_stick, slip_direction
from ..model.thermal_modes import ThermalModes, modes_for_tolerance, phi_functions
from ..model.validation import check_finite, check_nonnegative

STATE_VERSION = 1


class SolverError(RuntimeError):
    """The run cannot go on (thermal runaway, work cap reached); the state is left as it was."""


class _StepCollapse(ArithmeticError):
    """The slip step size underflowed: refine the modes, or report it as a SolverError."""


MAX_MODES = 20000
_NO_RECORD = np.zeros(1, dtype=np.bool_)  # advance(): one interval, no outputs recorded
_NO_RECORD_HF = np.zeros(1)
_NO_ROWS = np.empty((0, len(OUTPUTS)))


class FrogSlider:
    """Stepping object for the non-dimensional frog-slider (SPEC §3)."""

    def __init__(self, params: Parameters | dict | None = None, *, law: FrictionLaw | None = None,
                 options: SolverOptions | dict | None = None, **kw):
        if params is None:
            params = Parameters(**kw)
        elif isinstance(params, dict):
            params = Parameters.from_dict({**params, **kw})
        elif kw:
            raise TypeError("give parameters either as a Parameters object or as keywords")
        if isinstance(options, dict) or options is None:
            options = SolverOptions(**(options or {}))
        self.params = params
        self.options = options
        self.law = law if law is not None else params.friction_law()
        self.F_static = float(self.law.static)
        # a flash may refine the modes up to 16x the tolerance's count (each refinement doubles)
        self._mode_cap = 16 * (options.n_modes or modes_for_tolerance(options.tol, options.outputs))
        n = options.n_modes or modes_for_tolerance(options.tol, options.outputs)
        self._set_modes(n)
        self._ltol_factor = 0.1
        self._h_max = 2.0
        self.reset()

    # ----------------------------------------------------------------- state
    def reset(self):
        m = self.modes
        self._s = {
            "t": 0.0,
            "a": np.zeros(m.n_modes),
            "z": self.params.z0,
            "u": 0.0,            # speed along the slip direction (>= 0)
            "direction": 1.0,
            "stuck": True,       # at rest at tau = 0; breaks away at once if h_F != 0 (p = 0)
            "h_F": 0.0,          # inputs of the last step: h_T(0-) = 0 (SPEC §3)
            "h_T": 0.0,
            "h_next": 1e-3,
            "trusted_inputs": None,  # the held inputs under which h_next was last estimated
            "n_steps": 0,
            "n_events": 0,
        }

    @property
    def time(self) -> float:
        return self._s["t"]

    def get_state(self) -> dict:
        """A complete, JSON-serializable copy of the solver state."""
        s = dict(self._s)
        s["a"] = [float(x) for x in self._s["a"]]
        s["version"] = STATE_VERSION
        s["n_modes"] = self.modes.n_modes
        s["params"] = self.params.to_dict()
        s["law"] = self.law.describe()
        return s

    def set_state(self, state: dict) -> None:
        try:
            if state.get("version") != STATE_VERSION:
                raise ValueError(f"state version {state.get('version')!r} != {STATE_VERSION}")
            n = state.get("n_modes")
            if not (isinstance(n, int) and 1 <= n <= MAX_MODES):
                raise ValueError(f"state has n_modes = {n!r}")
            if state.get("params") != self.params.to_dict():
                raise ValueError("state was taken with other parameters")
            a = np.array(state["a"], dtype=float)
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise ValueError("state: modal amplitudes malformed")
            new = {k: state[k] for k in self._s}
            for k in ("t", "z", "u", "direction", "h_F", "h_T", "h_next"):
                new[k] = check_finite(f"state.{k}", new[k])
            new["stuck"] = bool(new["stuck"])
            ti = new["trusted_inputs"]
            if ti is not None and (len(ti) != 2 or not all(math.isfinite(float(x)) for x in ti)):
                raise ValueError("state.trusted_inputs malformed")
            new["n_steps"], new["n_events"] = int(new["n_steps"]), int(new["n_events"])
            new["a"] = a
        except (KeyError, TypeError) as e:
            raise ValueError(f"state malformed: {e!r}") from None
        if n != self.modes.n_modes:  # a state taken after a mode refinement (see _refine_modes)
            self._set_modes(n)
        self._s = new

    def copy(self) -> "FrogSlider":
        return copy.deepcopy(self)

    # --------------------------------------------------------------- physics
    def _pressure(self, a: np.ndarray, heat_gain: float, h_T: float) -> float:
        """p = max(0, int theta) (eq. 7, unilateral) with the quasi-static tail; Q = heat_gain * p.

        The tail depends on g = Bi h_T + Q, and Q on p: solved exactly (it is linear in p).
        """
        m = self.modes
        num = float(m.w_p @ a) + m.tail_p * self.params.Bi * h_T
        if num <= 0.0:  # open contact: no pressure, so no friction heat either
            return 0.0
        den = 1.0 - m.tail_p * heat_gain
        if den <= 0.5:
            raise SolverError(self._beyond_resolution(heat_gain))
        return num / den

    def _beyond_resolution(self, heat_gain: float) -> str:
        """The quasi-static tail holds while the friction heat gain gamma F(u) u (heat per unit
        pressure) stays far below the truncated modes' rates mu_M^2 (tail gain < 1/2)."""
        return (f"thermal runaway: the friction heat gain gamma F(u) u = {heat_gain:.4g} outruns "
                f"the {self.modes.n_modes} thermal modes (tail gain {self.modes.tail_p * heat_gain:.3g}"
                f" >= 0.5: a flash heating faster than conduction resolves; raise n_modes "
                f"(the tail gain falls like n_modes^-3) if the flash is meant to be followed)")

    def _stuck_modes(self, a: np.ndarray, s: np.ndarray, h_T: float) -> np.ndarray:
        """Closed-form modal amplitudes after times s while stuck (Q = 0): rows are times."""
        lam = self.modes.lam
        z = -np.outer(s, lam)
        gain = self.params.Bi * h_T * self.modes.c
        return np.exp(z) * a + (s[:, None] * phi_functions(z, order=1)[0]) * gain

    # --------------------------------------------------------------- outputs
    def outputs(self, h_F: float | None = None, which=OUTPUTS) -> dict:
        """The outputs of SPEC §9 at the current time.

        z, zdot, p, theta, theta_center come from the state only (no direct feedthrough); friction and
        stuck depend on h_F directly (right-continuous: a plate that would break away under this h_F
        is reported as slipping). h_F defaults to the last step's input.
        """
        s, P, m = self._s, self.params, self.modes
        h_F = s["h_F"] if h_F is None else check_finite("h_F", h_F)
        compiled = self._stepper()
        if compiled is not None:  # the same arithmetic as advance_batch's recorded outputs
            row = np.empty(len(OUTPUTS))
            args = self._kernel_args()
            if compiled.outputs(self._packed_state(), s["a"], h_F, args[0], args[5], row):
                return {w: bool(row[i]) if w == "stuck" else float(row[i])
                        for i, w in enumerate(OUTPUTS) if w in which}
            # else the reference below raises the error (the tail closure failing)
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

    # -------------------------------------------------------------- stepping
    def advance(self, dt: float, h_F: float = 1.0, h_T: float = 1.0) -> None:
        """Advance by ``dt`` with h_F, h_T held constant. On error the state is left unchanged."""
        dt = check_nonnegative("dt", dt)
        h_F = check_finite("h_F", h_F)
        h_T = check_finite("h_T", h_T)
        if dt == 0.0:
            return
        compiled = self._stepper()
        if compiled is not None:
            code = self._run_compiled(compiled, np.array([dt]), np.array([h_F]), np.array([h_T]),
                                      _NO_RECORD, _NO_RECORD_HF, _NO_ROWS)[2]
            if code == 0:
                return
            self._raise_cap(code)
            # handed back (a flash, a runaway): the reference path below redoes it
        s = dict(self._s)
        s["a"] = self._s["a"].copy()
        saved = (self.modes, self._col, self._kargs)
        try:
            self._run(s, dt, h_F, h_T)
        except BaseException:
            # a refinement inside a failed advance is undone too
            self.modes, self._col, self._kargs = saved
            raise
        s["h_F"], s["h_T"] = h_F, h_T
        self._s = s

    def advance_batch(self, dt, h_F, h_T, record=None, h_F_out=None, which=OUTPUTS) -> dict:
        """``advance(dt[i], h_F[i], h_T[i])`` for i = 0, 1, ...; after each interval with
        ``record[i]`` (default: all) the outputs, with ``h_F_out[i]`` (default: h_F[i]) as the
        direct-feedthrough input. Returns {name: array of the recorded values}.

        The same steps as the loop of ``advance`` calls, without its per-call cost (with numba
        the whole loop is compiled). On an error, the state is that after the last completed
        interval; the exception says which interval failed.
        """
        dt = np.array(dt, dtype=float, ndmin=1)
        n = dt.size
        h_F = np.broadcast_to(np.asarray(h_F, dtype=float), (n,)).copy()
        h_T = np.broadcast_to(np.asarray(h_T, dtype=float), (n,)).copy()
        record = (np.ones(n, dtype=np.bool_) if record is None
                  else np.broadcast_to(np.asarray(record, dtype=np.bool_), (n,)).copy())
        h_F_out = h_F.copy() if h_F_out is None else \
            np.broadcast_to(np.asarray(h_F_out, dtype=float), (n,)).copy()
        for name, x in (("dt", dt), ("h_F", h_F), ("h_T", h_T), ("h_F_out", h_F_out)):
            bad = np.flatnonzero(~np.isfinite(x) | ((x < 0) if name == "dt" else False))
            if bad.size:
                raise ValueError(f"{name}[{bad[0]}] = {float(x[bad[0]])!r}: "
                                 + ("must be finite and >= 0" if name == "dt" else "must be finite"))
        unknown = [w for w in which if w not in OUTPUTS]
        if unknown:
            raise ValueError(f"unknown output(s) {unknown}; known: {list(OUTPUTS)}")
        rows = np.empty((int(record.sum()), len(OUTPUTS)))
        i = row = 0
        compiled = self._stepper()
        while i < n:
            if compiled is not None:
                done, wrote, code = self._run_compiled(compiled, dt[i:], h_F[i:], h_T[i:],
                                                       record[i:], h_F_out[i:], rows[row:])
                i, row = i + done, row + wrote
                if i == n:
                    break
                try:
                    self._raise_cap(code)
                except SolverError as e:
                    raise SolverError(f"interval {i} (tau = {self.time!r}): {e}") from None
            try:  # the reference path: one interval (then the compiled loop again)
                self.advance(dt[i], h_F[i], h_T[i])
            except (SolverError, ValueError) as e:
                raise type(e)(f"interval {i} (tau = {self.time!r}): {e}") from e
            if record[i]:
                out = self.outputs(h_F=h_F_out[i])
                rows[row] = [float(out[k]) for k in OUTPUTS]
                row += 1
            i += 1
        return {w: (rows[:, OUTPUTS.index(w)] != 0.0) if w == "stuck" else
                rows[:, OUTPUTS.index(w)].copy() for w in which}

    # ------------------------------------------------------ compiled path
    def _stepper(self):
        """The compiled stepper (kernel.stepper), for the laws it knows (Stribeck, Coulomb)."""
        if not self._col.use_kernel or type(self.law) not in (Stribeck, Coulomb):
            return None
        return kernel.stepper()

    def _kernel_args(self) -> tuple:
        """The constant arrays of stepper_kernel.run_intervals (built once per mode set)."""
        if self._kargs is None:
            P, o, m, col, law = self.params, self.options, self.modes, self._col, self.law
            prm = np.array([P.eps1, P.gamma, P.Bi, P.m0, law.f_c, law.f_s, law.v_s, law.f_v,
                            self.F_static, o.tol * self._ltol_factor, self._h_max, o.p_max,
                            o.max_steps, o.max_events, "z" in o.outputs, "theta" in o.outputs,
                            "theta_center" in o.outputs, m.tail_p, m.tail_face, m.tail_center],
                           dtype=float)
            md = np.ascontiguousarray(np.stack([m.lam, m.c, m.w_p, m.w_face, m.w_center]))
            K, M, C = col.K, m.n_modes, 16  # C: the step-coefficient cache's slots
            # writable copies: numba compiles read-only arrays as another signature
            self._kargs = (prm, *(np.array(x) for x in (col.c, col.A, col.L, col._fact)), md,
                           np.array(col.dense), np.array(col.samples),
                           np.full(C, np.nan), np.empty((C, K, M)), np.empty((C, K, M)),
                           np.empty((C, K, K)), np.empty((C, M, K)), np.zeros(1, dtype=np.int64))
        return self._kargs

    def _raise_cap(self, code: int) -> None:
        """A work cap hit in the compiled loop: the error at once (the reference path would
        spend the same work again to reach it); the state is that before the interval."""
        if code == layout.BAIL_EVENTS:
            raise SolverError(f"more than max_events = {self.options.max_events} stick/slip events "
                              f"in one advance from tau = {self.time!r} (Zeno-like chattering)")
        if code == layout.BAIL_STEPS:
            raise SolverError(f"more than max_steps = {self.options.max_steps} internal steps in "
                              f"one advance from tau = {self.time!r}: the problem is too stiff for "
                              f"tol = {self.options.tol!r}, or raise max_steps")

    def _packed_state(self) -> np.ndarray:
        """The scalar state in stepper_kernel's layout (ST_* order)."""
        s = self._s
        ti = s["trusted_inputs"]
        return np.array([s["t"], s["z"], s["u"], s["direction"], s["stuck"], s["h_next"],
                         ti is not None, ti[0] if ti else 0.0, ti[1] if ti else 0.0,
                         s["n_steps"], s["n_events"], s["h_F"], s["h_T"]], dtype=float)

    def _run_compiled(self, compiled, dt, h_F, h_T, record, h_F_out, rows):
        """Run intervals through the compiled loop; commits the state of every interval done.
        Returns (intervals done, rows written, bail code: 0 = all done)."""
        L = layout
        st, a = self._packed_state(), self._s["a"].copy()
        args = self._kernel_args()
        prm = args[0]  # the step-size controller's knobs may be retuned after the build
        prm[L.P_LTOL], prm[L.P_HMAX] = self.options.tol * self._ltol_factor, self._h_max
        done, wrote, code = compiled.run_intervals(st, a, dt, h_F, h_T, record, h_F_out, rows,
                                                   *args)
        if done:
            self._s = {"t": float(st[L.ST_T]), "a": a, "z": float(st[L.ST_Z]),
                       "u": float(st[L.ST_U]), "direction": float(st[L.ST_DIR]),
                       "stuck": bool(st[L.ST_STUCK]), "h_next": float(st[L.ST_HNEXT]),
                       "trusted_inputs": ([float(st[L.ST_THF]), float(st[L.ST_THT])]
                                          if st[L.ST_TRUST] else None),
                       "n_steps": int(st[L.ST_NSTEPS]), "n_events": int(st[L.ST_NEVENTS]),
                       "h_F": float(st[L.ST_HF]), "h_T": float(st[L.ST_HT])}
        return int(done), int(wrote), int(code)

    def _set_modes(self, n: int) -> None:
        use_kernel = getattr(self, "_col", None) is None or self._col.use_kernel
        self.modes = ThermalModes.build(self.params.Bi, n)
        self._col = ExpRadau(self.modes, K=4, use_kernel=use_kernel)
        self._kargs = None

    def _refine_modes(self, s: dict, h_T: float) -> bool:
        """Double the mode count in place (a friction flash the modes cannot follow).

        The first M eigenvalues do not change; the new modes start at their quasi-static values
        c_m g / mu_m^2, which is what the tail closure assumed for them. Returns False at the cap.
        """
        M = self.modes.n_modes
        n = min(MAX_MODES, 2 * M, max(M, self._mode_cap))
        if n <= M:
            return False
        P = self.params
        u = s["u"] if not s["stuck"] else 0.0
        gain = P.gamma * self.law.scalar(u) * u
        m = self.modes.tail_p * gain
        p = self._pressure(s["a"], gain, h_T) if m < 0.5 else 0.0
        g = P.Bi * h_T + gain * p
        self._set_modes(n)
        extra = self.modes.c[M:] * g / self.modes.lam[M:]
        s["a"] = np.concatenate([s["a"], extra])
        s["trusted_inputs"] = None
        s["h_next"] = min(s["h_next"], 1e-3)
        return True

    def _run(self, s: dict, dt: float, h_F: float, h_T: float) -> None:
        opts = self.options
        t_end = s["t"] + dt
        # time resolution of events: a few ulps of the clock
        xtol = 8.0 * np.finfo(float).eps * max(1.0, abs(t_end))
        steps = events = 0
        while s["t"] < t_end:
            remaining = t_end - s["t"]
            if remaining <= xtol:
                s["t"] = t_end
                break
            if s["stuck"]:
                ev = self._advance_stuck(s, remaining, h_F, h_T, xtol)
                steps += 1
            else:
                try:
                    ev, n = self._advance_slip(s, remaining, h_F, h_T, xtol)
                except (_StepCollapse, HeatBeyondResolution) as e:
                    if self._refine_modes(s, h_T):
                        continue  # retry this slip step with twice the modes
                    if isinstance(e, HeatBeyondResolution):
                        raise SolverError(self._beyond_resolution(e.heat_gain)
                                          + f" near tau = {s['t']!r}") from None
                    raise SolverError(str(e)) from None
                steps += n
            if ev:
                events += 1
                s["n_events"] += 1
            if steps > opts.max_steps:
                raise SolverError(f"more than max_steps = {opts.max_steps} internal steps in one "
                                  f"advance at tau = {s['t']!r}: the problem is too stiff for tol "
                                  f"= {opts.tol!r}, or raise max_steps")
            if events > opts.max_events:
                raise SolverError(f"more than max_events = {opts.max_events} stick/slip events in "
                                  f"one advance at tau = {s['t']!r} (Zeno-like chattering)")
        s["t"] = t_end
        s["n_steps"] += steps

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
        ds = self._locate_breakaway(a0, h_T, abs(m0_hF), lo, float(grid[k]), xtol)
        s["a"] = self._stuck_modes(a0, np.array([ds]), h_T)[0]
        s["t"] += ds
        self._start_slip(s, h_F)
        return True

    def _locate_breakaway(self, a0, h_T, drive, lo, hi, xtol) -> float:
        """First ds in (lo, hi] with F_static p(ds) < |m0 h_F| (p from the closed form, falling
        there): Newton on p(ds) = drive / F_static with p' = w_p . (c g - lam a), kept in the
        bracket, and the bracket's right end returned: the slip starts just past the crossing."""
        m, P = self.modes, self.params
        target = drive / self.F_static if self.F_static > 0 else 0.0
        tail = m.tail_p * P.Bi * h_T
        guess = 0.5 * (lo + hi)
        for _ in range(100):
            a = self._stuck_modes(a0, np.array([guess]), h_T)[0]
            p = max(0.0, float(m.w_p @ a) + tail)
            if self.F_static * p < drive:
                hi = guess
            else:
                lo = guess
            if hi - lo <= xtol:
                break
            dp = float(m.w_p @ (m.c * (P.Bi * h_T) - m.lam * a))
            nxt = guess - (p - target) / dp if dp != 0.0 else 0.5 * (lo + hi)
            if abs(nxt - guess) <= xtol:  # converged from one side: close the bracket
                nxt = guess + xtol if hi == guess or guess == lo else nxt
            guess = nxt if lo < nxt < hi else 0.5 * (lo + hi)
        return hi

    def _start_slip(self, s, h_F):
        s["trusted_inputs"] = None  # a new phase: estimate again
        s["stuck"] = False
        s["direction"] = slip_direction(self.params.m0 * h_F, s["direction"])
        s["u"] = 0.0

    def _advance_slip(self, s, remaining, h_F, h_T, xtol):
        """Slip: adaptive exponential collocation until the end of the step or the stop u = 0.

        Returns (event, number of attempted steps).
        """
        P, opts, col = self.params, self.options, self._col
        d = s["direction"]
        prob = SlipProblem(P.eps1, P.gamma, P.Bi, d * P.m0 * h_F, h_T, d, self.law)
        a0, z0, u0 = s["a"], s["z"], s["u"]
        f0 = self.law.scalar(u0)
        p0 = self._pressure(a0, P.gamma * f0 * u0, h_T)
        start = (p0, P.Bi * h_T + P.gamma * f0 * u0 * p0, P.eps1 * (prob.drive - f0 * p0))
        ltol = opts.tol * self._ltol_factor
        h = min(s["h_next"], remaining)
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
            try:
                sol = full = solve_step(col, prob, a0, z0, u0, h, start)
                break
            except CollocationFailure:
                trusted = False
        while not trusted:
            n += 1
            if n > 200:
                raise SolverError(f"step-size control failed at tau = {s['t']!r} (h = {h!r})")
            try:  # step doubling: one step of h against two of h/2 (the accepted value)
                full = solve_step(col, prob, a0, z0, u0, h, start)
                mid = solve_step(col, prob, a0, z0, u0, 0.5 * h, start)
                sol = solve_step(col, prob, mid.a_end, mid.z_end, float(mid.U[-1]), 0.5 * h,
                                 (float(mid.P[-1]), float(mid.G[-1]), float(mid.F[-1])))
                err = self._error(full, sol, ltol)
            except CollocationFailure:
                err = math.inf
            if err <= 1.0:
                break
            h *= max(0.1, 0.9 * err ** -expo) if math.isfinite(err) else 0.25
            if h < 1e-14 * max(1.0, s["t"]):
                raise _StepCollapse(f"step size underflow at tau = {s['t']!r} (zdot = {d * u0:.6g}, "
                                    f"p = {start[0]:.6g}): the slip is faster than the solver "
                                    f"can follow at tol = {opts.tol!r} even with "
                                    f"{self.modes.n_modes} modes")
        if not trusted:
            fac = 4.0 if err == 0.0 else min(4.0, max(0.2, 0.9 * err ** -expo))
            if h < remaining:
                s["h_next"] = min(h * fac, self._h_max)
            else:  # cut short by the communication point: it may not shrink the next step, and
                # what its error allows lets h_next grow (4x per estimate) past small steps
                allowed = math.inf if err == 0.0 else 0.9 * h * err ** -expo
                s["h_next"] = max(s["h_next"], min(allowed, 4.0 * s["h_next"], self._h_max))
            s["trusted_inputs"] = [h_F, h_T]
        a1, z1, u1 = sol.a_end, sol.z_end, float(sol.U[-1])
        event, h_neg = u1 < 0.0, h
        # the stop inside the step: a dip of the collocation polynomial, confirmed by a solve
        # there (a grazing minimum just above 0 must not become a spurious event)
        dense = col.dense @ np.concatenate([[u0], full.U])
        k = int(np.argmin(dense))
        try:
            if not event and dense[k] < 0.0:
                h_neg = h * col.samples[k]
                event = float(solve_step(col, prob, a0, z0, u0, h_neg, start).U[-1]) < 0.0
            if event:
                h, (a1, z1, u1) = self._locate_stop(prob, a0, z0, u0, h_neg, start, full, xtol)
        except CollocationFailure:  # a sub-step failed: retry this step shorter (no progress yet)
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

    def _locate_stop(self, prob, a0, z0, u0, hi, start, sol, xtol):
        """First h* in (0, hi] with u(h*) = 0, where a solve gave u(hi) < 0 (u(0) >= 0): Newton on
        the step length (u' is known at the end), safeguarded by bisection; returns the point
        just past the stop and the end state there."""
        col = self._col
        lo = 0.0
        dense = col.dense @ np.concatenate([[u0], sol.U])  # first guess from the dense output
        below = np.flatnonzero(dense < 0.0)
        guess = hi * col.samples[below[0]] if below.size else 0.5 * hi
        if not lo < guess < hi:
            guess = 0.5 * (lo + hi)
        for _ in range(200):
            sol = solve_step(col, prob, a0, z0, u0, guess, start)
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
                sol = solve_step(col, prob, a0, z0, u0, nxt, start)
                guess = nxt
                break
            guess = nxt
        return guess, (sol.a_end, sol.z_end, 0.0)

    def _error(self, full, half, ltol) -> float:
        """Scaled step-doubling error on u, p and the outputs wanted (z, theta(1), theta(0))."""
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
        est = np.abs(diffs) / (2.0 ** self._col.order - 1.0)
        return float(np.max(est / (ltol * (1.0 + np.abs(vals)))))
