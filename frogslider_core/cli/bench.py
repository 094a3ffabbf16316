"""``frogslider bench``: the work-precision benchmark and the cold-start measurements."""
from __future__ import annotations

from . import lazy


def register(sub) -> None:
    p = sub.add_parser(
        "bench", help="work-precision benchmark: core vs FMU, solve_ivp and Volterra baselines",
        description="Work-precision benchmark of the core against the FMU, scipy solve_ivp on "
                    "the method of lines and the Volterra product quadrature; cold start of the "
                    "FMU next to a trivial pythonfmu FMU; writes DIR/bench.md and plots.")
    p.add_argument("--out", default="out/bench", help="output folder (default out/bench)")
    p.add_argument("--quick", action="store_true", help="a fast smoke run (~1 min)")
    p.add_argument("--no-fmu", action="store_true", help="skip the FMU part (no build)")
    p.add_argument("--silent", action="store_true", help="no progress on stderr")
    p.set_defaults(func=lazy("..tools.bench:cmd_bench"))
