"""Solver options: the accuracy target, the mode count and the work caps of one ``advance``."""
from __future__ import annotations

from dataclasses import dataclass

from ..model.parameters import OUTPUTS
from ..model.validation import check_positive


@dataclass(frozen=True)
class SolverOptions:
    """tol: target accuracy of the outputs relative to their scale; n_modes: None = from tol;
    p_max: pressure above which the run stops as a thermal runaway (SPEC §5, nu >= 1);
    max_steps: cap on internal steps in one ``advance`` (a clear error instead of a hang);
    max_events: cap on stick/slip events in one ``advance`` (Zeno guard);
    outputs: the outputs anyone will read — the mode count and the error control serve only
    these (a lean scene that asks for zdot and p needs a few dozen modes, not hundreds);
    tail: the truncated modes' dynamics as tail states (model.thermal_tail) when theta(1) or
    theta(0) is wanted; False keeps the quasi-static tail (for comparison: it needs thousands of
    modes for theta(1) at tight tolerances);
    dense_output: ``advance_batch`` runs consecutive intervals with equal inputs as one, and the
    outputs between are the method's solution at their times (csrc fs_run_dense), so an output
    grid finer than the steps tol allows does not cut them: the error then follows tol. False
    (default): every interval ends a step, as a loop of ``advance`` calls (an FMU's doSteps) —
    more accurate than tol where the grid is finer than the steps, for about the same work."""

    tol: float = 1e-6
    n_modes: int | None = None
    p_max: float = 1e6
    # a few seconds of work per advance at most: a master's doStep of 1e6 (or a storm) ends in a
    # clear error, not a call that runs for minutes (a long run takes many steps)
    max_steps: int = 200_000
    max_events: int = 10_000
    outputs: tuple = OUTPUTS
    tail: bool = True
    dense_output: bool = False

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
        if not isinstance(self.tail, bool):
            raise ValueError(f"tail must be true or false, got tail = {self.tail!r}")
        if not isinstance(self.dense_output, bool):
            raise ValueError(f"dense_output must be true or false, got dense_output = "
                             f"{self.dense_output!r}")
        check_positive("p_max", self.p_max)
        if int(self.max_steps) < 1 or int(self.max_events) < 1:
            raise ValueError("max_steps and max_events must be >= 1")
