"""The cross-check scenes (frogslider_core/tools/cross_check.py) without an FMU: the grid is
fmpy's, the inputs are continuous ramps, the scenes exercise what their ReadMe says (on the core
at the FMU's default tolerance), the CSV files round-trip exactly. The tree itself, fmpy's driver
and validators: tests/fmu/test_cross_check_tree.py."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

from frogslider_core.tools import cross_check as xc

SCENES = sorted(xc.SCENES)


def fmpy_grid(step, stop):
    """The communication points of fmpy's simulateCS loop (fmpy/simulation.py), restated."""
    t, n, out = 0.0, 0, [0.0]
    while not (t > stop or math.isclose(t, stop)):
        nxt = (n + 1) * step
        if nxt > stop and not math.isclose(nxt, stop):
            nxt = stop
        t, n = nxt, n + 1
        out.append(t)
    return np.array(out)


@pytest.mark.parametrize("model", SCENES)
def test_grid_is_fmpys_and_within_the_rules(model):
    sc = xc.SCENES[model]
    g = sc.grid
    assert np.array_equal(g, fmpy_grid(sc.step, sc.stop))
    assert g[0] == 0.0 and g[-1] == sc.stop
    assert g.size <= 1000  # the rules' row limit
    assert float(f"{sc.stop:g}") == sc.stop  # fmpy writes times with "%g"


def test_si_grid_ends_with_the_short_step_fmpy_takes():
    sc = xc.SCENES["FrogSliderSI"]
    steps = np.diff(sc.grid)
    assert np.allclose(steps[:-1], sc.step, rtol=1e-12)
    assert 0.0 < steps[-1] < sc.step


@pytest.mark.parametrize("model", SCENES)
def test_inputs_are_continuous_ramps(model):
    """No two rows at one time (fmpy's mark of a step), and each input exact at its knots."""
    sc = xc.SCENES[model]
    t, u = sc.knot_table()
    assert np.all(np.diff(t) > 0)
    for name, knots in sc.inputs.items():
        for tk, vk in knots:
            assert u[name][np.flatnonzero(t == tk)[0]] == vk


def test_tables_round_trip_exactly(tmp_path):
    table = {"time": np.array([0.0, 0.1, 1 / 3]), "x": np.array([1e-300, -2.5, math.pi]),
             "stuck": np.array([1.0, 0.0, 1.0])}
    xc.write_table(tmp_path / "a.csv", table)
    back = xc.read_table(tmp_path / "a.csv")
    theirs = read_csv(tmp_path / "a.csv")  # fmpy's reader agrees
    for n in table:
        assert np.array_equal(back[n], table[n])
        assert np.array_equal(theirs[n], table[n])
    assert (tmp_path / "a.csv").read_text().splitlines()[1].endswith(",1")


def _transitions(stuck, zdot):
    s = stuck != 0
    return [(bool(s[i]), bool(s[i + 1]), float(zdot[i + 2]) if i + 2 < zdot.size else 0.0)
            for i in np.flatnonzero(s[1:] != s[:-1])]


def _run(model):
    sc = xc.SCENES[model]
    t, u = sc.knot_table()
    return sc, xc.run_core(sc, xc.sampled_inputs(sc, t, u), 1e-6)


def test_tau_scene_breaks_away_sticks_again_and_reverses():
    sc, out = _run("FrogSlider")
    moves = [(a, b, v) for a, b, v in _transitions(out["stuck"], out["zdot"])]
    assert out["stuck"][0] == 1  # cold plate, no drive: stuck from the start
    away = [v for a, b, v in moves if a and not b]
    assert away[0] > 0 and any(v < 0 for v in away)  # breaks away forwards, later backwards
    assert sum(1 for a, b, _ in moves if b and not a) >= 2  # sticks again (more than once)
    _, u = sc.knot_table()
    hT = u["h_T"]
    assert hT.max() == 1.0 and hT[0] < hT.max() and hT[-1] < hT.max()  # rises and falls


def test_si_scene_flashes_forwards_then_backwards():
    sc, out = _run("FrogSliderSI")
    x = out["x"]
    assert np.all(out["stuck"] == 1) and np.all(out["v"] == 0)  # flashes end within a step
    k = int(np.argmax(x))
    assert x[k] > 0.1 and x[-1] < 0.0  # moves forwards (by jumps), then backwards
    assert np.all(np.diff(x[:k + 1]) >= 0) and 0 < k < x.size - 1
    assert out["P"].max() > 2 * out["P"][sc.grid.searchsorted(50.0)]  # the flashes heat


@pytest.mark.parametrize("extra, message", [
    ([], "exists and is not an empty folder"),
    (["--units", "tau"], "--cross-check builds both FMUs"),
])
def test_cli_refuses_before_building(tmp_path, extra, message):
    """A folder in use, or options that do not go with --cross-check: a clear error at once."""
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "x").write_text("")
    proc = subprocess.run([sys.executable, str(Path(xc.ROOT) / "build_fmu.py"), "--cross-check",
                           str(tmp_path / "old"), *extra], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode != 0 and message in proc.stderr
    assert not list(tmp_path.glob("old/fmus"))
