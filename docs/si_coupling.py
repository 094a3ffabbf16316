"""The spring-damper stick-slip rig of docs/si_coupling.md, stepped in Python on the core through
the SI map (the same Jacobi exchange as tests/fmu/masters/test_si_coupling.py's masters, no FMU needed).

    PYTHONPATH=. python docs/si_coupling.py [OUT.png]     (default docs/figures/si_coupling.png)
"""
import sys
from pathlib import Path

import numpy as np

from frogslider_core import FrogSlider
from frogslider_core.analysis.plotting import plot_si_coupling
from frogslider_core.model.si import PlateSI

plate = PlateSI(M=2.388e7)                     # eps1 ~ 800
k, c, v_d = 2.388e7, 0.0, 0.25 * 27.8 * plate.v_star
H, N = 0.05, 400                               # 20 s
T_amb = plate.T_ref + 5.0


def run():
    core = FrogSlider(plate.parameters())
    out = plate.to_si(core.outputs(h_F=0.0))
    rows = [dict(out, time=0.0)]
    F = k * (0.0 - out["x"]) + c * (v_d - out["v"])   # the spring's initial output
    for i in range(N):
        t = i * H
        x, v = out["x"], out["v"]                      # Jacobi: both take the values at t
        core.advance(plate.tau(H), plate.h_F(F), plate.h_T(T_amb))
        F = k * (v_d * (t + H) - x) + c * (v_d - v)
        out = plate.to_si(core.outputs())
        rows.append(dict(out, time=t + H))
    return {key: np.array([r[key] for r in rows], dtype=float) for key in rows[0]}


if __name__ == "__main__":
    r = run()
    path = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parent / "figures" / "si_coupling.png")
    plot_si_coupling(r, path, title=f"FrogSliderSI + spring-damper (M = {plate.M:.3g} kg, "
                     f"k = {k:.3g} N/m, v_d = {v_d * 1e3:.2f} mm/s)")
    print(f"wrote {path}; stuck {100 * r['stuck'].mean():.0f} % of the points, "
          f"{int(np.count_nonzero(np.diff(r['stuck'])))} toggles")
