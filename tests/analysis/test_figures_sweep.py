"""Sweeps on dask (sweep/engine.py), the linear stability checked by simulation, and the figures."""
import math

import numpy as np
import pytest

from frogslider_core import cli
from frogslider_core.analysis.figures import (case4_threshold, plot_bifurcation, plot_fig2,
                                     plot_stability_map, summarize_bifurcation)
from frogslider_core.solver.stepper import FrogSlider
from frogslider_core.analysis.stability import characteristic, critical_eps
from frogslider_core.analysis.stationary import stationary_roots, stationary_state
from frogslider_core.analysis.attractor import attractor_extrema, stationary_start
from frogslider_core.sweep.engine import load_csv, run_sweep, sweep_client, write_csv

CASE4 = dict(m0=0.14, Bi=5.0, gamma=1.87)


@pytest.fixture(scope="module")
def client():
    with sweep_client() as c:  # the default: LocalCluster, a process per core x 1 thread
        yield c


@pytest.fixture(scope="module")
def case4():
    r = stationary_roots(**CASE4)[0]
    c = critical_eps(r["v_st"], r["p_st"], CASE4["Bi"], CASE4["gamma"])
    return {"v_st": r["v_st"], "p_st": r["p_st"], "eps_crit": c["eps_crit"], "omega": c["omega"]}


# ----------------------------------------------------------------------------- (a) sweeps
def test_sweep_in_order_and_csv_round_trip(client, tmp_path):
    points = [{"v": 27.8, "Bi": 5.0, "gamma": 1.87}, {"v": 1000.0, "Bi": 0.1, "gamma": 1.87},
              {"v": 8.0, "Bi": 5.0, "gamma": 0.0}, {"v": 150.0, "Bi": 20.0, "gamma": 1.87}]
    path = tmp_path / "sweep.csv"
    rows = run_sweep(stationary_state, points, scheduler=client, progress=False, csv_path=path)
    assert rows == [{**p, **stationary_state(**p)} for p in points]
    assert rows[1]["runaway"] is True and rows[1]["p_st"] is None
    assert load_csv(path) == rows  # floats exact (repr), None and bools restored


def test_sweep_expands_list_results(client):
    points = [{"m0": 0.08, "Bi": 20.0, "gamma": 1.87}, {"m0": 0.05, "Bi": 5.0, "gamma": 1.87},
              {"m0": 0.14, "Bi": 5.0, "gamma": 1.87}]
    rows = run_sweep(stationary_roots, points, scheduler=client, progress=False)
    expect = [{**p, **r} for p in points for r in stationary_roots(**p)]
    assert rows == expect and [r["m0"] for r in rows] == [0.08, 0.08, 0.14]


def test_attractor_extrema_on_cluster(client, case4):
    rows = run_sweep(attractor_extrema, [{"eps1": 800.0}, {"eps1": 300.0}], scheduler=client,
                     progress=False)
    cyc, eq = rows
    assert [r["eps1"] for r in rows] == [800.0, 300.0]
    assert cyc["attractor"] == "cycle" and cyc["converged"] and cyc["zdot_min"] == 0.0
    assert 0.1 < cyc["stuck_fraction"] < 0.3
    assert 50.0 < cyc["zdot_max"] < 60.0
    assert eq["attractor"] == "stationary" and eq["converged"] and eq["stuck_fraction"] == 0.0
    assert abs(eq["zdot_min"] - case4["v_st"]) < 0.05 and abs(eq["zdot_max"] - case4["v_st"]) < 0.05


def test_sweep_error_is_raised(client):
    with pytest.raises(ValueError, match="start must be") as info:
        run_sweep(attractor_extrema, [{"eps1": 500.0, "start": "nowhere"}], scheduler=client,
                  progress=False)
    assert "'start': 'nowhere'" in "".join(getattr(info.value, "__notes__", []))


# ---------------------------------------------- (b) linear stability against simulation
def _root_near(s, eps1, st):
    """Newton on the characteristic function D(s) of SPEC §6."""
    args = (eps1, st["v_st"], st["p_st"], CASE4["Bi"], CASE4["gamma"])
    for _ in range(50):
        h = 1e-6
        d = characteristic(s, *args)
        ds = (characteristic(s + h, *args) - characteristic(s - h, *args)) / (2 * h)
        s = s - d / ds
        if abs(d) < 1e-13:
            break
    return complex(s)


def _perturbed_run(eps1, st, t_end=80.0, dt=0.05):
    sl = FrogSlider(eps1=eps1, **CASE4)
    stationary_start(sl, st["v_st"], st["p_st"], 1e-3)
    # the state really is the stationary one: p = p_st (modes + quasi-static tail)
    assert sl.outputs()["p"] == pytest.approx(st["p_st"], rel=1e-5)
    n = int(round(t_end / dt))
    t = dt * np.arange(1, n + 1)
    z = np.empty(n)
    for k in range(n):
        sl.advance(dt, 1.0, 1.0)
        z[k] = sl.outputs(which=("zdot",))["zdot"]
    return t, z - st["v_st"]


def _period(t, dev):
    """Mean period from the upward zero crossings of dev (linear interpolation)."""
    k = np.flatnonzero((dev[:-1] < 0.0) & (dev[1:] >= 0.0))
    tc = t[k] - dev[k] * (t[k + 1] - t[k]) / (dev[k + 1] - dev[k])
    tc = tc[tc > 5.0]  # past the fast thermal transient
    return float(np.mean(np.diff(tc))), tc.size


