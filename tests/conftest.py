import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory) -> Path:
    """The FMU, built once per session by the project's own build script."""
    out = tmp_path_factory.mktemp("fmu")
    subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--out", str(out)], check=True,
                   capture_output=True)
    fmu = out / "FrogSlider.fmu"
    assert fmu.is_file()
    return fmu
