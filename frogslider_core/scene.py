"""Scenes: parameters + input histories + output grid, run in batch by ``simulate``.

Inputs are constants, piecewise-constant tables [[tau_0, v_0], [tau_1, v_1], ...] (value v_i from
tau_i on; before tau_0 the value is 0, as h_T(0-) = 0 in SPEC §3) or callables of tau, which are
held constant over each output interval (zero-order hold, as a co-simulation master would).
Scenes load from TOML files (stdlib ``tomllib``). ``dense_output = true`` runs each stretch of
constant inputs as one, its outputs from the steps that pass them (``SolverOptions.dense_output``:
the error then follows tol; by default every output interval ends a step, as an FMU's doSteps).

SI scenes. A ``[parameters_si]`` table (instead of ``[parameters]``) gives the plate in SI units:
the ``model.si.PlateSI`` names of SPEC §10 (L, E, nu, alpha_th, k_th, a_th, h_c, M, A, T_ref, f_c,
f_s, v_s [m/s], f_v [s/m], x0 [m], and optionally the internal scale T0 [K]); missing ones take the
SPEC §10 defaults. Such a scene is SI throughout: its inputs are ``F`` [N] and ``T_amb`` [K]
(constants or tables [[t_s, value], ...] with times in seconds; defaults the SI FMU's start values
F = 9.31e4 N, T_amb = T_ref + 5 K), its grid is ``t_end_s``/``dt_s`` in seconds (defaults: 20 t*
and 0.05 t*, the paper's tau grid), and h_F/h_T/t_end/dt may not appear. ``PlateSI`` maps it to
the tau scene the core runs (m0 = 1, h_F = F/(2 A P*), h_T = (T_amb - T_ref)/T0, tau = t/t*);
``Result.to_si()`` maps the outputs back (SPEC §10 names, time in seconds)::

    name = "si_plate"
    t_end_s = 340.0
    dt_s = 0.85
    [parameters_si]
    M = 1.57
    h_c = 10500.0
    [inputs]
    F = 9.31e4
    T_amb = [[0.0, 298.15], [170.0, 295.0]]
"""
from __future__ import annotations

import csv
import math
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Callable

import numpy as np

from .model.friction import make_law
from .model.parameters import OUTPUTS, Parameters
from .model.si import PlateSI
from .model.validation import check_finite, check_positive
from .solver.options import SolverOptions
from .solver.stepper import FrogSlider


MAX_POINTS = 1e7  # output points of one scene (its arrays are held in memory)
_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]*")


class Input:
    """A zero-order-hold input history h(tau)."""

    def __init__(self, name: str, spec):
        self.name = name
        self.fn: Callable[[float], float] | None = None
        self.times = np.array([0.0])
        self.values = np.array([1.0])
        if callable(spec):
            self.fn = spec
        elif isinstance(spec, (int, float)):
            self.values = np.array([check_finite(name, spec)])
        else:
            try:
                table = np.array(spec, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"{name}: expected a number, a table [[tau, value], ...] or a "
                                 f"callable, got {spec!r}") from None
            if table.ndim != 2 or table.shape[1] != 2 or table.shape[0] < 1:
                raise ValueError(f"{name}: a table must be a list of [tau, value] pairs")
            if not np.all(np.isfinite(table)):
                raise ValueError(f"{name}: table entries must be finite")
            if np.any(np.diff(table[:, 0]) <= 0):
                raise ValueError(f"{name}: table times must increase strictly")
            self.times, self.values = table[:, 0], table[:, 1]

    def value(self, t: float) -> float:
        """The value held from t on."""
        if self.fn is not None:
            return check_finite(f"{self.name}({t!r})", self.fn(t))
        k = np.searchsorted(self.times, t, side="right") - 1
        return float(self.values[k]) if k >= 0 else 0.0

    def at(self, ts: np.ndarray) -> np.ndarray:
        """``value`` at each of ``ts``."""
        if self.fn is not None:
            return np.array([self.value(float(t)) for t in ts])
        k = np.searchsorted(self.times, ts, side="right") - 1
        return np.where(k >= 0, self.values[np.maximum(k, 0)], 0.0)

    def breakpoints(self, t0: float, t1: float) -> list[float]:
        if self.fn is not None:
            return []
        return [float(t) for t in self.times if t0 < t < t1]


