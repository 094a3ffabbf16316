"""Scales (8)-(10), stationary states (15)-(16) and linear stability (SPEC §2, §5, §6, §8)."""
import argparse
import json
import math

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st
from scipy.optimize import brentq, minimize_scalar

from frogslider_core.cli import analysis
from frogslider_core.model.friction import Coulomb, Stribeck
from frogslider_core.model.scales import STEEL, scales
from frogslider_core.analysis.stability import (count_unstable_roots, critical_eps, stability_map,
                                       transfer_H)
from frogslider_core.analysis.stationary import residual, stationary_roots, stationary_state
from frogslider_core.model.thermal_modes import eigenvalues

GAMMA = 1.87
FIG2 = [(0.14, 20.0), (0.1, 20.0), (0.1, 5.0), (0.14, 5.0)]


def eq16(v, m0, Bi, gamma, law):
    """|F(v) - m0/(1 + gamma m0 v/Bi)|, written out independently of stationary.residual."""
    return abs(law.f_c + law.f_s * math.exp(-v / law.v_s) + law.f_v * v
               - m0 / (1.0 + gamma * m0 * v / Bi))


# ---- scales (8)-(10) ---------------------------------------------------------------------------

def test_steel_scales():
    s = scales(**STEEL)
    assert round(s["gamma"], 3) == 1.868
    assert round(s["t_star"], 2) == 16.95
    assert s["v_star"] == pytest.approx(5.9e-4, rel=1e-12)
    assert s["P_star"] == pytest.approx(3.325e7, rel=1e-12)
    assert set(s) == {"gamma", "t_star", "v_star", "P_star"}


def test_optional_groups():
    s = scales(**STEEL, alpha_T=100.0, m=78.0, F_star=1e6)
    assert s["Bi"] == pytest.approx(0.01 * 100.0 / 21.0)
    assert s["eps1"] == pytest.approx(2 * 3.325e7 * (1e-4 / 5.9e-6) ** 2 / (78.0 * 0.01))
    assert s["m0"] == pytest.approx(1e6 / (2 * 3.325e7))


@pytest.mark.parametrize("bad, word", [({"nu": 0.5}, "nu"), ({"nu": -1.0}, "nu"),
                                       ({"E": 0.0}, "E"), ({"L": -1.0}, "L"),
                                       ({"T0": float("nan")}, "T0"), ({"lam": 0.0}, "lambda")])
def test_scales_reject_bad_input(bad, word):
    with pytest.raises(ValueError, match=word):
        scales(**{**STEEL, **bad})


# ---- stationary states (15)-(16) ---------------------------------------------------------------

def test_case4_unique_root():
    roots = stationary_roots(0.14, 5.0, GAMMA)
    assert len(roots) == 1
    r = roots[0]
    assert round(r["v_st"], 2) == 27.80
    assert round(r["p_st"], 3) == 2.456
    assert not r["runaway"] and not r["tangent"]
    assert r["p_st"] == pytest.approx(1.0 / (1.0 - r["nu"]), rel=1e-14)


@pytest.mark.parametrize("m0, Bi", FIG2)
def test_fig2_cases(m0, Bi):
    """Every Fig. 2 case has m0 > F_static, so R(0+) < 0 < R(inf); the scan finds one root each."""
    law = Stribeck()
    roots = stationary_roots(m0, Bi, GAMMA, law)
    assert len(roots) == 1
    for r in roots:
        assert eq16(r["v_st"], m0, Bi, GAMMA, law) < 1e-10
        assert r["p_st"] == pytest.approx(1.0 + GAMMA * m0 * r["v_st"] / Bi, rel=1e-12)


def test_two_roots_below_breakaway():
    """m0 < F_static: R(0+) > 0, so roots come in pairs; here two (Bi = 20, m0 = 0.07)."""
    roots = stationary_roots(0.07, 20.0, GAMMA)
    assert [round(r["v_st"], 3) for r in roots] == [21.394, 78.084]


def test_no_root_when_drive_too_small():
    assert stationary_roots(0.04, 5.0, GAMMA) == []
    assert stationary_roots(0.0, 5.0, GAMMA) == []


