"""The FMI plumbing every FrogSlider FMU shares (Python side): variable declarations and the
modelDescription they generate (``variables``), the base slave that never raises and applies a
call all or nothing (``slave``) and, at build time only (not packed into the FMU), the entry
module pythonfmu loads (``entry``) and the documentation page (``docs``). A model is a folder
beside this one: ``interface.py`` (its variables and capabilities) and ``model.py`` (the map
from FMI calls to frogslider_core)."""
