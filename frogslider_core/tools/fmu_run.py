"""Run a scene through the built FMU with fmpy (the path `frogslider simulate --fmu` takes)."""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ..scene import Input, Result, Scene, held_intervals, output_grid


class FmuSlave:
    """One FMU instance under fmpy, set up at t = 0 and initialized: the one way the tools and
    the tests open an FMU slave. ``start``: values set in initialization mode (parameters,
    inputs); ``tolerance``: fmi2SetupExperiment's. ``s`` is the fmpy FMU2Slave, ``vr`` the value
    references by name, ``t`` the time of the next doStep."""

    def __init__(self, fmu, name: str, unzipdir: str | None = None, start: dict | None = None,
                 tolerance: float | None = None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipdir or extract(str(fmu)),
                           modelIdentifier=self.md.coSimulation.modelIdentifier,
                           instanceName=name)
        self.s.instantiate()
        self.s.setupExperiment(tolerance=tolerance, startTime=0.0)
        self.s.enterInitializationMode()
        if start:
            self.set(**start)
        self.s.exitInitializationMode()
        self.t = 0.0

    def set(self, **values) -> None:
        self.s.setReal([self.vr[k] for k in values], list(values.values()))

    def get(self, name: str) -> float:
        return self.s.getReal([self.vr[name]])[0]

    def reals(self, *names) -> dict:
        return dict(zip(names, self.s.getReal([self.vr[n] for n in names])))

    def get_bool(self, name: str) -> bool:
        return bool(self.s.getBoolean([self.vr[name]])[0])

    def step(self, h: float, t: float | None = None) -> None:
        """doStep from ``t`` (default: where the last one ended) by ``h``."""
        t = self.t if t is None else t
        self.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        self.t = t + h

    def free(self) -> None:
        self.s.terminate()
        self.s.freeInstance()


def default_fmu_path() -> Path:
    """dist/FrogSlider.fmu of the source tree (build_fmu.py's default output)."""
    return Path(__file__).resolve().parents[2] / "dist" / "FrogSlider.fmu"


def simulate_fmu_scene(scene: Scene, fmu: Path | None = None,
                       unzipdir: str | None = None) -> Result:
    """The scene's run through the FMU: inputs set before each doStep (zero-order hold).
    unzipdir: the FMU already extracted there (a sweep's worker extracts it once)."""
    from fmpy import read_model_description

    fmu = Path(fmu or default_fmu_path())
    if not fmu.is_file():
        raise FileNotFoundError(f"{fmu} not found: build it with `python build_fmu.py`")
    if not zipfile.is_zipfile(fmu):
        raise ValueError(f"{fmu}: not an FMU (not a zip archive)")
    if scene.friction is not None:
        raise ValueError("the FMU carries the Stribeck law only; this scene sets [friction]")
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    missing = [n for n in scene.outputs if n not in vr]
    if missing:
        raise ValueError(f"the FMU does not expose {missing}")
    hF, hT = Input("h_F", scene.h_F), Input("h_T", scene.h_T)
    grid = output_grid(scene.t_end, scene.dt)
    cuts, _, h_F, h_T, record, _ = held_intervals(grid, hF, hT)
    reals = [n for n in scene.outputs if n != "stuck"]
    vr_in, vr_out = [vr["h_F"], vr["h_T"]], [vr[n] for n in reals]
    values = {n: np.empty(grid.size) for n in scene.outputs}
    fs = FmuSlave(fmu, "frogslider", unzipdir=unzipdir, start=scene.params.to_dict(),
                  tolerance=scene.tol)
    slave = fs.s
    try:
        def record_row(k, t):
            slave.setReal(vr_in, [hF.value(t), hT.value(t)])  # friction, stuck: feedthrough
            for n, x in zip(reals, slave.getReal(vr_out)):
                values[n][k] = x
            if "stuck" in values:
                values["stuck"][k] = slave.getBoolean([vr["stuck"]])[0]

        record_row(0, 0.0)
        k = 0
        for i in range(cuts.size - 1):
            if i > 0 and not record[i - 1]:  # a recorded step has set this interval's inputs
                slave.setReal(vr_in, [h_F[i], h_T[i]])
            slave.doStep(currentCommunicationPoint=cuts[i],
                         communicationStepSize=cuts[i + 1] - cuts[i])
            if record[i]:
                k += 1
                record_row(k, cuts[i + 1])
    finally:
        fs.free()
    return Result(grid, values, scene, {"fmu": str(fmu)})
