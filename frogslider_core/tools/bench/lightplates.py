"""Light plates (SPEC §10): the SI FMU's default plate has eps1 ~ 1.2e10, where each slip is a
flash of ~eps1^-1/2 in tau. Cost of tau 0..20 (steps of 0.05) on the core at the scene's
tolerance for eps1 = 1e8 ... 1e12 and the SI default plate (PlateSI() mapped to tau, its default
inputs), side by side with the paper's eps1 = 800 scene in the same run: the cases in turn, round by
round, and each ratio the median of the rounds' ratios."""
from __future__ import annotations

import statistics
import time

from ...model.si import PlateSI
from ...solver.options import SolverOptions
from ...solver.stepper import FrogSlider


def run_case(params, h_F, h_T, tol):
    """tau 0..20 in steps of 0.05 on a fresh core: (CPU s, internal steps, events, outputs)."""
    s = FrogSlider(params, options=SolverOptions(tol=tol))
    c0 = time.process_time()
    out = s.advance_batch([0.05] * 400, h_F, h_T, record=True)
    cpu = time.process_time() - c0
    st = s.stats()
    return cpu, st["n_steps"], st["n_events"], out


def cases() -> list[tuple]:
    """(name, parameters, h_F, h_T): the paper scene, eps1 = 1e8 ... 1e12, the SI default plate."""
    from ...model.parameters import Parameters
    plate = PlateSI()
    out = [("paper eps1 = 800", Parameters(eps1=800.0), 1.0, 1.0)]
    out += [(f"eps1 = {e:.0e}", Parameters(eps1=e), 1.0, 1.0)
            for e in (1e8, 1e9, 1e10, 1e11, 1e12)]
    out.append(("SI default plate (1.57 kg)", plate.parameters(), plate.h_F(9.31e4),
                plate.h_T(plate.T_ref + 5.0)))
    return out


def light_plates(tol: float, repeats: int = 5) -> list[dict]:
    cases_ = cases()
    # interleaved: every round runs each case once, so a change of the machine's load between
    # cases hits them alike; the ratio to the paper scene is taken within each round
    runs = [[] for _ in cases_]
    for _ in range(repeats):
        for k, (name, params, h_F, h_T) in enumerate(cases_):
            runs[k].append(run_case(params, h_F, h_T, tol))
    rows = []
    for (name, params, _, _), rr in zip(cases_, runs):
        ratios = sorted(r[0] / b[0] for r, b in zip(rr, runs[0]))
        rows.append({"case": name, "eps1": params.eps1, "cpu": statistics.median(r[0] for r in rr),
                     "steps": rr[0][1], "events": rr[0][2], "ratio": statistics.median(ratios),
                     "ratio_range": (ratios[0], ratios[-1])})
    return rows
