"""``frogslider simulate``: a scene on the core, or through the built FMU under fmpy."""
from __future__ import annotations

from . import lazy


def register(sub) -> None:
    p = sub.add_parser("simulate", help="run a scene (default: the paper's eps1 = 800 scene)")
    p.add_argument("scene", nargs="?", help="scene TOML file")
    p.add_argument("--out", default="out", help="output folder (default out/)")
    p.add_argument("--fmu", nargs="?", const="", default=None, metavar="FMU",
                   help="run the built FMU through fmpy (default dist/FrogSlider.fmu)")
    p.set_defaults(func=lazy(".simulate:run"))


def _progress(k, n):
    import sys
    if sys.stderr.isatty() and (k == n or k % max(1, n // 50) == 0):
        print(f"\r  tau step {k}/{n}", end="\n" if k == n else "", file=sys.stderr, flush=True)


def run(args) -> int:
    import time
    from pathlib import Path

    from ..analysis.plotting import plot_run
    from ..scene import Scene, simulate

    scene = Scene.load(args.scene) if args.scene else Scene.builtin("paper_eps800")
    t0 = time.perf_counter()
    if args.fmu is not None:
        from ..tools.fmu_run import simulate_fmu_scene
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
