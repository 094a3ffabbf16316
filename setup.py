"""Builds the C stepper (frogslider_core/solver/csrc) as a plain shared library next to the
solver, with the flags the FMU's copy is built with (frogslider_core/solver/cstepper.py), so that
`pip install .` / `pip install -e .` leave nothing to compile at run time. Everything else is in
pyproject.toml."""
import importlib.util
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location(
    "_cstepper_build", HERE / "frogslider_core" / "solver" / "cstepper.py")
cstepper = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cstepper)  # stdlib only: safe inside pip's isolated build


class BuildStepper(build_ext):
    """ctypes loads the library (no Python C-API in it): compile it with cstepper's own rule."""

    def build_extension(self, ext):
        cstepper.build_library(self.get_ext_fullpath(ext.name), "linux64" if self.plat_name
                               .startswith("linux") else "win64" if "win" in self.plat_name
                               else "linux64")


setup(
    ext_modules=[Extension("frogslider_core.solver._fsstep",
                           sources=[f"frogslider_core/solver/csrc/{s}" for s in cstepper.SOURCES])],
    cmdclass={"build_ext": BuildStepper},
)
