"""Friction laws F(zdot) of eq. (1)/(12), in the non-dimensional velocity (SPEC §7).

A law gives the magnitude f(u) for a speed u >= 0 along the slip direction, F(v) = sign(v) f(|v|),
and F_static = lim_{u->0+} f(u). ``smooth(u)`` is f continued to small u < 0: the integrator's stages
may overshoot the stop slightly before the event is located, and a smooth continuation keeps the
Runge-Kutta error estimate honest there (the event itself is located on the real stop, u = 0).
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from .validation import check_nonnegative, check_positive


class FrictionLaw:
    """Base class: subclasses implement ``smooth`` (vectorised) and set ``static``."""

    name = "law"
    static: float

    def smooth(self, u):
        raise NotImplementedError

    def __call__(self, v):
        """F(v) = sign(v) f(|v|) for v != 0 (at v = 0 friction is set-valued: see stickslip)."""
        v = np.asarray(v, dtype=float)
        return np.sign(v) * self.smooth(np.abs(v))

    def scalar(self, u: float) -> float:
        """f(u) for one float (the stepping loop's hot path)."""
        return float(self.smooth(u))

    def derivative(self, u):
        """df/du; central differences unless a law knows better."""
        u = np.asarray(u, dtype=float)
        h = 1e-6 * (1.0 + np.abs(u))
        return (self.smooth(u + h) - self.smooth(u - h)) / (2.0 * h)

    def magnitude(self, u):
        """f(u) for u >= 0."""
        return self.smooth(np.abs(u))

    def describe(self) -> dict:
        return {"law": self.name}


class Stribeck(FrictionLaw):
    """F(v) = sign(v) (f_c + f_s exp(-|v|/v_s) + f_v |v|), the Modelica form (SPEC §7)."""

    name = "stribeck"

    def __init__(self, f_c: float = 0.045384, f_s: float = 0.046685, v_s: float = 20.0,
                 f_v: float = 0.0):
        self.f_c = check_nonnegative("f_c", f_c)
        self.f_s = check_nonnegative("f_s", f_s)
        self.v_s = check_positive("v_s", v_s)
        self.f_v = check_nonnegative("f_v", f_v)
        self.static = self.f_c + self.f_s

    def smooth(self, u):
        return self.f_c + self.f_s * np.exp(-np.asarray(u) / self.v_s) + self.f_v * np.asarray(u)

    def scalar(self, u: float) -> float:
        return self.f_c + self.f_s * math.exp(-u / self.v_s) + self.f_v * u

    def derivative(self, u):
        """df/du for u > 0 (used by the stability analysis, SPEC §6)."""
        return -self.f_s / self.v_s * np.exp(-np.asarray(u) / self.v_s) + self.f_v

    def describe(self) -> dict:
        return {"law": self.name, "f_c": self.f_c, "f_s": self.f_s, "v_s": self.v_s,
                "f_v": self.f_v}


class Coulomb(Stribeck):
    """Pure Coulomb friction F(v) = f_c sign(v) (a Stribeck law with f_s = f_v = 0)."""

    name = "coulomb"

    def __init__(self, f_c: float = 0.09):
        super().__init__(f_c=f_c, f_s=0.0, v_s=1.0, f_v=0.0)

    def describe(self) -> dict:
        return {"law": self.name, "f_c": self.f_c}


class Tabulated(FrictionLaw):
    """f(u) interpolated linearly in a table (u_i, f_i), u_0 = 0, extrapolated linearly."""

    name = "table"

    def __init__(self, u: Sequence[float], f: Sequence[float]):
        u = np.asarray(u, dtype=float)
        f = np.asarray(f, dtype=float)
        if u.ndim != 1 or u.shape != f.shape or u.size < 2:
            raise ValueError("friction table: u and f must be 1-D of equal length >= 2")
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(f))):
            raise ValueError("friction table: entries must be finite")
        if u[0] != 0.0 or np.any(np.diff(u) <= 0):
            raise ValueError(f"friction table: u must start at 0 and increase, got u = {u.tolist()}")
        if np.any(f < 0):
            raise ValueError(f"friction table: f must be >= 0, got min f = {f.min()!r}")
        self.u, self.f = u, f
        self.static = float(f[0])
        self._slope0 = (f[1] - f[0]) / (u[1] - u[0])
        self._slope1 = (f[-1] - f[-2]) / (u[-1] - u[-2])

    def derivative(self, u):
        u = np.asarray(u, dtype=float)
        k = np.clip(np.searchsorted(self.u, u, side="right") - 1, 0, self.u.size - 2)
        return (self.f[k + 1] - self.f[k]) / (self.u[k + 1] - self.u[k])

    def smooth(self, u):
        u = np.asarray(u, dtype=float)
        inner = np.interp(u, self.u, self.f)
        below = self.f[0] + self._slope0 * u
        above = self.f[-1] + self._slope1 * (u - self.u[-1])
        return np.where(u < 0, below, np.where(u > self.u[-1], above, inner))

    def describe(self) -> dict:
        return {"law": self.name, "u": self.u.tolist(), "f": self.f.tolist()}


class UserLaw(FrictionLaw):
    """A user callable f(u) >= 0 for u >= 0; F_static = f(0) unless given."""

    name = "callable"

    def __init__(self, fn: Callable[[float], float], static: float | None = None):
        self.fn = fn
        self.static = check_nonnegative("F_static", float(fn(0.0) if static is None else static))

    def smooth(self, u):
        u = np.asarray(u, dtype=float)
        vals = np.vectorize(lambda x: float(self.fn(max(x, 0.0))), otypes=[float])(u)
        if not np.all(np.isfinite(vals)) or np.any(vals < 0):
            raise ValueError("user friction law returned a negative or non-finite value")
        return vals


def make_law(spec) -> FrictionLaw:
    """A law from a FrictionLaw, a callable, or a dict {"law": "stribeck"|"coulomb"|"table", ...}."""
    if isinstance(spec, FrictionLaw):
        return spec
    if callable(spec):
        return UserLaw(spec)
    if spec is None:
        return Stribeck()
    spec = dict(spec)
    kind = spec.pop("law", "stribeck")
    if kind == "stribeck":
        return Stribeck(**spec)
    if kind == "coulomb":
        return Coulomb(**spec)
    if kind == "table":
        return Tabulated(spec["u"], spec["f"])
    raise ValueError(f"friction law: unknown kind {kind!r} (stribeck, coulomb, table)")
