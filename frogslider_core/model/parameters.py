"""Parameters of the non-dimensional model (SPEC §2, §3, §7, §9) and the solver options."""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from .friction import FrictionLaw, Stribeck
from .validation import check_finite, check_known, check_nonnegative, check_positive


@dataclass(frozen=True)
class Parameters:
    """Bi, gamma, eps1, m0 as in (9)-(10); f_c, f_s, v_s, f_v the Stribeck law of SPEC §7; z0 = z(0)."""

    Bi: float = 5.0
    gamma: float = 1.87
    eps1: float = 800.0
    m0: float = 0.14
    f_c: float = 0.045384
    f_s: float = 0.046685
    v_s: float = 20.0
    f_v: float = 0.0
    z0: float = 0.0

    def __post_init__(self):
        check_positive("Bi", self.Bi)
        check_nonnegative("gamma", self.gamma)
        check_nonnegative("eps1", self.eps1)
        check_finite("m0", self.m0)
        check_nonnegative("f_c", self.f_c)
        check_nonnegative("f_s", self.f_s)
        check_positive("v_s", self.v_s)
        check_nonnegative("f_v", self.f_v)
        check_finite("z0", self.z0)
        for f in fields(self):  # store plain floats (numpy scalars would leak into JSON)
            object.__setattr__(self, f.name, float(getattr(self, f.name)))

    @classmethod
    def from_dict(cls, d: dict) -> "Parameters":
        check_known("parameter", d, {f.name for f in fields(cls)})
        return cls(**d)

    def to_dict(self) -> dict:
        return asdict(self)

    def friction_law(self) -> FrictionLaw:
        return Stribeck(self.f_c, self.f_s, self.v_s, self.f_v)


OUTPUTS = ("z", "zdot", "p", "theta", "theta_center", "friction", "stuck")  # SPEC §9
