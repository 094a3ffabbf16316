"""The sweep benchmark: points/s on 1 and 2 worker processes, the overhead per point against a
plain loop, FMU points (in a worker, and a fresh process per point), and extrapolations.

    python -m frogslider_core.tools.sweep_bench [--points 200] [--fmu dist/FrogSlider.fmu]

Each configuration runs the same points (the paper's eps1 = 800 scene, eps1 x Bi grid, window
[1, 20]); the cluster is started before the clock and the timing is the best of ``--repeat``
runs. The load average is printed with each row: other processes on the machine slow the
cluster rows, not the plain loop in the same way, so compare rows of one run only.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path

from ..sweep import Design, run
from ..sweep.engine import auto_chunk, map_points, sweep_client
from ..sweep.point import evaluate


def bench_design(n: int) -> Design:
    per = max(1, n // 2)
    return Design.from_dict({
        "name": "bench", "scene": "paper_eps800", "window": [1.0, 20.0],
        "metrics": ["max:zdot", "mean:p", "stuck_fraction", "events", "period"],
        "vary": {"eps1": {"linspace": [400.0, 1000.0, per]}, "Bi": [5.0, 20.0]}})


def _noop(k: int) -> int:
    return k


def _cpu(client=None) -> float:
    """CPU seconds of this process (with a LocalCluster's scheduler) and of the workers."""
    t = time.process_time()
    if client is not None:
        t += sum(client.run(time.process_time).values())
    return t


def _best(fn, repeat: int, client=None, cpu: dict | None = None) -> float:
    """The best wall time of ``repeat`` runs; ``cpu[...]``: the CPU seconds of that run."""
    best = float("inf")
    for _ in range(repeat):
        c0, t0 = _cpu(client), time.perf_counter()
        fn()
        t, c = time.perf_counter() - t0, _cpu(client) - c0
        if t < best:
            best = t
            if cpu is not None:
                cpu["last"] = c
    return best


def _load() -> str:
    return "%.1f" % os.getloadavg()[0]


LOOP = """
import sys, time
from frogslider_core.tools.sweep_bench import bench_design
from frogslider_core.sweep.point import evaluate
d = bench_design(int(sys.argv[1]))
spec = d.spec()
[evaluate(spec, p) for p in d.points[:2]]
t0 = time.perf_counter()
[evaluate(spec, p) for p in d.points]
print(time.perf_counter() - t0)
"""


def machine_parallelism(n: int) -> tuple[float, float]:
    """The plain loop in one process alone, then in two processes at once: (t1, 2 t1 / t2),
    the speedup two independent processes get on this machine now (2 on two idle cores; other
    users' processes lower it). The cluster's speedup is to be read against it."""
    def loops(k):
        ps = [subprocess.Popen([sys.executable, "-c", LOOP, str(n)], stdout=subprocess.PIPE,
                               text=True) for _ in range(k)]
        return [float(p.communicate()[0]) for p in ps]
    t1 = loops(1)[0]
    t2 = max(loops(2))
    return t1, 2.0 * t1 / t2


ONE_POINT = """
import sys, time, hashlib, json
from pathlib import Path
from frogslider_core.sweep.point import evaluate
spec, point, fmu = json.loads(sys.argv[1]), json.loads(sys.argv[2]), Path(sys.argv[3])
blob = fmu.read_bytes()
r = evaluate(spec, point, blob)
assert r["error"] == "", r
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--fmu", default=None, help="also time FMU points (an FMU file)")
    args = ap.parse_args(argv)
    import logging
    logging.getLogger("distributed").setLevel(logging.CRITICAL)  # closing clusters is noisy
    d = bench_design(args.points)
    n = len(d.points)
    spec = d.spec()
    rows = []  # (what, seconds for n points, CPU seconds, load)
    cpu: dict = {}

    [evaluate(spec, p) for p in d.points[:2]]  # warm
    t_loop = _best(lambda: [evaluate(spec, p) for p in d.points], args.repeat, cpu=cpu)
    rows.append(("plain loop, this process (core)", t_loop, cpu["last"], _load()))
    par = [machine_parallelism(args.points)]  # before the cluster rows, and after them
    t_workers, t_single = {}, {}
    for w in (1, 2):
        t0 = time.perf_counter()
        with sweep_client(n_workers=w) as c:
            start = time.perf_counter() - t0
            run(d, client=c)  # warm: imports and the C stepper loaded on every worker
            k = auto_chunk(n, w)
            t_single[w] = _best(lambda: run(d, client=c, chunk=1), args.repeat, c, cpu)
            rows.append((f"LocalCluster {w} worker(s) x 1 thread, 1 point/task (core)",
                         t_single[w], cpu["last"], _load()))
            t_workers[w] = _best(lambda: run(d, client=c), args.repeat, c, cpu)
            rows.append((f"LocalCluster {w} worker(s) x 1 thread, {k} points/task (core; "
                         f"cluster start {start:.1f} s)", t_workers[w], cpu["last"], _load()))
            if w == 2:
                n_noop = 1000
                t_noop = _best(lambda: map_points(_noop, [{"k": k} for k in range(n_noop)], c,
                                                  progress=False, chunk=1), 1)
    par.append(machine_parallelism(args.points))
    t_fmu = {}
    if args.fmu:
        import json
        blob = Path(args.fmu).read_bytes()
        fspec = d.spec(hashlib.sha256(blob).hexdigest())
        evaluate(fspec, d.points[0], blob)  # extract once, as a worker does
        t_fmu["loop"] = _best(lambda: [evaluate(fspec, p, blob) for p in d.points], args.repeat,
                              cpu=cpu)
        rows.append(("plain loop, this process (FMU under fmpy)", t_fmu["loop"], cpu["last"],
                     _load()))
        with sweep_client(n_workers=2) as c:
            run(d, client=c, fmu=args.fmu)  # warm: every worker has extracted the FMU
            t_fmu[2] = _best(lambda: run(d, client=c, fmu=args.fmu), args.repeat, c, cpu)
            rows.append(("LocalCluster 2 workers x 1 thread (FMU, one extraction per worker)",
                         t_fmu[2], cpu["last"], _load()))
        k = min(4, n)
        t0 = time.perf_counter()
        for p in d.points[:k]:
            subprocess.run([sys.executable, "-c", ONE_POINT, json.dumps(fspec), json.dumps(p),
                            str(Path(args.fmu).resolve())], check=True)
        t_sub = (time.perf_counter() - t0) * n / k
        rows.append((f"a fresh process per point (FMU; {k} points, scaled to {n})", t_sub,
                     float("nan"), _load()))

    print(f"sweep benchmark: {n} points (paper_eps800 scene, window [1, 20], eps1 x Bi), "
          f"{os.cpu_count()} cores, best of {args.repeat}\n")
    print("| configuration | wall [s] | points/s | ms/point | CPU ms/point | load avg (1 min) |")
    print("|---|---:|---:|---:|---:|---:|")
    for what, t, c, load in rows:
        cpu_cell = "-" if c != c else f"{1e3 * c / n:.1f}"  # NaN: not measured
        print(f"| {what} | {t:.2f} | {n / t:.1f} | {1e3 * t / n:.1f} | {cpu_cell} | {load} |")
    speedup = t_workers[1] / t_workers[2]
    over = (t_workers[1] - t_loop) / n
    over1 = (t_single[1] - t_loop) / n
    per_task = t_noop / n_noop
    t_point = t_loop / n
    print("\n```text")
    print("two independent plain loops at once (2 processes) against one: "
          + " and ".join(f"{p:.2f}x" for _, p in par)
          + " (before and after the cluster rows: the parallelism the machine offers)")
    print(f"2 workers / 1 worker: {speedup:.2f}x (1 point/task: "
          f"{t_single[1] / t_single[2]:.2f}x)")
    print(f"overhead per point against the plain loop, 1 worker: {1e3 * over:.2f} ms "
          f"({100 * over / t_point:.0f} % of a {1e3 * t_point:.1f} ms point); 1 point/task: "
          f"{1e3 * over1:.2f} ms")
    print(f"scheduler round trip of an empty task (1000 on 2 workers): {1e3 * per_task:.2f} ms")
    big = 10_000
    r2 = n / t_workers[2]
    print(f"10 000 points at the 2-worker rate ({r2:.1f}/s): {big / r2 / 60:.1f} min")
    tasks = -(-big // auto_chunk(big, 64))
    t64 = max(big * (t_workers[1] / n) / 64, tasks * per_task)
    print(f"10 000 points on 64 workers ({tasks} tasks of {auto_chunk(big, 64)} points; each "
          f"worker at the 1-worker rate; the scheduler's {1e3 * per_task:.2f} ms/task floor "
          f"{tasks * per_task:.1f} s): {t64:.0f} s")
    if args.fmu:
        print(f"FMU point / core point (plain loops): {t_fmu['loop'] / t_loop:.2f}x; "
              f"a fresh process per FMU point: {1e3 * t_sub / n:.0f} ms/point against "
              f"{1e3 * t_fmu['loop'] / n:.0f} ms in a long-lived process (the loop)")
    print("```")
    return 0


if __name__ == "__main__":
    sys.exit(main())
