"""One sweep point, on a worker: the point's scene run on the core or through the FMU, then its
metrics. A point never raises: an invalid parameter or a failed run is the row's ``error``.

FMU points. pythonfmu runs the FMU's Python in the one interpreter of the process that loads it,
so one FMU instance at a time per process: a lock serializes FMU points across the threads of a
worker (run the workers as processes with one thread each; that is what the LocalCluster does),
and each worker process extracts the FMU once (from its bytes, sent once to every worker by the
client, so a remote worker needs no shared file system).
"""
from __future__ import annotations

import atexit
import shutil
import tempfile
import threading
from pathlib import Path

from ..scene import Scene, simulate
from .design import point_scene_table
from .engine import one_line
from .metrics import compute

_FMU_LOCK = threading.Lock()
_EXTRACTED: dict[str, tuple[Path, str]] = {}  # FMU sha256 -> (FMU file, extracted folder)


def _extracted(fmu: bytes, sha: str) -> tuple[Path, str]:
    if sha not in _EXTRACTED:
        from fmpy import extract
        tmp = Path(tempfile.mkdtemp(prefix="frogslider-sweep-fmu-"))
        atexit.register(shutil.rmtree, tmp, True)
        path = tmp / "FrogSlider.fmu"
        path.write_bytes(fmu)
        _EXTRACTED[sha] = (path, extract(str(path), unzipdir=str(tmp / "unzipped")))
    return _EXTRACTED[sha]


def evaluate(spec: dict, point: dict, fmu: bytes | None = None) -> dict:
    """The metrics of ``point`` ({name: value}) and ``error`` ("" or a one-line message).

    spec: {"scene": scene table, "fixed": [set] values, "window": [t0, t1], "metrics": [...],
    "si": bool, "fmu_sha": sha256 of the FMU or None}; fmu: the FMU's bytes for an FMU point.
    """
    metrics, si = spec["metrics"], spec["si"]
    try:
        table = point_scene_table(spec["scene"], {**spec["fixed"], **point}, spec["window"][1])
        # all outputs, as the FMU has: the mode count and the error control follow the outputs
        # asked for (SolverOptions), so a subset would change the numbers (by ~1e-5 at tol 1e-6)
        table.pop("outputs", None)
        scene = Scene.from_dict(table)  # checks the values before an FMU sees them
        if fmu is None:
            result = simulate(scene)
        else:
            from ..tools.fmu_run import simulate_fmu_scene
            with _FMU_LOCK:
                path, unzipdir = _extracted(fmu, spec["fmu_sha"])
                result = simulate_fmu_scene(scene, path, unzipdir=unzipdir)
        if si:
            values = result.to_si()
            time = values.pop("time")
        else:
            time, values = result.time, result.values
        return {**compute(metrics, time, values, spec["window"], si), "error": ""}
    except Exception as exc:  # noqa: BLE001 - any failure of a point is its row's error
        return {**{m: None for m in metrics}, "error": one_line(exc)}
