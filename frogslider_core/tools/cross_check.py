"""The FMI Cross-Check tree of both FMUs (the rules of modelica/fmi-cross-check, as fmpy's
``fmpy.cross_check`` validates them): ``python build_fmu.py --cross-check DIR``.

The exporter's side, ``DIR/fmus/2.0/cs/<platform>/FrogSlider/<version>/<Model>/`` (linux64, and
win64 where the FMU carries win64 binaries): <Model>.fmu, <Model>_ref.opt, <Model>_in.csv,
<Model>_ref.csv and ReadMe.md. The importer's side, ``DIR/results/2.0/cs/linux64/FMPy/<fmpy
version>/FrogSlider/<version>/<Model>/``, is written by fmpy's own driver (``python -m
fmpy.cross_check --simulate``), run in a subprocess, unchanged but for its result plot
(``run_fmpy_driver``); then fmpy's two validators (``validate_test_fmu``,
``validate_cross_check_result``) check the tree. docs/compliance.md has the numbers.

Input semantics (read from fmpy/simulation.py and fmuCheck's fmi2_cs_sim.c): both importers set
each input to its value at the communication point t_k (fmpy interpolates the _in.csv rows
linearly), call fmi2DoStep(t_k, h), and read the outputs at t_k + h before setting the next
inputs. The FMU holds its inputs constant over a step (``FrogSlider.advance``: zero-order hold),
so a ramp reaches the core as a staircase, and the direct-feedthrough outputs (friction, stuck)
of row k+1 are those of the step's input u(t_k). The reference is made exactly so (``run_fmu``);
``run_core`` is the same sampled-input problem on the core alone, without the FMU, which the
ReadMe's accuracy and the test check the reference against.
"""
from __future__ import annotations

import csv
import importlib.util
import math
import os
import shutil
import subprocess
import sys
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import fmpy
import numpy as np
from fmpy import read_model_description
from fmpy.util import read_csv, validate_result

from .. import __version__
from ..model.parameters import OUTPUTS, Parameters
from ..model.si import OUTPUTS_SI, PlateSI
from ..solver.options import SolverOptions
from ..solver.stepper import FrogSlider
from .fmu_run import FmuSlave

TOOL = "FrogSlider"          # the exporting tool's name in the tree
IMPORTER = "FMPy"            # fmpy's driver names itself so
HOST = "linux64"             # where the importer's results are made
REL_TOL = 1e-10              # the reference run's tolerance (<Model>_ref.opt RelTol)
CHECK_TOL = 1e-11            # the core run the reference's accuracy is measured against
ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class CrossCheckScene:
    """One model's cross-check run: continuous piecewise-linear inputs (knots [[t, value], ...]
    per input, in the FMU's units), a communication grid 0, step, ..., stop, and what it
    exercises (ReadMe.md)."""

    model: str
    inputs: dict
    step: float
    stop: float
    time_unit: str
    outputs: tuple
    feedthrough: tuple   # the outputs that depend directly on an input (ModelStructure)
    exercises: str

    @property
    def grid(self) -> np.ndarray:
        """The communication points as fmpy's driver makes them (simulateCS): k * step (not a
        running sum) up to stop (math.isclose), a last shorter step to stop if it is no
        multiple of step."""
        t = [0.0]
        while not (t[-1] > self.stop or math.isclose(t[-1], self.stop)):
            nxt = len(t) * self.step
            t.append(self.stop if nxt > self.stop and not math.isclose(nxt, self.stop) else nxt)
        return np.array(t)

    def knot_table(self) -> tuple[np.ndarray, dict]:
        """The _in.csv rows: the union of the inputs' knots, each input exact on it (linear
        between its own knots)."""
        t = np.unique(np.concatenate([np.asarray(k, float)[:, 0] for k in self.inputs.values()]))
        return t, {n: np.interp(t, *np.asarray(k, float).T) for n, k in self.inputs.items()}


