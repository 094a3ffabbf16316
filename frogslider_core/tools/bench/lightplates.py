"""Light plates (SPEC §10): the SI FMU's default plate has eps1 ~ 1.2e10, where each slip is a
flash of ~eps1^-1/2 in tau. Cost of tau 0..20 (steps of 0.05) on the core at the scene's
tolerance for eps1 = 1e8 ... 1e12 and the SI default plate (PlateSI() mapped to tau, its default
inputs), side by side with the paper's eps1 = 800 scene in the same run."""
from __future__ import annotations

import statistics
import time

from ...model.si import PlateSI
from ...solver.options import SolverOptions
from ...solver.stepper import FrogSlider


def _run(params, h_F, h_T, tol):
    s = FrogSlider(params, options=SolverOptions(tol=tol))
    c0 = time.process_time()
    s.advance_batch([0.05] * 400, h_F, h_T, record=True)
    cpu = time.process_time() - c0
    st = s.stats()
    return cpu, st["n_steps"], st["n_events"]


def light_plates(tol: float, repeats: int = 5) -> list[dict]:
    from ...model.parameters import Parameters
    plate = PlateSI()
    cases = [("paper eps1 = 800", Parameters(eps1=800.0), 1.0, 1.0)]
    cases += [(f"eps1 = {e:.0e}", Parameters(eps1=e), 1.0, 1.0)
              for e in (1e8, 1e9, 1e10, 1e11, 1e12)]
    cases.append(("SI default plate (1.57 kg)", plate.parameters(), plate.h_F(9.31e4),
                  plate.h_T(plate.T_ref + 5.0)))
    rows = []
    for name, params, h_F, h_T in cases:
        runs = [_run(params, h_F, h_T, tol) for _ in range(repeats)]
        rows.append({"case": name, "eps1": params.eps1, "cpu": statistics.median(r[0] for r in runs),
                     "steps": runs[0][1], "events": runs[0][2]})
    base = rows[0]["cpu"]
    for r in rows:
        r["ratio"] = r["cpu"] / base
    return rows
