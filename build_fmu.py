"""Build FrogSlider.fmu: ``python build_fmu.py [--out DIR]`` (default dist/).

pythonfmu packs fmu_src/FrogSlider.py with frogslider_core; this script then completes the
modelDescription that pythonfmu 0.7 leaves unfinished (ModelStructure: Outputs dependencies and
InitialUnknowns) so that fmpy's validate_fmu reports nothing.
"""
from __future__ import annotations

import argparse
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
            deps = " ".join(str(index[n]) for n in DIRECT_FEEDTHROUGH.get(v.get("name"), []))
            attrs = {"index": str(index[v.get("name")]), "dependencies": deps}
            if deps:
                attrs["dependenciesKind"] = " ".join("dependent" for _ in deps.split())
            ET.SubElement(outputs, "Unknown", attrs)
        if v.get("initial") in ("calculated", "approx"):
            initial.append(index[v.get("name")])
    if initial:
        init = ET.SubElement(structure, "InitialUnknowns")
        for i in initial:
            ET.SubElement(init, "Unknown", {"index": str(i)})
    return parseString(ET.tostring(root, "utf-8")).toprettyxml(indent="  ", encoding="UTF-8")


def rewrite_fmu(fmu: Path, edit) -> None:
    """Rewrite the zip with modelDescription.xml passed through ``edit``."""
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = edit(data)
            dst.writestr(item.filename, data)
    tmp.replace(fmu)


def add_status_shim(fmu: Path) -> bool:
    """Put the status shim in front of pythonfmu's Linux binary (see native/fmi2_status_shim.c).

    Returns False (and leaves the FMU as pythonfmu made it) where gcc is missing.
    """
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        print("warning: no C compiler: FrogSlider.fmu keeps pythonfmu's binary, whose errors "
              "are fmi2Fatal", file=sys.stderr)
        return False
    src = HERE / "fmu_src" / "native" / "fmi2_status_shim.c"
    with tempfile.TemporaryDirectory() as tmpd:
        so = Path(tmpd) / "shim.so"
        subprocess.run([cc, "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-o", str(so),
                        str(src), "-ldl", "-lpthread"], check=True)
        shim = so.read_bytes()
    inner_name = "binaries/linux64/FrogSlider.so"
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as zsrc, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in zsrc.infolist():
            data = zsrc.read(item.filename)
            if item.filename == inner_name:
                dst.writestr("binaries/linux64/FrogSlider_pythonfmu.so", data)
                data = shim
            dst.writestr(item.filename, data)
    tmp.replace(fmu)
    return True


def build(out: Path = HERE / "dist") -> Path:
    from pythonfmu.builder import FmuBuilder

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="frogslider_build_") as tmpd:
        pkg = Path(tmpd) / "frogslider_core"
        shutil.copytree(HERE / "frogslider_core", pkg,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        req = Path(tmpd) / "requirements.txt"
        req.write_text("numpy>=1.24\nscipy>=1.10\n")
        sys.path.insert(0, str(HERE))
        try:
            fmu = FmuBuilder.build_FMU(
                HERE / "fmu_src" / "FrogSlider.py", dest=out, project_files=[pkg, req],
                canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                canHandleVariableCommunicationStepSize=True, needsExecutionTool=True)
        finally:
            sys.path.remove(str(HERE))
    rewrite_fmu(Path(fmu), fix_model_structure)
    if sys.platform.startswith("linux"):
        add_status_shim(Path(fmu))
    return Path(fmu)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=HERE / "dist", help="output folder (default dist/)")
    args = ap.parse_args(argv)
    fmu = build(args.out)
    print(fmu)


if __name__ == "__main__":
    main()
