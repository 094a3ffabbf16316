"""The frog-slider stepping object: eqs. (7), (11)-(13) with the stick-slip rules of SPEC §3.

``FrogSlider.advance(dt, h_F, h_T)`` holds the inputs constant over the step (zero-order hold, as a
co-simulation master does). The stepping itself is the compiled stepper (``csrc/``, through
``cstepper``):
- while stuck, the thermal modes have a closed-form solution (Q = 0, constant h_T); the break-away
  instant (F_static p = |m0 h_F|) is located on it (csrc/fs_stick.c);
- while slipping, exponential Radau collocation (``collocation``; csrc/fs_newton.c) with step
  doubling (csrc/fs_slip.c) integrates modes + (z, u), u = zdot along the slip direction; the stop
  u = 0 is located by Newton on the step length with the same integrator.
This object owns the state (``state``: one layout, JSON in/out), the thermal modes, and what the C
stepper hands back: a friction flash that outruns the modes (the modes are doubled here and the
interval resumed) and the errors, which become a ``SolverError`` with the state unchanged.
"""
from __future__ import annotations

import ctypes
import math

import numpy as np

from . import cstepper, state
from .collocation import K, method_constants
from .cstepper import FsReport, FsState, dptr
from .options import SolverOptions
from ..model.friction import FrictionLaw, Stribeck, Tabulated
from ..model.parameters import OUTPUTS, Parameters
from ..model.thermal_modes import ThermalModes, modes_for_tolerance, tail_tol
from ..model.validation import check_finite, check_nonnegative

MAX_MODES = state.MAX_MODES
H_MAX = 2.0          # largest slip step (tau)
LTOL_FACTOR = 0.1    # the step-doubling estimate is held to tol * LTOL_FACTOR
_ROW = len(OUTPUTS) * 8  # bytes per recorded row
_PU8 = ctypes.POINTER(ctypes.c_ubyte)
_ST_BYTES = ctypes.sizeof(FsState)
_ST_DOUBLES = _ST_BYTES // 8  # the scalar state in front of the amplitudes, in one buffer
assert _ST_BYTES % 8 == 0


class SolverError(RuntimeError):
    """The run cannot go on (thermal runaway, work cap reached); the state is left as it was."""


def _at(arr: np.ndarray, i: int, ptype=cstepper._PD):
    """Pointer to arr[i] (flat, C-contiguous)."""
    return ctypes.cast(arr.ctypes.data + i * arr.itemsize, ptype)


_GRID = (0.5, 0.5946035575013605, 0.7071067811865476, 0.8408964152537145)  # 2^(j/4) / 2


def quantize_step(h: float) -> float:
    """A step length rounded down to the step-size grid 2^(j/4) 2^e (csrc/fs_slip.c, quantize):
    the slips of a run then take steps of repeating lengths, whose coefficients are cached."""
    if not (h > 0.0 and math.isfinite(h)):
        return h
    m, e = math.frexp(h)
    j = 3
    while j > 0 and m < _GRID[j]:
        j -= 1
    return math.ldexp(_GRID[j], e)


