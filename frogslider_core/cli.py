"""The ``frogslider`` command line."""
from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

from .plotting import plot_run
from .scene import Scene, simulate


COMMAND_MODULES = ["analysis_cli", "extremes", "figures", "bench", "doctor"]


def _progress(k, n):
    if sys.stderr.isatty() and (k == n or k % max(1, n // 50) == 0):
        print(f"\r  tau step {k}/{n}", end="\n" if k == n else "", file=sys.stderr, flush=True)


def cmd_simulate(args) -> int:
    scene = Scene.load(args.scene) if args.scene else Scene.builtin("paper_eps800")
    t0 = time.perf_counter()
    if args.fmu is not None:
        from .fmu_run import simulate_fmu_scene
        result = simulate_fmu_scene(scene, None if args.fmu == "" else Path(args.fmu))
        how = f"FMU {result.stats['fmu']} under fmpy"
    else:
        result = simulate(scene, progress=_progress)
        how = "core"
    elapsed = time.perf_counter() - t0
    out = Path(args.out)
    csv_path = result.to_csv(out / f"{scene.name}.csv")
    png_path = plot_run(result.time, result.values, out / f"{scene.name}.png",
                        title=f"{scene.name}: Bi={scene.params.Bi:g}, gamma={scene.params.gamma:g},"
                              f" eps1={scene.params.eps1:g}, m0={scene.params.m0:g}")
    print(f"{scene.name}: tau 0..{scene.t_end:g}, {result.time.size} points, {how}, "
          f"{elapsed:.2f} s")
    print(f"wrote {csv_path}\nwrote {png_path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="frogslider", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="run a scene (default: the paper's eps1 = 800 scene)")
    sim.add_argument("scene", nargs="?", help="scene TOML file")
    sim.add_argument("--out", default="out", help="output folder (default out/)")
    sim.add_argument("--fmu", nargs="?", const="", default=None, metavar="FMU",
                     help="run the built FMU through fmpy (default dist/FrogSlider.fmu)")
    sim.set_defaults(func=cmd_simulate)
    # each command family lives in its own module with a register(subparsers) function
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__package__}.{name}").register(sub)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, RuntimeError) as e:
        print(f"frogslider {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
