"""`python build_fmu.py --cross-check DIR`: the FMI Cross-Check tree of both FMUs, checked by
fmpy's own validators (fmpy.cross_check.validate_vendor_repo), fmpy's driver's result checked
against the reference with the cross-check's comparison (fmpy.util.validate_result), and the
reference checked against frogslider_core alone, read from the tree with fmpy's CSV reader."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.cross_check.validate_vendor_repo import (validate_cross_check_result, validate_repo,
                                                   validate_test_fmu)
from fmpy.util import read_csv, read_ref_opt_file, validate_result

from frogslider_core import __version__
from frogslider_core.tools import cross_check as xc

ROOT = Path(__file__).resolve().parents[2]
MODELS = sorted(xc.SCENES)
# builds both FMUs, runs each at 1e-10 and the core at 1e-11 (about 80 s)
pytestmark = [pytest.mark.fmu, pytest.mark.slow, pytest.mark.filterwarnings(
    "ignore:Please import:DeprecationWarning")]  # fmpy.cross_check's scipy.ndimage.filters


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    root = tmp_path_factory.mktemp("xc") / "cross-check"
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--cross-check",
                           str(root)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return root, proc.stdout


def platforms():
    return ["linux64"] + (["win64"] if shutil.which("x86_64-w64-mingw32-gcc") else [])


@pytest.mark.parametrize("model", MODELS)
def test_vendor_folders_pass_fmpys_validator(tree, model):
    root, _ = tree
    for platform in platforms():
        d = root / "fmus" / "2.0" / "cs" / platform / "FrogSlider" / __version__ / model
        names = {p.name for p in d.iterdir()}
        assert names == {f"{model}.fmu", f"{model}_ref.opt", f"{model}_in.csv",
                         f"{model}_ref.csv", "ReadMe.md"}
        assert validate_test_fmu(str(d)) == []
        with zipfile.ZipFile(d / f"{model}.fmu") as z:
            assert "documentation/index.html" in z.namelist()
            assert any(n.startswith(f"binaries/{platform}/") for n in z.namelist())
        md = read_model_description(str(d / f"{model}.fmu"))
        opt = read_ref_opt_file(str(d / f"{model}_ref.opt"))
        assert opt["StepSize"] == float(md.defaultExperiment.stepSize)  # what fmpy steps by
        ref = read_csv(d / f"{model}_ref.csv")
        assert ref.size <= 1000 and (d / f"{model}_ref.csv").stat().st_size <= 1e6
        assert ref["time"][-1] == opt["StopTime"]
        outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        assert list(ref.dtype.names) == ["time", *outputs]
        assert list(read_csv(d / f"{model}_in.csv").dtype.names) == ["time", *inputs]
        # the outputs the ReadMe names as direct feedthrough are the ModelStructure's
        assert tuple(u.variable.name for u in md.outputs
                     if any(v.name in inputs for v in u.dependencies or ())) == \
            xc.SCENES[model].feedthrough


@pytest.mark.parametrize("model", MODELS)
def test_fmpys_results_pass(tree, model):
    root, _ = tree
    r = (root / "results" / "2.0" / "cs" / "linux64" / "FMPy" / fmpy.__version__ / "FrogSlider"
         / __version__ / model)
    assert {p.name for p in r.iterdir()} >= {f"{model}_out.csv", "passed", "ReadMe.txt"}
    assert not (r / "failed").exists()
    assert validate_cross_check_result(str(r)) == []
    d = root / "fmus" / "2.0" / "cs" / "linux64" / "FrogSlider" / __version__ / model
    out, ref = read_csv(r / f"{model}_out.csv"), read_csv(d / f"{model}_ref.csv")
    # the driver's own comparison (a band of 10 % of each output's range around the reference
    # resampled on 1000 points): no more samples outside it than the reference's own (the SI
    # flashes are single-sample spikes the resampled band cuts off)
    own = validate_result(read_csv(d / f"{model}_ref.csv"), read_csv(d / f"{model}_ref.csv"))
    assert validate_result(out, ref) <= own < 0.01
    # closer than that: the importer ran at the FMU's default tolerance, wrote 6 digits
    got = xc.agreement({n: ref[n] for n in ref.dtype.names}, {n: out[n] for n in out.dtype.names},
                       ref.dtype.names[1:])
    assert got.pop("stuck") == 0
    assert max(got.values()) < 2e-3, got


def test_whole_tree_validates(tree):
    root, stdout = tree
    n_fmus, n_results, problems = validate_repo(str(root))
    assert problems == []
    assert (n_fmus, n_results) == (2 * len(platforms()), 2)
    assert "0 problems" in stdout
    assert (root / "report.html").is_file()
    assert sum(p.stat().st_size for p in root.rglob("*") if p.is_file()) < 20e6


@pytest.mark.parametrize("model", MODELS)
def test_reference_against_the_core_alone(tree, model):
    """The reference as written, its inputs as written (both read by fmpy's reader), the core
    at the reference's tolerance fed those inputs sampled at the communication points and held
    over each step: the same numbers. And the ReadMe's accuracy (the reference against the core
    at the tighter CHECK_TOL, measured by the build) is within 1e-8 of each output's range."""
    root, _ = tree
    sc = xc.SCENES[model]
    d = root / "fmus" / "2.0" / "cs" / "linux64" / "FrogSlider" / __version__ / model
    ref = read_csv(d / f"{model}_ref.csv")
    inp = read_csv(d / f"{model}_in.csv")
    assert np.array_equal(ref["time"], sc.grid)
    u = {n: np.interp(ref["time"], inp["time"], inp[n]) for n in sc.inputs}
    ref = {n: ref[n] for n in ref.dtype.names}
    same = xc.agreement(ref, xc.run_core(sc, u, xc.REL_TOL), sc.outputs)
    assert same.pop("stuck") == 0 and max(same.values()) <= 1e-12, same
    text = (d / "ReadMe.md").read_text().replace("\n  ", " ")
    line = re.search(rf"tighter tolerance {xc.CHECK_TOL:g} [^:]*: ([^;]*);", text).group(1)
    stated = {n: float(v) for n, v in re.findall(r"(\w+) ([-+.e0-9]+)", line)}
    assert set(stated) == set(sc.outputs)
    assert stated.pop("stuck") == 0 and max(stated.values()) < 1e-8, stated
