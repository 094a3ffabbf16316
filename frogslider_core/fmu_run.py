"""Run a scene through the built FMU with fmpy (the path `frogslider simulate --fmu` takes)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .scene import Input, Result, Scene, output_grid


def default_fmu_path() -> Path:
    return Path(__file__).resolve().parent.parent / "dist" / "FrogSlider.fmu"


def simulate_fmu_scene(scene: Scene, fmu: Path | None = None) -> Result:
    """The scene's run through the FMU: inputs set before each doStep (zero-order hold)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmu = Path(fmu or default_fmu_path())
    if not fmu.is_file():
        raise FileNotFoundError(f"{fmu} not found: build it with `python build_fmu.py`")
    if scene.friction is not None:
        raise ValueError("the FMU carries the Stribeck law only; this scene sets [friction]")
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    missing = [n for n in scene.outputs if n not in vr]
    if missing:
        raise ValueError(f"the FMU does not expose {missing}")
    unzipdir = extract(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="frogslider")
    hF, hT = Input("h_F", scene.h_F), Input("h_T", scene.h_T)
    grid = output_grid(scene.t_end, scene.dt)
    reals = [n for n in scene.outputs if n != "stuck"]
    values = {n: np.empty(grid.size) for n in scene.outputs}
    try:
        slave.instantiate()
        slave.setupExperiment(tolerance=scene.tol, startTime=0.0)
        slave.enterInitializationMode()
        params = scene.params.to_dict()
        slave.setReal([vr[k] for k in params], list(params.values()))
        slave.exitInitializationMode()

        def record(k, t):
            slave.setReal([vr["h_F"], vr["h_T"]], [hF.value(t), hT.value(t)])
            for n, x in zip(reals, slave.getReal([vr[n] for n in reals])):
                values[n][k] = x
            if "stuck" in values:
                values["stuck"][k] = slave.getBoolean([vr["stuck"]])[0]

        record(0, 0.0)
        for k in range(1, grid.size):
            t0, t1 = grid[k - 1], grid[k]
            cuts = [t0, *sorted(set(hF.breakpoints(t0, t1) + hT.breakpoints(t0, t1))), t1]
            for a, b in zip(cuts[:-1], cuts[1:]):
                slave.setReal([vr["h_F"], vr["h_T"]], [hF.value(a), hT.value(a)])
                slave.doStep(currentCommunicationPoint=a, communicationStepSize=b - a)
            record(k, t1)
        slave.terminate()
    finally:
        slave.freeInstance()
    return Result(grid, values, scene, {"fmu": str(fmu)})
