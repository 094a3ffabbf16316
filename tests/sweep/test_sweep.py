"""``frogslider sweep`` / ``sweep.run`` on a real cluster: a ``dask scheduler`` and ``dask worker``
processes on 127.0.0.1, started here and stopped here by their process ids.

The reference of every comparison is the plain loop in this process (``point.evaluate`` point by
point, no dask): the cluster's results must equal it bit for bit (CSV bytes, floats in repr).
"""
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from frogslider_core import cli, sweep
from frogslider_core.sweep.engine import write_csv
from frogslider_core.sweep.point import evaluate

DASK = Path(sys.executable).with_name("dask")
METRICS = ["max:zdot", "min:zdot", "mean:p", "final:theta", "stuck_fraction", "events", "period"]


def design_dict(name="eps", t1=400.0, **extra):
    """3 x 4 points, one of each row invalid (Bi = -1); ~0.1 s a point on the core (long enough
    to kill a sweep half-way on a fast machine), ~1 s through the FMU."""
    return {"name": name, "scene": "paper_eps800", "window": [5.0, t1], "metrics": METRICS,
            "vary": {"eps1": [400.0, 800.0, 1000.0], "Bi": [5.0, 20.0, -1.0, 2.0]}, **extra}


def reference_csv(design, path, fmu=None):
    """The plain loop: each point's evaluate() in this process, written as the sweep writes."""
    d = sweep.load_design(design)
    spec = d.spec()
    rows, cols = sweep.table(d, [evaluate(spec, p) for p in d.points])
    return write_csv(rows, path, columns=cols)


def _stop(procs):
    for p in procs:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            print(f"{' '.join(map(str, p.args[1:]))}: no exit 15 s after SIGTERM, killed",
                  file=sys.stderr)
            os.kill(p.pid, signal.SIGKILL)
            p.wait(timeout=15)


