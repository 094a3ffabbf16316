"""Parameter sweeps on dask.distributed: ``frogslider sweep DESIGN.toml`` and ``run(design)``.

    from frogslider_core import sweep
    df = sweep.run("eps.toml")                 # a LocalCluster of processes, one per core
    df = sweep.run(design, client="tcp://host:8786", fmu="dist/FrogSlider.fmu", out="out/eps")

A design (``design.Design``, docs/sweeps.md) names a scene, the points (a [vary] grid or a
[sample] of scipy.stats.qmc), a window and the metrics (``metrics``). Each point runs on a worker
(``point.evaluate``: the core, or the FMU under fmpy) through the one sweep machinery
(``engine.map_points``, which the figures' sweeps use too). The result is a pandas DataFrame in
design order: the varied values, each metric, and ``error`` ("" or the point's one-line error:
an invalid point is a row and the sweep goes on). With ``out``: DIR/<name>.csv, DIR/<name>.png
and the resume journal DIR/<name>.points.jsonl (``journal``).
"""
from __future__ import annotations

import hashlib
from pathlib import Path

from .design import Design
from .engine import map_points, sweep_client, write_csv

__all__ = ["Design", "run", "load_design", "table"]


def load_design(design) -> Design:
    """A Design from a Design, a TOML file's path or a dict (scene files relative to the cwd)."""
    if isinstance(design, Design):
        return design
    if isinstance(design, dict):
        return Design.from_dict(design)
    return Design.load(design)


def _fmu_bytes(fmu) -> bytes:
    import zipfile
    from ..tools.fmu_run import default_fmu_path
    path = Path(default_fmu_path() if fmu in (True, "") else fmu)
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: build it with `python build_fmu.py`")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path}: not an FMU (not a zip archive)")
    from fmpy import read_model_description
    names = {v.name for v in read_model_description(str(path)).modelVariables}
    if not {"h_F", "h_T", "eps1"} <= names:
        raise ValueError(f"{path}: a sweep runs the tau FMU (FrogSlider.fmu, inputs h_F, h_T); "
                         f"an SI scene is mapped to it (SPEC §10)")
    return path.read_bytes()


def table(design: Design, results: list[dict]) -> tuple[list[dict], list[str]]:
    """The CSV's rows and columns: the varied values, each metric, ``error``; design order."""
    cols = [*design.varied, *design.metrics, "error"]
    rows = [{**p, **{m: r.get(m) for m in design.metrics}, "error": r.get("error", "")}
            for p, r in zip(design.points, results)]
    return rows, cols


def _compute(d, spec, blob, keys, client, n_workers, chunk, progress, done, journal) -> list:
    """The points not in ``done`` on the cluster (the FMU's bytes sent once to every worker),
    each appended to the journal as it arrives; all results in design order."""
    from .point import evaluate
    with sweep_client(client, n_workers=n_workers) as c:
        fmu_arg = c.scatter(blob, broadcast=True) if blob is not None else None
        args = [{"spec": spec, "point": p, "fmu": fmu_arg} for p in d.points]
        return map_points(evaluate, args, c, progress=progress, desc=d.name, errors="row",
                          done=done, chunk=chunk,
                          on_result=(lambda k, r: journal.add(keys[k], r)) if journal else None)


def run(design, client=None, fmu=None, out=None, resume: bool = False, progress: bool = False,
        n_workers: int | None = None, chunk: int | None = None):
    """Run a sweep; returns a pandas DataFrame (design order; ``df.attrs``: computed, reused).

    design: a Design, a design file or a dict. client: a ``distributed.Client``, a scheduler
    address, or None for a LocalCluster of ``n_workers`` processes (default one per core) x 1
    thread. fmu: None (the core), an FMU file, or True (dist/FrogSlider.fmu): each point through
    the FMU under fmpy. out: a folder for <name>.csv, <name>.png and the resume journal.
    resume: reuse the points already in out's journal (needs ``out``). chunk: points per dask
    task (default: ``engine.auto_chunk``; the results do not depend on it).
    """
    import pandas as pd

    from .journal import Journal, point_key
    from .plot import plot_sweep

    d = load_design(design)
    if resume and out is None:
        raise ValueError("resume needs an output folder (out)")
    blob = _fmu_bytes(fmu) if fmu is not None else None
    spec = d.spec(hashlib.sha256(blob).hexdigest() if blob else None)
    keys = [point_key(spec, p) for p in d.points]
    journal = Journal(Path(out) / f"{d.name}.points.jsonl", resume) if out is not None else None
    done = {}
    if journal is not None:
        done = {k: journal.rows[key] for k, key in enumerate(keys) if key in journal.rows}
    try:
        if len(done) == len(d.points):  # all reused: no cluster to start
            results = [done[k] for k in range(len(d.points))]
        else:
            results = _compute(d, spec, blob, keys, client, n_workers, chunk, progress, done,
                               journal)
    finally:
        if journal is not None:
            journal.close()
    rows, cols = table(d, results)
    df = pd.DataFrame(rows, columns=cols)
    for m in d.metrics:  # an all-empty metric column is NaN, not None objects
        df[m] = pd.to_numeric(df[m])
    df.attrs.update(computed=len(d.points) - len(done), reused=len(done), name=d.name)
    if out is not None:
        write_csv(rows, Path(out) / f"{d.name}.csv", columns=cols)
        plot_sweep(df, d, Path(out) / f"{d.name}.png")
    return df
