"""FrogSlider: the FMI calls mapped onto frogslider_core (SPEC §9), time tau.

The variables are declared in ``interface``; the plumbing (never raising, all-or-nothing calls,
FMU states) is ``fmi.slave``. A lean scene FMU (build_fmu.py --scene) carries resources/scene.json:
its parameters are fixed (not exposed) and only its outputs exist, so the core computes only those.
"""
from __future__ import annotations

import json
from pathlib import Path

from pythonfmu.default_experiment import DefaultExperiment

from . import interface as I
from ..fmi.slave import Slave
from ..frogslider_core import FrogSlider, Parameters, SolverOptions, __version__


def load_scene(resources):
    path = Path(resources or ".") / "scene.json"
    return json.loads(path.read_text()) if path.is_file() else None


class Model(Slave):
    MODEL = I.MODEL
    VARIABLES = I.VARIABLES
    version = __version__

    def __init__(self, **kwargs):
        self.scene = load_scene(kwargs.get("resources"))
        super().__init__(**kwargs)
        sc = self.scene
        self.description = I.DESCRIPTION + (f" - lean scene {sc['name']!r}" if sc else "")
        ex = dict(I.DEFAULT_EXPERIMENT)
        if sc:
            ex.update(stop_time=float(sc["t_end"]), step_size=float(sc["dt"]))
        self.default_experiment = DefaultExperiment(**ex)
        self._fixed = dict(sc["parameters"]) if sc else {}
        self._outputs_wanted = tuple(sc["outputs"]) if sc else tuple(
            v.name for v in self.VARIABLES if v.causality == "output")
        if sc and sc.get("tol"):
            self._tolerance = sc["tol"]

    def declared_variables(self):
        sc = self.scene
        if not sc:
            return self.VARIABLES
        return tuple(v for v in self.VARIABLES
                     if not (v.causality == "parameter" and v.name in sc["parameters"])
                     and not (v.causality == "output" and v.name not in sc["outputs"]))

    def setup_experiment(self, start_time, stop_time, tolerance):
        super().setup_experiment(start_time, stop_time, tolerance)
        if tolerance is None and self.scene and self.scene.get("tol"):
            self._tolerance = self.scene["tol"]

    def _parameters(self, values: dict) -> Parameters:
        p = dict(self._fixed)
        p.update({v.name: values[v.name] for v in self.variables if v.causality == "parameter"})
        return Parameters(**p)

    def check_parameters(self, values: dict) -> str | None:
        try:
            self._parameters(values)
        except ValueError as e:
            return str(e)
        return None

    def make_core(self, values: dict) -> FrogSlider:
        opts = {"outputs": self._outputs_wanted}
        if self._tolerance:
            opts["tol"] = self._tolerance
        return FrogSlider(self._parameters(values), options=SolverOptions(**opts))

    def advance(self, core: FrogSlider, dt: float) -> None:
        core.advance(dt, self.values["h_F"], self.values["h_T"])

    def fast_inputs(self, fast) -> bool:
        fast.h_F, fast.h_T = self.values["h_F"], self.values["h_T"]  # time in tau: dt_unit 1
        return True

    def outputs(self, core: FrogSlider) -> dict:
        return core.outputs(h_F=self.values["h_F"], which=self._outputs_wanted)
