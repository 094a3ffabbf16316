"""The SI <-> tau map (SPEC §10): one place for everything that speaks SI units.

``PlateSI`` holds the physical parameters of the SI FMU "FrogSliderSI" (SPEC §10: names, units,
defaults) and maps them, the SI inputs, the SI outputs and the time to the non-dimensional model of
SPEC §3 that the core solves:

=========================  ======================================  =========================
SI                          tau model (SPEC §3)                     map
=========================  ======================================  =========================
t [s]                       tau                                     tau = t/t*,  t* = L^2/a_th
F [N] (input)               m0*h_F, with m0 = 1                     h_F = F/(2 A P*)
T_amb [K] (input)           h_T                                     h_T = (T_amb - T_ref)/T0
v [m/s]                     zdot                                    v = v* zdot,  v* = a_th/L
x [m], x0 [m]               z, z0                                   x = L z
P [Pa]                      p                                       P = P* p
T_face, T_center [K]        theta(1), theta(0)                      T = T_ref + T0 theta
F_friction [N]              friction (units of (12))                F_friction = 2 A P* friction
stuck                       stuck                                   the same
h_c [W/(m^2 K)]             Bi                                      Bi = L h_c/k_th
E, nu, alpha_th, a_th,k_th  gamma                                   gamma = E alpha_th a_th/((1-2nu) k_th)
M [kg], A [m^2]             eps1                                    eps1 = 2 P* t*^2 A/(M L)
f_c, f_s [1]                f_c, f_s                                the same
v_s [m/s]                   v_s                                     v_s/v*
f_v [s/m]                   f_v                                     f_v v*
=========================  ======================================  =========================

with P* = T0 E alpha_th/(1 - 2 nu).

The drive. The core sees the drive only as the product m0*h_F (eq. (12), the stick test
|m0 h_F| <= F_static p, the friction output m0 h_F while stuck), so any split of F/(2 A P*) between
m0 and h_F is the same physics. The map fixes m0 = 1 and h_F = F/(2 A P*): the SI drive F is the
whole input, and the friction output of the core (units of (12), i.e. of m0*h_F) times 2 A P* is
the friction force on both faces in N. (The paper's m0 = 0.14, h_F = 1 is h_F = 0.14 here.)

T0. The temperature scale T0 of SPEC §2 is only a scale: theta, p, h_T and m0*h_F scale as 1/T0 and
eps1 as T0, so the SI results do not depend on it; ``PlateSI(T0=...)`` (keyword, default 5 K, the
paper's) picks it. Numerically the core's error norm (1 + |x| on tau quantities) is not
scale-invariant, so two T0 choices agree to the solver tolerance, not to round-off, unless both
runs use a tight tolerance (tests/model/test_si_map.py measures it).

Everything here is plain floats (no numpy): an FMU adapter can call it per step.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, fields

from .parameters import Parameters
from .validation import check_known

# SPEC §7, the friction law calibrated to the paper
F_C_DEFAULT = 0.045384
F_S_DEFAULT = 0.046685
#: 20 v* of the default plate (v* = a_th/L = 5.9e-6/0.01 m/s): SPEC §7's v_s = 20 in m/s
V_S_DEFAULT = 20.0 * 5.9e-6 / 0.01

_TINY, _HUGE = sys.float_info.min, sys.float_info.max  # the normal doubles

#: name -> (unit, meaning) of every SPEC §10 variable of the SI FMU
UNITS = {
    "F": ("N", "drive force on the plate along the slide"),
    "T_amb": ("K", "ambient temperature"),
    "v": ("m/s", "plate velocity"),
    "x": ("m", "plate displacement"),
    "P": ("Pa", "contact pressure"),
    "T_face": ("K", "contact-face temperature"),
    "T_center": ("K", "mid-plane temperature"),
    "F_friction": ("N", "friction force on both faces"),
    "stuck": ("1", "true while the plate sticks"),
    "L": ("m", "half thickness"),
    "E": ("Pa", "Young's modulus E1"),
    "nu": ("1", "Poisson's ratio nu1"),
    "alpha_th": ("1/K", "linear thermal expansion alpha1"),
    "k_th": ("W/(m K)", "thermal conductivity lambda1"),
    "a_th": ("m^2/s", "thermal diffusivity a1"),
    "h_c": ("W/(m^2 K)", "heat transfer coefficient alpha_T"),
    "M": ("kg", "plate mass"),
    "A": ("m^2", "area of one contact face"),
    "T_ref": ("K", "stress-free initial temperature"),
    "f_c": ("1", "Coulomb level of the Stribeck law"),
    "f_s": ("1", "Stribeck (static excess) level"),
    "v_s": ("m/s", "Stribeck velocity"),
    "f_v": ("s/m", "viscous friction coefficient"),
    "x0": ("m", "initial displacement"),
    "T0": ("K", "internal temperature scale T0 (SPEC §2; the physics does not depend on it)"),
}

#: the SI outputs of SPEC §10, in order
OUTPUTS_SI = ("v", "x", "P", "T_face", "T_center", "F_friction", "stuck")


def _label(name: str) -> str:
    unit, meaning = UNITS[name]
    return f"{name} ({meaning})", ("" if unit == "1" else f" {unit}")


def _check(name: str, value, *, positive=False, nonnegative=False) -> float:
    """A finite float, > 0 or >= 0 if asked; the message names the variable, its value, its unit."""
    what, unit = _label(name)
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a real number, got {name} = {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{what} must be finite, got {name} = {x!r}{unit}")
    if positive and not x > 0.0:
        raise ValueError(f"{what} must be > 0{unit}, got {name} = {x!r}{unit}")
    if nonnegative and not x >= 0.0:
        raise ValueError(f"{what} must be >= 0{unit}, got {name} = {x!r}{unit}")
    return x


@dataclass(frozen=True)
class PlateSI:
    """The SI parameters of SPEC §10 (defaults: the paper's steel plate, 2 cm thick, 10 cm x 10 cm,
    1.57 kg) and the map to the tau model. ``T0`` (keyword only) is the internal temperature
    scale [K]. Raises ValueError naming the variable, its value and its unit."""

    L: float = 0.01
    E: float = 1.9e11
    nu: float = 0.3
    alpha_th: float = 1.4e-5
    k_th: float = 21.0
    a_th: float = 5.9e-6
    h_c: float = 10500.0
    M: float = 1.57
    A: float = 0.01
    T_ref: float = 293.15
    f_c: float = F_C_DEFAULT
    f_s: float = F_S_DEFAULT
    v_s: float = V_S_DEFAULT
    f_v: float = 0.0
    x0: float = 0.0
    T0: float = field(default=5.0, kw_only=True)

    def __post_init__(self):
        for name in ("L", "E", "alpha_th", "k_th", "a_th", "h_c", "M", "A", "T_ref", "v_s", "T0"):
            object.__setattr__(self, name, _check(name, getattr(self, name), positive=True))
        for name in ("f_c", "f_s", "f_v"):
            object.__setattr__(self, name, _check(name, getattr(self, name), nonnegative=True))
        object.__setattr__(self, "x0", _check("x0", self.x0))
        nu = _check("nu", self.nu)
        if not 0.0 <= nu < 0.5:
            raise ValueError(f"{_label('nu')[0]} must be in [0, 0.5), got nu = {nu!r}")
        object.__setattr__(self, "nu", nu)

    @classmethod
    def from_dict(cls, d: dict) -> "PlateSI":
        check_known("SI parameter", d, {f.name for f in fields(cls)})
        return cls(**d)

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    # ------------------------------------------------------------ scales (8) and groups (9)-(10)
    @property
    def t_star(self) -> float:
        """t* = L^2/a_th [s]."""
        return self.L * self.L / self.a_th

    @property
    def v_star(self) -> float:
        """v* = a_th/L [m/s]."""
        return self.a_th / self.L

    @property
    def P_star(self) -> float:
        """P* = T0 E alpha_th/(1 - 2 nu) [Pa]."""
        return self.T0 * self.E * self.alpha_th / (1.0 - 2.0 * self.nu)

    @property
    def F_star(self) -> float:
        """2 A P* [N]: the force that is m0*h_F = 1 (the unit of the core's friction output)."""
        return 2.0 * self.A * self.P_star

    @property
    def gamma(self) -> float:
        return self.E * self.alpha_th * self.a_th / ((1.0 - 2.0 * self.nu) * self.k_th)

    @property
    def Bi(self) -> float:
        return self.L * self.h_c / self.k_th

    @property
    def eps1(self) -> float:
        """eps1 = 2 P* t*^2/(m L) with m = M/A the mass per contact area."""
        return 2.0 * self.P_star * self.t_star ** 2 * self.A / (self.M * self.L)

    def parameters(self) -> Parameters:
        """The tau model's parameters; m0 = 1 (the drive is all in h_F, see ``h_F``).

        Every SI value may be valid on its own and the map still fail together: a ValueError
        names the SI parameters and the derived quantity (a scale of (8), a group of (9)-(10) or
        a tau parameter) that overflows or underflows, e.g. ``L = 0.01 m, a_th = 1e-300 m^2/s
        make t*^2 = (L^2/a_th)^2 > 1.8e308 s^2: it overflows``. What it returns is finite, and
        every positive quantity a normal double (>= 2.2e-308: no silent flush to 0)."""
        d = self._derived
        t_star = d("t*", "L^2/a_th", " s", ("L", "a_th"), lambda: self.t_star)
        v_star = d("v*", "a_th/L", " m/s", ("L", "a_th"), lambda: self.v_star)
        d("P*", "T0 E alpha_th/(1 - 2 nu)", " Pa", ("E", "alpha_th", "nu"), lambda: self.P_star)
        d("2 A P*", "2 A T0 E alpha_th/(1 - 2 nu)", " N", ("A", "E", "alpha_th", "nu"),
          lambda: self.F_star)  # the unit of the drive and of the friction force
        Bi = d("Bi", "L h_c/k_th", "", ("L", "h_c", "k_th"), lambda: self.Bi)
        gamma = d("gamma", "E alpha_th a_th/((1 - 2 nu) k_th)", "",
                  ("E", "alpha_th", "a_th", "nu", "k_th"), lambda: self.gamma)
        d("t*^2", "(L^2/a_th)^2", " s^2", ("L", "a_th"), lambda: t_star ** 2)
        eps1 = d("eps1", "2 P* t*^2 A/(M L)", "", ("E", "alpha_th", "nu", "L", "a_th", "A", "M"),
                 lambda: self.eps1)
        v_s = d("v_s/v*", "v_s L/a_th", "", ("v_s", "L", "a_th"), lambda: self.v_s / v_star)
        f_v = d("f_v v*", "f_v a_th/L", "", ("f_v", "L", "a_th"), lambda: self.f_v * v_star,
                zero_ok=self.f_v == 0.0)
        z0 = d("z0", "x0/L", "", ("x0", "L"), lambda: self.x0 / self.L, zero_ok=self.x0 == 0.0)
        return Parameters(Bi=Bi, gamma=gamma, eps1=eps1, m0=1.0, f_c=self.f_c, f_s=self.f_s,
                          v_s=v_s, f_v=f_v, z0=z0)

    def _derived(self, symbol: str, formula: str, unit: str, uses, compute, zero_ok=False):
        """``compute()`` if it is a finite double with |x| >= 2.2e-308 (or 0 where ``zero_ok``:
        a factor is exactly 0); else ValueError naming ``uses``, the quantity and its formula.
        (Float ``**`` raises OverflowError where a product gives inf: both are caught.)"""
        try:
            x = compute()
        except (OverflowError, ZeroDivisionError):
            x = math.inf
        ax = abs(x)
        if ax <= _HUGE and (ax >= _TINY or (ax == 0.0 and zero_ok)):
            return x
        given = ", ".join(f"{n} = {getattr(self, n)!r}{_label(n)[1]}" for n in uses)
        how = (f"> {_HUGE:.2g}{unit}: it overflows" if not ax <= _HUGE else
               f"{'= 0' if ax == 0.0 else f'= {x:.3g}'}{unit}, below {_TINY:.2g}: it underflows")
        raise ValueError(f"{given} make {symbol} = {formula} {how} (not representable: no tau "
                         f"model for these SI parameters together)")

    # ------------------------------------------------------------ inputs, time, outputs
    def h_F(self, F: float) -> float:
        """The core's input h_F for the drive F [N] (m0 = 1): F/(2 A P*)."""
        F = _check("F", F)
        return self._mapped("F", F, "h_F = F/(2 A P*)", F / self.F_star)

    def h_T(self, T_amb: float) -> float:
        """The core's input h_T for the ambient temperature T_amb [K]: (T_amb - T_ref)/T0."""
        return (_check("T_amb", T_amb, positive=True) - self.T_ref) / self.T0

    def F(self, h_F: float) -> float:
        """The drive [N] that is h_F (m0 = 1): the inverse of ``h_F``."""
        return h_F * self.F_star

    def T_amb(self, h_T: float) -> float:
        """The ambient temperature [K] that is h_T: the inverse of ``h_T``."""
        return self.T_ref + self.T0 * h_T

    def tau(self, t: float) -> float:
        """tau = t/t* (t in s)."""
        return self._mapped("t", t, "tau = t/t*", t / self.t_star)

    def _mapped(self, name: str, value: float, formula: str, x: float) -> float:
        """``x``, the tau value of the SI ``value``; ValueError when it overflows."""
        if not math.isfinite(x) and math.isfinite(value):
            unit = " s" if name == "t" else _label(name)[1]
            raise ValueError(f"{name} = {value!r}{unit} makes {formula} > {_HUGE:.2g}: it "
                             f"overflows (t* = {self.t_star:.6g} s, 2 A P* = {self.F_star:.6g} N)")
        return x

    def t(self, tau: float) -> float:
        """t = t* tau [s]."""
        return tau * self.t_star

    # the SI FMU's name of each core output (SPEC §9 -> §10)
    SI_NAMES = {"z": "x", "zdot": "v", "p": "P", "theta": "T_face", "theta_center": "T_center",
                "friction": "F_friction", "stuck": "stuck"}

    def output_map(self) -> dict:
        """{core output: (scale, offset)}: its SI value is scale * y, or offset + scale * y
        where offset != 0 (the temperatures); stuck is not mapped (1, 0)."""
        return {"z": (self.L, 0.0), "zdot": (self.v_star, 0.0), "p": (self.P_star, 0.0),
                "theta": (self.T0, self.T_ref), "theta_center": (self.T0, self.T_ref),
                "friction": (self.F_star, 0.0), "stuck": (1.0, 0.0)}

    def to_si(self, out: dict) -> dict:
        """The core's outputs (SPEC §9 names, any subset) as the SI FMU's outputs (SPEC §10)."""
        m = self.output_map()
        res = {}
        for k, y in out.items():
            if k not in m:
                raise ValueError(f"to_si: unknown output {k!r}; known: {sorted(m)}")
            if k == "stuck":
                res["stuck"] = bool(y) if isinstance(y, (bool, int, float)) else y
                continue
            scale, offset = m[k]
            res[self.SI_NAMES[k]] = offset + scale * y if offset != 0.0 else scale * y
        return res

    def summary(self) -> dict:
        """Scales and groups (SI units for the scales), for ``frogslider scales`` and reports."""
        return {"gamma": self.gamma, "t_star": self.t_star, "v_star": self.v_star,
                "P_star": self.P_star, "Bi": self.Bi, "eps1": self.eps1, "F_star": self.F_star}