def test_tangential_double_root():
    law = Stribeck()

    def min_residual(m0):
        return minimize_scalar(lambda v: float(residual(v, m0, 20.0, GAMMA, law)), bounds=(1, 300),
                               method="bounded", options={"xatol": 1e-12}).fun

    m_star = brentq(min_residual, 0.06, 0.065, xtol=1e-17)
    roots = stationary_roots(m_star, 20.0, GAMMA, law)
    assert len(roots) == 1 and roots[0]["tangent"]
    assert eq16(roots[0]["v_st"], m_star, 20.0, GAMMA, law) < 1e-10
    assert len(stationary_roots(m_star * (1 + 1e-6), 20.0, GAMMA, law)) == 2
    assert stationary_roots(m_star * (1 - 1e-6), 20.0, GAMMA, law) == []


def test_negative_drive_mirrors():
    pos, neg = stationary_roots(0.14, 5.0, GAMMA), stationary_roots(-0.14, 5.0, GAMMA)
    assert neg[0]["v_st"] == -pos[0]["v_st"] and neg[0]["p_st"] == pos[0]["p_st"]


def test_runaway_flag_large_gamma():
    """nu >= 1 (no bounded stationary temperature) at an imposed speed; the roots of (16)
    themselves always have nu = x/(1 + x) < 1 for m0 > 0, however large gamma is."""
    s = stationary_state(27.8, 5.0, 100.0)
    assert s["runaway"] and s["nu"] > 1 and s["p_st"] is None
    assert not stationary_state(27.8, 5.0, GAMMA)["runaway"]
    roots = stationary_roots(0.14, 5.0, 100.0)
    assert roots and not any(r["runaway"] for r in roots)
    assert all(r["nu"] < 1 for r in roots)


@settings(max_examples=60, deadline=None)
@given(m0=st.floats(0.01, 0.3), Bi=st.floats(0.5, 100.0), gamma=st.floats(0.0, 10.0),
       f_c=st.floats(0.01, 0.1), f_s=st.floats(0.0, 0.1), v_s=st.floats(0.5, 100.0),
       f_v=st.floats(0.0, 1e-3))
@example(m0=0.0625, Bi=1.0, gamma=0.0, f_c=0.0625, f_s=0.0625, v_s=2.0, f_v=0.0)  # F -> m0: plateau
def test_property_roots_satisfy_eq16(m0, Bi, gamma, f_c, f_s, v_s, f_v):
    law = Stribeck(f_c, f_s, v_s, f_v)
    v_max = 1e3
    roots = stationary_roots(m0, Bi, gamma, law, v_max=v_max)
    for r in roots:
        assert 0 < r["v_st"] <= v_max
        assert eq16(r["v_st"], m0, Bi, gamma, law) < 1e-10
        assert r["nu"] < 1 and r["p_st"] == pytest.approx(1 / (1 - r["nu"]), rel=1e-12)
    # the residual's sign at the ends fixes the parity of the number of simple roots
    ends = residual(np.array([1e-9 * v_max, v_max]), m0, Bi, gamma, law)
    simple = sum(not r["tangent"] for r in roots)
    assert simple % 2 == (1 if ends[0] * ends[1] < 0 else 0)


# ---- linear stability (SPEC §6) ----------------------------------------------------------------

def test_transfer_function_matches_modal_sum():
    """H(s) = s L[G_p](s) = 1/Bi - sum 2Bi s/(mu^2 (Bi(Bi+1) + mu^2)(s + mu^2)), kernel (14)."""
    Bi = 5.0
    mu = eigenvalues(Bi, 20000)
    c = 2 * Bi / (mu ** 2 * (Bi * (Bi + 1) + mu ** 2))
    for s in (0.5, 1j, 3 + 4j, 1.29j, 1e-5, 2e-4j):
        assert transfer_H(s, Bi) == pytest.approx(1 / Bi - np.sum(c * s / (s + mu ** 2)), rel=1e-9)
    assert transfer_H(0.0, Bi) == 1 / Bi
    assert np.all(np.isfinite(transfer_H(np.array([1e8, 1e12j, 1e300]), Bi)))


