"""Design files and metrics of ``frogslider sweep`` (no cluster: points evaluated in process)."""
import numpy as np
import pytest

from frogslider_core.analysis.attractor import attractor_extrema
from frogslider_core.scene import Scene, simulate
from frogslider_core.sweep import Design
from frogslider_core.sweep.metrics import compute, mean_period
from frogslider_core.sweep.point import evaluate

BASE = {"name": "d", "scene": "paper_eps800", "window": [1.0, 20.0], "metrics": ["max:zdot"]}


def design(**kw):
    return Design.from_dict({**BASE, **kw})


def test_grid_lists_linspace_logspace_in_order():
    d = design(vary={"eps1": {"linspace": [400.0, 1000.0, 4]}, "Bi": {"logspace": [1.0, 100.0, 3]},
                     "h_T": [0.5, 1.0]})
    assert d.varied == ["eps1", "Bi", "h_T"] and len(d.points) == 24
    assert d.grid["eps1"] == [400.0, 600.0, 800.0, 1000.0]
    assert d.grid["Bi"] == pytest.approx([1.0, 10.0, 100.0], rel=1e-15)
    assert d.points[0] == {"eps1": 400.0, "Bi": 1.0, "h_T": 0.5}
    assert d.points[1] == {"eps1": 400.0, "Bi": 1.0, "h_T": 1.0}  # last name fastest
    assert d.points[-1] == {"eps1": 1000.0, "Bi": d.grid["Bi"][-1], "h_T": 1.0}


@pytest.mark.parametrize("method", ["sobol", "lhs"])
def test_sample_within_bounds_seeded(method):
    kw = {"sample": {"n": 16, "method": method, "seed": 3, "log": ["Bi"],
                     "bounds": {"eps1": [400.0, 1000.0], "Bi": [1.0, 100.0]}}}
    a, b = design(**kw), design(**kw)
    assert a.points == b.points and len(a.points) == 16 and a.grid is None
    e = np.array([p["eps1"] for p in a.points])
    bi = np.array([p["Bi"] for p in a.points])
    assert e.min() >= 400.0 and e.max() <= 1000.0 and bi.min() >= 1.0 and bi.max() <= 100.0
    # log: about half the points below the geometric middle 10
    assert 4 <= np.count_nonzero(bi < 10.0) <= 12
    kw["sample"]["seed"] = 4
    assert design(**kw).points != a.points


@pytest.mark.parametrize("kw, match", [
    ({"vary": {"nope": [1.0]}}, r"unknown name\(s\) \['nope'\]"),
    ({"vary": {"eps1": {"linspace": [1.0, 2.0]}}}, "linspace = \\[a, b, n\\]"),
    ({"vary": {"eps1": {"logspace": [0.0, 2.0, 3]}}}, "logspace needs a, b > 0"),
    ({"vary": {"eps1": ["a"]}}, "expected a number"),
    ({}, "either \\[vary\\]"),
    ({"vary": {"eps1": [1.0]}, "sample": {"n": 2}}, "either \\[vary\\]"),
    ({"sample": {"n": 4, "method": "grid", "bounds": {"Bi": [1.0, 2.0]}}}, "sobol' or 'lhs"),
    ({"sample": {"n": 4, "bounds": {"Bi": [2.0, 1.0]}}}, "need low < high"),
    ({"vary": {"eps1": [1.0]}, "metrics": ["max:v"]}, "unknown output 'v'"),
    ({"vary": {"eps1": [1.0]}, "metrics": ["median:zdot"]}, "unknown metric"),
    ({"vary": {"eps1": [1.0]}, "window": [5.0, 1.0]}, "0 <= start < end"),
    ({"vary": {"eps1": [1.0]}, "window": [0.0, 20.01]}, "does not divide"),
    ({"vary": {"eps1": [1.0]}, "set": {"eps1": 2.0}}, "both in \\[set\\] and varied"),
    ({"vary": {"eps1": [1.0]}, "scene": "nowhere.toml"}, "not found"),
    ({"vary": {"eps1": [1.0]}, "scene": "paper_eps999"}, "no built-in scene"),
    ({"vary": {"eps1": [1.0]}, "colour": "red"}, "unknown key"),
])
def test_bad_designs_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        design(**kw)


def test_table_input_cannot_be_varied(tmp_path):
    (tmp_path / "s.toml").write_text("t_end = 20.0\ndt = 0.05\n[inputs]\n"
                                     "h_T = [[0.0, 0.0], [5.0, 1.0]]\n")
    (tmp_path / "d.toml").write_text('scene = "s.toml"\nwindow = [0.0, 20.0]\n'
                                     'metrics = ["max:zdot"]\n[vary]\nh_T = [1.0, 2.0]\n')
    with pytest.raises(ValueError, match="input h_T is a table"):
        Design.load(tmp_path / "d.toml")


