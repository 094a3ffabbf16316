"""What dense output from the slip steps would give (issue 18's err~tol slope): run a scene with
outputs far apart, so that the output grid does not cut the steps, and evaluate the state inside
each accepted slip step from that step's own collocation data; its error at a fine grid against
a converged reference.

The dense state at the fraction theta of a solved step of length h from (a0, u0), with flux G
and speed U at the Radau nodes c_1..c_K:
- the modes and tail states exactly, for the flux polynomial g(s) = sum_i l_i(s/h) G_i (the
  Lagrange basis on the nodes, as the step itself, eq. 11-12):
  a(theta h) = exp(-lam theta h) a0 + c * sum_i W_i(theta) G_i,
  W_i(theta) = h sum_k L[i, k] k! theta^(k+1) phi_(k+1)(-lam theta h) (ExpRadau.flux_weights,
  the step's own coefficients at theta);
- u by its collocation polynomial through (0, u0) and the nodes (numpy_stepper.guess_from),
  or e^ of ln u's in a take-off step (ln_u);
- p, theta(1), theta(0) from (a, u) as at a step's end (the tail closure at the state).
At theta = 1 this is the step's end state (``check_end``). Accepted steps are taken from the
numpy reference (``baselines.numpy_stepper``, the C stepper's steps): a step-doubled step is its
two halves; steps that end at a stop are left out (few grid points fall in them).

    python -m frogslider_core.tools.bench.dense_probe [--scene paper_eps800] [--every 1]
"""
from __future__ import annotations

import argparse
import contextlib

import numpy as np

from ...baselines import numpy_stepper as ns
from ...scene import Scene
from ...solver.cstepper import FsState
from ...solver.options import SolverOptions
from ...solver.stepper import FrogSlider
from .common import SIGNALS, rel_errors


@contextlib.contextmanager
def _recording(steps: list):
    """While inside: every accepted slip step (not ending at a stop) of NumpyFrogSlider is
    appended to ``steps`` as its pieces [(t_start, a0, u0, h, StepResult, direction, h_T,
    ln_u)]."""
    solve, slip = ns.solve_step, ns.NumpyFrogSlider._advance_slip
    calls = []

    def solve_rec(col, prob, a0, z0, u0, h, start=None, guess=None, ln_u=False):
        r = solve(col, prob, a0, z0, u0, h, start, guess, ln_u)
        calls.append((a0.copy(), u0, h, r, prob.direction, prob.h_T, ln_u))
        return r

    def slip_rec(self, s, remaining, h_F, h_T, xtol, jump=False):
        calls.clear()
        t0 = s["t"]
        event, n = slip(self, s, remaining, h_F, h_T, xtol, jump)
        h = s["t"] - t0
        if not event and h > 0.0 and calls:
            half = [c for c in calls[-2:] if abs(c[2] - 0.5 * h) <= 1e-14 * h]
            if len(calls) >= 3 and len(half) == 2:  # step doubling: the two halves
                steps.append([(t0, *calls[-2]), (t0 + 0.5 * h, *calls[-1])])
            elif abs(calls[-1][2] - h) <= 1e-14 * h:  # a single (trusted) solve
                steps.append([(t0, *calls[-1])])
        return event, n

    ns.solve_step, ns.NumpyFrogSlider._advance_slip = solve_rec, slip_rec
    try:
        yield steps
    finally:
        ns.solve_step, ns.NumpyFrogSlider._advance_slip = solve, slip


def dense_state(col, modes, piece, theta: float):
    """(a, u) at the fraction theta of the solved step ``piece`` (module docstring)."""
    _, a0, u0, h, r = piece[:5]
    ln_u = piece[7]
    z, W = col.flux_weights(np.array([theta]), h)  # the step's own formula, at theta
    a = np.exp(z[0]) * a0 + modes.c * (W[0].T @ r.G)
    u = ns.guess_from(col, r, u0, 0.0, [theta], ln_u)[0]  # u's (or ln u's) polynomial
    return a, float(np.exp(u) if ln_u else u)


