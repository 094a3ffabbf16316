"""``frogslider figures``: the paper's figures, the stability map, the bifurcation diagram."""
from __future__ import annotations

from . import lazy


def register(sub) -> None:
    p = sub.add_parser("figures", help="the paper's Figs. 2-3, the stability map and the "
                       "bifurcation diagram (PNG + CSV)")
    p.add_argument("--out", default="out/figures", help="output folder (default out/figures)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask scheduler address (default: a local cluster, a process per core)")
    p.add_argument("--from-csv", action="store_true",
                   help="redraw from OUT/stability_map.csv and OUT/bifurcation.csv")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=lazy("..analysis.figures:cmd_figures"))