def _growth_rate(t, dev, t1=10.0, t2=70.0, half=5.0):
    amp = lambda tm: np.max(np.abs(dev[(t > tm - half) & (t < tm + half)]))
    return math.log(amp(t2) / amp(t1)) / (t2 - t1)


@pytest.mark.parametrize("factor", [0.95, 1.05])
def test_perturbation_decays_below_grows_above(case4, factor):
    eps1 = factor * case4["eps_crit"]
    t, dev = _perturbed_run(eps1, case4)
    s = _root_near(1j * case4["omega"], eps1, case4)
    rate = _growth_rate(t, dev)
    assert (rate < 0.0) if factor < 1 else (rate > 0.0)
    assert rate == pytest.approx(s.real, rel=0.05)  # |Re s| = 0.0186 here (observed: 1 %)
    period, n = _period(t, dev)
    assert n >= 12
    assert period == pytest.approx(2 * math.pi / s.imag, rel=2e-3)
    assert np.max(np.abs(dev)) < 0.5  # stayed in the linear regime (v_st = 27.8)


def test_frequency_at_threshold_matches_omega(case4):
    t, dev = _perturbed_run(case4["eps_crit"], case4)
    period, _ = _period(t, dev)
    assert 2 * math.pi / period == pytest.approx(case4["omega"], rel=0.02)
    assert abs(_growth_rate(t, dev)) < 2e-3  # neutral: |rate| << 0.0186 at 5 % off


# ------------------------------------------------------------------------ (c) figures
def _small_data(tmp_path):
    bif = [{"eps1": 400.0, "start": "rest", "zdot_min": 27.79, "zdot_max": 27.81,
            "stuck_fraction": 0.0, "converged": True, "tau_end": 100.0},
           {"eps1": 550.0, "start": "rest", "zdot_min": 27.5, "zdot_max": 28.1,
            "stuck_fraction": 0.0, "converged": False, "tau_end": 400.0},
           {"eps1": 570.0, "start": "rest", "zdot_min": 0.0, "zdot_max": 47.4,
            "stuck_fraction": 0.05, "converged": True, "tau_end": 60.0},
           {"eps1": 570.0, "start": "stationary", "zdot_min": 27.78, "zdot_max": 27.82,
            "stuck_fraction": 0.0, "converged": True, "tau_end": 60.0},
           {"eps1": 800.0, "start": "rest", "zdot_min": 0.0, "zdot_max": 54.1,
            "stuck_fraction": 0.16, "converged": True, "tau_end": 60.0}]
    smap = [{"m0": 0.08, "Bi": 5.0, "gamma": 1.87, "v_st": None, "eps_crit": None,
             "reason": "no stationary root of (16)"},
            {"m0": 0.14, "Bi": 5.0, "gamma": 1.87, "v_st": 27.8, "eps_crit": 586.5, "root": 0},
            {"m0": 0.3, "Bi": 5.0, "gamma": 1.87, "v_st": 43.96, "eps_crit": 261.0, "root": 0},
            {"m0": 0.08, "Bi": 20.0, "gamma": 1.87, "v_st": 9.2, "eps_crit": None,
             "static_unstable": True, "root": 0},
            {"m0": 0.08, "Bi": 20.0, "gamma": 1.87, "v_st": 100.4, "eps_crit": 7.5e5, "root": 1},
            {"m0": 0.3, "Bi": 20.0, "gamma": 1.87, "v_st": 200.0, "eps_crit": 1.9e9, "root": 0}]
    write_csv(bif, tmp_path / "bifurcation.csv")
    write_csv(smap, tmp_path / "stability_map.csv")
    return bif, smap


def _is_png(path):
    data = path.read_bytes()
    return len(data) > 5000 and data[:8] == b"\x89PNG\r\n\x1a\n"


def test_plots_from_small_csv(tmp_path, case4):
    _small_data(tmp_path)
    bif, smap = load_csv(tmp_path / "bifurcation.csv"), load_csv(tmp_path / "stability_map.csv")
    assert summarize_bifurcation(bif, case4["eps_crit"]) == {
        "stick_onset": 570.0, "last_without_stick": 550.0, "kind": "subcritical"}
    for p in (plot_bifurcation(bif, tmp_path / "b.png", case4),
              plot_stability_map(smap, tmp_path / "m.png"), plot_fig2(tmp_path / "f2.png")):
        assert _is_png(p)


def test_cli_figures_from_csv(tmp_path, capsys):
    assert cli.main(["figures", "--out", str(tmp_path / "none"), "--from-csv", "--quiet"]) == 2
    assert "missing" in capsys.readouterr().err
    _small_data(tmp_path)
    assert cli.main(["figures", "--out", str(tmp_path), "--from-csv", "--quiet"]) == 0
    assert "subcritical" in capsys.readouterr().out
    for name in ("fig2_stationary", "fig3_time_histories", "stability_map", "bifurcation"):
        assert _is_png(tmp_path / f"{name}.png")


def test_case4_threshold_reference_numbers():
    thr = case4_threshold()
    assert thr["v_st"] == pytest.approx(27.80, abs=5e-3)
    assert thr["eps_crit"] == pytest.approx(586.5, abs=0.05)
    assert thr["omega"] == pytest.approx(1.291, abs=5e-4)
