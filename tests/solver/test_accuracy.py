"""Accuracy on the paper's scenes against an independent method of lines (reference_mol:
Chebyshev collocation in x, scipy Radau in time, its own stick-slip events; no shared code)."""
import numpy as np
import pytest

from frogslider_core.baselines.mol import simulate_mol
from frogslider_core.scene import Scene, simulate

SIGNALS = ("zdot", "p", "theta", "theta_center", "z", "friction")


@pytest.fixture(scope="module", params=[("paper_eps400", 400.0), ("paper_eps586", 586.5),
                                        ("paper_eps800", 800.0)], ids=lambda p: p[0])
def scene_and_reference(request, reference_cache):
    """The scene and its method-of-lines reference (computed once per machine, ~5 s each)."""
    name, eps1 = request.param
    scene = Scene.builtin(name)
    grid = np.arange(401) * 0.05
    args = dict(params={"eps1": eps1}, scheme="chebyshev", N=32, rtol=1e-11, atol=1e-13)
    ref = reference_cache(f"mol_{name}", args, lambda: simulate_mol(
        args["params"], grid, scheme="chebyshev", N=32, rtol=1e-11, atol=1e-13))
    return scene, ref


def rel_err(a, b):
    return np.max(np.abs(np.asarray(a, float) - b)) / np.max(np.abs(b))


def test_default_tolerance_is_within_1e6_of_reference(scene_and_reference):
    scene, ref = scene_and_reference
    r = simulate(scene)
    for k in SIGNALS:
        assert rel_err(r[k], ref[k]) <= 1e-6, k
    assert np.array_equal(r["stuck"].astype(bool), np.asarray(ref["stuck"], bool))


def test_tight_tolerance_reaches_the_reference_floor(scene_and_reference):
    """At tol = 1e-8 the core agrees with the reference to its own accuracy (~2e-8 in theta)."""
    scene, ref = scene_and_reference
    scene.tol = 1e-8
    r = simulate(scene)
    scene.tol = 1e-6
    for k in SIGNALS:
        assert rel_err(r[k], ref[k]) <= 3e-8, k


@pytest.mark.parametrize("tol", [1e-4, 1e-7])
def test_dense_output_is_within_tol_of_the_reference(scene_and_reference, tol):
    """With dense output (the output grid does not cut the steps) the error stays below tol
    against the method of lines, and the stick/slip flags are the reference's."""
    scene, ref = scene_and_reference
    scene.tol = tol
    r = simulate(scene, slider=scene.make_slider(dense_output=True))
    scene.tol = 1e-6
    for k in SIGNALS:
        assert rel_err(r[k], ref[k]) <= tol, k
    assert np.array_equal(r["stuck"].astype(bool), np.asarray(ref["stuck"], bool))