def cache_slots(n_modes: int) -> int:
    """Slots of the step-coefficient cache (least recently used replaced): 64 at the default
    mode count, fewer for many modes (a slot holds ~16 n_modes doubles)."""
    return max(8, min(64, 12288 // n_modes))


def c_law(law: FrictionLaw, errors: list):
    """The law for the C stepper: (FsLaw, objects to keep alive). Stribeck and Coulomb run in C,
    a table too; any other law is called back (its exceptions are kept in ``errors``)."""
    if isinstance(law, Stribeck):  # Coulomb too
        return cstepper.stribeck_law(law.f_c, law.f_s, law.v_s, law.f_v), None
    if isinstance(law, Tabulated):
        u, f = np.ascontiguousarray(law.u, float), np.ascontiguousarray(law.f, float)
        return cstepper.table_law(u, f)

    def smooth(u):
        try:
            return law.scalar(u)
        except Exception as e:  # noqa: BLE001 - re-raised after the C call returns
            errors.append(e)
            raise
    return cstepper.callback_law(smooth)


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
        self._lib = cstepper.load()
        self._law_errors: list = []
        self._claw, self._claw_keep = c_law(self.law, self._law_errors)
        self._buffers()
        n = options.n_modes or modes_for_tolerance(options.tol, options.outputs, options.tail)
        self._tail_tol = tail_tol(options.tol, options.outputs) if options.tail else None
        # a flash may refine the modes up to 16x the tolerance's count (each refinement doubles),
        # and to 1536 at least (a flash at loose tol, where the count is a handful)
        self._mode_cap = max(16 * n, 1536)
        self._set_modes(n)
        self.reset()

    def _buffers(self) -> None:
        """Per-instance buffers of the C calls and their pointers (a doStep's hot path)."""
        self._row = np.empty(len(OUTPUTS))
        self._no_rows = self._row[:0].reshape(0, len(OUTPUTS))
        self._rep = FsReport()
        self._one = [np.zeros(1) for _ in range(4)] + [np.zeros(1, np.uint8)]
        self._p_one = [dptr(x) for x in self._one[:4]] + [_at(self._one[4], 0, _PU8)]
        self._p_row, self._p_rep = dptr(self._row), ctypes.byref(self._rep)
        self._st0, self._a0 = FsState(), np.empty(0)  # the start of an interval that bails
        self._p_st0, self._p_a0 = ctypes.byref(self._st0), dptr(self._a0)
        self._pkey = None
        self._save = np.empty(0)  # fill_fast's undo buffer

    def _ptrs(self):
        """byref/pointers of the model, the state and the amplitudes, rebuilt when one of them is
        replaced (the key holds the objects themselves: alive while their pointers are used)."""
        k = self._pkey
        if k is None or k[0] is not self._model or k[1] is not self._st or k[2] is not self._a:
            self._p = (ctypes.byref(self._model.c), ctypes.byref(self._st), dptr(self._a))
            self._pkey = (self._model, self._st, self._a)
        return self._p

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        if self.modes.n_modes != self._base_modes:
            self._set_modes(self._base_modes)
        self._hold(state.initial(self.params.z0), np.zeros(self.modes.n_states))

    def _hold(self, st: FsState, a: np.ndarray) -> None:
        """Make copies of (st, a) the state, in one buffer: the scalar state (the C struct)
        in front of the amplitudes, so that a checkpoint is one copy. Every change of the
        state's objects goes through here (the C stepper writes into them in place)."""
        buf = np.empty(_ST_DOUBLES + a.size)
        ctypes.memmove(buf.ctypes.data, ctypes.addressof(st), _ST_BYTES)
        buf[_ST_DOUBLES:] = a
        self._adopt(buf)

    def _adopt(self, buf: np.ndarray) -> None:
        """``buf`` (laid out by ``_hold``) becomes the state: _st and _a are views of it."""
        self._buf, self._st, self._a = buf, FsState.from_buffer(buf), buf[_ST_DOUBLES:]

    @property
    def time(self) -> float:
        return self._st.t

    def stats(self) -> dict:
        """Work counters since the start: internal steps, stick/slip events, modes, tail states
        (cheap: no copy of the state)."""
        return {"n_steps": int(self._st.n_steps), "n_events": int(self._st.n_events),
                "n_modes": self.modes.n_modes, "n_tail": self.modes.n_tail}

    def get_state(self) -> dict:
        """A complete, JSON-serializable copy of the solver state (``state.to_json``)."""
        return state.to_json(self._st, self._a, self.params.to_dict(), self.law.describe(),
                             self.modes.n_modes, self.modes.tail_tol)

    def set_state(self, d: dict) -> None:
        """Restore a state of ``get_state`` (also one taken from another instance with the same
        parameters, law and tolerance); ValueError naming the field, and nothing changed, if it
        is bad."""
        st, a, n = state.from_json(d, self.params.to_dict(), self.law.describe(), H_MAX)
        # a state taken after a mode refinement has more modes, and their own tail states
        m = self.modes if n == self.modes.n_modes else \
            ThermalModes.build(self.params.Bi, n, self._tail_tol)
        if d["tail_tol"] != m.tail_tol or a.size != m.n_states:
            raise ValueError(f"state.tail_tol = {d['tail_tol']!r} with {a.size - n} tail states: "
                             f"this solver's tail is fitted to {m.tail_tol!r} with {m.n_tail} "
                             f"(a state taken at another tolerance or output set)")
        if m is not self.modes:
            self._set_modes(n)
        self._hold(st, a)

    def checkpoint(self):
        """The state now, cheaply (no JSON, unlike ``get_state``; the raw bytes of the one
        buffer that holds the C state and the amplitudes, ``_hold``: an FMU takes one every
        doStep): a token for ``rollback``."""
        return self._buf.tobytes(), self.modes

    def rollback(self, token) -> None:
        """Back to a ``checkpoint`` of this solver, its modes too (e.g. a step whose outputs the
        caller cannot represent)."""
        data, modes = token
        if modes is not self.modes:
            self._set_modes(modes.n_modes)
        self._adopt(np.frombuffer(data).copy())

    def copy(self) -> "FrogSlider":
        """An independent solver in the same state (the modes, read-only, are shared)."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new._law_errors = []
        new._claw, new._claw_keep = c_law(self.law, new._law_errors)
        new._buffers()
        new._set_modes(self.modes.n_modes)
        new._hold(self._st, self._a)
        return new

    def _set_modes(self, n: int) -> None:
        """Modes for (Bi, n) and the C stepper's model and cache built on them."""
        if not hasattr(self, "_base_modes"):
            self._base_modes = n
        self.modes = m = ThermalModes.build(self.params.Bi, n, self._tail_tol)
        P, o = self.params, self.options
        cR, A, L, fact, samples, dense = method_constants(K)
        scalars = dict(eps1=P.eps1, gamma=P.gamma, Bi=P.Bi, m0=P.m0, F_static=self.F_static,
                       ltol=o.tol * LTOL_FACTOR, h_max=H_MAX, p_max=o.p_max,
                       max_steps=int(o.max_steps), max_events=int(o.max_events),
                       want_z="z" in o.outputs, want_theta="theta" in o.outputs,
                       want_center="theta_center" in o.outputs, tail_p=m.tail_p,
                       tail_face=m.tail_face, tail_center=m.tail_center)
        arrays = dict(lam=m.lam, c=m.c, w_p=m.w_p, w_face=m.w_face, w_center=m.w_center, cR=cR,
                      A=A, L=L, fact=fact, dense=dense, samples=samples)
        self._model = cstepper.Model(scalars, arrays, self._claw, self._claw_keep)
        self._cache = cstepper.Cache(K, m.n_states, cache_slots(m.n_states), self._lib)

    def fill_fast(self, fast: cstepper.FsFast) -> bool:
        """Point the C handle ``fast`` (cstepper.FsFast) at this solver's model, cache and
        state: ``fs_fast_step(fast, h)`` then is ``advance(h / fast.dt_unit, fast.h_F,
        fast.h_T)`` with no Python around it (an FMU's doStep in its native layer), the same
        call of the C stepper. The caller sets the inputs and ``ready``, keeps this solver alive
        while the handle is used and fills it again after every call of this solver that may
        replace what it points to (advance, rollback, set_state, reset; cheap when nothing
        was). False for a friction law in Python: its C callback needs the interpreter."""
        k = fast.__dict__.get("_filled")  # what the handle points at (another core, maybe)
        if (k is None or k[0] is not self or k[1] is not self._buf or k[2] is not self._model
                or k[3] is not self._cache):
            if self._claw.kind == cstepper.LAW_CALLBACK:
                return False
            n = _ST_DOUBLES + self.modes.n_states
            if self._save.size != n:
                self._save = np.empty(n)
            at = self._buf.ctypes.data
            fast.M = self.modes.n_states
            fast.model = ctypes.addressof(self._model.c)
            fast.cache = self._cache.ptr
            fast.st, fast.a, fast.save = at, at + _ST_BYTES, self._save.ctypes.data
            fast._filled = (self, self._buf, self._model, self._cache)  # alive while pointed at
        return True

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

    def _refine_modes(self, h_T: float) -> bool:
        """Double the mode count in place (a friction flash the modes cannot follow).

        The first M eigenvalues do not change; the new modes start at their quasi-static values
        c_m g / mu_m^2, which is what the tail closure assumed for them, and so do the tail states
        of the new count (b_k = g / beta_k). Returns False at the cap.
        """
        M = self.modes.n_modes
        n = min(MAX_MODES, 2 * M, max(M, self._mode_cap))
        if n <= M:
            return False
        P, st = self.params, self._st
        u = st.u if not st.stuck else 0.0
        gain = P.gamma * self.law.scalar(u) * u
        p = self._pressure(self._a, gain, h_T) if self.modes.tail_p * gain < 0.5 else 0.0
        g = P.Bi * h_T + gain * p
        self._set_modes(n)
        st.trusted = 0
        st.h_next = min(st.h_next, 1e-3)
        self._hold(st, np.concatenate([self._a[:M], self.modes.c[M:] * g / self.modes.lam[M:]]))
        return True

    # --------------------------------------------------------------- outputs
    def outputs(self, h_F: float | None = None, which=OUTPUTS) -> dict:
        """The outputs of SPEC §9 at the current time.

        z, zdot, p, theta, theta_center come from the state only (no direct feedthrough); friction and
        stuck depend on h_F directly (right-continuous: a plate that would break away under this h_F
        is reported as slipping). h_F defaults to the last step's input.
        """
        h_F = self._st.h_F if h_F is None else check_finite("h_F", h_F)
        model, st, a = self._ptrs()
        if self._lib.outputs_raw(model, st, a, ctypes.c_double(h_F), self._p_row, self._p_rep):
            raise SolverError(self._message(self._rep))
        row = self._row.tolist()
        if which is OUTPUTS or (type(which) is tuple and which == OUTPUTS):  # all (1 us less)
            out = dict(zip(OUTPUTS, row))
            out["stuck"] = bool(out["stuck"])
            return out
        return {w: bool(row[i]) if w == "stuck" else row[i]
                for i, w in enumerate(OUTPUTS) if w in which}

    # -------------------------------------------------------------- stepping
    def advance(self, dt: float, h_F: float = 1.0, h_T: float = 1.0) -> None:
        """Advance by ``dt`` with h_F, h_T held constant. On error the state is left unchanged."""
        dt = check_nonnegative("dt", dt)
        h_F = check_finite("h_F", h_F)
        h_T = check_finite("h_T", h_T)
        if dt == 0.0:
            return
        one = self._one
        one[0][0], one[1][0], one[2][0] = dt, h_F, h_T
        self._run(*one[:3], one[4], one[3], self._no_rows, ptrs=self._p_one)

    def advance_batch(self, dt, h_F, h_T, record=None, h_F_out=None, which=OUTPUTS) -> dict:
        """``advance(dt[i], h_F[i], h_T[i])`` for i = 0, 1, ...; after each interval with
        ``record[i]`` (default: all) the outputs, with ``h_F_out[i]`` (default: h_F[i]) as the
        direct-feedthrough input. Returns {name: array of the recorded values}.

        The same steps as the loop of ``advance`` calls, in one call of the C stepper. On an
        error, the state is that after the last completed interval; the exception says which
        interval failed. With ``options.dense_output``, consecutive intervals with equal inputs
        run as one (their outputs from the steps that pass them: csrc fs_run_dense); an error
        then leaves the state at the start of the failed run of equal inputs.
        """
        dt = np.array(dt, dtype=float, ndmin=1)
        n = dt.size
        h_F = np.ascontiguousarray(np.broadcast_to(np.asarray(h_F, dtype=float), (n,)))
        h_T = np.ascontiguousarray(np.broadcast_to(np.asarray(h_T, dtype=float), (n,)))
        record = (np.ones(n, dtype=np.uint8) if record is None else np.ascontiguousarray(
            np.broadcast_to(np.asarray(record, dtype=bool), (n,)), dtype=np.uint8))
        h_F_out = h_F.copy() if h_F_out is None else \
            np.ascontiguousarray(np.broadcast_to(np.asarray(h_F_out, dtype=float), (n,)))
        for name, x in (("dt", dt), ("h_F", h_F), ("h_T", h_T), ("h_F_out", h_F_out)):
            bad = np.flatnonzero(~np.isfinite(x) | ((x < 0) if name == "dt" else False))
            if bad.size:
                raise ValueError(f"{name}[{bad[0]}] = {float(x[bad[0]])!r}: "
                                 + ("must be finite and >= 0" if name == "dt" else "must be finite"))
        unknown = [w for w in which if w not in OUTPUTS]
        if unknown:
            raise ValueError(f"unknown output(s) {unknown}; known: {list(OUTPUTS)}")
        rows = np.empty((int(record.sum()), len(OUTPUTS)))
        self._run(dt, h_F, h_T, record, h_F_out, rows, batch=True)
        return {w: (rows[:, OUTPUTS.index(w)] != 0.0) if w == "stuck" else
                rows[:, OUTPUTS.index(w)].copy() for w in which}

    def _run(self, dts, hFs, hTs, record, rec_hF, rows, batch: bool = False, ptrs=None) -> None:
        """The intervals through the C stepper; a flash that outruns the modes refines them and
        resumes the interval where it stopped. Errors raise with the state of the start of the
        failed interval (its mode count too)."""
        n = dts.size
        i = row = 0
        resume = None
        start = None  # (state, amplitudes, modes) at the start of an interval being resumed
        rep = self._rep
        while True:
            if self._a0.size != self.modes.n_states:  # its pointer made once (dptr: ~3 us)
                self._a0 = np.empty(self.modes.n_states)
                self._p_a0 = dptr(self._a0)
            st0, a0 = self._st0, self._a0
            if ptrs is None or i:
                ptrs = (_at(dts, i), _at(hFs, i), _at(hTs, i), _at(rec_hF, i),
                        _at(record, i, _PU8))
            p_dt, p_hF, p_hT, p_rhF, p_rec = ptrs
            model, st, a = self._ptrs()
            # unconverted (cstepper.unconverted): every argument a ctypes object of its type
            run = self._lib.run_dense_raw if batch and self.options.dense_output else \
                self._lib.run_intervals_raw
            done = run(
                model, self._cache.vptr, st, a, ctypes.c_int64(n - i), p_dt, p_hF, p_hT, p_rec,
                p_rhF,
                ctypes.cast(rows.ctypes.data + row * _ROW, cstepper._PD) if row else
                (self._p_row if not rows.size else dptr(rows)),
                ctypes.byref(resume) if resume is not None else None, self._p_st0,
                self._p_a0, self._p_rep)
            i += done
            row += rep.rows
            if done > 0:
                start = None  # an interval being resumed has completed
            if rep.code == cstepper.DONE:
                return
            if rep.code in cstepper.REFINE:
                if start is None:
                    start = (state.copy(st0), a0.copy(), self.modes.n_modes)
                if self._refine_modes(float(hTs[i])):
                    resume = rep.resume()
                    continue
            if start is not None:  # undo the refinements of the failed interval
                st_start, a_start, n_modes = start
                if n_modes != self.modes.n_modes:
                    self._set_modes(n_modes)
                self._hold(st_start, a_start)
            msg = self._message(rep)
            if self._law_errors:
                e = self._law_errors.pop()
                self._law_errors.clear()
                if isinstance(e, ValueError):
                    raise type(e)(f"interval {i} (tau = {self.time!r}): {e}" if batch else
                                  str(e)) from None
                raise e
            raise SolverError(f"interval {i} (tau = {self.time!r}): {msg}" if batch else msg)

    def _message(self, rep: FsReport) -> str:
        """The error of a bail code, in words."""
        c, o, P = rep.code, self.options, self.params
        if c == cstepper.HEAT:
            return self._beyond_resolution(rep.heat_gain) + f" near tau = {rep.t!r}"
        if c == cstepper.PRESSURE:
            return self._beyond_resolution(rep.heat_gain)
        if c == cstepper.COLLAPSE:
            return (f"step size underflow at tau = {rep.t!r} (zdot = {rep.direction * rep.u:.6g}, "
                    f"p = {rep.p:.6g}): the slip is faster than the solver can follow at tol = "
                    f"{o.tol!r} even with {self.modes.n_modes} modes")
        if c == cstepper.PMAX:
            return (f"thermal runaway: p = {rep.p:.6g} exceeds p_max = {o.p_max:g} at tau = "
                    f"{rep.t:.6g} (gamma = {P.gamma!r}: no bounded stationary state when nu = "
                    f"gamma F(v) v / Bi >= 1, SPEC §5)")
        if c == cstepper.STEPS:
            return (f"more than max_steps = {o.max_steps} internal steps in one advance from tau "
                    f"= {self.time!r}: the problem is too stiff for tol = {o.tol!r}, or raise "
                    f"max_steps")
        if c == cstepper.EVENTS:
            return (f"more than max_events = {o.max_events} stick/slip events in one advance from "
                    f"tau = {self.time!r} (chattering, or a step too long for one call: split "
                    f"it)")
        if c == cstepper.CONTROL:
            return f"step-size control failed at tau = {rep.t!r} (h = {rep.h!r})"
        if c == cstepper.STOP:
            return f"step size underflow locating a stop at tau = {rep.t!r}"
        if c == cstepper.NONFINITE:
            return (f"the state would not be finite at tau = {rep.t!r} (an input or parameter "
                    f"so large that the heat flux Bi h_T or the drive overflows)")
        if c == cstepper.LAW:
            return (f"the friction law gave a negative or non-finite value near u = {rep.u!r} "
                    f"(tau = {rep.t!r})")
        return f"C stepper: {cstepper.CODE_NAMES.get(c, c)} (internal error)"
