"""The Volterra baseline and the benchmark: fast smoke checks."""
import numpy as np
import pytest

from frogslider_core.tools import bench
from frogslider_core.baselines.mol import simulate_mol
from frogslider_core.model.thermal_modes import G_p, G_theta
from frogslider_core.baselines.volterra import _Kernel, simulate_volterra


def test_pure_heating_is_the_step_response():
    """gamma = 0, h_F = 0: p = Bi G_p and theta(1) = Bi G_theta(1, .) (SPEC §8), on the grid."""
    r = simulate_volterra({"gamma": 0.0}, t_end=2.0, N=40, h_F=0.0, h_T=1.0)
    t = r["time"][1:]
    assert r["p"][0] == 0.0 and r["theta"][0] == 0.0
    assert np.abs(r["p"][1:] - 5.0 * G_p(t, 5.0)).max() < 1e-12
    assert np.abs(r["theta"][1:] - 5.0 * G_theta(1.0, t, 5.0)).max() < 1e-6
    assert r["stuck"].all() and np.all(r["zdot"] == 0.0)


def test_product_weights_integrate_linear_heat_exactly():
    """Cell weights: a constant Q gives G(tau_n); a linear Q gives int_0^tau G(s) ds."""
    from frogslider_core.model.thermal_modes import eigenvalues
    Bi, h, N = 5.0, 0.05, 40
    mu = eigenvalues(Bi, 20000)
    lam = mu * mu
    a = 2.0 / (Bi * (Bi + 1.0) + lam)          # G_theta(1, .): the weakly singular kernel
    K = _Kernel(a, lam, Bi, h, N)
    n = N
    Q = np.ones(N + 1)
    conv = K.w_new1 * Q[n] + np.dot(K.C_rev[N - n + 1:N], Q[1:n]) + K.w_old[n - 1] * Q[0]
    assert conv == pytest.approx(1.0 / Bi - np.exp(-lam * n * h) @ a, abs=1e-12)
    Q = h * np.arange(N + 1)                    # Q(xi) = xi: int_0^T xi G'(T - xi) = int_0^T G
    conv = K.w_new1 * Q[n] + np.dot(K.C_rev[N - n + 1:N], Q[1:n]) + K.w_old[n - 1] * Q[0]
    T = n * h
    exact = T / Bi - np.sum(a * -np.expm1(-lam * T) / lam)
    assert conv == pytest.approx(exact, abs=1e-9)


def test_volterra_converges_on_a_short_stick_slip_scene():
    """eps1 = 800 to tau = 4 (slip, stick, break-away): error falls like h^~2 against the MOL."""
    t = np.round(np.arange(0.0, 4.0 + 1e-9, 0.05), 10)
    ref = simulate_mol({}, t, method="Radau", scheme="chebyshev", N=24, rtol=1e-10, atol=1e-12)
    assert ref["n_events"] >= 2
    mask = t >= 0.5
    errs = []
    for N in (160, 320, 640):
        r = simulate_volterra({}, t_end=4.0, N=N, t_eval=t)
        errs.append(max(np.abs(r[k][mask] - ref[k][mask]).max() / np.abs(ref[k][mask]).max()
                        for k in ("zdot", "p", "theta")))
    assert errs[0] > errs[1] > errs[2]
    order = np.log2(errs[1] / errs[2])
    assert 1.3 < order < 3.0, errs
    assert errs[2] < 2e-3


def test_bench_registers_in_the_cli():
    from frogslider_core.cli import build_parser
    args = build_parser().parse_args(["bench", "--quick", "--out", "x"])
    assert args.command == "bench" and args.quick and args.out == "x"


def test_bench_smoke_writes_the_report(tmp_path):
    R = bench.run(tmp_path, bench.Config.smoke(), verbose=False)
    md = (tmp_path / "bench.md").read_text()
    png = tmp_path / "work_precision.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "scaling.png").is_file() and (tmp_path / "profile.txt").is_file()
    for section in ("## Reference", "## Targets", "## Error and cost", "## Observed orders",
                    "## Cost against tau_end", "## Profile of the core"):
        assert section in md
    fams = {r["family"] for r in R["rows"]}
    assert {"core", "Volterra (product trapezoid)"} <= fams
    assert any(f.startswith("MOL Radau") for f in fams)
    finite = [r for r in R["rows"] if np.isfinite(r.get("err", np.inf))]
    assert len(finite) == len(R["rows"])
    assert all(r["cpu"] > 0 for r in finite)
    # the Volterra rows converge; the core is far more accurate than its coarsest N
    vol = [r["err"] for r in R["rows"] if r["family"].startswith("Volterra")]
    assert vol == sorted(vol, reverse=True)
    lines = bench.target_lines(R)
    assert any("SI default plate" in ln for ln in lines)
    # five, then issue 18's: the speed-up at each of the 4 error levels, err <= tol with the
    # err~tol slope on the dense-output run (the target) and on the default run (n/a, shown
    # beside it); the smoke config has no tol 1e-10 run, so no mode-count line
    assert len(lines) == 11 and all(ln.split(":")[0].strip() in ("PASS", "FAIL", "n/a")
                                    for ln in lines)
    assert sum("the fastest baseline at equal accuracy" in ln for ln in lines) == 4
    slope_lines = [ln for ln in lines if "err~tol slope" in ln]
    assert len(slope_lines) == 2 and "dense output" in slope_lines[0]
    assert slope_lines[1].startswith("n/a")
    dense = [r for r in R["rows"] if r["family"] == "core, dense output"]
    assert dense and all(r["n_steps"] <= c["n_steps"] for r, c in zip(dense, (
        r for r in R["rows"] if r["family"] == "core")))
    assert R["reference"]["cross"]["err"] < 1e-6
    # the slope diagnosis: outputs every 1, so the 0.05 grid does not cut the steps (fewer
    # steps at the loose tol), its error taken on its own points; it has its own plot
    coarse = [r for r in R["rows"] if r["family"] == "core, outputs every 1"]
    core = [r for r in R["rows"] if r["family"] == "core"]
    assert [r["value"] for r in coarse] == [r["value"] for r in core]
    assert coarse[0]["n_steps"] < core[0]["n_steps"]
    assert all(0 < r["err"] <= 10 * r["value"] for r in coarse)
    assert (tmp_path / "err_vs_tol.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "### Error against the tolerance" in md


def test_ab_tool_runs_two_builds_side_by_side():
    """The A/B tool on one build twice: the same steps, events and bits, and the stepper that
    was loaded before is back afterwards."""
    from frogslider_core.solver import cstepper
    from frogslider_core.tools.bench import ab
    before = cstepper.load()
    path = before._name
    rows = ab.compare([path, path], rounds=1)
    assert [r["case"] for r in rows] == [c[0] for c in ab.cases()]
    for r in rows:
        assert (r["steps0"], r["events0"]) == (r["steps1"], r["events1"]) and r["steps0"] > 0
        assert r["maxdiff"] == 0.0 and r["cpu0"] > 0 and r["cpu1"] > 0
    assert cstepper.load() is before
