"""The table of docs/accuracy.md "Against an independent method": the core at its default
tolerance against the method of lines (Chebyshev N = 32, scipy Radau at rtol 1e-11; shares no
code with the core), outputs every 0.05 over tau 0..20, max error relative to each signal's max.

    python docs/accuracy_table.py        # about half a minute
"""
import numpy as np

from frogslider_core.baselines.mol import simulate_mol
from frogslider_core.scene import Scene, simulate

SIGNALS = ("zdot", "p", "theta", "theta_center", "z", "friction")
HEAD = ("ż", "p", "θ(1)", "θ(0)", "z", "friction")


def main():
    grid = np.arange(401) * 0.05
    print("| scene | " + " | ".join(HEAD) + " | stuck |")
    print("|---|" + "---|" * (len(HEAD) + 1))
    for name, eps1 in (("paper_eps400", 400.0), ("paper_eps586", 586.5), ("paper_eps800", 800.0)):
        ref = simulate_mol({"eps1": eps1}, grid, scheme="chebyshev", N=32, rtol=1e-11, atol=1e-13)
        r = simulate(Scene.builtin(name))
        errs = [np.max(np.abs(np.asarray(r[k], float) - ref[k])) / np.max(np.abs(ref[k]))
                for k in SIGNALS]
        same = np.array_equal(r["stuck"].astype(bool), np.asarray(ref["stuck"], bool))
        print(f"| ε1 = {eps1:g} | " + " | ".join(f"{e:.2g}" for e in errs)
              + f" | {'identical' if same else 'differs'} |")


if __name__ == "__main__":
    main()
