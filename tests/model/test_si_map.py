"""The SI <-> tau map (frogslider_core.model.si, SPEC §10) against SPEC §2's steel numbers, its
round trips, T0 independence of the SI results, bad-input messages and SI scenes."""
import math

import numpy as np
import pytest

from frogslider_core import FrogSlider
from frogslider_core.model.parameters import Parameters
from frogslider_core.model.si import OUTPUTS_SI, PlateSI
from frogslider_core.scene import Scene, simulate

M_PAPER = 2.388e7  # kg on 0.01 m^2: eps1 = 800 (SPEC §10 "about 2.4e7 kg")


def test_steel_scales_of_spec_2():
    p = PlateSI()
    assert round(p.t_star, 2) == 16.95
    assert p.v_star == pytest.approx(5.9e-4, rel=1e-12)
    assert p.P_star == pytest.approx(3.325e7, rel=1e-12)
    assert round(p.gamma, 3) == 1.868
    assert p.Bi == pytest.approx(5.0, rel=1e-12)                    # h_c = 10500
    assert f"{p.eps1:.2g}" == "1.2e+10"                              # M = 1.57 kg
    assert PlateSI(M=M_PAPER).eps1 == pytest.approx(800.0, rel=1e-3)  # the paper's inertia
    assert p.F_star == pytest.approx(2 * 0.01 * 3.325e7)


def test_parameters_and_inputs_of_the_default_plate():
    p = PlateSI()
    P = p.parameters()
    assert isinstance(P, Parameters)
    assert P.m0 == 1.0 and P.v_s == pytest.approx(20.0, rel=1e-12) and P.f_v == 0.0
    assert (P.f_c, P.f_s) == (0.045384, 0.046685) and P.z0 == 0.0
    assert p.h_F(9.31e4) == pytest.approx(0.14, rel=1e-12)   # SPEC §10: F start = m0 h_F 0.14
    assert p.h_T(p.T_ref + 5.0) == pytest.approx(1.0, rel=1e-12)
    assert PlateSI(f_v=2.0).parameters().f_v == pytest.approx(2.0 * 5.9e-4)
    assert PlateSI(x0=0.003).parameters().z0 == pytest.approx(0.3)


@pytest.mark.parametrize("T0", [5.0, 0.37, 80.0])
def test_round_trips(T0):
    p = PlateSI(T0=T0, L=0.02, a_th=1.1e-5, A=0.05)
    for F in (-3.0e4, 0.0, 9.31e4, 1e7):
        assert p.F(p.h_F(F)) == pytest.approx(F, rel=1e-14, abs=1e-9)
    for T in (250.0, 293.15, 1500.0):
        assert p.T_amb(p.h_T(T)) == pytest.approx(T, rel=1e-14)
    for t in (0.0, 1.0, 333.3):
        assert p.t(p.tau(t)) == pytest.approx(t, rel=1e-14)
    si = p.to_si({"z": 2.0, "zdot": 3.0, "p": 1.5, "theta": 2.0, "theta_center": 0.5,
                  "friction": 0.1, "stuck": 1.0})
    assert set(si) == set(OUTPUTS_SI)
    assert si["x"] == pytest.approx(0.04) and si["v"] == pytest.approx(3.0 * p.v_star)
    assert si["P"] == pytest.approx(1.5 * p.P_star)
    assert si["T_face"] == pytest.approx(p.T_ref + 2.0 * T0)
    assert si["T_center"] == pytest.approx(p.T_ref + 0.5 * T0)
    assert si["F_friction"] == pytest.approx(0.1 * 2 * p.A * p.P_star)
    assert si["stuck"] is True


