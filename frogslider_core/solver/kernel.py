"""Optional compiled kernel (numba) for the Stribeck law: the collocation Newton solve and the
whole interval loop of the stepper (source: ``stepper_kernel.py``).

The numpy path (``slider.FrogSlider._run``, ``collocation._newton``) is the reference and stays
available (and tested): set FROGSLIDER_NUMBA=0 to use it, or simply run without numba installed.
The kernel repeats its arithmetic with explicit loops: microseconds per step instead of the
~100 us of Python and small-array numpy calls.

numba's on-disk cache is keyed by the source file's path and time stamp, and an FMU is unpacked
into a new temporary folder for every run; compiling anew costs ~3 s each time. So the kernel's
source is written once to a stable per-user folder (XDG cache, keyed by its hash) and compiled
from there: the first run on a machine compiles, every later one (any FMU copy) loads the cache.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path


# numba is imported (and the kernel compiled or loaded) on first use, not at import time
AVAILABLE = (os.environ.get("FROGSLIDER_NUMBA", "1") != "0"
             and importlib.util.find_spec("numba") is not None)
_compiled = None


def newton_stribeck():
    """The compiled Newton (stepper_kernel._newton_stribeck), or None where numba is off/missing."""
    module = _module()
    return None if module is None else module._newton_stribeck


def stepper():
    """The compiled stepper module (stepper_kernel: run_intervals, outputs), or None without
    numba."""
    return _module()


def _module():
    global _compiled, AVAILABLE
    if _compiled is None and AVAILABLE:
        try:
            _compiled = _compile()
        except Exception:  # a broken numba install: fall back to the numpy path
            AVAILABLE = False
    return _compiled


def _cache_bases() -> list[Path]:
    """Where the compiled kernel may live: the XDG cache (~/.cache), else the temp folder (a host
    run under a user without a writable home)."""
    bases = []
    try:
        bases.append(Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"))
    except RuntimeError:  # no home directory at all
        pass
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    bases.append(Path(tempfile.gettempdir()) / f"frogslider-{uid}")
    return bases


def _compile():
    """Load stepper_kernel's source from a stable per-user folder and jit its functions there
    (numba resolves a callee from the module's globals when the caller compiles, so every function
    of JIT_FUNCTIONS is replaced by its dispatcher before the first call)."""
    import numba

    source = (Path(__file__).with_name("stepper_kernel.py")).read_text()
    digest = hashlib.sha256(source.encode()).hexdigest()[:16]
    name = f"frogslider_stepper_kernel_{digest}"
    path, cache = Path(__file__).with_name("stepper_kernel.py"), False
    for base in _cache_bases():
        folder = base / "frogslider" / f"kernel-{digest}"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            target = folder / "frogslider_stepper_kernel.py"
            if not target.is_file() or target.read_text() != source:
                tmp = target.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_text(source)
                os.replace(tmp, target)
            path, cache = target, True
            break
        except OSError:  # not writable: the next candidate; none: compile in memory (~10 s)
            continue
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # numba's cache records the module by name
    spec.loader.exec_module(module)
    for fn in module.JIT_FUNCTIONS:
        setattr(module, fn, numba.njit(cache=cache, nogil=True)(getattr(module, fn)))
    return module
