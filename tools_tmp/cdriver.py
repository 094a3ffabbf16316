"""Minimal Python driver of the C stepper for the comparison (tools_tmp/compare_c.py): builds the
FsModel from a FrogSlider's params/options/modes/_col/law (as slider._kernel_args does), runs
fs_run_intervals on the slider's state and answers REFINE bails the way slider._run does
(slider._refine_modes, then resume the interval). Not the integration: a test harness."""
from __future__ import annotations

import ctypes

import numpy as np

from frogslider_core.friction import Stribeck, Tabulated
from frogslider_core.solver import cstepper as cs


class CBail(RuntimeError):
    def __init__(self, code, rep):
        super().__init__(f"C stepper bail {cs.CODE_NAMES.get(code, code)} at interval "
                         f"{rep.interval} (t = {rep.t!r}, h = {rep.h!r}, p = {rep.p!r})")
        self.code = code
        self.rep = rep


def law_of(slider):
    law = slider.law
    if isinstance(law, Stribeck):  # Coulomb too
        return cs.stribeck_law(law.f_c, law.f_s, law.v_s, law.f_v), None
    if isinstance(law, Tabulated):
        return cs.table_law(np.ascontiguousarray(law.u, dtype=float),
                            np.ascontiguousarray(law.f, dtype=float))
    return cs.callback_law(law.scalar)


def model_of(slider) -> cs.Model:
    P, o, m, col = slider.params, slider.options, slider.modes, slider._col
    law, keep = law_of(slider)
    scalars = dict(eps1=P.eps1, gamma=P.gamma, Bi=P.Bi, m0=P.m0, F_static=slider.F_static,
                   ltol=o.tol * slider._ltol_factor, h_max=slider._h_max, p_max=o.p_max,
                   max_steps=int(o.max_steps), max_events=int(o.max_events),
                   want_z="z" in o.outputs, want_theta="theta" in o.outputs,
                   want_center="theta_center" in o.outputs,
                   tail_p=m.tail_p, tail_face=m.tail_face, tail_center=m.tail_center)
    f64 = lambda x: np.ascontiguousarray(x, dtype=float)
    arrays = dict(lam=f64(m.lam), c=f64(m.c), w_p=f64(m.w_p), w_face=f64(m.w_face),
                  w_center=f64(m.w_center), cR=f64(col.c), A=f64(col.A), L=f64(col.L),
                  fact=f64(col._fact), dense=f64(col.dense), samples=f64(col.samples))
    return cs.Model(scalars, arrays, law, keep)


def state_of(s: dict) -> cs.FsState:
    ti = s["trusted_inputs"]
    return cs.FsState(t=s["t"], z=s["z"], u=s["u"], direction=s["direction"],
                      stuck=int(bool(s["stuck"])), h_next=s["h_next"], trusted=ti is not None,
                      trusted_hF=ti[0] if ti else 0.0, trusted_hT=ti[1] if ti else 0.0,
                      n_steps=s["n_steps"], n_events=s["n_events"], h_F=s["h_F"], h_T=s["h_T"])


def dict_of(st: cs.FsState, a) -> dict:
    return {"t": st.t, "a": a, "z": st.z, "u": st.u, "direction": st.direction,
            "stuck": bool(st.stuck), "h_F": st.h_F, "h_T": st.h_T, "h_next": st.h_next,
            "trusted_inputs": [st.trusted_hF, st.trusted_hT] if st.trusted else None,
            "n_steps": int(st.n_steps), "n_events": int(st.n_events)}


class CDriver:
    """Runs a FrogSlider's state through the C stepper (the slider object holds modes + state)."""

    def __init__(self, slider, lib=None):
        self.slider = slider
        self.lib = lib or cs.load()
        self._rebuild()
        self.refinements = 0

    def _rebuild(self):
        self.model = model_of(self.slider)
        self.cache = cs.Cache(self.model.K, self.model.M, 16, self.lib)

    def run(self, dt, h_F, h_T, record=None, h_F_out=None):
        """advance_batch semantics; returns the rows (n_recorded x 7). On a non-REFINE bail:
        CBail, the slider's state that at the start of the failed interval."""
        dt = np.ascontiguousarray(dt, dtype=float)
        n = dt.size
        h_F = np.ascontiguousarray(np.broadcast_to(h_F, (n,)), dtype=float)
        h_T = np.ascontiguousarray(np.broadcast_to(h_T, (n,)), dtype=float)
        record = np.ascontiguousarray(np.ones(n, bool) if record is None
                                      else np.broadcast_to(record, (n,)), dtype=np.uint8)
        h_F_out = h_F.copy() if h_F_out is None else \
            np.ascontiguousarray(np.broadcast_to(h_F_out, (n,)), dtype=float)
        rows = np.empty((int(record.sum()), 7))
        s = self.slider._s
        st = state_of(s)
        a = np.array(s["a"], dtype=float)
        i = row = 0
        resume = None
        start = None  # (state, a) at the start of an interval being resumed
        while True:
            rep = cs.FsReport()
            st0 = cs.FsState()
            a0 = np.empty_like(a)
            P = lambda x, k: x[k:].ctypes.data_as(ctypes.POINTER(ctypes.c_double))
            done = self.lib.fs_run_intervals(
                ctypes.byref(self.model.c), self.cache.ptr, ctypes.byref(st), cs.dptr(a),
                n - i, P(dt, i), P(h_F, i), P(h_T, i),
                record[i:].ctypes.data_as(ctypes.POINTER(ctypes.c_ubyte)), P(h_F_out, i),
                rows[row:].ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                ctypes.byref(resume) if resume is not None else None,
                ctypes.byref(st0), cs.dptr(a0), ctypes.byref(rep))
            i += done
            row += rep.rows
            if rep.code == cs.DONE:
                break
            if done > 0 or resume is None:
                start = (cs.FsState.from_buffer_copy(st0), a0.copy())
            if rep.code in cs.REFINE:
                s2 = dict_of(st, a)
                if not self.slider._refine_modes(s2, float(h_T[i])):
                    self._commit(*start)
                    raise CBail(rep.code, rep)
                self.refinements += 1
                st, a = state_of(s2), np.ascontiguousarray(s2["a"], dtype=float)
                self._rebuild()
                resume = rep.resume()
                continue
            # any other bail: the state at the start of the interval that failed
            self._commit(*start)
            raise CBail(rep.code, rep)
        self._commit(st, a)
        return rows

    def _commit(self, st, a):
        if len(a) != self.slider.modes.n_modes:  # a refinement inside a failed interval: undone
            self.slider._set_modes(len(a))
            self._rebuild()
        self.slider._s = dict_of(st, np.array(a))

    def outputs(self, h_F=None):
        s = self.slider._s
        st = state_of(s)
        a = np.ascontiguousarray(s["a"], dtype=float)
        out = np.empty(7)
        rep = cs.FsReport()
        code = self.lib.fs_outputs(ctypes.byref(self.model.c), ctypes.byref(st), cs.dptr(a),
                                   s["h_F"] if h_F is None else h_F, cs.dptr(out),
                                   ctypes.byref(rep))
        if code:
            raise CBail(code, rep)
        return out
