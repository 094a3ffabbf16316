"""The dense-output probe (tools/bench/dense_probe.py): its formula gives back each step's end
state at theta = 1, and it measures an error inside the steps."""
from __future__ import annotations

import math
from dataclasses import replace

from frogslider_core.scene import Scene
from frogslider_core.tools.bench import dense_probe


def test_the_dense_state_at_the_step_end_is_the_steps_end_state():
    scene = replace(Scene.builtin("paper_eps800"), t_end=3.0)
    (row,) = dense_probe.probe(scene, [1e-6], every=1.0, ref_tol=1e-10, t_min=0.0)
    assert row["slip_steps"] > 0 and row["points"] > 0, row
    assert row["end_check"] <= 1e-13, row
    assert all(math.isfinite(e) and e > 0.0 for e in row["dense"].values()), row
    # inside the steps the interpolant is below the step's order: not better than the step ends
    assert row["dense_max"] >= row["at_outputs"], row
