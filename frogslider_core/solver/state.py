"""The solver state: one named layout, its JSON form and its validation (one schema).

The scalar state lives in ``cstepper.FsState`` (what the C stepper reads and writes), the modal
amplitudes a_m of the thermal modes (``model.thermal_modes``), then the n_tail tail states
(``model.thermal_tail``, fitted to tail_tol), in a float64 array beside it. Version 3 added the
tail states; a state of version 2 is refused (ValueError: the FMU's fmi2Error). The
JSON form is a plain dict: ``to_json`` writes it, ``from_json`` checks every field (type,
finiteness, range, array length, mode count) before anything is applied and raises ValueError
naming the first bad field, so a damaged or foreign state never reaches the stepper.
"""
from __future__ import annotations

import math

import numpy as np

from .cstepper import FsState

FORMAT = "frogslider-state"
VERSION = 3
MAX_MODES = 20000          # the most modes a refinement may reach (stepper.MAX_MODES)
MAX_TAIL = 96              # the most tail states (thermal_tail.MAX_STATES)
MAX_COUNT = 2 ** 53        # counters stay exact in a double

# field: (what it must be, the check). h_next is checked against the step-size limits below.
_FLOATS = ("t", "z", "u", "h_F", "h_T", "h_next")
_KEYS = ("format", "version", "n_modes", "n_tail", "tail_tol", "params", "law", "a", "t", "z",
         "u", "direction",
         "stuck", "h_F", "h_T", "h_next", "trusted_inputs", "n_steps", "n_events")


def initial(z0: float) -> FsState:
    """At rest at tau = 0, stuck (it breaks away at once if h_F != 0: p = 0); h_T(0-) = 0."""
    return FsState(t=0.0, z=z0, u=0.0, direction=1.0, stuck=1, h_next=1e-3, trusted=0,
                   trusted_hF=0.0, trusted_hT=0.0, n_steps=0, n_events=0, h_F=0.0, h_T=0.0)


def copy(st: FsState) -> FsState:
    return FsState.from_buffer_copy(st)


def to_json(st: FsState, a: np.ndarray, params: dict, law: dict, n_modes: int,
            tail_tol: float | None) -> dict:
    return {
        "format": FORMAT, "version": VERSION, "n_modes": int(n_modes),
        "n_tail": int(a.size - n_modes), "tail_tol": tail_tol, "params": params,
        "law": law, "a": [float(x) for x in a],
        "t": st.t, "z": st.z, "u": st.u, "direction": st.direction, "stuck": bool(st.stuck),
        "h_F": st.h_F, "h_T": st.h_T, "h_next": st.h_next,
        "trusted_inputs": [st.trusted_hF, st.trusted_hT] if st.trusted else None,
        "n_steps": int(st.n_steps), "n_events": int(st.n_events),
    }


def _float(d: dict, key: str) -> float:
    x = d[key]
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ValueError(f"state.{key} must be a number, got {type(x).__name__} {x!r}")
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"state.{key} must be finite, got {x!r}")
    return x


def _count(d: dict, key: str) -> int:
    x = d[key]
    if isinstance(x, bool) or not isinstance(x, int) or not 0 <= x < MAX_COUNT:
        raise ValueError(f"state.{key} must be an integer in [0, 2^53), got {x!r}")
    return x


def from_json(d, params: dict, law: dict, h_max: float) -> tuple[FsState, np.ndarray, int]:
    """The state of ``d`` (as ``to_json`` writes it) for a solver with these parameters and law,
    and its mode count; ValueError naming the first field that is missing, of the wrong type or
    out of range. (Whether its tail states are the solver's is the solver's check.)"""
    if not isinstance(d, dict):
        raise ValueError(f"state must be a JSON object, got {type(d).__name__}")
    if d.get("format") != FORMAT or d.get("version") != VERSION:
        raise ValueError(f"state format {d.get('format')!r} version {d.get('version')!r}: this "
                         f"solver reads {FORMAT!r} version {VERSION} (a state of another build "
                         f"or version)")
    missing = [k for k in _KEYS if k not in d]
    if missing:
        raise ValueError(f"state lacks {missing}")
    unknown = sorted(set(d) - set(_KEYS))
    if unknown:
        raise ValueError(f"state has unknown field(s) {unknown}")
    if d["params"] != params:
        raise ValueError("state was taken with other parameters")
    if d["law"] != law:
        raise ValueError("state was taken with another friction law")
    n = d["n_modes"]
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_MODES:
        raise ValueError(f"state.n_modes must be an integer in [1, {MAX_MODES}], got {n!r}")
    nt = d["n_tail"]
    if isinstance(nt, bool) or not isinstance(nt, int) or not 0 <= nt <= MAX_TAIL:
        raise ValueError(f"state.n_tail must be an integer in [0, {MAX_TAIL}], got {nt!r}")
    tt = d["tail_tol"]
    if tt is not None and (isinstance(tt, bool) or not isinstance(tt, (int, float))
                           or not 1e-13 <= tt <= 1e-2):
        raise ValueError(f"state.tail_tol must be null or a number in [1e-13, 1e-2], got {tt!r}")
    if (tt is None) != (nt == 0):
        raise ValueError(f"state.n_tail = {nt} with tail_tol = {tt!r}: tail states need their "
                         f"tolerance, and only they")
    a = d["a"]
    if not isinstance(a, list) or len(a) != n + nt:
        raise ValueError(f"state.a must be a list of n_modes + n_tail = {n + nt} numbers")
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in a):
        raise ValueError("state.a must hold numbers only")
    a = np.array(a, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ValueError("state.a must be finite")
    f = {k: _float(d, k) for k in _FLOATS}
    if f["t"] < 0.0:
        raise ValueError(f"state.t must be >= 0, got {f['t']!r}")
    if f["u"] < 0.0:
        raise ValueError(f"state.u (the speed along the slip direction) must be >= 0, "
                         f"got {f['u']!r}")
    # any positive step the stepper can leave: a slip's last step stays in the state through a
    # stick of any length, so h_next may fall far below the collapse limit 1e-14 t (a flash of a
    # light plate leaves ~2e-9; stuck to t = 1e8 its own state was refused before). The next
    # slip grows it 4x per step; 0 would never advance
    if not 0.0 < f["h_next"] <= h_max:
        raise ValueError(f"state.h_next must be in (0, {h_max!r}], got {f['h_next']!r}")
    direction = d["direction"]
    if direction not in (1, -1, 1.0, -1.0) or isinstance(direction, bool):
        raise ValueError(f"state.direction must be +1 or -1, got {direction!r}")
    stuck = d["stuck"]
    if not isinstance(stuck, bool):
        raise ValueError(f"state.stuck must be true or false, got {stuck!r}")
    if stuck and f["u"] != 0.0:
        raise ValueError(f"state.u must be 0 while stuck, got {f['u']!r}")
    ti = d["trusted_inputs"]
    if ti is not None:
        if not (isinstance(ti, list) and len(ti) == 2 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                for x in ti)):
            raise ValueError(f"state.trusted_inputs must be null or two finite numbers, "
                             f"got {ti!r}")
    st = FsState(t=f["t"], z=f["z"], u=f["u"], direction=float(direction), stuck=int(stuck),
                 h_next=f["h_next"], trusted=int(ti is not None),
                 trusted_hF=float(ti[0]) if ti else 0.0, trusted_hT=float(ti[1]) if ti else 0.0,
                 n_steps=_count(d, "n_steps"), n_events=_count(d, "n_events"),
                 h_F=f["h_F"], h_T=f["h_T"])
    return st, a, n
