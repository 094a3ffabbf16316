"""The design of a sweep: a TOML file (docs/sweeps.md) -> the scene, the points, the metrics.

    name = "eps"                  # DIR/eps.csv, DIR/eps.png
    scene = "paper_eps800"        # a built-in scene or a scene file (relative to the design)
    window = [1.0, 20.0]          # the metrics' window, in the scene's time unit (tau; SI: s)
    metrics = ["max:zdot", "stuck_fraction"]
    [set]                         # fixed values for every point (optional)
    [vary]                        # a full grid: lists, {linspace=[a,b,n]}, {logspace=[a,b,n]}
    [sample]                      # or quasi-random points: n, method, bounds, seed, log

Names that can be set or varied: the scene's parameters (tau scenes: Parameters, SPEC §9; SI
scenes: PlateSI, SPEC §10), the levels of its inputs (h_F, h_T; SI: F, T_amb; the scene's input
must then be a constant) and ``tol``. The run of every point ends at the window's end.
"""
from __future__ import annotations

import copy
import itertools
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..model.parameters import Parameters
from ..model.si import PlateSI
from ..scene import Scene, scene_data
from .metrics import parse_metrics

KEYS = {"name", "scene", "window", "metrics", "set", "vary", "sample"}
SAMPLE_KEYS = {"n", "method", "bounds", "seed", "log"}


@dataclass
class Design:
    """A parsed design: ``points`` (design order) of {name: value}, ``scene`` the raw scene table
    every point starts from."""

    name: str
    scene: dict
    window: tuple[float, float]
    metrics: list[str]
    points: list[dict]
    varied: list[str]
    fixed: dict = field(default_factory=dict)
    grid: dict | None = None      # {name: values} of a [vary] grid (the plot's axes)
    si: bool = False

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, path) -> "Design":
        """A design from a TOML file; errors name the file. A scene file is looked up next to it."""
        path = Path(path)
        try:
            with path.open("rb") as fh:
                data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{path}: not valid TOML: {e}") from None
        data.setdefault("name", path.stem)
        try:
            return cls.from_dict(data, base=path.parent)
        except (ValueError, TypeError) as e:
            raise ValueError(f"{path}: {e}") from None

    @classmethod
    def from_dict(cls, d: dict, base=".") -> "Design":
        unknown = set(d) - KEYS
        if unknown:
            raise ValueError(f"design: unknown key(s) {sorted(unknown)}; known: {sorted(KEYS)}")
        for key in ("scene", "window", "metrics"):
            if key not in d:
                raise ValueError(f"design: missing {key!r}")
        name = d.get("name", "sweep")
        if not isinstance(name, str) or not name or name.startswith(".") or "/" in name:
            raise ValueError(f"design name {name!r}: it names DIR/<name>.csv")
        scene = _scene_table(d["scene"], Path(base))
        si = "parameters_si" in scene
        window = _window(d["window"])
        metrics = parse_metrics(d["metrics"], si=si)
        settable = _settable(scene)
        fixed = _numbers("set", d.get("set", {}), settable)
        if ("vary" in d) == ("sample" in d):
            raise ValueError("design: give either [vary] (a grid) or [sample] (quasi-random "
                             "points)")
        if "vary" in d:
            grid = _grid(d["vary"], settable)
            names = list(grid)
            points = [dict(zip(names, vals)) for vals in itertools.product(*grid.values())]
        else:
            grid = None
            names, points = _sample(d["sample"], settable)
        both = sorted(set(fixed) & set(names))
        if both:
            raise ValueError(f"design: {both} both in [set] and varied")
        for k in [*fixed, *names]:
            if k in ("h_F", "h_T", "F", "T_amb") and not isinstance(
                    scene.get("inputs", {}).get(k, 0.0), (int, float)):
                raise ValueError(f"design: input {k} is a table in the scene; only a constant "
                                 f"input's level can be set or varied")
        design = cls(name=name, scene=scene, window=window, metrics=metrics, points=points,
                     varied=names, fixed=fixed, grid=grid, si=si)
        design.make_scene({})  # the scene itself (with [set], to the window's end) must load
        return design

    # ------------------------------------------------------------------ points
    def scene_table(self, point: dict) -> dict:
        """The scene table of one point: [set] and the point's values put in, run to the window's
        end."""
        return point_scene_table(self.scene, {**self.fixed, **point}, self.window[1])

    def make_scene(self, point: dict) -> Scene:
        return Scene.from_dict(self.scene_table(point))

    def spec(self, fmu_sha: str | None = None) -> dict:
        """What every point's computation (``point.evaluate``) needs besides the point; fmu_sha:
        the sha256 of the FMU's bytes for FMU points."""
        return {"scene": self.scene, "fixed": self.fixed, "window": list(self.window),
                "metrics": self.metrics, "si": self.si, "fmu_sha": fmu_sha}


def point_scene_table(scene: dict, values: dict, t_end: float) -> dict:
    """``scene`` with ``values`` (parameters, input levels, tol) put in and t_end (SI: t_end_s)
    set; the values are checked by ``Scene.from_dict``, not here."""
    data = copy.deepcopy(scene)
    si = "parameters_si" in data
    params = data.setdefault("parameters_si" if si else "parameters", {})
    inputs = data.setdefault("inputs", {})
    for k, v in values.items():
        if k == "tol":
            data["tol"] = v
        elif k in ("F", "T_amb", "h_F", "h_T"):
            inputs[k] = v
        else:
            params[k] = v
    data["t_end_s" if si else "t_end"] = t_end
    return data