def _run_si(T0, M, n, tol, F=9.31e4, T_amb=298.15, dt_s=0.85):
    """n communication steps of dt_s seconds with F, T_amb held, mapped to SI."""
    p = PlateSI(M=M, T0=T0)
    s = FrogSlider(p.parameters(), options={"tol": tol})
    rows = []
    for _ in range(n):
        s.advance(p.tau(dt_s), p.h_F(F), p.h_T(T_amb))
        rows.append(p.to_si(s.outputs()))
    out = {k: np.array([r[k] for r in rows], dtype=float) for k in rows[0]}
    out["T_face"] -= p.T_ref  # compare the temperature rises
    out["T_center"] -= p.T_ref
    return out


@pytest.mark.parametrize("M, n", [(M_PAPER, 70), (1.57, 12)])
def test_si_results_do_not_depend_on_T0(M, n):
    """T0 = 5 K against 3 K (not a power of two: no exact float rescaling): the SI outputs
    agree to <= 1e-12 relative at tol = 1e-12 (paper plate: tau 0..3.5, through its first stick;
    default plate: tau 0..0.6, the start-up flight and flash, then stuck). (At the default tol 1e-6 they agree to ~1e-8:
    the core's error norm 1 + |x| on tau quantities is not scale-invariant.)"""
    a = _run_si(5.0, M, n, 1e-12)
    b = _run_si(3.0, M, n, 1e-12)
    assert np.any(a["stuck"] != a["stuck"][0]) or M == 1.57  # the paper plate stick-slips
    for k in ("v", "x", "P", "T_face", "T_center", "F_friction"):
        scale = max(float(np.max(np.abs(a[k]))), 1e-300)
        dev = float(np.max(np.abs(a[k] - b[k]))) / scale
        assert dev <= 1e-12, (k, dev)
    assert np.array_equal(a["stuck"], b["stuck"])


@pytest.mark.parametrize("bad, words", [
    ({"nu": 0.5}, ["nu", "0.5", "[0, 0.5)"]), ({"nu": -0.1}, ["nu", "-0.1"]),
    ({"L": 0.0}, ["L", "0.0", " m"]), ({"M": -1.0}, ["M", "-1.0", "kg"]),
    ({"A": float("inf")}, ["A", "inf", "m^2"]), ({"a_th": 0.0}, ["a_th", "m^2/s"]),
    ({"k_th": 0.0}, ["k_th", "W/(m K)"]), ({"E": -1.0}, ["E", "Pa"]),
    ({"alpha_th": 0.0}, ["alpha_th", "1/K"]), ({"h_c": 0.0}, ["h_c", "W/(m^2 K)"]),
    ({"T_ref": 0.0}, ["T_ref", "0.0 K"]), ({"f_c": -0.1}, ["f_c", "-0.1"]),
    ({"f_s": float("nan")}, ["f_s", "nan"]), ({"f_v": -1.0}, ["f_v", "s/m"]),
    ({"v_s": 0.0}, ["v_s", "m/s"]), ({"x0": float("nan")}, ["x0", "m"]),
    ({"T0": 0.0}, ["T0", "K"]), ({"E": "steel"}, ["E", "'steel'"]),
])
def test_bad_parameters_name_variable_value_unit(bad, words):
    with pytest.raises(ValueError) as e:
        PlateSI(**bad)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_bad_inputs_name_variable_value_unit():
    p = PlateSI()
    for T in (0.0, -10.0):
        with pytest.raises(ValueError, match=r"T_amb .* > 0 K, got T_amb = .*K"):
            p.h_T(T)
    with pytest.raises(ValueError, match=r"F .*finite, got F = nan N"):
        p.h_F(float("nan"))
    with pytest.raises(ValueError, match="unknown SI parameter"):
        PlateSI.from_dict({"mass": 1.0})
    with pytest.raises(ValueError, match="unknown output"):
        p.to_si({"speed": 1.0})


