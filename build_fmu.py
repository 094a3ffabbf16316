"""Build FrogSlider.fmu: ``python build_fmu.py [--out DIR] [--scene SCENE.toml]`` (default dist/).

pythonfmu packs fmu_src/FrogSlider.py with frogslider_core; this script then
- completes the modelDescription that pythonfmu 0.7 leaves unfinished (ModelStructure: Outputs
  dependencies and InitialUnknowns), so that fmpy's validate_fmu reports nothing;
- puts the FMI 2.0 shim (fmu_src/native/fmi2_status_shim.c, compiled by fmu_src/native/build.py:
  gcc for linux64, MinGW-w64 for win64) in front of pythonfmu's binaries, so that errors are
  fmi2Error instead of fmi2Fatal, illegal call sequences and arguments are fmi2Error, and FMU
  states are checked (without MinGW-w64 the FMU has no win64 binary);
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


# The modules the FMU runs (the adapter imports frogslider_core; kernel.py loads stepper_kernel.py
# by path); the analysis, benchmark and CLI modules stay out of the FMU.
RUNTIME_MODULES = ["__init__", "collocation", "friction", "kernel", "parameters", "slider",
                   "stepper_kernel", "stickslip", "thermal_modes", "validation"]


def check_runtime_closed(folder: Path) -> None:
    """The packed subset imports on its own (a new import in the core must join RUNTIME_MODULES)."""
    probe = ("import sys; sys.path.insert(0, sys.argv[1]); import frogslider_core, "
             "frogslider_core.kernel as k; mods = [m for m in sys.modules "
             "if m.startswith('frogslider_core.')]; "
             "assert all(m.split('.')[-1] in sys.argv[2].split(',') for m in mods), mods")
    r = subprocess.run([sys.executable, "-c", probe, str(folder), ",".join(RUNTIME_MODULES)],
                       capture_output=True, text=True, cwd=folder)
    if r.returncode:
        raise SystemExit(f"build_fmu.py: the FMU's frogslider_core subset does not import on its "
                         f"own (add the module to RUNTIME_MODULES):\n{r.stderr}")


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


def compile_status_shim(target: str) -> bytes | None:
    """The shim (fmu_src/native/build.py) for target, or None (with a warning on stderr)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("frogslider_native_build",
                                                  HERE / "fmu_src" / "native" / "build.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.compile_shim(target)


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
    """One pass over the zip: model structure, status shims, documentation.

    Each platform's pythonfmu library becomes <id>_pythonfmu.<ext> behind the shim <id>.<ext>.
    Without MinGW-w64 the win64 binary is dropped (with a warning), not shipped with pythonfmu's
    own error semantics (fmi2Fatal, no state machine, no state checks); without gcc on Linux the
    linux64 binary stays pythonfmu's (with a warning), as before."""
    shims = {"linux64": compile_status_shim("linux64") if sys.platform.startswith("linux") else None,
             "win64": compile_status_shim("win64")}
    if shims["win64"] is None:
        print("warning: FrogSlider.fmu is built without binaries/win64 (no MinGW-w64 compiler "
              "for its status shim; apt-get install mingw-w64)", file=sys.stderr)
    inner = {"binaries/linux64/FrogSlider.so": "linux64", "binaries/win64/FrogSlider.dll": "win64"}
    tmp = fmu.with_suffix(".tmp")
    # stored, not deflated: every fmpy run unzips the FMU anew, and inflating it took 7.5 ms of
    # a 35 ms run (stored: 1.9 ms); the FMU grows from 0.8 to 1.3 MB
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED) as dst:
        for item in src.infolist():
            if item.filename.startswith("binaries/win64/") and shims["win64"] is None:
                continue
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = fix_model_structure(data)
                for name, blob in documentation(data, scene_name).items():
                    dst.writestr(name, blob)
            elif item.filename in inner and shims[inner[item.filename]] is not None:
                stem, ext = item.filename.rsplit(".", 1)
                dst.writestr(f"{stem}_pythonfmu.{ext}", data)
                data = shims[inner[item.filename]]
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
        for name in RUNTIME_MODULES:  # the stepping core only: less to unpack at every run
            shutil.copy2(HERE / "frogslider_core" / f"{name}.py", pkg / f"{name}.py")
        check_runtime_closed(tmp)
        (tmp / "requirements.txt").write_text(
            "numpy>=1.24\nscipy>=1.10\n# optional, the compiled stepper (~27x faster at tol 1e-6): numba\n")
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
