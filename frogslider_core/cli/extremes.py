"""``frogslider extremes``: the stiff and extreme cases, with a report."""
from __future__ import annotations

from . import lazy


def register(sub) -> None:
    p = sub.add_parser("extremes", help="run the stiff and extreme cases, write a report")
    p.add_argument("--out", default="out", help="output folder for extremes.md (default out/)")
    p.add_argument("--quick", action="store_true", help="shorter long runs")
    p.add_argument("--case", action="append", help="run only this case (repeatable)")
    p.set_defaults(func=lazy("..tools.extremes:cmd_extremes"))