# fmpy's driver communicates at the FMU's DefaultExperiment stepSize (simulate_fmu ignores the
# step_size it is given for a co-simulation FMU), so each scene's step is its FMU's: 0.05 in tau,
# 0.05 t* in seconds for the SI FMU (fmu_src/FrogSliderSI/interface.py); checked in write_vendor.
# It also writes its times with '%g': a StopTime of more than 6 digits would look unreached.
_SI_STEP = round(0.05 * PlateSI().t_star, 9)
SCENES = {
    "FrogSlider": CrossCheckScene(
        "FrogSlider",
        {"h_F": [[0, 0], [3, 0], [8, 1.2], [14, 0.3], [18, 0.3], [24, -1.2], [36, -1.2],
                 [40, -0.6]],
         "h_T": [[0, 0], [2, 1], [25, 1], [35, 0.4], [40, 0.4]]},
        step=0.05, stop=40.0, time_unit="tau (non-dimensional time t/t*)", outputs=OUTPUTS,
        feedthrough=("friction", "stuck"),
        exercises=(
            "The default parameters (Bi = 5, gamma = 1.87, eps1 = 800, m0 = 0.14: the paper's "
            "self-excited case). The ambient temperature h_T rises from 0 to 1 over tau 0..2 "
            "while the drive h_F is 0: the plate, cold at first (p = 0), sticks while the "
            "pressure builds. h_F then ramps up (tau 3..8) and breaks the plate away when "
            "m0 h_F exceeds F_static p (tau ~5.8); the friction heat raises p and the plate "
            "sticks again (tau ~9.2, ~12) as h_F ramps down to 0.3. From tau 18 h_F ramps to "
            "-1.2: the plate breaks away backwards (tau ~21.9) and, while h_T falls from 1 to "
            "0.4 (tau 25..35), runs stick-slip cycles in reverse; h_F eases to -0.6 at the "
            "end.")),
    "FrogSliderSI": CrossCheckScene(
        "FrogSliderSI",
        {"F": [[0, 0], [51, 0], [136, 1.1e5], [238, 2.8e4], [306, 2.8e4], [408, -1.1e5],
               [612, -1.1e5], [678, -5.6e4]],
         "T_amb": [[0, 293.15], [34, 298.15], [425, 298.15], [595, 295.15], [678, 295.15]]},
        step=_SI_STEP, stop=678.0, time_unit="s", outputs=OUTPUTS_SI,
        feedthrough=("F_friction", "stuck"),
        exercises=(
            "The default plate (steel, 2 cm thick, 10 cm x 10 cm, 1.57 kg: t* = 16.95 s, "
            "eps1 = 1.2e10, a light plate whose slips are friction flashes of ~0.1 ms). The "
            "ambient temperature T_amb rises from T_ref = 293.15 K to 298.15 K over 0..34 s "
            "with no drive: the plate sticks while the contact pressure builds. The drive F "
            "ramps to 1.1e5 N (51..136 s) and breaks the plate away each time it exceeds the "
            "static friction (F_static P 2A): a flash heats the faces, raises P and sticks "
            "the plate again; F ramps down to 2.8e4 N (the plate stays stuck), then to "
            "-1.1e5 N (306..408 s): the flashes run backwards, and more of them while T_amb "
            "falls to 295.15 K (425..595 s) and the pressure with it; F eases to -5.6e4 N. "
            "On the grid the flashes show as jumps of x, P and T_face: every flash is over "
            "within its step, so v is 0 and stuck true at every communication point.")),
}


# ------------------------------------------------------------------ the two runs
def sampled_inputs(scene: CrossCheckScene, t_in: np.ndarray, u_in: dict) -> dict:
    """The inputs at the communication points, from the _in.csv rows (t_in, u_in), linearly
    interpolated as fmpy's Input does."""
    return {n: np.interp(scene.grid, t_in, u_in[n]) for n in scene.inputs}


def run_core(scene: CrossCheckScene, u: dict, tol: float) -> dict:
    """The core alone (no FMU) on the sampled inputs ``u`` (values at the grid points, held
    over each step), outputs read after each step with that step's input (row 0: after
    initialization). Names and units those of the FMU."""
    t = scene.grid
    if scene.model == "FrogSlider":
        params, h_F, h_T, dt = Parameters(), u["h_F"], u["h_T"], np.diff(t)
        to_fmu = dict
    else:
        plate = PlateSI()
        params = plate.parameters()
        h_F = np.array([plate.h_F(x) for x in u["F"]])
        h_T = np.array([plate.h_T(x) for x in u["T_amb"]])
        dt = np.array([plate.tau(x) for x in np.diff(t)])  # as the SI FMU maps each doStep
        to_fmu = plate.to_si
    slider = FrogSlider(params, options=SolverOptions(tol=tol))
    first = slider.outputs(h_F=h_F[0])
    rec = slider.advance_batch(dt, h_F[:-1], h_T[:-1], h_F_out=h_F[:-1])
    out = {n: np.concatenate([[float(first[n])], rec[n].astype(float)]) for n in OUTPUTS}
    return {"time": t, **{k: np.asarray(v, float) for k, v in to_fmu(out).items()}}