@pytest.fixture(scope="module")
def case4():
    r = stationary_roots(0.14, 5.0, GAMMA)[0]
    return r, critical_eps(r["v_st"], r["p_st"], 5.0, GAMMA)


def test_case4_critical_eps(case4):
    _, c = case4
    assert f"{c['eps_crit']:.4g}" == "586.5"
    assert c["omega"] == pytest.approx(1.291, abs=5e-4)
    assert c["period"] == pytest.approx(4.87, abs=5e-3)
    assert not c["static_unstable"] and c["dRe_s_deps"] > 0


def test_case4_stable_below_unstable_above(case4):
    r, c = case4
    args = (r["v_st"], r["p_st"], 5.0, GAMMA)
    e = c["eps_crit"]
    for eps in (1.0, 100.0, 400.0, 0.999 * e):
        assert count_unstable_roots(eps, *args) == 0
    for eps in (1.001 * e, 800.0, 1e4):
        assert count_unstable_roots(eps, *args) == 2


def test_statically_unstable_root():
    """The lower root of a pair, where the residual of (16) decreases, has a real root s > 0."""
    low, high = stationary_roots(0.07, 20.0, GAMMA)
    c = critical_eps(low["v_st"], low["p_st"], 20.0, GAMMA)
    assert c["eps_crit"] is None and c["static_unstable"]
    assert count_unstable_roots(10.0, low["v_st"], low["p_st"], 20.0, GAMMA) == 1
    c = critical_eps(high["v_st"], high["p_st"], 20.0, GAMMA)
    assert c["eps_crit"] > 0 and not c["static_unstable"]


def test_coulomb_never_loses_stability():
    law = Coulomb()
    r = stationary_roots(0.1, 5.0, GAMMA, law)[0]
    c = critical_eps(r["v_st"], r["p_st"], 5.0, GAMMA, law)
    assert c["eps_crit"] is None and not c["static_unstable"]
    assert count_unstable_roots(1e5, r["v_st"], r["p_st"], 5.0, GAMMA, law) == 0


def test_stability_map_rows():
    rows = stability_map([0.04, 0.14], 5.0, GAMMA)
    assert rows[0]["v_st"] is None and rows[0]["eps_crit"] is None
    assert f"{rows[1]['eps_crit']:.4g}" == "586.5"


# ---- CLI ---------------------------------------------------------------------------------------

def run_cli(argv, capsys):
    parser = argparse.ArgumentParser(prog="frogslider")
    analysis.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    code = args.func(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_scales_json(capsys):
    code, out, _ = run_cli(["scales", "--json"], capsys)
    d = json.loads(out)
    assert code == 0 and round(d["gamma"], 3) == 1.868 and d["P_star"] == pytest.approx(3.325e7)
    code, out, _ = run_cli(["scales", "--alpha_T", "100", "--m", "78", "--F_star", "1e6", "--json"],
                           capsys)
    assert {"Bi", "eps1", "m0"} <= set(json.loads(out))


def test_cli_stationary_and_stability_json(capsys):
    code, out, _ = run_cli(["stationary", "--m0", "0.14", "--Bi", "5", "--gamma", "1.87", "--json"],
                           capsys)
    roots = json.loads(out)["roots"]
    assert code == 0 and len(roots) == 1 and round(roots[0]["v_st"], 2) == 27.80
    code, out, _ = run_cli(["stability", "--json"], capsys)
    r = json.loads(out)["roots"][0]
    assert code == 0 and f"{r['eps_crit']:.4g}" == "586.5"
    assert r["omega"] == pytest.approx(1.291, abs=5e-4)
    code, out, _ = run_cli(["stability", "--law", "coulomb", "--json"], capsys)
    r = json.loads(out)["roots"][0]
    assert r["eps_crit"] is None and r["static_unstable"] is False and "stable" in r["note"]


def test_cli_text_and_errors(capsys):
    code, out, _ = run_cli(["stability", "--eps1", "800"], capsys)
    assert code == 0 and "586.5" in out and "n_unstable" in out
    code, _, err = run_cli(["stationary", "--Bi", "-1"], capsys)
    assert code == 2 and "Bi" in err
    code, _, err = run_cli(["scales", "--nu", "0.7"], capsys)
    assert code == 2 and "nu" in err
