"""Parameters of the non-dimensional model (SPEC §2, §3, §7, §9) and the solver options."""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from .friction import FrictionLaw, Stribeck
from .validation import check_finite, check_nonnegative, check_positive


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
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown parameter(s) {sorted(unknown)}; known: {sorted(names)}")
        return cls(**d)

    def to_dict(self) -> dict:
        return asdict(self)

    def friction_law(self) -> FrictionLaw:
        return Stribeck(self.f_c, self.f_s, self.v_s, self.f_v)


OUTPUTS = ("z", "zdot", "p", "theta", "theta_center", "friction", "stuck")  # SPEC §9


@dataclass(frozen=True)
class SolverOptions:
    """tol: target accuracy of the outputs relative to their scale; n_modes: None = from tol;
    p_max: pressure above which the run stops as a thermal runaway (SPEC §5, nu >= 1);
    max_steps: cap on internal steps in one ``advance`` (a clear error instead of a hang);
    max_events: cap on stick/slip events in one ``advance`` (Zeno guard);
    outputs: the outputs anyone will read — the mode count and the error control serve only
    these (a lean scene that asks for zdot and p needs a few dozen modes, not hundreds)."""

    tol: float = 1e-6
    n_modes: int | None = None
    p_max: float = 1e6
    max_steps: int = 1_000_000
    max_events: int = 100_000
    outputs: tuple = OUTPUTS

    def __post_init__(self):
        unknown = [o for o in self.outputs if o not in OUTPUTS]
        if unknown or not self.outputs:
            raise ValueError(f"outputs must be a non-empty subset of {list(OUTPUTS)}, got "
                             f"{list(self.outputs)!r}")
        object.__setattr__(self, "outputs", tuple(self.outputs))
        tol = check_positive("tol", self.tol)
        if not 1e-13 <= tol <= 1e-2:
            raise ValueError(f"tol must be in [1e-13, 1e-2], got tol = {tol!r}")
        if self.n_modes is not None and not (isinstance(self.n_modes, int) and 1 <= self.n_modes <= 20000):
            raise ValueError(f"n_modes must be an integer in [1, 20000], got n_modes = {self.n_modes!r}")
        check_positive("p_max", self.p_max)
        if int(self.max_steps) < 1 or int(self.max_events) < 1:
            raise ValueError("max_steps and max_events must be >= 1")