class Cluster:
    """A scheduler and workers (no nanny: a killed worker stays dead) on 127.0.0.1 only (also
    their HTTP servers, which would otherwise listen on 0.0.0.0:8787)."""

    def __init__(self, tmp: Path):
        self.tmp, self.procs, self.workers = tmp, [], []
        self.file = tmp / "scheduler.json"
        self.procs.append(self._start("scheduler", "--host", "127.0.0.1", "--port", "0",
                                      "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                                      "--scheduler-file", str(self.file)))
        t0 = time.monotonic()
        while not self.file.is_file() or not self.file.read_text().strip():
            if time.monotonic() - t0 > 60 or self.procs[0].poll() is not None:
                raise RuntimeError("dask scheduler did not start: "
                                   + (tmp / "scheduler.log").read_text()[-2000:])
            time.sleep(0.1)
        self.address = json.loads(self.file.read_text())["address"]
        assert self.address.startswith("tcp://127.0.0.1:")

    def _start(self, what, *args):
        log = (self.tmp / f"{what}.log").open("ab")
        return subprocess.Popen([str(DASK), what, *args], stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL)

    def add_worker(self, name):
        p = self._start("worker", "--scheduler-file", str(self.file), "--nthreads", "1",
                        "--no-nanny", "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                        "--host", "127.0.0.1", "--name", name)
        self.procs.append(p)
        self.workers.append(p)
        return p

    def wait_for(self, n):
        from distributed import Client
        with Client(self.address, timeout=30) as c:
            c.wait_for_workers(n, timeout=60)

    def stop(self):
        _stop(self.procs[::-1])  # workers first, the scheduler last


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("dask"))
    try:
        c.add_worker("w1")
        c.add_worker("w2")
        c.wait_for(2)
        yield c
    finally:
        c.stop()
    assert all(p.poll() is not None for p in c.procs)  # nothing left running


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    return reference_csv(design_dict(), tmp_path_factory.mktemp("ref") / "eps.csv").read_bytes()


@pytest.fixture
def client(cluster):
    from distributed import Client
    with Client(cluster.address) as c:
        yield c


# ------------------------------------------------------------------------------ the core
def test_sweep_on_the_remote_cluster_equals_the_plain_loop(client, reference, tmp_path):
    df = sweep.run(design_dict(), client=client, out=tmp_path)
    assert (tmp_path / "eps.csv").read_bytes() == reference
    assert list(df.columns) == ["eps1", "Bi", *METRICS, "error"]
    assert len(df) == 12 and df.attrs["computed"] == 12
    # design order: the last [vary] name fastest
    assert list(df["eps1"]) == [400.0] * 4 + [800.0] * 4 + [1000.0] * 4
    assert list(df["Bi"][:4]) == [5.0, 20.0, -1.0, 2.0]
    # the invalid point is a row with the message, its metrics empty; the others have none
    bad = df[df["Bi"] == -1.0]
    assert len(bad) == 3 and all(bad["error"] == "ValueError: Bi must be > 0, got Bi = -1.0")
    assert bad[METRICS].isna().all().all()
    good = df[df["Bi"] != -1.0]
    assert (good["error"] == "").all() and good[METRICS[:5]].notna().all().all()
    # physics: at Bi = 5, stick-slip (stuck phases, zdot reaching 0) at eps1 = 800 (SPEC §8)
    row = df[(df["eps1"] == 800.0) & (df["Bi"] == 5.0)].iloc[0]
    assert row["min:zdot"] == 0.0 and 0.1 < row["stuck_fraction"] < 0.3 and row["events"] > 4
    png = (tmp_path / "eps.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10000


def test_cli_default_local_cluster_same_file(reference, tmp_path, capsys):
    (tmp_path / "eps.toml").write_text(_toml(design_dict()))
    assert cli.main(["sweep", str(tmp_path / "eps.toml"), "--out", str(tmp_path / "out"),
                     "--workers", "1", "--quiet"]) == 0
    assert "12 points (12 computed, 0 reused), 3 errors" in capsys.readouterr().out
    assert (tmp_path / "out" / "eps.csv").read_bytes() == reference


def test_sweep_through_the_fmu_on_the_cluster(client, fmu_path, reference, tmp_path):
    df = sweep.run(design_dict(), client=client, fmu=fmu_path, out=tmp_path)
    core = pd.read_csv(pd.io.common.BytesIO(reference))
    assert list(df["error"]) == list(core["error"].fillna(""))
    for m in METRICS:
        a, b = df[m].to_numpy(float), core[m].to_numpy(float)
        assert np.array_equal(np.isnan(a), np.isnan(b)), m
        ok = ~np.isnan(a)
        assert np.max(np.abs(a[ok] - b[ok])) <= 1e-9 * max(1.0, np.max(np.abs(b[ok]))), m


def test_worker_killed_mid_sweep_points_rerun_same_result(cluster, client, reference, tmp_path):
    w3 = cluster.add_worker("w3")
    cluster.wait_for(3)
    journal = tmp_path / "eps.points.jsonl"
    box = {}
    th = threading.Thread(target=lambda: box.update(df=sweep.run(design_dict(), client=client,
                                                                 out=tmp_path)))
    th.start()
    try:
        t0 = time.monotonic()
        w3_addr = None
        while w3_addr is None and time.monotonic() - t0 < 60:
            proc = client.processing()
            names = {a: info["name"] for a, info in client.scheduler_info()["workers"].items()}
            w3_addr = next((a for a, keys in proc.items() if names.get(a) == "w3" and keys),
                           None)
            time.sleep(0.01)
        assert w3_addr is not None, "w3 never got a point"
        os.kill(w3.pid, signal.SIGKILL)  # mid-point: its points go back to w1, w2
        w3.wait(timeout=15)
    finally:
        th.join(timeout=120)
    assert "df" in box
    assert (tmp_path / "eps.csv").read_bytes() == reference
    assert len(journal.read_text().splitlines()) == 12


def test_resume_after_the_client_is_killed(cluster, client, reference, tmp_path):
    """`frogslider sweep --scheduler` killed (SIGKILL) half-way, then --resume: only the rest is
    computed and the file is the uninterrupted one, byte for byte."""
    (tmp_path / "eps.toml").write_text(_toml(design_dict()))
    out = tmp_path / "out"
    journal = out / "eps.points.jsonl"
    cmd = [sys.executable, "-m", "frogslider_core.cli", "sweep", str(tmp_path / "eps.toml"),
           "--scheduler", cluster.address, "--out", str(out), "--quiet"]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 90 and p.poll() is None:
            if journal.is_file() and len(journal.read_text().splitlines()) >= 4:
                break
            time.sleep(0.005)
    finally:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=15)
    n_done = len(journal.read_text().splitlines())
    assert 4 <= n_done < 12 and not (out / "eps.csv").exists(), "not killed half-way"
    df = sweep.run(tmp_path / "eps.toml", client=client, out=out, resume=True)
    assert df.attrs["reused"] >= n_done - 1 and df.attrs["computed"] == 12 - df.attrs["reused"]
    assert (out / "eps.csv").read_bytes() == reference
    # and again: nothing left to compute
    df = sweep.run(tmp_path / "eps.toml", client=client, out=out, resume=True)
    assert df.attrs["computed"] == 0 and (out / "eps.csv").read_bytes() == reference


def _toml(d: dict) -> str:
    lines = [f"name = {json.dumps(d['name'])}", f"scene = {json.dumps(d['scene'])}",
             f"window = {json.dumps(d['window'])}", f"metrics = {json.dumps(d['metrics'])}",
             "[vary]"]
    lines += [f"{k} = {json.dumps(v)}" for k, v in d["vary"].items()]
    return "\n".join(lines) + "\n"
