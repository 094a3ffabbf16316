"""Fast checks of the independent method-of-lines reference solver (SPEC §3, §4, §6, §8)."""
import importlib.util
import pathlib

import numpy as np
import pytest
from scipy.optimize import brentq

# Load by path: the reference shares no code with (and must not depend on) the package.
_path = pathlib.Path(__file__).resolve().parents[2] / "frogslider_core" / "baselines" / "mol.py"
_spec = importlib.util.spec_from_file_location("reference_mol", _path)
ref = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ref)
simulate_mol = ref.simulate_mol

BI = 5.0
MU = np.array([brentq(lambda m: m * np.tan(m) - BI, (k - 1) * np.pi + 1e-12,
                      (k - 0.5) * np.pi - 1e-12) for k in range(1, 300)])   # mu tan mu = Bi


def closed_form(t):
    """Bi*G_p, Bi*G_theta(1), Bi*G_theta(0) of SPEC §4 (response to a unit step of h_T)."""
    e = np.exp(-MU ** 2 * np.asarray(t)[:, None])
    den = BI * (BI + 1) + MU ** 2
    Gp = 1 / BI - (2 * BI / (MU ** 2 * den) * e).sum(1)
    G1 = 1 / BI - (2 / den * e).sum(1)
    G0 = 1 / BI - (2 / (np.cos(MU) * den) * e).sum(1)
    return BI * Gp, BI * G1, BI * G0


@pytest.mark.parametrize("kw, tol", [(dict(scheme="chebyshev", N=24), 1e-9),
                                     (dict(scheme="fv", n_cells=400), 2e-6)])
def test_pure_heating_matches_closed_form(kw, tol):
    t = np.r_[0.0, np.linspace(0.05, 3.0, 60)]
    r = simulate_mol({"gamma": 0.0}, t, h_F=0.0, h_T=1.0, **kw)
    p, th1, th0 = closed_form(t[1:])
    assert r["stuck"].all() and r["n_events"] == 0
    assert r["p"][0] == 0.0 and r["theta"][0] == 0.0      # continuous value at the h_T jump
    for key, exact in (("p", p), ("theta", th1), ("theta_center", th0)):
        assert np.abs(r[key][1:] - exact).max() < tol, key


def test_fv_is_second_order():
    t = np.linspace(0.05, 1.0, 20)
    err = [np.abs(simulate_mol({"gamma": 0.0}, t, h_F=0.0, scheme="fv", n_cells=n)["p"]
                  - closed_form(t)[0]).max() for n in (100, 200)]
    assert 3.6 < err[0] / err[1] < 4.4


def test_chebyshev_vs_finite_volume_stick_slip():
    t = np.round(np.arange(0.0, 5.0001, 0.05), 10)
    a = simulate_mol({"eps1": 800.0}, t, scheme="chebyshev", N=24)
    b = simulate_mol({"eps1": 800.0}, t, scheme="fv", n_cells=400)
    assert a["stuck"].any() and (a["stuck"] == b["stuck"]).all()
    assert [k for _, k in a["events"]] == ["stick", "slip"]
    for key in ("zdot", "p", "theta", "theta_center", "friction"):
        assert np.abs(a[key] - b[key]).max() < 3e-5 * np.abs(a[key]).max(), key
    assert abs(a["events"][0][0] - b["events"][0][0]) < 1e-5
    st = a["stuck"]
    assert np.all(a["zdot"][st] == 0.0) and np.allclose(a["friction"][st], 0.14)


def test_eps400_decays_at_linear_rate_to_stationary_state():
    """eps1 = 400 < 586.5: decays to (v_st, p_st) of (15)-(16) at the rate of the §6 root."""
    t = np.linspace(0.0, 150.0, 3001)
    r = simulate_mol({"eps1": 400.0}, t)
    assert abs(r["zdot"][-1] - 27.800436) < 1e-4 and abs(r["p"][-1] - 2.455631) < 1e-5
    dv = r["zdot"] - 27.800436
    i = np.flatnonzero((dv[1:-1] > dv[:-2]) & (dv[1:-1] > dv[2:])) + 1
    i = i[(t[i] > 20) & (t[i] < 80)]
    rate = np.polyfit(t[i], np.log(dv[i]), 1)[0]           # Re s of the §6 root: -0.11798
    period = np.diff(t[i]).mean()                           # 2 pi / Im s = 2 pi / 1.05865
    assert abs(rate + 0.11798) < 2e-3 and abs(period - 2 * np.pi / 1.05865) < 0.03


def test_drive_reversal_and_release():
    """h_F = 1 -> -1 while stuck: break-away in the negative direction; h_F -> 0: sticks."""
    t = np.round(np.linspace(0.0, 10.0, 201), 10)
    r = simulate_mol({}, t, h_F=[(0.0, 1.0), (3.0, -1.0), (8.0, 0.0)])
    kinds = [k for _, k in r["events"]]
    assert kinds[:2] == ["stick", "slip"] and kinds[-1] == "stick"
    assert r["friction"][t == 3.0][0] == pytest.approx(-0.14)   # right-continuous: new h_F
    assert (r["zdot"][(t > 3.5) & (t < 8.0)] <= 0).all()
    assert r["stuck"][-1] and r["friction"][-1] == 0.0