def run_fmu(fmu: Path, scene: CrossCheckScene, u: dict, tol: float) -> dict:
    """The FMU as the cross-check importers run it (inputs at t_k, doStep, outputs at t_k + h
    before the next inputs), at fmi2SetupExperiment tolerance ``tol``."""
    t = scene.grid
    fs = FmuSlave(fmu, "cross_check_reference", start={n: float(u[n][0]) for n in u},
                  tolerance=tol)
    kinds = {v.name: v.type for v in fs.md.modelVariables if v.causality == "output"}
    out = {n: np.empty(t.size) for n in scene.outputs}
    try:
        def read(k):
            for n in scene.outputs:
                out[n][k] = fs.get_bool(n) if kinds[n] == "Boolean" else fs.get(n)
        read(0)
        for k in range(t.size - 1):
            if k:
                fs.set(**{n: float(u[n][k]) for n in u})
            fs.step(t[k + 1] - t[k], t[k])
            read(k + 1)
    finally:
        fs.free()
    return {"time": t, **out}


def agreement(ref: dict, other: dict, names) -> dict:
    """Per output: max |ref - other| over the grid divided by the range of ref (for stuck: the
    number of samples that differ)."""
    res = {}
    for n in names:
        a, b = np.asarray(ref[n], float), np.asarray(other[n], float)
        if n == "stuck":
            res[n] = int(np.count_nonzero(a != b))
        else:
            span = float(a.max() - a.min()) or 1.0
            res[n] = float(np.max(np.abs(a - b)) / span)
    return res


# ------------------------------------------------------------------ files
def read_table(path: Path) -> dict:
    """A cross-check CSV, read by fmpy's reader, as {name: array}."""
    t = read_csv(path)
    return {n: t[n] for n in t.dtype.names}


def write_table(path: Path, table: dict) -> None:
    """time first; every float in full (repr) precision, Booleans as 0/1."""
    names = list(table)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(names)
        for row in zip(*(table[n] for n in names)):
            w.writerow([str(int(x)) if n == "stuck" else repr(float(x))
                        for n, x in zip(names, row)])


def model_dir(root: Path, platform: str, model: str) -> Path:
    return Path(root) / "fmus" / "2.0" / "cs" / platform / TOOL / __version__ / model


def result_dir(root: Path, model: str) -> Path:
    return (Path(root) / "results" / "2.0" / "cs" / HOST / IMPORTER / fmpy.__version__ / TOOL
            / __version__ / model)


def check_fmu(fmu: Path, scene: CrossCheckScene) -> list[str]:
    """What the tree needs of a built FMU; returns the platforms whose binaries it carries."""
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
    platforms = [p for p in ("linux64", "win64") if any(n.startswith(f"binaries/{p}/")
                                                        for n in names)]
    if HOST not in platforms:
        raise SystemExit(f"cross-check: {fmu} carries no {HOST} binary")
    if "documentation/index.html" not in names:
        raise SystemExit(f"cross-check: {fmu} has no documentation/index.html")
    ex = read_model_description(str(fmu)).defaultExperiment
    if ex is None or ex.stepSize is None or float(ex.stepSize) != scene.step:
        raise SystemExit(f"cross-check: {scene.model}'s DefaultExperiment stepSize "
                         f"{getattr(ex, 'stepSize', None)!r} is not the scene's step "
                         f"{scene.step!r}: fmpy's driver would communicate at the former")
    return platforms


