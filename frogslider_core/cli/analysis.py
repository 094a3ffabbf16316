"""Analysis subcommands of the ``frogslider`` CLI: scales (8)-(10), stationary states (15)-(16)
and linear stability (SPEC §6).

The main CLI calls ``register(sub)`` with ``sub = parser.add_subparsers(dest="command")``; each
subcommand sets ``func(args) -> int`` (exit code: 0, or 2 with a message on stderr for bad input).
"""
from __future__ import annotations

import argparse
import json
import math
import sys

from ..model.scales import STEEL  # plain numbers: the parser's defaults
# numpy/scipy (friction laws, roots, eigenvalues) are imported when a command runs


def _clean(x):
    """JSON-safe copy: numpy scalars to float, non-finite floats to None."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    x = float(x)
    return x if math.isfinite(x) else None


def _fmt(x) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.6g}"
    return str(x)


def _table(rows: list[dict], cols: list[str]) -> str:
    cells = [[_fmt(r.get(c)) for c in cols] for r in rows]
    width = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(cols)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(cols, width))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(row, width)) for row in cells]
    return "\n".join(lines)


def _law(args):
    from ..model.friction import Coulomb, Stribeck
    if args.law == "coulomb":
        extra = [n for n in ("f_s", "v_s", "f_v") if getattr(args, n) is not None]
        if extra:
            raise ValueError(f"--{', --'.join(extra)} apply to the stribeck law only")
        return Coulomb() if args.f_c is None else Coulomb(args.f_c)
    kw = {n: getattr(args, n) for n in ("f_c", "f_s", "v_s", "f_v") if getattr(args, n) is not None}
    return Stribeck(**kw)


def _guarded(fn):
    def run(args) -> int:
        try:
            return fn(args)
        except ValueError as exc:
            print(f"frogslider {args.command}: error: {exc}", file=sys.stderr)
            return 2
    return run


def _emit(args, payload: dict, text: str) -> int:
    print(json.dumps(_clean(payload), allow_nan=False) if args.json else text)
    return 0


@_guarded
def _cmd_scales(args) -> int:
    from ..model.scales import scales
    out = scales(args.E, args.nu, args.lam, args.a, args.alpha, args.L, args.T0,
                 alpha_T=args.alpha_T, m=args.m, F_star=args.F_star)
    units = {"t_star": "s", "v_star": "m/s", "P_star": "Pa"}
    text = "\n".join(f"{k:>7} = {v:.6g} {units.get(k, '')}".rstrip() for k, v in out.items())
    return _emit(args, out, text)


@_guarded
def _cmd_stationary(args) -> int:
    from ..analysis.stationary import stationary_roots
    roots = stationary_roots(args.m0, args.Bi, args.gamma, _law(args), v_max=args.v_max)
    text = (_table(roots, ["v_st", "p_st", "nu", "runaway", "tangent"]) if roots else
            f"no stationary root of (16) on (0, {args.v_max:g}]")
    return _emit(args, {"roots": roots}, text)


@_guarded
def _cmd_stability(args) -> int:
    from ..analysis.stability import count_unstable_roots, critical_eps
    from ..analysis.stationary import stationary_roots
    law = _law(args)
    rows = []
    for r in stationary_roots(args.m0, args.Bi, args.gamma, law, v_max=args.v_max):
        row = {"v_st": r["v_st"], "p_st": r["p_st"], "nu": r["nu"], "eps_crit": None,
               "omega": None, "period": None}
        if r["runaway"]:
            row.update(static_unstable=None, note="thermal runaway (nu >= 1)")
        else:
            c = critical_eps(r["v_st"], r["p_st"], args.Bi, args.gamma, law)
            row.update({k: c.get(k) for k in ("eps_crit", "omega", "period", "static_unstable")})
            row["note"] = c.get("reason", "Hopf crossing: unstable for eps1 > eps_crit")
            if args.eps1 is not None:
                row["eps1"] = args.eps1
                row["n_unstable"] = count_unstable_roots(args.eps1, r["v_st"], r["p_st"], args.Bi,
                                                         args.gamma, law)
        rows.append(row)
    cols = ["v_st", "p_st", "eps_crit", "omega", "period", "static_unstable"]
    cols += ["n_unstable"] if args.eps1 is not None else []
    notes = "\n".join(f"v_st = {r['v_st']:.6g}: {r['note']}" for r in rows)
    text = (_table(rows, cols) + "\n" + notes
            if rows else f"no stationary root of (16) on (0, {args.v_max:g}]")
    return _emit(args, {"roots": rows}, text)


def _law_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--m0", type=float, default=0.14, help="drive m0 = F*/(2P*) (10) [0.14]")
    p.add_argument("--Bi", type=float, default=5.0, help="Biot number (10) [5]")
    p.add_argument("--gamma", type=float, default=1.87, help="heating number gamma (10) [1.87]")
    p.add_argument("--law", choices=["stribeck", "coulomb"], default="stribeck",
                   help="friction law (SPEC §7) [stribeck]")
    for name in ("f_c", "f_s", "v_s", "f_v"):
        p.add_argument(f"--{name}", type=float, default=None,
                       help="friction law parameter (default: SPEC §7 values)")
    p.add_argument("--v_max", type=float, default=1e3, help="search (0, v_max] for roots [1e3]")
    p.add_argument("--json", action="store_true", help="print JSON")


def register(subparsers) -> None:
    """Add the ``scales``, ``stationary`` and ``stability`` subcommands."""
    p = subparsers.add_parser("scales", help="physical scales and groups, eqs. (8)-(10)",
                              description="Scales (8)-(10); defaults: the paper's steel plate.")
    for flag, dest, unit in [("--E", "E", "Pa"), ("--nu", "nu", "-"),
                             ("--lambda", "lam", "W/(m K)"), ("--a", "a", "m^2/s"),
                             ("--alpha", "alpha", "1/K"), ("--L", "L", "m"), ("--T0", "T0", "K")]:
        p.add_argument(flag, dest=dest, type=float, default=STEEL[dest],
                       help=f"[{unit}] (default {STEEL[dest]:g}, steel)")
    p.add_argument("--alpha_T", type=float, default=None, help="heat transfer [W/(m^2 K)] -> Bi")
    p.add_argument("--m", type=float, default=None, help="mass per contact area [kg/m^2] -> eps1")
    p.add_argument("--F_star", type=float, default=None, help="drive per contact area [Pa] -> m0")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_scales)

    p = subparsers.add_parser("stationary", help="stationary sliding states, eqs. (15)-(16)")
    _law_options(p)
    p.set_defaults(func=_cmd_stationary)

    p = subparsers.add_parser("stability", help="critical eps1 of each stationary state (SPEC §6)")
    _law_options(p)
    p.add_argument("--eps1", type=float, default=None,
                   help="also count the unstable roots at this eps1 (argument principle)")
    p.set_defaults(func=_cmd_stability)
