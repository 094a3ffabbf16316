"""The command line: bad arguments are one line naming the file or value (exit status 2), and
the parser answers without importing the numerics."""
import subprocess
import sys

import pytest

from frogslider_core.cli import main

SCENES = {
    "dt_not_dividing": ('name = "x"\nt_end = 20.0\ndt = 0.03\n', "dt = 0.03 does not divide"),
    "escape": ('name = "../escape"\n', "scene name '../escape'"),
    "toml_syntax": ('name = [\n', "not valid TOML"),
    "huge": ('t_end = 1e15\ndt = 1.0\n', "output points: at most"),
    "unknown_key": ('speed = 3\n', "unknown key"),
}


@pytest.mark.parametrize("name", sorted(SCENES))
def test_bad_scene_is_one_line_naming_the_file(tmp_path, capsys, name):
    text, message = SCENES[name]
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and message in err[0], err
    assert not (tmp_path.parent / "escape.csv").exists()


def test_a_non_zip_fmu_is_one_line(tmp_path, capsys):
    fake = tmp_path / "fake.fmu"
    fake.write_text("not a zip")
    assert main(["simulate", "--fmu", str(fake), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not an FMU" in err[0] and str(fake) in err[0]


def test_the_parser_imports_no_numerics():
    """--help and the analysis commands' parser load argparse, not numpy/scipy/matplotlib."""
    code = ("import sys; from frogslider_core.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('numpy', 'scipy', 'matplotlib', 'fmpy') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr
    r = subprocess.run([sys.executable, "-m", "frogslider_core.cli", "scales", "--json"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and '"gamma"' in r.stdout


def test_the_default_fmu_is_build_fmus_output():
    """`frogslider simulate --fmu` and `frogslider doctor` default to dist/FrogSlider.fmu of the
    source tree, where `python build_fmu.py` writes it."""
    from pathlib import Path

    from frogslider_core.tools.fmu_run import default_fmu_path
    root = Path(__file__).resolve().parents[2]
    assert default_fmu_path() == root / "dist" / "FrogSlider.fmu"
