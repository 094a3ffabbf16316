"""Two builds of the C stepper side by side in one process: the bench's light-plate cases at tol
1e-6 and the paper scene also at tol 1e-3 and 1e-10 (tau 0..20 in steps of 0.05, lightplates.py),
round by round, each case on each build in turn.
Prints steps, events and median CPU per case and build, the CPU ratio and the largest difference
of the outputs (0: the same bits).

    python -m frogslider_core.tools.bench.ab OLD.so NEW.so [--rounds 7]

A build of another commit: ``git worktree add /tmp/old <commit>`` and, from there,
``python -c "from frogslider_core.solver import cstepper; cstepper.build_library('/tmp/old.so')"``.
"""
from __future__ import annotations

import argparse
import statistics

import numpy as np

from ...model.parameters import Parameters
from ...solver import cstepper
from .common import pin_blas_threads
from .lightplates import cases as light_plate_cases, run_case


def cases() -> list[tuple]:
    """(name, parameters, h_F, h_T, tol)"""
    paper = Parameters(eps1=800.0)
    out = [(f"paper, tol {tol:g}", paper, 1.0, 1.0, tol) for tol in (1e-3, 1e-10)]
    return out + [(name, p, h_F, h_T, 1e-6) for name, p, h_F, h_T in light_plate_cases()]


def compare(paths, rounds: int = 7) -> list[dict]:
    libs = [cstepper.load(p) for p in paths]
    saved = cstepper._lib
    runs: dict = {}
    try:
        for _ in range(rounds):
            for b, lib in enumerate(libs):
                cstepper._lib = lib  # FrogSlider() loads the stepper through cstepper.load()
                for name, params, h_F, h_T, tol in cases():
                    runs.setdefault((b, name), []).append(run_case(params, h_F, h_T, tol))
    finally:
        cstepper._lib = saved
    rows = []
    for name, *_ in cases():
        r = {"case": name}
        for b in range(len(libs)):
            rr = runs[(b, name)]
            r[f"cpu{b}"] = statistics.median(x[0] for x in rr)
            r[f"steps{b}"], r[f"events{b}"] = rr[0][1], rr[0][2]
        if len(libs) == 2:
            a, b_ = runs[(0, name)][0][3], runs[(1, name)][0][3]
            r["ratio"] = r["cpu1"] / r["cpu0"]
            r["maxdiff"] = max(float(np.max(np.abs(np.asarray(a[k], float)
                                                   - np.asarray(b_[k], float)))) for k in a)
        rows.append(r)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args(argv)
    pin_blas_threads(1)
    rows = compare([args.old, args.new], args.rounds)
    print(f"{'case':<27} {'steps/events old':>17} {'new':>11} {'CPU ms old':>11} {'new':>8} "
          f"{'new/old':>8} {'maxdiff':>9}")
    for r in rows:
        print(f"{r['case']:<27} {r['steps0']:>10}/{r['events0']:<6} {r['steps1']:>6}/"
              f"{r['events1']:<4} {1e3 * r['cpu0']:>11.2f} {1e3 * r['cpu1']:>8.2f} "
              f"{r['ratio']:>8.2f} {r['maxdiff']:>9.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