def write_vendor(root: Path, fmu: Path, scene: CrossCheckScene) -> dict:
    """The model's vendor folders (every platform the FMU carries); returns the measurements."""
    model = scene.model
    platforms = check_fmu(fmu, scene)
    d = model_dir(root, HOST, model)
    d.mkdir(parents=True, exist_ok=True)
    shutil.copy2(fmu, d / f"{model}.fmu")
    (d / f"{model}_ref.opt").write_text(
        f"StartTime, 0.0\nStopTime, {scene.stop!r}\nStepSize, {scene.step!r}\n"
        f"RelTol, {REL_TOL!r}\n")
    t_in, u_in = scene.knot_table()
    write_table(d / f"{model}_in.csv", {"time": t_in, **u_in})
    # from the files as written: the _in.csv read back and sampled as fmpy does
    back = read_table(d / f"{model}_in.csv")
    u = sampled_inputs(scene, back["time"], back)
    t0 = time.perf_counter()
    write_table(d / f"{model}_ref.csv", run_fmu(d / f"{model}.fmu", scene, u, REL_TOL))
    m = {"seconds_ref": time.perf_counter() - t0, "platforms": platforms}
    ref = read_table(d / f"{model}_ref.csv")
    m["same_tol"] = agreement(ref, run_core(scene, u, REL_TOL), scene.outputs)
    t0 = time.perf_counter()
    m["check_tol"] = agreement(ref, run_core(scene, u, CHECK_TOL), scene.outputs)
    m["seconds_check"] = time.perf_counter() - t0
    m["default_tol"] = agreement(ref, run_core(scene, u, SolverOptions().tol), scene.outputs)
    m["self_outliers"] = float(validate_result(read_csv(d / f"{model}_ref.csv"),
                                               read_csv(d / f"{model}_ref.csv")))
    m.update(rows=int(ref["time"].size), ref_bytes=(d / f"{model}_ref.csv").stat().st_size,
             stick_transitions=stick_transitions(ref))
    (d / "ReadMe.md").write_text(readme(scene, m))
    for p in platforms:
        if p != HOST:  # the same FMU and files: the reference was computed on linux64
            shutil.copytree(d, model_dir(root, p, model), dirs_exist_ok=True)
    return m


def stick_transitions(ref: dict) -> list[float]:
    s = np.asarray(ref["stuck"]) != 0
    return [float(ref["time"][i + 1]) for i in np.flatnonzero(s[1:] != s[:-1])]


def _fmt(d: dict) -> str:
    return ", ".join(f"{n} {v}" if n == "stuck" else f"{n} {v:.1e}" for n, v in d.items())


def readme(scene: CrossCheckScene, m: dict) -> str:
    model = scene.model
    t_in, u_in = scene.knot_table()
    knots = "\n".join(f"| {t:g} | " + " | ".join(f"{u_in[n][i]:g}" for n in u_in) + " |"
                      for i, t in enumerate(t_in))
    trans = (f"`stuck` changes at t = {', '.join(f'{t:g}' for t in m['stick_transitions'])} "
             f"(in the reference)." if m["stick_transitions"] else
             "`stuck` is true at every communication point of the reference: each slip is over "
             "long before the step ends.")
    win = ("\nThe win64 folder holds the same FMU (it carries both binaries) and the same files; "
           "its reference was computed on linux64.\n" if "win64" in m["platforms"] else "")
    return f"""# {model} {__version__}: FMI Cross-Check test case

Made by `python build_fmu.py --cross-check DIR` (frogslider_core/tools/cross_check.py) from the
FrogSlider sources; FMI 2.0 co-simulation. Time unit: {scene.time_unit}. The FMU runs with its
default parameters; the _in.csv sets only its inputs.

## What the scene exercises
{scene.exercises}

The inputs are continuous piecewise-linear ramps (no step anywhere, so none on a communication
point: importers disagree on whether a step at t already holds at t). _in.csv holds their knots:

| time | {" | ".join(u_in)} |
|{"---|" * (1 + len(u_in))}
{knots}

{trans}

## How the reference was made
StepSize {scene.step!r}, StopTime {scene.stop!r} ({m["rows"]} rows, {m["ref_bytes"]} bytes).
The StepSize is the FMU's DefaultExperiment stepSize: fmpy's cross-check driver (fmpy 0.3.32)
communicates at that step for a co-simulation FMU whatever StepSize says, and it passes no
tolerance (the FMU then uses its default, 1e-6). The reference is the
FMU itself (this {model}.fmu, linux64 binary, under fmpy's FMU2Slave) at fmi2SetupExperiment
tolerance RelTol = {REL_TOL:g}, driven as the cross-check importers (fmpy's
`fmpy.cross_check`, fmuCheck) drive it: at each communication point t_k the inputs are set to the
_in.csv interpolated linearly at t_k, then fmi2DoStep(t_k, StepSize), then the outputs of row
k+1 are read before the next inputs are set. The FMU holds its inputs constant over a step
(zero-order hold), so the ramps act as staircases sampled at the communication points; the
direct-feedthrough outputs {" and ".join(f"`{n}`" for n in scene.feedthrough)} of a row are those of the input of the
step that ended there. An importer that interpolates inputs within a step, or sets the next inputs
before reading the outputs, solves a slightly different problem (the difference is of the order
of StepSize times the ramps' slopes).

## Accuracy
The reference against frogslider_core alone (no FMU, no CSV round trip of the outputs) fed the
same sampled inputs, max |difference| / range of the output over the run (for `stuck`: samples
that differ), measured when this file was written:
- core at the reference's tolerance {REL_TOL:g} (the FMU path: packing, FMI calls, CSV):
  {_fmt(m["same_tol"])};
- core at the tighter tolerance {CHECK_TOL:g} (an estimate of the reference's error):
  {_fmt(m["check_tol"])};
- core at the FMU's default tolerance 1e-06 (what an importer that passes no tolerance, as
  fmpy's cross-check driver, computes): {_fmt(m["default_tol"])}.

fmpy's comparison (fmpy.util.validate_result: a band of 10 % of each output's range around the
reference resampled on 1000 points; a result passes with less than 10 % of its samples outside)
finds {100 * m["self_outliers"]:.2g} % of this reference's own samples outside its band{_SPIKES if m["self_outliers"] else ""}.
{win}"""