def test_metrics_against_numpy_on_the_run():
    """The metrics of a point from a run of the same scene read directly."""
    metrics = ["max:zdot", "min:zdot", "mean:p", "std:theta", "range:friction", "final:z",
               "stuck_fraction", "events", "period", "period:p"]
    d = design(metrics=metrics, window=[4.0, 20.0], vary={"eps1": [800.0]})
    got = evaluate(d.spec(), d.points[0])
    r = simulate(Scene.builtin("paper_eps800"))
    w = (r.time >= 4.0 - 1e-9) & (r.time <= 20.0 + 1e-9)
    z, st = r["zdot"][w], r["stuck"][w].astype(bool)
    assert got["error"] == ""
    assert got["max:zdot"] == z.max() and got["min:zdot"] == z.min() == 0.0
    assert got["mean:p"] == np.mean(r["p"][w]) and got["final:z"] == r["z"][-1]
    assert got["std:theta"] == np.std(r["theta"][w])
    assert got["range:friction"] == np.ptp(r["friction"][w])
    assert got["stuck_fraction"] == st.mean() and got["events"] == np.count_nonzero(np.diff(st))
    # the period against the bifurcation diagram's (integer-sample crossings, another window)
    ref = attractor_extrema(800.0)["period"]
    assert got["period"] == pytest.approx(ref, abs=0.06)  # dt = 0.05
    assert got["period:p"] == pytest.approx(got["period"], rel=0.02)


def test_period_of_a_sine_and_none_without_oscillation():
    t = np.linspace(0.0, 10.0, 2001)
    assert mean_period(t, np.sin(2 * np.pi * t / 1.7)) == pytest.approx(1.7, rel=1e-5)
    assert mean_period(t, np.ones_like(t)) is None
    assert compute(["period"], t, {"zdot": np.ones_like(t)}, (0.0, 10.0))["period"] is None


def test_invalid_and_failing_points_are_error_rows():
    d = design(metrics=["max:zdot", "events"], vary={"Bi": [5.0, -1.0], "tol": [1e-6, 0.0]})
    rows = [evaluate(d.spec(), p) for p in d.points]
    assert rows[0]["error"] == "" and rows[0]["max:zdot"] > 50.0
    assert rows[1]["error"].startswith("ValueError: ") and "tol" in rows[1]["error"]
    assert rows[2] == {"max:zdot": None, "events": None,
                       "error": "ValueError: Bi must be > 0, got Bi = -1.0"}


def test_si_scene_sweep_in_si_units(tmp_path):
    """An SI scene: SI names, window in seconds, outputs mapped by PlateSI (SPEC §10)."""
    (tmp_path / "si.toml").write_text('name = "si"\nt_end_s = 10.0\ndt_s = 0.05\n'
                                      "[parameters_si]\nM = 1.57\n[inputs]\nF = 9.31e4\n")
    d = Design.from_dict({"scene": "si.toml", "window": [2.0, 8.5], "metrics":
                          ["max:v", "mean:T_face", "stuck_fraction"],
                          "vary": {"h_c": [10500.0, 2000.0], "F": [9.31e4]}}, base=tmp_path)
    assert d.si and d.varied == ["h_c", "F"]
    got = evaluate(d.spec(), d.points[1])
    assert got["error"] == ""
    sc = Scene.load(tmp_path / "si.toml")
    sc2 = Scene.from_dict({**d.scene_table(d.points[1])})
    assert sc2.params.Bi == pytest.approx(sc.params.Bi * 2000.0 / 10500.0, rel=1e-12)
    r = simulate(sc2).to_si()
    w = (r["time"] >= 2.0 - 1e-8) & (r["time"] <= 8.5 + 1e-8)
    assert got["max:v"] == r["v"][w].max() and got["mean:T_face"] == np.mean(r["T_face"][w])
    with pytest.raises(ValueError, match="unknown name"):
        Design.from_dict({"scene": "si.toml", "window": [0.0, 1.0], "metrics": ["max:v"],
                          "vary": {"eps1": [1.0]}}, base=tmp_path)


def test_the_designs_of_docs_sweeps_md_load():
    import re
    import tomllib
    from pathlib import Path
    text = (Path(__file__).resolve().parents[2] / "docs" / "sweeps.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", text, re.S)
    assert len(blocks) == 2
    grid, sobol = (Design.from_dict(tomllib.loads(b)) for b in blocks)
    assert len(grid.points) == 9 and grid.fixed == {"h_T": 1.0}
    assert grid.grid["Bi"] == pytest.approx([5.0, 10.0, 20.0], rel=1e-15)
    assert len(sobol.points) == 64 and sobol.varied == ["eps1", "Bi"]


def test_cli_bad_design_and_wrong_fmu(tmp_path, capsys):
    from frogslider_core import cli
    assert cli.main(["sweep", str(tmp_path / "none.toml")]) == 2
    assert "none.toml" in capsys.readouterr().err
    (tmp_path / "d.toml").write_text('scene = "paper_eps800"\nwindow = [0.0, 1.0]\n'
                                     'metrics = ["max:zdot"]\n[vary]\nBI = [1.0]\n')
    assert cli.main(["sweep", str(tmp_path / "d.toml")]) == 2
    assert "unknown name(s) ['BI']" in capsys.readouterr().err
    (tmp_path / "d.toml").write_text('scene = "paper_eps800"\nwindow = [0.0, 1.0]\n'
                                     'metrics = ["max:zdot"]\n[vary]\nBi = [1.0]\n')
    (tmp_path / "x.fmu").write_text("not a zip")
    assert cli.main(["sweep", str(tmp_path / "d.toml"), "--fmu", str(tmp_path / "x.fmu"),
                     "--out", str(tmp_path / "o")]) == 2
    assert "not an FMU" in capsys.readouterr().err
