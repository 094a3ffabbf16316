"""``frogslider sweep``: a parameter study from a design file on dask.distributed (docs/sweeps.md)."""
from __future__ import annotations

from . import lazy


def register(sub) -> None:
    p = sub.add_parser("sweep", help="a parameter sweep from a design file (CSV + PNG), on dask",
                       description="Run the points of DESIGN.toml (a [vary] grid or a [sample]) "
                                   "on dask.distributed; write OUT/<name>.csv and OUT/<name>.png "
                                   "(docs/sweeps.md).")
    p.add_argument("design", help="design TOML file")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask scheduler address (default: a local cluster, a process per core)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes of the local cluster (default: one per core)")
    p.add_argument("--fmu", nargs="?", const="", default=None, metavar="FMU",
                   help="run each point through the FMU under fmpy (default dist/FrogSlider.fmu)")
    p.add_argument("--out", default="out/sweeps", help="output folder (default out/sweeps)")
    p.add_argument("--resume", action="store_true",
                   help="reuse the points already finished in OUT (OUT/<name>.points.jsonl)")
    p.add_argument("--chunk", type=int, default=None, metavar="N",
                   help="points per dask task (default: from the number of points and workers)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=lazy(".sweep:run_cli"))


def run_cli(args) -> int:
    import sys
    import time
    from pathlib import Path

    from ..sweep import load_design, run

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    design = load_design(args.design)
    t0 = time.perf_counter()
    df = run(design, client=args.scheduler, fmu=None if args.fmu is None else (args.fmu or True),
             out=args.out, resume=args.resume, progress=not args.quiet, n_workers=args.workers,
             chunk=args.chunk)
    out = Path(args.out)
    n_err = int((df["error"] != "").sum())
    print(f"{design.name}: {len(df)} points ({df.attrs['computed']} computed, "
          f"{df.attrs['reused']} reused), {n_err} errors, {time.perf_counter() - t0:.1f} s")
    print(f"wrote {out / (design.name + '.csv')}\nwrote {out / (design.name + '.png')}")
    if n_err:
        first = df.loc[df["error"] != "", "error"].iloc[0]
        print(f"first error: {first}", file=sys.stderr)
    return 0