_SPIKES = (" (single-sample spikes, the flashes, fall between the band's points and are cut "
           "off)")


# ------------------------------------------------------------------ the importer
def run_fmpy_driver() -> None:
    """fmpy's cross-check driver (``python -m fmpy.cross_check``) with this process's arguments.
    Its result plot needs plotly with kaleido (a headless Chrome) to write result.png; without
    kaleido it would raise after the first model's results, so the plot is drawn with
    matplotlib instead. Nothing else of the driver is changed."""
    import runpy

    if importlib.util.find_spec("kaleido") is None:
        import fmpy.cross_check.cross_check as driver
        driver.plot_result = _plot_result
    runpy.run_module("fmpy.cross_check", run_name="__main__", alter_sys=True)


def _plot_result(result, reference=None, filename=None, **_):
    from ..analysis.plotting import plt

    names = [n for n in result.dtype.names[1:]]
    fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(8, 1.6 * len(names)))
    for ax, n in zip(np.atleast_1d(axes), names):
        if reference is not None and n in reference.dtype.names:
            ax.plot(reference["time"], reference[n], "k-", lw=2.5, alpha=0.3, label="reference")
        ax.plot(result["time"], result[n], lw=1, label="result")
        ax.set_ylabel(n)
    np.atleast_1d(axes)[0].legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(filename, dpi=60)
    plt.close(fig)


