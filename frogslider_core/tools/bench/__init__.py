"""``frogslider bench``: work-precision benchmark of the core against the baselines.

One run measures, side by side on the paper's eps1 = 800 scene (Fig. 3, stick-slip):

- the error of zdot, p, theta(1), theta(0) (max over tau in [1, t_end] of |x - x_ref|, relative
  to max |x_ref|, the largest of the four is "err") against the CPU time
  (``time.process_time``, median of repeats) of: the core over tol (and over the mode count, a
  separate knob, with and without the tail states), the FMU under fmpy (comm step 0.05),
  scipy ``solve_ivp`` Radau/BDF/LSODA on ``reference_mol`` (Chebyshev N = 24 and a finite-volume
  grid) over rtol, and the paper's Volterra equations by product quadrature over N
  (``volterra``);
- the reference: the core at tol 1e-11 (with its tail states), cross-checked against ``reference_mol``;
- observed orders, cost against tau_end and against the number of modes, the per-doStep overhead of
  the FMU next to a trivial pythonfmu FMU (one input copied to one output), a cProfile of the core;
- the targets (speed against the baselines, cold start, light plates) as PASS/FAIL lines.

Writes DIR/bench.md, DIR/work_precision.png, DIR/scaling.png, DIR/err_vs_tol.png, DIR/profile.txt, DIR/bench.json.
"""
from __future__ import annotations

import cProfile
import io
import math
import os
import platform
import pstats
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ...scene import Scene, output_grid, simulate
from .common import Config, pin_blas_threads, timed, rel_errors, fmt, Log, _git_state, _kernel_state, mol_family
from .fmus import run_fmu_child
from .plots import DENSE
from .report import analyse, print_summary, target_lines, write_report  # noqa: F401 (API)


# ------------------------------------------------------------------------------ profile
def profile_core(scene: Scene, out_dir: Path) -> dict:
    """cProfile of one run of the scene on the core's numpy reference path (the compiled
    stepper is one opaque call to cProfile); writes profile.txt, returns a summary."""
    from ...baselines.numpy_stepper import NumpyFrogSlider
    slider = scene.make_slider(cls=NumpyFrogSlider)
    pr = cProfile.Profile()
    c0 = time.process_time()
    pr.enable()
    res = simulate(scene, slider=slider)
    pr.disable()
    cpu_plain_est = time.process_time() - c0
    st = pstats.Stats(pr)
    total = st.total_tt
    buf = io.StringIO()
    ps = pstats.Stats(pr, stream=buf)
    ps.sort_stats("tottime").print_stats(40)
    ps.sort_stats("cumulative").print_stats(45)
    ps.sort_stats("cumulative").print_callers("solve_step|_newton|coefficients|phi_functions")
    (out_dir / "profile.txt").write_text(buf.getvalue())
    rows = []
    for (fname, line, func), (cc, nc, tt, ct, _callers) in st.stats.items():
        path = Path(fname)
        if "frogslider_core" in path.parts:
            where = f"{path.stem}.{func}"
        elif fname == "~":
            where = func           # built-in (numpy C functions, math, ...)
        else:
            where = f"{path.stem}.{func}"
        rows.append({"function": where, "ncalls": nc, "tottime": tt, "cumtime": ct,
                     "own": "frogslider_core" in path.parts})
    own = sorted([r for r in rows if r["own"]], key=lambda r: -r["cumtime"])
    for r in own + rows:
        r["per_call_us"] = 1e6 * r["cumtime"] / max(1, r["ncalls"])
        r["cum_pct"] = 100.0 * r["cumtime"] / total
        r["tot_pct"] = 100.0 * r["tottime"] / total
    top_tot = sorted(rows, key=lambda r: -r["tottime"])[:15]
    n_steps = res.stats.get("n_steps")
    calls = {}
    for r in own:
        calls[r["function"].split(".")[-1]] = calls.get(r["function"].split(".")[-1], 0) + r["ncalls"]
    derived = []
    if n_steps:
        derived.append(f"{1e6 * total / n_steps:.0f} us per internal step (profiled)")
        if calls.get("solve_step"):
            derived.append(f"{calls['solve_step'] / n_steps:.2f} collocation solves per internal "
                           f"step ({calls['solve_step']} solve_step calls)")
    if calls.get("coefficients") and calls.get("phi_functions") is not None:
        derived.append(f"step-coefficient cache: {calls['coefficients']} look-ups, "
                       f"{calls.get('phi_functions', 0)} phi_functions evaluations")
    if calls.get("advance"):
        derived.append(f"{1e6 * total / calls['advance']:.0f} us per advance() "
                       f"({calls['advance']} calls)")
    return {"total": total, "cpu_with_profiler": cpu_plain_est, "own": own[:20],
            "top_tottime": top_tot, "n_steps": n_steps, "n_modes": res.stats.get("n_modes"),
            "n_events": res.stats.get("n_events"), "n_outputs": res.time.size - 1,
            "derived": derived}