def _scene_table(spec, base: Path) -> dict:
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"scene must be a built-in scene's name or a scene file, got {spec!r}")
    path = Path(spec) if Path(spec).is_absolute() else base / spec
    if spec.endswith(".toml") or path.is_file():
        if not path.is_file():
            raise ValueError(f"scene file {str(path)!r} not found")
        try:
            return scene_data(path)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None
    return scene_data(spec, builtin=True)


def _settable(scene: dict) -> set[str]:
    if "parameters_si" in scene:
        return {f.name for f in fields(PlateSI)} | {"F", "T_amb", "tol"}
    return {f.name for f in fields(Parameters)} | {"h_F", "h_T", "tol"}


def _number(what: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{what}: expected a number, got {v!r}")
    return float(v)


def _numbers(table: str, d, settable) -> dict:
    if not isinstance(d, dict):
        raise ValueError(f"[{table}] must be a table of name = value")
    unknown = set(d) - settable
    if unknown:
        raise ValueError(f"[{table}]: unknown name(s) {sorted(unknown)}; this scene takes: "
                         f"{sorted(settable)}")
    return {k: _number(f"[{table}] {k}", v) for k, v in d.items()}


def _window(w) -> tuple[float, float]:
    if not isinstance(w, list) or len(w) != 2:
        raise ValueError(f"window must be [start, end], got {w!r}")
    t0, t1 = (_number("window", x) for x in w)
    if not (math.isfinite(t0) and math.isfinite(t1) and 0.0 <= t0 < t1):
        raise ValueError(f"window must have 0 <= start < end, got {w!r}")
    return t0, t1


def _known(names, settable, where: str) -> None:
    """Every name is a parameter or input level the scene takes, else one message naming them."""
    unknown = set(names) - settable
    if unknown:
        raise ValueError(f"{where}: unknown name(s) {sorted(unknown)}; this scene takes: "
                         f"{sorted(settable)}")


def _grid(vary, settable) -> dict:
    """[vary] -> {name: [values]} in the file's order."""
    if not isinstance(vary, dict) or not vary:
        raise ValueError("[vary] must name at least one parameter")
    _known(vary, settable, "[vary]")
    grid = {}
    for k, spec in vary.items():
        if isinstance(spec, list):
            vals = [_number(f"[vary] {k}", v) for v in spec]
        elif isinstance(spec, dict) and len(spec) == 1 and set(spec) <= {"linspace", "logspace"}:
            (kind, args), = spec.items()
            if not (isinstance(args, list) and len(args) == 3 and isinstance(args[2], int)
                    and not isinstance(args[2], bool) and args[2] >= 1):
                raise ValueError(f"[vary] {k}: {kind} = [a, b, n] with an integer n >= 1, "
                                 f"got {args!r}")
            a, b = _number(f"[vary] {k}", args[0]), _number(f"[vary] {k}", args[1])
            if kind == "logspace" and not (a > 0.0 and b > 0.0):
                raise ValueError(f"[vary] {k}: logspace needs a, b > 0 (the end values), got "
                                 f"{args!r}")
            fn = np.linspace if kind == "linspace" else np.geomspace
            vals = [float(x) for x in fn(a, b, args[2])]
        else:
            raise ValueError(f"[vary] {k}: expected a list of numbers, {{linspace = [a, b, n]}} "
                             f"or {{logspace = [a, b, n]}}, got {spec!r}")
        if not vals:
            raise ValueError(f"[vary] {k}: no values")
        grid[k] = vals
    return grid


def _sample(s, settable) -> tuple[list[str], list[dict]]:
    """[sample] -> scipy.stats.qmc points scaled to the bounds (in log10 for names in ``log``)."""
    from scipy.stats import qmc

    if not isinstance(s, dict):
        raise ValueError("[sample] must be a table: n, method, bounds, seed, log")
    unknown = set(s) - SAMPLE_KEYS
    if unknown:
        raise ValueError(f"[sample]: unknown key(s) {sorted(unknown)}; known: "
                         f"{sorted(SAMPLE_KEYS)}")
    n, method, seed = s.get("n"), s.get("method", "sobol"), s.get("seed", 0)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"[sample] n must be an integer >= 1, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"[sample] seed must be an integer >= 0, got {seed!r}")
    bounds = s.get("bounds")
    if not isinstance(bounds, dict) or not bounds:
        raise ValueError("[sample] bounds must be a table name = [low, high]")
    _known(bounds, settable, "[sample] bounds")
    log = s.get("log", [])
    if not isinstance(log, list) or set(log) - set(bounds):
        raise ValueError(f"[sample] log must list names of bounds, got {log!r}")
    names, lo, hi = list(bounds), [], []
    for k in names:
        b = bounds[k]
        if not (isinstance(b, list) and len(b) == 2):
            raise ValueError(f"[sample] bounds {k}: expected [low, high], got {b!r}")
        a, c = _number(f"[sample] bounds {k}", b[0]), _number(f"[sample] bounds {k}", b[1])
        if not a < c or (k in log and a <= 0.0):
            raise ValueError(f"[sample] bounds {k}: need low < high (> 0 for log), got {b!r}")
        lo.append(math.log10(a) if k in log else a)
        hi.append(math.log10(c) if k in log else c)
    if method == "sobol":
        engine = qmc.Sobol(d=len(names), scramble=True, seed=seed)
    elif method == "lhs":
        engine = qmc.LatinHypercube(d=len(names), seed=seed)
    else:
        raise ValueError(f"[sample] method must be 'sobol' or 'lhs', got {method!r}")
    import warnings
    with warnings.catch_warnings():  # Sobol's balance wants n = 2^k: documented, not an error
        warnings.simplefilter("ignore", UserWarning)
        unit = engine.random(n)
    x = qmc.scale(unit, lo, hi)
    points = [{k: float(10.0 ** v if k in log else v) for k, v in zip(names, row)} for row in x]
    return names, points