def outputs_at(slider, piece, theta: float) -> dict:
    """zdot, p, theta(1), theta(0) at the fraction theta of the step ``piece``: the slider's
    own outputs of that state (it is left in it)."""
    a, u = dense_state(slider._col, slider.modes, piece, theta)
    direction, h_T = piece[5], piece[6]
    slider._hold(FsState(u=u, direction=direction, stuck=0, h_T=h_T), a)
    return slider.outputs(which=SIGNALS)


def check_end(col, modes, piece) -> float:
    """|a(theta = 1) - the step's a_end| / (1 + |a_end|), max: the formula's round-off."""
    a, u = dense_state(col, modes, piece, 1.0)
    r = piece[4]
    return max(float(np.max(np.abs(a - r.a_end) / (1.0 + np.abs(r.a_end)))),
               abs(u - float(r.U[-1])) / (1.0 + abs(float(r.U[-1]))))


def probe(scene: Scene, tols, every: float = 1.0, fine: float | None = None,
          ref_tol: float = 1e-11, t_min: float = 1.0) -> list[dict]:
    """Per tol: the largest error of the dense output at the fine grid points inside slip steps,
    beside the error at the coarse output points themselves, both as the bench measures
    (``common.rel_errors``: relative to each signal's largest |value| for tau >= t_min); the
    reference is the C core at ref_tol on the fine grid."""
    fine = fine or scene.dt
    n_fine = int(round(scene.t_end / fine))
    n_coarse = int(round(scene.t_end / every))
    stride = int(round(every / fine))
    ref = FrogSlider(scene.params, options=SolverOptions(tol=ref_tol)).advance_batch(
        [fine] * n_fine, 1.0, 1.0)
    grid = np.arange(1, n_fine + 1) * fine
    mask = grid >= t_min - 1e-12
    rows = []
    for tol in tols:
        steps: list = []
        with _recording(steps):
            s = ns.NumpyFrogSlider(scene.params, options=SolverOptions(tol=tol))
            coarse = s.advance_batch([every] * n_coarse, 1.0, 1.0)
        col, modes = s._col, s.modes
        # the dense values at the points inside slip steps, the reference's elsewhere (no error)
        dense = {k: np.array(ref[k], dtype=float) for k in SIGNALS}
        points, end = 0, 0.0
        for pieces in steps:
            for pc in pieces:
                t0, h = pc[0], pc[3]
                end = max(end, check_end(col, modes, pc))
                inside = np.flatnonzero((grid > t0 + 1e-12) & (grid < t0 + h - 1e-12) & mask)
                for j in inside:
                    o = outputs_at(s, pc, (grid[j] - t0) / h)
                    for k in SIGNALS:
                        dense[k][j] = o[k]
                points += inside.size
        err = rel_errors(dense, ref, mask)
        sub = slice(stride - 1, None, stride)  # the fine points at the coarse outputs
        at_outputs = rel_errors(coarse, {k: np.asarray(ref[k])[sub] for k in SIGNALS},
                                mask[sub])["err"]
        rows.append({"tol": tol, "slip_steps": len(steps), "points": points,
                     "dense": {k: err[k] for k in SIGNALS}, "dense_max": err["err"],
                     "at_outputs": at_outputs, "end_check": end})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="paper_eps800")
    ap.add_argument("--every", type=float, default=1.0, help="the coarse output interval")
    ap.add_argument("--tols", type=float, nargs="+",
                    default=[1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10])
    a = ap.parse_args(argv)
    rows = probe(Scene.builtin(a.scene), a.tols, a.every)
    print(f"| tol | slip steps | grid points in them | dense err (max) | {' | '.join(SIGNALS)} "
          f"| dense err / tol | err at the outputs every {a.every:g} | theta = 1 check |")
    print("|" + "---|" * (8 + len(SIGNALS) - 1))
    for r in rows:
        print(f"| {r['tol']:.0e} | {r['slip_steps']} | {r['points']} | {r['dense_max']:.2e} | "
              + " | ".join(f"{r['dense'][k]:.1e}" for k in SIGNALS)
              + f" | {r['dense_max'] / r['tol']:.2f} | {r['at_outputs']:.2e} | "
                f"{r['end_check']:.1e} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