# ------------------------------------------------------------------------------ the run
def run(out_dir, cfg: Config | None = None, verbose: bool = True) -> dict:
    """Run the benchmark described by ``cfg``; write the report files into ``out_dir``."""
    from ...baselines import mol
    from ...baselines.volterra import simulate_volterra
    cfg = cfg or Config.full()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    log = Log(verbose)
    pinned = pin_blas_threads(1)
    load0 = os.getloadavg() if hasattr(os, "getloadavg") else None
    wall0, cpu0 = time.perf_counter(), time.process_time()

    scene = replace(Scene.builtin(cfg.scene), t_end=cfg.t_end)
    grid = output_grid(scene.t_end, scene.dt)
    mask = grid >= cfg.err_from - 1e-12
    pdict = scene.params.to_dict()
    R = dict(config=cfg.name, rows=[], notes=[])
    rows = R["rows"]

    def add(family, knob, value, vals, cpu, wall, nrep, against=None, **extra):
        """against: (reference, mask) of a run on another output grid"""
        r_, m_ = against or (ref, mask)
        e = rel_errors(vals, r_, m_) if r_ is not None else {}
        row = dict(family=family, knob=knob, value=value, cpu=cpu, wall=wall, repeats=nrep,
                   **e, **extra)
        rows.append(row)
        log(f"{family:<24} {knob}={fmt(value)}: err {fmt(row.get('err'))}, cpu {cpu:.3g} s")
        return row

    # --- reference ------------------------------------------------------------------------
    ref = None
    sref = replace(scene, tol=cfg.ref_tol)
    log(f"reference: core at tol {cfg.ref_tol:g}")
    c0, w0 = time.process_time(), time.perf_counter()
    ref_slider = sref.make_slider(**({} if cfg.ref_modes is None else {"n_modes": cfg.ref_modes}))
    ref_res = simulate(sref, slider=ref_slider)
    ref_cpu, ref_wall = time.process_time() - c0, time.perf_counter() - w0
    ref = ref_res.values
    kw = dict(cfg.ref_mol)
    log(f"cross-check: reference_mol {kw}")
    (mol_ref, mol_cpu, mol_wall, _) = timed(
        lambda: mol.simulate_mol(pdict, grid, h_F=scene.h_F, h_T=scene.h_T, **kw), 1, 0)
    cross = rel_errors(mol_ref, ref, mask)
    R["reference"] = dict(tol=cfg.ref_tol, n_modes=ref_res.stats.get("n_modes"),
                          n_steps=ref_res.stats.get("n_steps"), cpu=ref_cpu, wall=ref_wall,
                          mol=kw, mol_cpu=mol_cpu, mol_nfev=mol_ref.get("nfev"), cross=cross)
    log(f"reference vs reference_mol: {fmt(cross['err'])}")

    def measure(family, knob, value, fn, values, extra=lambda r: {}, repeats=None, against=None):
        """Time fn (skipped once the family had a run above cfg.cap; failures are rows)."""
        if any(r_["family"] == family and r_.get("cpu", 0.0) > cfg.cap for r_ in rows):
            R["notes"].append(f"{family} {knob} = {fmt(value)} skipped: an easier run took "
                              f"> {cfg.cap:g} s CPU")
            return None
        try:
            r, cpu, wall, nrep = timed(fn, cfg.repeats if repeats is None else repeats,
                                       cfg.budget)
        except Exception as e:  # a run that fails is reported, not fatal
            rows.append(dict(family=family, knob=knob, value=value, err=math.inf, cpu=math.nan,
                             note=f"failed: {type(e).__name__}: {e}"))
            R["notes"].append(f"{family} {knob} = {fmt(value)} failed: {type(e).__name__}: {e}")
            log(f"{family} {knob}={fmt(value)} failed: {e}")
            return None
        return add(family, knob, value, values(r), cpu, wall, nrep, against, **extra(r))

    core_stats = lambda r: {"n_steps": r.stats.get("n_steps"), "n_modes": r.stats.get("n_modes"),
                            "n_tail": r.stats.get("n_tail")}

    # --- the core over tol ------------------------------------------------------------------
    for tol in cfg.core_tols:
        sc = replace(scene, tol=tol)
        measure("core", "tol", tol, lambda: simulate(sc), lambda r: r.values, core_stats)

    # --- the core with outputs every cfg.coarse_dt: its steps are then not cut at the 0.05 grid,
    # so this is what the error control gives where the output grid does not set the steps
    # (the error against the reference at those points; not a target, a diagnosis of the
    # err~tol slope: docs/accuracy.md)
    sub = int(round(cfg.coarse_dt / scene.dt))
    coarse = ({k: np.asarray(v)[::sub] for k, v in ref.items()}, mask[::sub])
    for tol in cfg.core_tols:
        sc = replace(scene, tol=tol, dt=cfg.coarse_dt)
        measure(f"core, outputs every {cfg.coarse_dt:g}", "tol", tol, lambda: simulate(sc),
                lambda r: r.values, core_stats, against=coarse)

    # --- the core with dense output (SolverOptions.dense_output): outputs every 0.05 that do not
    # cut its steps (issue 18's err~tol target is measured on it)
    for tol in cfg.core_tols:
        sc = replace(scene, tol=tol)
        measure(DENSE, "tol", tol, lambda: simulate(sc, slider=sc.make_slider(dense_output=True)),
                lambda r: r.values, core_stats)

    # --- the same on the numpy reference of the stepper (baselines.numpy_stepper) ---------------
    from ...baselines.numpy_stepper import NumpyFrogSlider

    def reference_path(sc):
        return simulate(sc, slider=sc.make_slider(cls=NumpyFrogSlider))
    for tol in cfg.core_tols:
        sc = replace(scene, tol=tol)
        measure("core, numpy reference", "tol", tol, lambda: reference_path(sc),
                lambda r: r.values, core_stats)

    # --- a lean scene: only zdot and p asked for (build_fmu.py --scene); the mode count and the
    # error control then serve p alone -------------------------------------------------------
    for tol in cfg.core_tols:
        sc = replace(scene, tol=tol, outputs=("zdot", "p"))
        measure("core lean (zdot, p only)", "tol", tol, lambda: simulate(sc), lambda r: r.values,
                core_stats)

    # --- the core over the mode count (tol fixed) -------------------------------------------
    sc_m = replace(scene, tol=cfg.mode_tol)
    for M in cfg.mode_counts:
        measure(f"core modes (tol {cfg.mode_tol:g})", "n_modes", M,
                lambda: simulate(sc_m, slider=sc_m.make_slider(n_modes=M)), lambda r: r.values,
                core_stats)
    # the same without the tail states (the quasi-static tail: theta(1)'s slow convergence)
    for M in cfg.mode_counts:
        measure(f"core modes, quasi-static tail (tol {cfg.mode_tol:g})", "n_modes", M,
                lambda: simulate(sc_m, slider=sc_m.make_slider(n_modes=M, tail=False)),
                lambda r: r.values, core_stats)

    # --- the core with a capped internal step (observed order) ------------------------------
    sc_h = replace(scene, tol=1e-2)
    for H in cfg.fixed_h:
        sl = sc_h.make_slider(n_modes=cfg.fixed_h_modes)
        if not hasattr(sl, "_h_max"):
            R["notes"].append("fixed-step order check skipped: FrogSlider has no _h_max")
            break

        def go(H=H):
            sl = sc_h.make_slider(n_modes=cfg.fixed_h_modes)
            sl._h_max = H          # private: the largest internal step
            return simulate(sc_h, slider=sl)
        measure(f"core h_max (tol 1e-2, {cfg.fixed_h_modes} modes)", "h", H, go,
                lambda r: r.values, core_stats, repeats=1)

    # --- the FMU (in a child process) -------------------------------------------------------
    if cfg.fmu:
        log("FMU part: child process")
        fr = run_fmu_child(cfg, verbose)
        if "error" in fr:
            R["notes"].append(f"FMU part failed: {fr['error']}")
        R["notes"] += fr.get("notes", [])
        R["fmu_build_wall"] = fr.get("build_wall")
        for run_ in fr.get("runs", []):
            vals = {k: np.asarray(v) for k, v in run_["values"].items()}
            add("FMU (fmpy, comm 0.05)", "tol", run_["tol"], vals, run_["cpu"], run_["wall"],
                run_["repeats"], n_doStep=run_["n_doStep"])
        if "per_step" in fr:
            R["per_step"] = fr["per_step"]
            R["cold_start"] = fr.get("cold_start")
            R["si_experiment"] = fr.get("si_experiment")
        if "cold" in fr:
            R["fmu_cold"] = fr["cold"]
        if "phases" in fr:
            R["fmu_phases"] = fr["phases"]
            R["fmu_phase_tol"] = scene.tol
            R["fmu_phase_steps"] = grid.size - 1

    # --- method of lines under solve_ivp ----------------------------------------------------
    for scheme, grid_kw in cfg.mol_grids:
        grid_kw = dict(grid_kw)
        for method in cfg.mol_methods:
            for rtol in cfg.mol_rtols:
                measure(mol_family(method, scheme, grid_kw), "rtol", rtol,
                        lambda: mol.simulate_mol(
                            pdict, grid, h_F=scene.h_F, h_T=scene.h_T, method=method,
                            scheme=scheme, rtol=rtol, atol=rtol * cfg.mol_atol_factor, **grid_kw),
                        lambda r: r, lambda r: {"nfev": r.get("nfev")})

    # --- Volterra product quadrature --------------------------------------------------------
    for N in cfg.volterra_N:
        measure("Volterra (product trapezoid)", "N", N,
                lambda: simulate_volterra(scene.params, scene.t_end, N, h_F=scene.h_F,
                                          h_T=scene.h_T, t_eval=grid),
                lambda r: r, lambda r: {"h": r["h"]})

    # --- cost against tau_end -----------------------------------------------------------
    R["tau_end"] = []
    for T in cfg.tau_ends:
        row = {"tau_end": T}
        sc = replace(scene, t_end=T)
        _, row["core"], _, _ = timed(lambda: simulate(sc), min(cfg.repeats, 3), cfg.budget)
        if cfg.tau_end_mol:
            m, nb, tol_ = cfg.baseline
            g = output_grid(T, scene.dt)
            _, row["mol"], _, _ = timed(lambda: mol.simulate_mol(
                pdict, g, method=m, scheme="chebyshev", N=nb, rtol=tol_,
                atol=tol_ * cfg.mol_atol_factor), 1, 0)
        NV = int(round(cfg.tau_end_volterra_per_tau * T))
        _, row["volterra"], _, _ = timed(
            lambda: simulate_volterra(scene.params, T, NV), 1, 0)
        row["volterra_N"] = NV
        R["tau_end"].append(row)
        log(f"tau_end {T:g}: core {row['core']:.3g} s, volterra(N={NV}) {row['volterra']:.3g} s")

    # --- light plates (SPEC §10's default plate) ---------------------------------------------
    from .lightplates import light_plates
    R["light_plates"] = light_plates(scene.tol, cfg.repeats)
    log("light plates: " + ", ".join(f"{r['case']} {r['ratio']:.1f}x" for r in R["light_plates"]))

    # --- profile ------------------------------------------------------------------------
    if cfg.profile:
        log("profiling the core")
        R["profile"] = profile_core(scene, out_dir)

    R["machine"] = dict(python=platform.python_version(), numpy=np.__version__,
                        platform=platform.platform(), cpus=os.cpu_count(), load_start=load0,
                        load_end=os.getloadavg() if hasattr(os, "getloadavg") else None,
                        blas_pinned=pinned, git=_git_state(), kernel=_kernel_state())
    R["elapsed_wall"] = time.perf_counter() - wall0
    R["elapsed_cpu"] = time.process_time() - cpu0
    analyse(R, cfg)
    write_report(R, cfg, out_dir)
    return R


def cmd_bench(args) -> int:
    cfg = Config.quick() if args.quick else Config.full()
    if args.no_fmu:
        cfg.fmu = False
    R = run(Path(args.out), cfg, verbose=not args.silent)
    print_summary(R)
    out = Path(args.out)
    print(f"\nwrote {out / 'bench.md'}\nwrote {out / 'work_precision.png'}")
    return 0
