"""Run a scene through the built FMU with fmpy (the path `frogslider simulate --fmu` takes)."""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ..scene import Input, Result, Scene, held_intervals, output_grid


def default_fmu_path() -> Path:
    return Path(__file__).resolve().parent.parent / "dist" / "FrogSlider.fmu"


def simulate_fmu_scene(scene: Scene, fmu: Path | None = None) -> Result:
    """The scene's run through the FMU: inputs set before each doStep (zero-order hold)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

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
    unzipdir = extract(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="frogslider")
    hF, hT = Input("h_F", scene.h_F), Input("h_T", scene.h_T)
    grid = output_grid(scene.t_end, scene.dt)
    cuts, _, h_F, h_T, record, _ = held_intervals(grid, hF, hT)
    reals = [n for n in scene.outputs if n != "stuck"]
    vr_in, vr_out = [vr["h_F"], vr["h_T"]], [vr[n] for n in reals]
    values = {n: np.empty(grid.size) for n in scene.outputs}
    try:
        slave.instantiate()
        slave.setupExperiment(tolerance=scene.tol, startTime=0.0)
        slave.enterInitializationMode()
        params = scene.params.to_dict()
        slave.setReal([vr[k] for k in params], list(params.values()))
        slave.exitInitializationMode()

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
        slave.terminate()
    finally:
        slave.freeInstance()
    return Result(grid, values, scene, {"fmu": str(fmu)})