def run_importer(root: Path) -> subprocess.CompletedProcess:
    """fmpy's driver on the host platform's FMUs: results under DIR/results, report DIR/report.html."""
    root = Path(root)
    cmd = [sys.executable, "-c",
           "from frogslider_core.tools.cross_check import run_fmpy_driver; run_fmpy_driver()",
           "--fmus_dir", str(root / "fmus"), "--result_dir", str(root / "results"),
           "--report", str(root / "report.html"), "--simulate",
           "--include", f"{os.sep}{HOST}{os.sep}"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    return subprocess.run(cmd, capture_output=True, text=True, env=env)


def validate(root: Path) -> tuple[list[str], list[Path], list[Path]]:
    """fmpy's validators on every model folder and every result folder of the tree:
    (problems, model folders, result folders)."""
    from fmpy.cross_check.validate_vendor_repo import (validate_cross_check_result,
                                                       validate_test_fmu)
    root = Path(root)
    models = sorted(p.parent for p in (root / "fmus").glob("2.0/cs/*/*/*/*/*.fmu"))
    results = sorted(p.parent for p in (root / "results").glob("2.0/cs/*/*/*/*/*/*/*_out.csv"))
    problems = [p for d in models for p in validate_test_fmu(str(d))]
    problems += [p for d in results for p in validate_cross_check_result(str(d))]
    return problems, models, results


def check_result(root: Path, scene: CrossCheckScene) -> tuple[list[str], dict]:
    """fmpy's result of one model against its reference: (problems, measurements)."""
    r = result_dir(root, scene.model)
    if not (r / "passed").is_file():
        found = sorted(os.listdir(r)) if r.is_dir() else "no folder"
        return [f"{r}: fmpy's result is not 'passed' ({found})"], {}
    out_csv = r / f"{scene.model}_out.csv"
    ref_csv = model_dir(root, HOST, scene.model) / f"{scene.model}_ref.csv"
    out, ref = read_table(out_csv), read_table(ref_csv)
    # fmpy writes its _out.csv with '%g' (6 significant digits), its times too
    if out["time"].shape != ref["time"].shape or \
            np.max(np.abs(out["time"] - ref["time"])) > 1e-5 * scene.stop:
        return [f"{r}: fmpy's result is not on the reference's grid"], {}
    return [], {"fmpy_vs_ref": agreement(ref, out, scene.outputs),
                "fmpy_outliers": float(validate_result(read_csv(out_csv), read_csv(ref_csv)))}


def check_target(root: Path) -> None:
    """The tree goes into a new (or empty) folder: an old tree's results would be validated
    with the new."""
    root = Path(root)
    if root.exists() and (not root.is_dir() or any(root.iterdir())):
        raise SystemExit(f"cross-check: {root} exists and is not an empty folder: give a new "
                         f"one (an old tree's results would be validated with the new)")


def write(root: Path, fmus: dict) -> dict:
    """The whole tree for ``fmus`` ({model: built .fmu}); raises SystemExit naming the problems
    if a validator reports one or an importer's result is not 'passed'."""
    root = Path(root)
    check_target(root)
    t0 = time.perf_counter()
    models = {m: write_vendor(root, Path(f), SCENES[m]) for m, f in fmus.items()}
    t1 = time.perf_counter()
    proc = run_importer(root)
    if proc.returncode != 0:
        raise SystemExit(f"cross-check: fmpy's driver failed ({proc.returncode}):\n"
                         f"{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}")
    t2 = time.perf_counter()
    problems, model_dirs, result_dirs = validate(root)
    for m in fmus:
        more, measured = check_result(root, SCENES[m])
        problems += more
        models[m].update(measured)
    if problems:
        raise SystemExit("cross-check: " + "\n".join(problems))
    size = sum(p.stat().st_size for p in root.rglob("*") if p.is_file())
    return {"models": models, "validated": (len(model_dirs), len(result_dirs)), "bytes": size,
            "seconds_vendor": t1 - t0, "seconds_importer": t2 - t1}


def report(summary: dict) -> str:
    """What ``write`` measured, as lines for the terminal."""
    n_models, n_results = summary["validated"]
    lines = [f"cross-check tree: {n_models} test FMU folders and {n_results} importer results, "
             f"0 problems (fmpy.cross_check validators); {summary['bytes'] / 1e6:.1f} MB; "
             f"vendor side {summary['seconds_vendor']:.1f} s, fmpy's driver "
             f"{summary['seconds_importer']:.1f} s"]
    for m, s in summary["models"].items():
        lines += [f"{m}: {s['rows']} rows, ref {s['ref_bytes']} bytes, platforms "
                  f"{' '.join(s['platforms'])}; ref run {s['seconds_ref']:.1f} s, core at "
                  f"{CHECK_TOL:g} {s['seconds_check']:.1f} s",
                  f"  ref vs core at tol {REL_TOL:g}: {_fmt(s['same_tol'])}",
                  f"  ref vs core at tol {CHECK_TOL:g}: {_fmt(s['check_tol'])}",
                  f"  fmpy's result vs ref: {_fmt(s['fmpy_vs_ref'])}; outside fmpy's band: "
                  f"{100 * s['fmpy_outliers']:.2g} % of samples (the ref itself: "
                  f"{100 * s['self_outliers']:.2g} %)"]
    return "\n".join(lines)
