"""Build the FMUs: ``python build_fmu.py [--units tau|si|all] [--out DIR] [--scene SCENE.toml]``.

Default: both FMUs, FrogSlider.fmu (time tau, SPEC §9) and FrogSliderSI.fmu (SI units, SPEC §10),
into dist/. Each FMU carries (resources/frogslider_fmu/, loaded under its build id by the entry
module pythonfmu imports, fmu_src/fmi/entry.py):
- the shared FMI plumbing fmu_src/fmi/ and the model's folder fmu_src/<model>/ (its variables and
  capabilities in interface.py, the map onto the core in model.py);
- frogslider_core's model/ and solver/ (copied whole) with the C stepper built for linux64 (gcc)
  and win64 (mingw-w64, where installed);
- the status shim (fmu_src/native) in front of pythonfmu's binaries, so that errors are fmi2Error
  and the FMI call order is enforced; a platform without its shim is not shipped;
- documentation/index.html generated from the declared variables.
The modelDescription is generated from the declarations by the slave's ``to_xml`` (units,
ranges, nominals, ModelStructure). With --scene, a lean scene FMU of the tau model: the scene's
parameters fixed and only the scene's outputs exist (and are computed).
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
FMU_SRC = HERE / "fmu_src"
MODELS = {"tau": "FrogSlider", "si": "FrogSliderSI"}
FIGURES = {"FrogSlider": ["paper_eps800.png", "fig2_stationary.png", "fig3_time_histories.png",
                          "stability_map.png", "bifurcation.png"],
           "FrogSliderSI": ["si_coupling.png", "paper_eps800.png"]}
# What the FMU carries of frogslider_core: the package's __init__ and the model/ and solver/
# subpackages, copied whole (the analysis, baselines, tools and CLI stay out of the FMU).
RUNTIME_PARTS = ["__init__.py", "model", "solver"]
sys.path.insert(0, str(HERE))
from fmu_src.fmi import entry  # noqa: E402  (stdlib only)
from fmu_src.native import build as native  # noqa: E402
from frogslider_core.solver import cstepper  # noqa: E402  (stdlib only)


def copy_runtime(dest: Path) -> list[str]:
    """The runtime copied into ``dest`` (a frogslider_core folder), with the C stepper built for
    every platform the FMU ships (linux64 with gcc; win64 with mingw-w64 where it is installed).
    Returns the platforms built."""
    src = HERE / "frogslider_core"
    for part in RUNTIME_PARTS:
        if (src / part).is_dir():
            shutil.copytree(src / part, dest / part, ignore=shutil.ignore_patterns(
                "__pycache__", "*.pyc", "*.so", "*.dll", "csrc"))
        else:
            shutil.copy2(src / part, dest / part)
    built = []
    for target, name in (("linux64", "fsstep-linux64.so"), ("win64", "fsstep-win64.dll")):
        if shutil.which(cstepper.COMPILERS[target]) is None:
            print(f"warning: no {cstepper.COMPILERS[target]}: no {target} stepper",
                  file=sys.stderr)
            continue
        cstepper.build_library(dest / "solver" / name, target)
        built.append(target)
    if "linux64" not in built:
        raise SystemExit("build_fmu.py: gcc is needed to build the C stepper (linux64)")
    return built


def stage(model: str, tmp: Path, scene: dict | None) -> tuple[Path, list[Path], list[str]]:
    """resources/ of the FMU in ``tmp``: the entry module, the package, its build id."""
    pkg = tmp / entry.PACKAGE
    pkg.mkdir()
    shutil.copy2(FMU_SRC / "__init__.py", pkg / "__init__.py")
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.md", "*.csv")
    # entry.py (the entry module's template) and docs.py (the documentation page) are build
    # time only: the FMU runs without them
    shutil.copytree(FMU_SRC / "fmi", pkg / "fmi", ignore=shutil.ignore_patterns(
        "__pycache__", "*.pyc", "entry.py", "docs.py"))
    shutil.copytree(FMU_SRC / model, pkg / model, ignore=ignore)
    (pkg / "frogslider_core").mkdir()
    platforms = copy_runtime(pkg / "frogslider_core")
    files = [pkg]
    if scene is not None:
        (tmp / "scene.json").write_text(json.dumps(scene, indent=1))
        files.append(tmp / "scene.json")
    h = entry.build_id(tmp)
    (tmp / entry.INFO_FILE).write_text(json.dumps(
        {"model": model, "build": h, "package": entry.PACKAGE, "protocol": entry.PROTOCOL}))
    # the FMU's Python needs numpy only: the stepper is the C library in frogslider_core/solver
    (tmp / "requirements.txt").write_text("numpy>=1.24\n")
    # after the build id: which Python built it is no part of what the FMU computes
    (tmp / native.RECORD).write_text(native.python_record())
    script = tmp / "entry" / f"{model}.py"
    script.parent.mkdir()
    script.write_text(entry.entry_module(model))
    return script, files + [tmp / entry.INFO_FILE, tmp / "requirements.txt",
                            tmp / native.RECORD], platforms


def finish_fmu(fmu: Path, model: str, platforms: list[str]) -> None:
    """One pass over the zip: the status shim in front of pythonfmu's binaries (a platform
    without a shim or a stepper is dropped), the documentation."""
    shims = {t: native.compile_shim(t) for t in ("linux64", "win64") if t in platforms}
    ext = {"linux64": ".so", "win64": ".dll"}
    tmp = fmu.with_suffix(".tmp")
    # stored, not deflated: every fmpy run unzips the FMU anew (inflating cost 7.5 ms of a
    # 35 ms run; stored: 1.9 ms)
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            parts = item.filename.split("/")
            if parts[0] == "binaries" and len(parts) == 3:
                plat = parts[1]
                if shims.get(plat) is None:
                    print(f"warning: {model}.fmu ships no {plat} binary (no status shim or C "
                          f"stepper for it: its errors would not be fmi2Error)", file=sys.stderr)
                    continue
                dst.writestr(f"binaries/{plat}/{model}_pythonfmu{ext[plat]}", data)
                data = shims[plat]
            elif item.filename == "modelDescription.xml":
                for name, blob in documentation(data, model).items():
                    dst.writestr(name, blob)
            elif item.filename.endswith(".py") and (
                    item.filename.startswith("resources/frogslider_fmu/")
                    or item.filename == f"resources/{model}.py"):  # the code the FMU runs
                path, pyc = bytecode(item.filename, data)
                dst.writestr(path, pyc)
            dst.writestr(item.filename, data)
    tmp.replace(fmu)


def bytecode(name: str, source: bytes) -> tuple[str, bytes]:
    """The module's bytecode for this Python, as a checked-hash .pyc (PEP 552) beside it in
    __pycache__: every fmpy run unzips the FMU anew, and compiling its Python each time cost
    ~20 ms of a fresh process's start. A hash pyc stays valid whatever the extracted file's time
    (Python checks the source's hash, and recompiles if it differs or the version does not
    match); tracebacks name the extracted source (the importer fixes co_filename)."""
    import importlib.util
    from importlib._bootstrap_external import _code_to_hash_pyc

    code = compile(source, name, "exec", dont_inherit=True)
    folder, _, stem = name.rpartition("/")
    tag = sys.implementation.cache_tag
    pyc = _code_to_hash_pyc(code, importlib.util.source_hash(source), checked=True)
    return f"{folder}/__pycache__/{stem[:-3]}.{tag}.pyc", bytes(pyc)


def documentation(md_xml: bytes, model: str) -> dict[str, bytes]:
    """documentation/index.html (from the FMU's own declarations) and its figures."""
    from xml.etree import ElementTree as ET

    root = ET.fromstring(md_xml)
    files, figs = {}, []
    for name in FIGURES[model]:
        path = HERE / "docs" / "figures" / name
        if path.is_file():
            files[f"documentation/{name}"] = path.read_bytes()
            figs.append(name)
    doc = (FMU_SRC / model / "README.md")
    text = doc.read_text() if doc.is_file() else ""
    files["documentation/index.html"] = _DOC_PAGE(root, model, text, figs).encode()
    return files


def _DOC_PAGE(root, model, readme: str, figs) -> str:
    import html

    from fmu_src.fmi.docs import page
    from fmu_src.fmi.variables import Var

    variables = []
    for sv in root.find("ModelVariables").findall("ScalarVariable"):
        typ = next(iter(sv))
        num = (lambda k: float(typ.get(k)) if typ.get(k) is not None else None)
        variables.append(Var(sv.get("name"), sv.get("causality"), sv.get("description") or "",
                             unit=typ.get("unit") or "1", type=typ.tag,
                             variability=sv.get("variability"),
                             start=typ.get("start"), min=num("min"), max=num("max"),
                             nominal=num("nominal")))
    deps = {}
    index = {i + 1: v.name for i, v in enumerate(variables)}
    for u in root.find("ModelStructure").find("Outputs") or []:
        deps[index[int(u.get("index"))]] = " ".join(
            index[int(d)] for d in (u.get("dependencies") or "").split())
    variables = [Var(**{**v.__dict__, "depends": tuple(deps.get(v.name, "").split())})
                 for v in variables]
    model_text = "".join(f"<p>{html.escape(p)}</p>" for p in readme.split("\n\n") if p.strip())
    return page(f"{root.get('modelName', model)} - {root.get('description', '')}", "", model_text,
                variables, figs, CONTRACT)


CONTRACT = """<p>The FMU follows the FMI 2.0 co-simulation state machine. An illegal call
(a call out of order, a doStep before initialization or after fmi2Terminate, a doStep whose
currentCommunicationPoint is not the last successful time, non-finite or negative step sizes,
non-finite start time or tolerance, NULL or freed FMU-state handles, a damaged or foreign
serialized state, a value outside a variable's range, a parameter set after initialization)
returns <b>fmi2Error</b> with a log message naming the call or the variable, its value and its
unit, and changes nothing: every call is all or nothing, the instance stays usable and keeps its
state (fmi2GetRealStatus(fmi2LastSuccessfulTime) is the time of the last successful step).
fmi2Fatal is never returned for bad input. The FMU state is the whole solver state; it can be
serialized, restored bit for bit, also into another instance of the same build.</p>"""


def build(out: Path = HERE / "dist", scene_path: Path | None = None, units: str = "tau") -> Path:
    from pythonfmu.builder import FmuBuilder

    model = MODELS[units]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scene = None
    if scene_path is not None:
        if units != "tau":
            raise SystemExit("build_fmu.py --scene: lean scene FMUs are of the tau model")
        from frogslider_core.scene import Scene
        sc = Scene.load(scene_path)
        if sc.friction is not None:
            raise SystemExit("build_fmu.py --scene: the FMU carries the Stribeck law only; "
                             "this scene sets [friction]")
        scene = {"name": sc.name, "parameters": sc.params.to_dict(), "outputs": list(sc.outputs),
                 "tol": sc.tol, "t_end": sc.t_end, "dt": sc.dt}
    interface = _interface(model)
    dont_write = sys.dont_write_bytecode
    sys.dont_write_bytecode = True  # no __pycache__ in the staged resources
    try:
        with tempfile.TemporaryDirectory(prefix="frogslider_build_") as tmpd:
            script, files, platforms = stage(model, Path(tmpd), scene)
            fmu = FmuBuilder.build_FMU(script, dest=out, project_files=files,
                                       **interface)
    finally:
        sys.dont_write_bytecode = dont_write
    finish_fmu(Path(fmu), model, platforms)
    return Path(fmu)


def _interface(model: str) -> dict:
    """The model's CAPABILITIES, read from its interface.py (a dict literal) without importing
    the package (it imports the core relative to the staged FMU package)."""
    import ast
    tree = ast.parse((FMU_SRC / model / "interface.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "CAPABILITIES":
            return eval(compile(ast.Expression(node.value), "interface.py", "eval"),
                        {"__builtins__": {}, "dict": dict})
    raise SystemExit(f"{model}/interface.py declares no CAPABILITIES")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=HERE / "dist", help="output folder (default dist/)")
    ap.add_argument("--units", choices=["tau", "si", "all"], default="all",
                    help="tau: FrogSlider.fmu, si: FrogSliderSI.fmu, all: both (default)")
    ap.add_argument("--scene", type=Path, default=None,
                    help="build a lean scene FMU: the scene's parameters fixed, only its outputs")
    ap.add_argument("--cross-check", type=Path, default=None, metavar="DIR",
                    help="write the FMI Cross-Check tree of both FMUs into DIR (fmus/ with "
                         "inputs, references and options; results/ of fmpy's cross-check "
                         "driver), validated by fmpy.cross_check (docs/compliance.md)")
    args = ap.parse_args(argv)
    if args.cross_check is not None:
        if args.scene or args.units != "all":
            ap.error("--cross-check builds both FMUs: no --scene or --units with it")
        from frogslider_core.tools import cross_check
        cross_check.check_target(args.cross_check)
        with tempfile.TemporaryDirectory(prefix="frogslider_xc_") as tmpd:
            # built in a child process: building loads the FMU's code from the builder's staging
            # folder (gone afterwards) under the build id the FMU's own instances would use
            subprocess.run([sys.executable, __file__, "--out", tmpd], check=True,
                           stdout=subprocess.DEVNULL)
            fmus = {m: Path(tmpd) / f"{m}.fmu" for m in MODELS.values()}
            print(cross_check.report(cross_check.write(args.cross_check, fmus)))
        return
    units = ["tau"] if args.scene else (["tau", "si"] if args.units == "all" else [args.units])
    for u in units:
        if u == "si" and not (FMU_SRC / MODELS[u] / "model.py").is_file():
            print("warning: fmu_src/FrogSliderSI not present: FrogSliderSI.fmu not built",
                  file=sys.stderr)
            continue
        print(build(args.out, args.scene, u))


if __name__ == "__main__":
    main()
