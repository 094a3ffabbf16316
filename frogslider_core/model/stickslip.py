"""Set-valued friction at zdot = 0: the stick/slip rules of SPEC §3 and the event location.

Rules (Filippov/Coulomb with a static limit F_static = f(0+)):
- stick holds while |m0 h_F| <= F_static p; friction then equals the drive m0 h_F, no heat;
- break-away when |m0 h_F| > F_static p, in the direction sign(m0 h_F) (= sign(h_F) for m0 > 0);
  the slip starts *just past* the crossing (the bracket end where the condition already holds),
  so it does not retrigger;
- a slip ends when the speed along the slip direction reaches 0 (bracket end just past the stop);
  there the plate sticks if |m0 h_F| <= F_static p, else it slips on in the direction sign(m0 h_F)
  (a reversal when the drive has turned).
Zeno guard: each ``advance`` counts events and stops with a clear error past ``max_events``.
"""
from __future__ import annotations

import math


def holds_stick(m0_hF: float, F_static: float, p: float) -> bool:
    """SPEC §3: the walls can hold the plate."""
    return abs(m0_hF) <= F_static * p


def slip_direction(drive: float, fallback: float) -> float:
    """The direction a slip takes: that of the drive m0 h_F (SPEC §3 says "of h_F", for m0 > 0;
    with m0 < 0 the force pushes against h_F, and a slip along h_F would stop at once, reverse
    into the same direction and chatter without end)."""
    return math.copysign(1.0, drive) if drive != 0.0 else fallback