def test_si_scene_maps_through_the_plate():
    """A [parameters_si] scene (times in s, F in N, T_amb in K) is the tau scene of the map."""
    plate = PlateSI(M=M_PAPER)
    t_star = plate.t_star
    sc = Scene.from_dict({"name": "si", "t_end_s": 4.0 * t_star, "dt_s": 0.05 * t_star,
                          "parameters_si": {"M": M_PAPER},
                          "inputs": {"F": 9.31e4, "T_amb": [[0.0, 298.15], [2.0 * t_star, 296.0]]}})
    assert sc.si == plate and sc.params == plate.parameters()
    assert sc.t_end == pytest.approx(4.0) and sc.dt == pytest.approx(0.05)
    assert sc.h_F == pytest.approx(0.14)
    assert sc.h_T[1][0] == pytest.approx(2.0) and sc.h_T[1][1] == pytest.approx(0.57)
    tau = Scene(params=plate.parameters(), h_F=0.14, h_T=[[0.0, 1.0], [2.0, 0.57]], t_end=4.0,
                dt=0.05)
    r, q = simulate(sc), simulate(tau)
    si = r.to_si()
    assert si["time"][-1] == pytest.approx(4.0 * t_star)
    np.testing.assert_allclose(si["v"], plate.v_star * q["zdot"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(si["P"], plate.P_star * q["p"], rtol=1e-12)
    with pytest.raises(ValueError, match="not an SI scene"):
        q.to_si()
    with pytest.raises(ValueError, match="unknown key"):
        Scene.from_dict({"parameters_si": {}, "t_end": 3.0})
    with pytest.raises(ValueError, match="T_amb"):
        Scene.from_dict({"parameters_si": {}, "inputs": {"T_amb": -3.0}})
    with pytest.raises(ValueError, match="unknown input"):
        Scene.from_dict({"parameters_si": {}, "inputs": {"h_F": 1.0}})


def test_default_si_scene_is_the_spec_start():
    sc = Scene.from_dict({"parameters_si": {}})
    assert sc.h_F == pytest.approx(0.14) and sc.h_T == pytest.approx(1.0)
    assert sc.t_end == pytest.approx(20.0) and sc.dt == pytest.approx(0.05)
    assert math.isclose(sc.params.eps1, PlateSI().eps1)


@pytest.mark.parametrize("kw, words", [
    ({"a_th": 1e-300}, "a_th = 1e-300 m^2/s make t*^2 = (L^2/a_th)^2 > 1.8e+308 s^2: it overflows"),
    ({"L": 1e200}, "L = 1e+200 m, a_th = 5.9e-06 m^2/s make t* = L^2/a_th > 1.8e+308 s"),
    ({"E": 1e-300, "alpha_th": 1e-10}, "make P* = T0 E alpha_th/(1 - 2 nu) = 1.25e-309 Pa, below "
                                       "2.2e-308: it underflows"),
    ({"f_v": 1e-300, "a_th": 1e-20}, "make f_v v* = f_v a_th/L = 1e-318, below 2.2e-308: it "
                                     "underflows"),
])
def test_si_values_valid_alone_that_have_no_tau_model_together(kw, words):
    plate = PlateSI(**kw)   # each value is valid on its own
    with pytest.raises(ValueError) as e:
        plate.parameters()
    assert words in str(e.value)


def test_si_inputs_and_times_that_overflow_the_map_are_named():
    with pytest.raises(ValueError, match=r"F = 1e\+300 N makes h_F = F/\(2 A P\*\) > 1.8e\+308"):
        PlateSI(E=1e-300).h_F(1e300)
    with pytest.raises(ValueError, match=r"t = 1e\+300 s makes tau = t/t\* > 1.8e\+308"):
        PlateSI(L=1e-150, a_th=1.0).tau(1e300)
    p = PlateSI()  # the map itself is as before: the same operations, bit for bit
    assert p.parameters().eps1 == 2.0 * p.P_star * p.t_star ** 2 * p.A / (p.M * p.L)
    assert p.h_F(9.31e4) == 9.31e4 / p.F_star and p.tau(0.5) == 0.5 / p.t_star
