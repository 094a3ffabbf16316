"""Build FrogSlider.fmu: ``python build_fmu.py [--out DIR] [--scene SCENE.toml]`` (default dist/).

pythonfmu packs fmu_src/FrogSlider.py with frogslider_core; this script then
- completes the modelDescription that pythonfmu 0.7 leaves unfinished (ModelStructure: Outputs
  dependencies and InitialUnknowns), so that fmpy's validate_fmu reports nothing;
- puts the status shim (fmu_src/native/fmi2_status_shim.c, compiled with gcc) in front of
  pythonfmu's Linux binary, so that errors are fmi2Error instead of fmi2Fatal;
- adds documentation/index.html (the model, every variable, the figures).
With --scene, the FMU is a lean scene FMU: the scene's parameters are fixed and only the scene's
outputs exist (and are computed).
"""
from __future__ import annotations

import argparse
import html
import json
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree import ElementTree as ET

HERE = Path(__file__).resolve().parent
# Outputs that depend directly on an input (SPEC §9); the others depend on the state only.
DIRECT_FEEDTHROUGH = {"friction": ["h_F"], "stuck": ["h_F"]}
FIGURES = ["paper_eps800.png", "fig2_stationary.png", "fig3_time_histories.png",
           "stability_map.png", "bifurcation.png"]


# What the FMU carries of frogslider_core: the package's __init__ and the model/ and solver/
# subpackages, copied whole (the analysis, baselines, tools and CLI stay out of the FMU).
RUNTIME_PARTS = ["__init__.py", "model", "solver"]


def copy_runtime(dest: Path) -> list[str]:
    """The runtime copied into ``dest`` (a frogslider_core folder), with the C stepper built for
    every platform binary the FMU ships (linux64 with gcc; win64 with mingw-w64 where it is
    installed). Returns the platforms built."""
    src = HERE / "frogslider_core"
    for part in RUNTIME_PARTS:
        if (src / part).is_dir():
            shutil.copytree(src / part, dest / part, ignore=shutil.ignore_patterns(
                "__pycache__", "*.pyc", "*.so", "*.dll", "csrc"))
        else:
            shutil.copy2(src / part, dest / part)
    sys.path.insert(0, str(HERE))
    try:
        from frogslider_core.solver import cstepper
    finally:
        sys.path.remove(str(HERE))
    built = []
    for target, name in (("linux64", "fsstep-linux64.so"), ("win64", "fsstep-win64.dll")):
        if shutil.which(cstepper.COMPILERS[target]) is None:
            print(f"warning: no {cstepper.COMPILERS[target]}: the FMU ships no {target} binary",
                  file=sys.stderr)
            continue
        cstepper.build_library(dest / "solver" / name, target)
        built.append(target)
    if "linux64" not in built:
        raise SystemExit("build_fmu.py: gcc is needed to build the C stepper (linux64)")
    return built


def fix_model_structure(xml_bytes: bytes) -> bytes:
    root = ET.fromstring(xml_bytes)
    for el in root.iter():  # drop pythonfmu's pretty-print whitespace before re-indenting
        if el.text is not None and not el.text.strip():
            el.text = None
        el.tail = None
    variables = root.find("ModelVariables").findall("ScalarVariable")
    index = {v.get("name"): i + 1 for i, v in enumerate(variables)}
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = ET.SubElement(structure, "Outputs")
    initial = []
    for v in variables:
        if v.get("causality") == "output":
            deps = [str(index[n]) for n in DIRECT_FEEDTHROUGH.get(v.get("name"), []) if n in index]
            attrs = {"index": str(index[v.get("name")]), "dependencies": " ".join(deps)}
            if deps:
                attrs["dependenciesKind"] = " ".join("dependent" for _ in deps)
            ET.SubElement(outputs, "Unknown", attrs)
        if v.get("initial") in ("calculated", "approx"):
            initial.append(index[v.get("name")])
    if initial:
        init = ET.SubElement(structure, "InitialUnknowns")
        for i in initial:
            ET.SubElement(init, "Unknown", {"index": str(i)})
    return parseString(ET.tostring(root, "utf-8")).toprettyxml(indent="  ", encoding="UTF-8")


def compile_status_shim() -> bytes | None:
    """The shim as a shared object, or None (with a warning) where no C compiler exists."""
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        print("warning: no C compiler: FrogSlider.fmu keeps pythonfmu's binary, whose errors "
              "are fmi2Fatal", file=sys.stderr)
        return None
    src = HERE / "fmu_src" / "native" / "fmi2_status_shim.c"
    with tempfile.TemporaryDirectory() as tmpd:
        so = Path(tmpd) / "shim.so"
        subprocess.run([cc, "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-o", str(so),
                        str(src), "-ldl", "-lpthread"], check=True)
        return so.read_bytes()


