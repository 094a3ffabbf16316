"""The compiled Newton (numba) and the numpy reference path give the same steps."""
import numpy as np
import pytest

from frogslider_core import FrogSlider, kernel


pytestmark = pytest.mark.skipif(kernel.newton_stribeck() is None,
                                reason="numba not installed or disabled (FROGSLIDER_NUMBA=0)")


def run(eps1, use_kernel, h_F=1.0):
    s = FrogSlider(eps1=eps1)
    s._col.use_kernel = use_kernel
    out = []
    for k in range(200):
        s.advance(0.05, h_F if k < 150 else -h_F, 1.0)
        out.append([s.outputs()[n] for n in ("zdot", "p", "theta", "z")])
    return np.array(out), s


@pytest.mark.parametrize("eps1", [400.0, 800.0])
def test_kernel_and_numpy_paths_agree(eps1):
    a, sa = run(eps1, True)
    b, sb = run(eps1, False)
    assert np.max(np.abs(a - b) / (1 + np.abs(b))) < 1e-11
    assert sa.get_state()["n_events"] == sb.get_state()["n_events"]