@dataclass
class Scene:
    """A batch run: what ``frogslider simulate`` and ``build_fmu.py --scene`` read."""

    params: Parameters = field(default_factory=Parameters)
    h_F: object = 1.0
    h_T: object = 1.0
    t_end: float = 20.0
    dt: float = 0.05
    tol: float = 1e-6
    outputs: tuple = OUTPUTS
    friction: dict | None = None
    name: str = "scene"
    si: PlateSI | None = None       # the SI plate an SI scene was mapped from (``Result.to_si``)
    dense_output: bool = False      # SolverOptions.dense_output: the grid does not cut the steps

    def __post_init__(self):
        self.t_end = check_positive("t_end", self.t_end)
        self.dt = check_positive("dt", self.dt)
        n = self.t_end / self.dt
        if n > MAX_POINTS:
            raise ValueError(f"t_end / dt = {n:.3g} output points: at most {MAX_POINTS:g} "
                             f"(t_end = {self.t_end!r}, dt = {self.dt!r})")
        if abs(round(n) - n) > 1e-9 * max(1.0, n):
            raise ValueError(f"dt = {self.dt!r} does not divide t_end = {self.t_end!r} "
                             f"(t_end / dt = {n!r}): the last output step would be shorter")
        if not isinstance(self.name, str) or not _NAME.fullmatch(self.name):
            raise ValueError(f"scene name {self.name!r}: letters, digits, '_', '-', '.' only, "
                             f"not starting with '.' (it names the output files)")
        unknown = [o for o in self.outputs if o not in OUTPUTS]
        if unknown:
            raise ValueError(f"unknown output(s) {unknown}; known: {list(OUTPUTS)}")
        self.outputs = tuple(self.outputs)
        if not isinstance(self.dense_output, bool):
            raise ValueError(f"dense_output must be true or false, got {self.dense_output!r}")

    @classmethod
    def from_dict(cls, d: dict) -> "Scene":
        d = dict(d)
        if "parameters_si" in d:
            return cls._from_si_dict(d)
        known = {"name", "t_end", "dt", "tol", "outputs", "parameters", "inputs", "friction",
                 "dense_output"}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"scene: unknown key(s) {sorted(unknown)}; known: {sorted(known)}")
        inputs = d.pop("inputs", {})
        bad = set(inputs) - {"h_F", "h_T"}
        if bad:
            raise ValueError(f"scene: unknown input(s) {sorted(bad)}; known: h_F, h_T")
        return cls(params=Parameters.from_dict(d.pop("parameters", {})),
                   h_F=inputs.get("h_F", 1.0), h_T=inputs.get("h_T", 1.0), **d)

    @classmethod
    def _from_si_dict(cls, d: dict) -> "Scene":
        """An SI scene (see the module docstring), mapped through ``PlateSI``."""
        known = {"name", "t_end_s", "dt_s", "tol", "outputs", "parameters_si", "inputs",
                 "friction", "dense_output"}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"SI scene ([parameters_si]): unknown key(s) {sorted(unknown)}; "
                             f"known: {sorted(known)} (times in seconds: t_end_s, dt_s)")
        plate = PlateSI.from_dict(d.pop("parameters_si"))
        inputs = dict(d.pop("inputs", {}))
        bad = set(inputs) - {"F", "T_amb"}
        if bad:
            raise ValueError(f"SI scene: unknown input(s) {sorted(bad)}; known: F [N], T_amb [K]")

        def mapped(name, spec, fn):
            if isinstance(spec, (int, float)):
                return fn(spec)
            try:
                rows = [(float(t), float(v)) for t, v in spec]
            except (TypeError, ValueError):
                raise ValueError(f"{name}: expected a number or a table [[t_s, value], ...], "
                                 f"got {spec!r}") from None
            return [[plate.tau(t), fn(v)] for t, v in rows]

        h_F = mapped("F", inputs.get("F", 9.31e4), plate.h_F)
        h_T = mapped("T_amb", inputs.get("T_amb", plate.T_ref + 5.0), plate.h_T)
        t_end = plate.tau(check_positive("t_end_s", d.pop("t_end_s", plate.t(20.0))))
        dt = plate.tau(check_positive("dt_s", d.pop("dt_s", plate.t(0.05))))
        return cls(params=plate.parameters(), h_F=h_F, h_T=h_T, t_end=t_end, dt=dt, si=plate,
                   **d)

    @classmethod
    def load(cls, path) -> "Scene":
        """A scene from a TOML file; errors name the file."""
        try:
            return cls.from_dict(scene_data(path))
        except (ValueError, TypeError) as e:
            raise ValueError(f"{path}: {e}") from None

    @classmethod
    def builtin(cls, name: str) -> "Scene":
        """A scene shipped with the package (``paper_eps400``, ``paper_eps586``, ``paper_eps800``)."""
        return cls.from_dict(scene_data(name, builtin=True))

    def make_slider(self, cls=FrogSlider, **options) -> FrogSlider:
        """The solver of this scene (``cls``: FrogSlider, or a reference stepper of baselines/)."""
        law = make_law(self.friction) if self.friction is not None else None
        options = {"dense_output": self.dense_output, **options}
        return cls(self.params, law=law,
                   options=SolverOptions(tol=self.tol, outputs=self.outputs, **options))