def documentation(md_xml: bytes, scene_name: str | None) -> dict[str, bytes]:
    """documentation/index.html and the figures it shows (those that exist in docs/figures)."""
    root = ET.fromstring(md_xml)
    rows = []
    for v in root.find("ModelVariables").findall("ScalarVariable"):
        typ = next(iter(v))
        rows.append("<tr>" + "".join(f"<td>{html.escape(x or '')}</td>" for x in (
            v.get("name"), v.get("causality"), v.get("variability"), typ.tag,
            typ.get("start"), v.get("description"))) + "</tr>")
    files, figs = {}, []
    for name in FIGURES:
        path = HERE / "docs" / "figures" / name
        if path.is_file():
            files[f"documentation/{name}"] = path.read_bytes()
            figs.append(f'<figure><img src="{name}" alt="{name}" style="max-width:100%">'
                        f"<figcaption>{name}</figcaption></figure>")
    title = "FrogSlider" + (f" - lean scene {html.escape(scene_name)}" if scene_name else "")
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title></head><body>
<h1>{title}</h1>
<p>{html.escape(root.get("description", ""))}</p>
<h2>Model</h2>
<p>Non-dimensional frictional thermoelastic contact (time tau = t/t*). Heat conduction in the half
slab x in [0, 1]: theta_tau = theta_xx, theta_x(0) = 0, theta_x(1) + Bi (theta(1) - h_T) = Q, with
the friction heat Q = gamma |F(zdot) zdot| p. The contact pressure is the mean temperature,
p = max(0, integral of theta). The plate: z'' = eps1 (m0 h_F - F(zdot) p), with stick-slip at
zdot = 0: it sticks while |m0 h_F| &lt;= F_static p. Friction: Stribeck
F(v) = sign(v)(f_c + f_s exp(-|v|/v_s) + f_v |v|). Equation numbers and derivation: the paper
"Stick-slip motions in a contact thermoelastic problem" and the project's SPEC.</p>
<p>Outputs z, zdot, p, theta, theta_center depend on the inputs only through the state; friction
and stuck depend directly on h_F. Errors (bad inputs or parameters) return fmi2Error with a log
message naming the variable and its value. The FMU state (get/set/serialize) is the whole solver
state.</p>
<h2>Variables</h2>
<table border="1" cellpadding="3"><tr><th>name</th><th>causality</th><th>variability</th>
<th>type</th><th>start</th><th>description</th></tr>
{chr(10).join(rows)}
</table>
<h2>Figures</h2>
{chr(10).join(figs) or "<p>(build the figures with <code>frogslider figures</code>)</p>"}
</body></html>
"""
    files["documentation/index.html"] = page.encode()
    return files


def finish_fmu(fmu: Path, scene_name: str | None) -> None:
    """One pass over the zip: model structure, status shim, documentation."""
    shim = compile_status_shim() if sys.platform.startswith("linux") else None
    inner = "binaries/linux64/FrogSlider.so"
    tmp = fmu.with_suffix(".tmp")
    # stored, not deflated: every fmpy run unzips the FMU anew, and inflating it took 7.5 ms of
    # a 35 ms run (stored: 1.9 ms); the FMU grows from 0.8 to 1.3 MB
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = fix_model_structure(data)
                for name, blob in documentation(data, scene_name).items():
                    dst.writestr(name, blob)
            elif item.filename == inner and shim is not None:
                dst.writestr("binaries/linux64/FrogSlider_pythonfmu.so", data)
                data = shim
            dst.writestr(item.filename, data)
    tmp.replace(fmu)


def build(out: Path = HERE / "dist", scene_path: Path | None = None) -> Path:
    from pythonfmu.builder import FmuBuilder

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scene_name = None
    with tempfile.TemporaryDirectory(prefix="frogslider_build_") as tmpd:
        tmp = Path(tmpd)
        pkg = tmp / "frogslider_core"
        pkg.mkdir()
        copy_runtime(pkg)
        # the FMU's Python needs numpy only: the stepper is the C library in frogslider_core/solver
        (tmp / "requirements.txt").write_text("numpy>=1.24\n")
        extra = [tmp / "frogslider_core", tmp / "requirements.txt"]
        if scene_path is not None:
            sys.path.insert(0, str(HERE))
            from frogslider_core.scene import Scene
            scene = Scene.load(scene_path)
            if scene.friction is not None:
                raise SystemExit("build_fmu.py --scene: the FMU carries the Stribeck law only; "
                                 "this scene sets [friction]")
            scene_name = scene.name
            (tmp / "scene.json").write_text(json.dumps({
                "name": scene.name, "parameters": scene.params.to_dict(),
                "outputs": list(scene.outputs), "tol": scene.tol, "t_end": scene.t_end,
                "dt": scene.dt}, indent=1))
            extra.append(tmp / "scene.json")
        sys.path.insert(0, str(HERE))
        try:
            fmu = FmuBuilder.build_FMU(
                HERE / "fmu_src" / "FrogSlider.py", dest=out, project_files=extra,
                canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                canHandleVariableCommunicationStepSize=True, needsExecutionTool=True)
        finally:
            sys.path.remove(str(HERE))
    finish_fmu(Path(fmu), scene_name)
    return Path(fmu)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=HERE / "dist", help="output folder (default dist/)")
    ap.add_argument("--scene", type=Path, default=None,
                    help="build a lean scene FMU: the scene's parameters fixed, only its outputs")
    args = ap.parse_args(argv)
    print(build(args.out, args.scene))


if __name__ == "__main__":
    main()
