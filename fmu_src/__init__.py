"""The code an FMU carries (staged by build_fmu.py as resources/frogslider_fmu/): the shared FMI
plumbing (fmi/), the models (FrogSlider/, FrogSliderSI/) and frogslider_core's runtime. The entry
module (fmi/entry.py) loads it under a name unique to the build."""
from importlib import import_module

from .fmi.slave import decode_state as _decode_state

_INFO = {}


def slave_class(info: dict):
    """The slave class of ``info["model"]``, bound to this build (``info["build"]``)."""
    cls = import_module(f".{info['model']}.model", __name__).Model
    if cls.BUILD != info["build"]:
        cls.BUILD = info["build"]
    _INFO.update(info)
    return cls


def decode_state(data: bytes):
    return _decode_state(data, _INFO.get("model", ""), _INFO.get("build", ""))