def scene_data(source, builtin: bool = False) -> dict:
    """The raw table of a scene (what ``Scene.from_dict`` takes): a TOML file, or with
    ``builtin`` a scene shipped with the package; ``name`` defaults to the file's stem."""
    if builtin:
        files = resources.files("frogslider_core") / "scenes"
        path = files / f"{source}.toml"
        if not path.is_file():
            names = sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))
            raise ValueError(f"no built-in scene {source!r}; available: {names}")
        with path.open("rb") as fh:
            data = tomllib.load(fh)
        data.setdefault("name", source)
        return data
    try:
        with open(source, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"not valid TOML: {e}") from None
    data.setdefault("name", Path(source).stem)
    return data


@dataclass
class Result:
    time: np.ndarray
    values: dict
    scene: Scene
    stats: dict

    def __getitem__(self, key):
        return self.time if key == "time" else self.values[key]

    def to_si(self) -> dict:
        """An SI scene's result in SI (SPEC §10 names): {"time": seconds, "v": ..., ...}."""
        plate = self.scene.si
        if plate is None:
            raise ValueError(f"scene {self.scene.name!r} is not an SI scene ([parameters_si])")
        out = {"time": plate.t(self.time)}
        out.update(plate.to_si(self.values))
        return out

    def to_csv(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        names = list(self.values)
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["time", *names])
            for k, t in enumerate(self.time):
                w.writerow([repr(float(t)), *(repr(float(self.values[n][k])) for n in names)])
        return path


def output_grid(t_end: float, dt: float) -> np.ndarray:
    n = int(math.floor(t_end / dt + 1e-9))
    grid = dt * np.arange(n + 1)
    return grid if math.isclose(grid[-1], t_end, rel_tol=1e-12) else np.append(grid, t_end)


def held_intervals(grid: np.ndarray, hF: Input, hT: Input):
    """The output grid cut at the tables' breakpoints: (cuts, dt, h_F, h_T, record, h_F_out) for
    ``FrogSlider.advance_batch``; record marks the intervals that end on a grid point."""
    inside = hF.breakpoints(grid[0], grid[-1]) + hT.breakpoints(grid[0], grid[-1])
    cuts = np.union1d(grid, inside) if inside else grid
    ends = cuts[1:]
    record = np.isin(ends, grid) if inside else np.ones(ends.size, dtype=bool)
    return cuts, np.diff(cuts), hF.at(cuts[:-1]), hT.at(cuts[:-1]), record, hF.at(ends)


def simulate(scene: Scene, slider: FrogSlider | None = None, progress=None) -> Result:
    """Run ``scene`` on the core; outputs on the grid 0, dt, ..., t_end (SPEC §9 names).

    The held-input intervals go to ``FrogSlider.advance_batch`` in chunks of up to 2000 output
    steps, or ~50 chunks when ``progress`` is given (``progress(k, n)`` after each, k of n done).
    """
    slider = slider or scene.make_slider()
    hF, hT = Input("h_F", scene.h_F), Input("h_T", scene.h_T)
    grid = output_grid(scene.t_end, scene.dt)
    values = {name: np.empty(grid.size) for name in scene.outputs}
    out = slider.outputs(h_F=hF.value(grid[0]), which=scene.outputs)
    for name in scene.outputs:
        values[name][0] = out[name]
    _, dt, h_F, h_T, record, h_F_out = held_intervals(grid, hF, hT)
    n = grid.size - 1
    ends = np.flatnonzero(record) + 1  # interval index just past grid point k (k = 1..n)
    # chunks: progress reports, and a Ctrl-C is seen between them (not inside compiled code)
    chunk = max(1, n // 50) if progress is not None else min(max(1, n), 2000)
    for k0 in range(0, n, chunk):
        k1 = min(n, k0 + chunk)
        i0, i1 = (ends[k0 - 1] if k0 else 0), ends[k1 - 1]
        rec = slider.advance_batch(dt[i0:i1], h_F[i0:i1], h_T[i0:i1], record[i0:i1],
                                   h_F_out[i0:i1], which=scene.outputs)
        for name in scene.outputs:
            values[name][k0 + 1:k1 + 1] = rec[name]
        if progress is not None:
            progress(k1, n)
    return Result(grid, values, scene, slider.stats())
