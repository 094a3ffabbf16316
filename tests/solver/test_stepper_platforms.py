"""The C stepper gives the same results on every platform the FMU ships: the linux64 library
(gcc) and the win64 DLL (MinGW-w64, run under wine) step the paper scene like the Python solver
(the same steps and events, values to round-off; libm differs between glibc and msvcrt).

A small C host (host/fs_host.c) reads the model (``FrogSlider()._model``, dumped here), runs the
intervals and writes the recorded rows."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from frogslider_core import FrogSlider
from frogslider_core.solver import cstepper

HOST = Path(__file__).resolve().parent / "host" / "fs_host.c"
N, DT = 400, 0.05


def dump_model(s: FrogSlider, path: Path) -> None:
    c, mo = s._model.c, s._model
    hdr = [c.eps1, c.gamma, c.Bi, c.m0, c.F_static, c.ltol, c.h_max, c.p_max, c.max_steps,
           c.max_events, c.want_z, c.want_theta, c.want_center, c.tail_p, c.tail_face,
           c.tail_center, c.K, c.M, c.S, c.law.f_c, c.law.f_s, c.law.v_s, c.law.f_v]
    with open(path, "wb") as f:
        f.write(np.array(hdr, dtype=float).tobytes())
        for k in mo.ARRAYS:
            f.write(np.ascontiguousarray(mo.arrays[k], dtype=float).tobytes())


def build_host(target: str, tmp: Path) -> list[str]:
    cc = cstepper.COMPILERS[target]
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not installed (the FMU then ships no {target} binary)")
    exe = tmp / ("fs_host.exe" if target == "win64" else "fs_host")
    lib = tmp / ("fsstep-win64.dll" if target == "win64" else "libfsstep.so")
    cstepper.build_library(lib, target)
    flags = ["-O2", f"-I{cstepper.CSRC}", *cstepper.sanitizer_flags(target)]
    link = [str(lib)] if target == "win64" else [f"-L{tmp}", "-lfsstep", f"-Wl,-rpath,{tmp}"]
    subprocess.run([cc, *flags, "-o", str(exe), str(HOST), *link, "-lm"], check=True,
                   capture_output=True, text=True)
    if target == "win64":
        if shutil.which("wine") is None:
            pytest.skip("wine not installed")
        return ["wine", str(exe)]
    return [str(exe)]


@pytest.mark.parametrize("target", ["linux64", "win64"])
def test_every_platform_steps_like_the_solver(target, tmp_path):
    s = FrogSlider()
    dump_model(s, tmp_path / "model.bin")
    cmd = build_host(target, tmp_path)
    env = {**os.environ, "WINEPREFIX": str(tmp_path / "wine"), "WINEDEBUG": "-all"}
    r = subprocess.run([*cmd, str(tmp_path / "model.bin"), str(N), str(DT),
                        str(tmp_path / "rows.bin")], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    info = dict(zip(*[iter(r.stdout.split()[:12])] * 2))
    rows = np.fromfile(tmp_path / "rows.bin").reshape(-1, 7)
    ref = s.advance_batch([DT] * N, 1.0, 1.0)
    st = s.get_state()
    assert int(info["code"]) == 0 and rows.shape == (N, 7)
    assert (int(info["n_steps"]), int(info["n_events"])) == (st["n_steps"], st["n_events"])
    names = ("z", "zdot", "p", "theta", "theta_center", "friction", "stuck")
    for k, name in enumerate(names):
        want = np.asarray(ref[name], float)
        err = np.max(np.abs(rows[:, k] - want)) / (1.0 + np.max(np.abs(want)))
        assert err <= (0.0 if target == "linux64" else 1e-13), (name, err)
