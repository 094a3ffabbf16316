"""Compile the status shim (fmi2_status_shim.c) for a platform of the FMU."""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def compile_shim(target: str = "linux64") -> bytes | None:
    """The shim as a shared object for ``target``, or None (with a warning) where it cannot be
    built: the FMU then does not ship that platform."""
    if target != "linux64":
        return None
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        print("warning: no C compiler: no status shim", file=sys.stderr)
        return None
    with tempfile.TemporaryDirectory() as tmpd:
        so = Path(tmpd) / "shim.so"
        subprocess.run([cc, "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-o", str(so),
                        str(HERE / "fmi2_status_shim.c"), "-ldl", "-lpthread"], check=True)
        return so.read_bytes()
