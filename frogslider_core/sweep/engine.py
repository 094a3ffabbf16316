"""The one sweep machinery: map a point function over points on dask.distributed.

``map_points(func, points, client)`` evaluates ``func(**point)`` for every point and returns the
results in the points' order, whatever order they finish in. Both the user's sweeps
(``frogslider sweep``, ``sweep.run``) and the figures' stability map and bifurcation diagram
(``run_sweep``) go through it.

The cluster (``sweep_client``): a LocalCluster of worker processes with one thread each by
default — a point holds the GIL (Python around a C stepper), and an FMU point needs a process of
its own (pythonfmu runs the FMU in its process's one interpreter) —, ``Client(address)`` for a
scheduler address, or a Client passed in. Each point is computed independently from its own
arguments, so a result does not depend on the worker, the cluster's size or the order of
completion; a worker lost mid-point has its points rerun by the scheduler.
"""
from __future__ import annotations

import contextlib
import csv
import os
from pathlib import Path
from typing import Callable, Iterable

import numpy as np


@contextlib.contextmanager
def sweep_client(scheduler=None, n_workers: int | None = None, threads_per_worker: int = 1):
    """A dask.distributed Client: the one given, Client(address) for a string, or a fresh
    LocalCluster of ``n_workers`` processes (default: one per core) x ``threads_per_worker``,
    shut down on exit."""
    from distributed import Client, LocalCluster

    if isinstance(scheduler, Client):
        yield scheduler
    elif scheduler:
        with Client(scheduler) as client:
            yield client
    else:
        n = n_workers or os.cpu_count() or 1
        # the scheduler's HTTP server on a free local port: the default 8787 may be taken
        # (another cluster), which only costs a warning, but users read warnings as errors
        with LocalCluster(n_workers=n, threads_per_worker=threads_per_worker, processes=True,
                          dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as client:
            yield client


def one_line(exc: BaseException) -> str:
    """``Type: message`` on one line (the error cell of a sweep row)."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _chunk(func: Callable, points: list[dict]) -> list:
    """A task: ``func(**p)`` for the points of one chunk, in order."""
    out = []
    for p in points:
        try:
            out.append(func(**p))
        except Exception as exc:
            exc.add_note(f"in sweep point {p!r}")
            raise
    return out


def auto_chunk(n_points: int, n_workers: int) -> int:
    """Points per task: a task costs the scheduler a few ms (3-8 ms measured on 2 loaded cores,
    docs/sweeps.md), as much as a short point, so short-point sweeps group points; at least 8
    tasks per worker keep the load balanced, and at most 32 points per task keep the progress
    and the journal fine-grained (and what a lost worker's rerun costs small)."""
    return max(1, min(32, n_points // (8 * max(1, n_workers))))


def map_points(func: Callable, points: list[dict], client, *, progress: bool = True,
               desc: str | None = None, errors: str = "raise", done: dict | None = None,
               on_result: Callable[[int, object], None] | None = None,
               chunk: int | None = None) -> list:
    """``[func(**p) for p in points]`` computed on ``client``'s workers, in the points' order.

    done: {index: result} already known (a resumed sweep): those points are not submitted.
    on_result(index, result): called on the client as each point's result arrives (the resume
    journal). errors: "raise" re-raises a point's exception (with the point in a note; the other
    points are cancelled); "row" makes it the result ``{"error": "Type: message"}`` for every
    point of its task and goes on (e.g. a task whose worker died more often than the scheduler
    allows). chunk: points per task (default ``auto_chunk``; consecutive points of the ones
    left to do). ``func`` must be importable by the workers (a module-level function of an
    installed package).
    """
    from distributed import as_completed
    from tqdm import tqdm

    if errors not in ("raise", "row"):
        raise ValueError(f"errors must be 'raise' or 'row', got {errors!r}")
    results: list = [None] * len(points)
    done = done or {}
    for k, r in done.items():
        results[k] = r
    todo = [k for k in range(len(points)) if k not in done]
    if chunk is None:
        chunk = auto_chunk(len(todo), sum(client.nthreads().values()))
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk!r}")
    groups = [todo[i:i + chunk] for i in range(0, len(todo), chunk)]
    futures = [client.submit(_chunk, func, [points[k] for k in g], pure=False) for g in groups]
    index = {f.key: g for g, f in zip(groups, futures)}
    bar = tqdm(total=len(points), initial=len(points) - len(todo),
               desc=desc or getattr(func, "__name__", "sweep"), disable=not progress, leave=True)
    try:
        for fut in as_completed(futures):
            group = index[fut.key]
            if fut.status == "error":
                exc = fut.exception()
                if errors == "raise":
                    raise exc
                for k in group:
                    results[k] = {"error": one_line(exc)}
            else:
                for k, r in zip(group, fut.result()):
                    results[k] = r
                    if on_result is not None:
                        on_result(k, r)
            fut.release()  # a 10 000-point sweep must not keep every result on the cluster
            bar.update(len(group))
    except BaseException:
        client.cancel(futures)  # a shared client must not keep computing the rest
        raise
    finally:
        bar.close()
    return results


def run_sweep(func: Callable[..., dict | list[dict]], points: list[dict], scheduler=None,
              progress: bool = True, csv_path=None, desc: str | None = None) -> list[dict]:
    """``map_points`` as rows: ``{**point, **result}`` per point, in input order.

    func returns a dict (one row) or a list of dicts (one row each, for a point with several
    results, e.g. several stationary roots). scheduler: None (a LocalCluster of processes), a
    scheduler address, or a ``distributed.Client``. progress: a tqdm bar (stderr). csv_path: also
    write the rows there (``write_csv``). An exception in a point is re-raised (the rest are
    cancelled). The figures' sweeps run here.
    """
    points = [dict(p) for p in points]
    with sweep_client(scheduler) as client:
        # a figure's point takes seconds, and unevenly: one point per task
        results = map_points(func, points, client, progress=progress, chunk=1,
                             desc=desc or getattr(func, "__name__", "sweep"))
    rows = []
    for p, res in zip(points, results):
        for r in (res if isinstance(res, list) else [res]):
            rows.append({**p, **r})
    if csv_path is not None:
        write_csv(rows, csv_path)
    return rows


# ------------------------------------------------------------------------------ CSV
def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "True" if v else "False"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def _parse(s: str):
    if s == "":
        return None
    if s in ("True", "False"):
        return s == "True"
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        return s


def write_csv(rows: Iterable[dict], path, columns: list[str] | None = None) -> Path:
    """Rows to CSV; the columns are ``columns`` or the union of the rows' keys in first-seen
    order, a missing or None value is an empty cell, floats are written with repr (round-trip
    exact). Written to a temporary file and renamed: a killed run never leaves half a file."""
    rows = list(rows)
    cols: list[str] = list(columns or [])
    if columns is None:
        for r in rows:
            cols += [k for k in r if k not in cols]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in cols])
    os.replace(tmp, path)
    return path


def load_csv(path) -> list[dict]:
    """Rows written by ``write_csv``: empty cells -> None, True/False -> bool, numbers -> int or
    float, anything else stays a string."""
    with Path(path).open(newline="") as fh:
        return [{k: _parse(v) for k, v in row.items()} for row in csv.DictReader(fh)]
