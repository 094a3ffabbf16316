"""The code an FMU carries (staged by build_fmu.py as resources/frogslider_fmu/): the shared FMI
plumbing (fmi/), the models (FrogSlider/, FrogSliderSI/) and frogslider_core's runtime. The entry
module (fmi/entry.py) loads it under a name unique to the build."""
from importlib import import_module

_INFO = {}


def slave_class(info: dict):
    """The slave class of ``info["model"]``, bound to this build (``info["build"]``)."""
    cls = import_module(f".{info['model']}.model", __name__).Model
    if cls.BUILD != info["build"]:
        cls.BUILD = info["build"]
    _INFO.update(info)
    return cls


def decode_state(data: bytes):
    # imported here: build_fmu.py imports this package's fmi.entry from the source tree, where
    # the core (a sibling only in the staged FMU package) is not beside it
    from .fmi.slave import decode_state as decode
    return decode(data, _INFO.get("model", ""), _INFO.get("build", ""))
