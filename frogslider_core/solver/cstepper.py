"""ctypes binding of the C stepper (csrc/fs_stepper.h).

Nothing is compiled at run time: ``load()`` opens a prebuilt shared library next to this file
(``_fsstep<EXTENSION_SUFFIX>`` as a setuptools Extension builds it, else ``fsstep-linux64.so`` /
``fsstep-win64.dll``); ``build_library`` is for the build script and setup.py. The structs below
mirror the C ones field for field (same order, natural alignment). Python owns every array a
``FsModel`` points to (C-contiguous float64): keep them alive while the model is used (``Model``
does that).

No numpy import here (arrays are passed by their ``.ctypes`` pointers).
"""
from __future__ import annotations

import ctypes
import importlib.machinery
import math
import os
import subprocess
import sys
from ctypes import (CFUNCTYPE, POINTER, Structure, c_double, c_int, c_int32, c_int64, c_ubyte,
                    c_void_p)
from pathlib import Path

HERE = Path(__file__).resolve().parent
CSRC = HERE / "csrc"
SOURCES = ("fs_law.c", "fs_coefficients.c", "fs_newton.c", "fs_stick.c", "fs_slip.c", "fs_run.c")
HEADERS = ("fs_stepper.h", "fs_internal.h")
API_VERSION = 3
KMAX = 8

# fs_report.code
DONE, HEAT, COLLAPSE, PRESSURE, PMAX, STEPS, EVENTS, CONTROL, STOP, LAW, ARGS, NONFINITE = \
    range(12)
CODE_NAMES = {DONE: "DONE", HEAT: "HEAT", COLLAPSE: "COLLAPSE", PRESSURE: "PRESSURE",
              PMAX: "PMAX", STEPS: "STEPS", EVENTS: "EVENTS", CONTROL: "CONTROL", STOP: "STOP",
              LAW: "LAW", ARGS: "ARGS", NONFINITE: "NONFINITE"}
REFINE = (HEAT, COLLAPSE)  # bails the caller answers by doubling the modes and resuming

LAW_STRIBECK, LAW_TABLE, LAW_CALLBACK = 0, 1, 2
N_OUTPUTS = 7  # z, zdot, p, theta, theta_center, friction, stuck (parameters.OUTPUTS)

LAW_FN = CFUNCTYPE(c_double, c_double, c_void_p)
_PD = POINTER(c_double)


class FsLaw(Structure):
    _fields_ = [("kind", c_int32), ("n", c_int32),
                ("f_c", c_double), ("f_s", c_double), ("v_s", c_double), ("f_v", c_double),
                ("u", _PD), ("f", _PD), ("fn", LAW_FN), ("user", c_void_p)]


class FsModel(Structure):
    _fields_ = [("eps1", c_double), ("gamma", c_double), ("Bi", c_double), ("m0", c_double),
                ("F_static", c_double), ("ltol", c_double), ("h_max", c_double),
                ("p_max", c_double), ("max_steps", c_int64), ("max_events", c_int64),
                ("want_z", c_int32), ("want_theta", c_int32), ("want_center", c_int32),
                ("tail_p", c_double), ("tail_face", c_double), ("tail_center", c_double),
                ("K", c_int32), ("M", c_int32), ("S", c_int32),
                ("lam", _PD), ("c", _PD), ("w_p", _PD), ("w_face", _PD), ("w_center", _PD),
                ("cR", _PD), ("A", _PD), ("L", _PD), ("fact", _PD), ("dense", _PD),
                ("samples", _PD), ("law", FsLaw)]


class FsState(Structure):
    _fields_ = [("t", c_double), ("z", c_double), ("u", c_double), ("direction", c_double),
                ("stuck", c_int32), ("h_next", c_double), ("trusted", c_int32),
                ("trusted_hF", c_double), ("trusted_hT", c_double),
                ("n_steps", c_int64), ("n_events", c_int64), ("h_F", c_double),
                ("h_T", c_double)]


class FsFast(Structure):
    """fs_fast: a held-input step without Python around it (``FrogSlider.fill_fast``)."""
    _fields_ = [("ready", c_int32), ("M", c_int32), ("model", c_void_p), ("cache", c_void_p),
                ("st", c_void_p), ("a", c_void_p), ("save", c_void_p), ("h_F", c_double),
                ("h_T", c_double), ("dt_unit", c_double), ("steps", c_int64),
                ("check", c_int32), ("n_vr", c_int32), ("scale", c_double * N_OUTPUTS),
                ("offset", c_double * N_OUTPUTS), ("real_of", c_void_p), ("bool_of", c_void_p),
                ("out", c_double * N_OUTPUTS), ("out_steps", c_int64)]


class FsResume(Structure):
    _fields_ = [("t_end", c_double), ("steps", c_int64), ("events", c_int64)]


class FsReport(Structure):
    _fields_ = [("code", c_int32), ("interval", c_int64), ("rows", c_int64),
                ("t", c_double), ("h", c_double), ("p", c_double), ("heat_gain", c_double),
                ("u", c_double), ("direction", c_double),
                ("t_end", c_double), ("steps", c_int64), ("events", c_int64)]

    def resume(self) -> FsResume:
        return FsResume(self.t_end, self.steps, self.events)


def dptr(arr):
    """The data pointer of a C-contiguous float64 numpy array (raises on anything else)."""
    if arr.dtype.str != "<f8" or not arr.flags.c_contiguous:
        raise TypeError(f"need a C-contiguous float64 array, got {arr.dtype} "
                        f"(contiguous: {arr.flags.c_contiguous})")
    # a cast of the address, not arr.ctypes.data_as: that one ties the pointer and the array in
    # a reference cycle per call (garbage until the cycle collector runs); callers keep the
    # arrays alive
    return ctypes.cast(arr.ctypes.data, _PD)


# ------------------------------------------------------------------ laws
def stribeck_law(f_c: float, f_s: float, v_s: float, f_v: float) -> FsLaw:
    """Stribeck (Coulomb: f_s = f_v = 0, v_s = 1)."""
    return FsLaw(kind=LAW_STRIBECK, f_c=f_c, f_s=f_s, v_s=v_s, f_v=f_v)


def table_law(u, f) -> tuple[FsLaw, tuple]:
    """A friction.Tabulated table (u, f: float64 arrays); returns (law, arrays to keep alive)."""
    return FsLaw(kind=LAW_TABLE, n=len(u), u=dptr(u), f=dptr(f)), (u, f)


def callback_law(smooth) -> tuple[FsLaw, object]:
    """A law given by f(u) = smooth(u) (a float for a float, e.g. ``law.scalar``): the C side
    takes df/du by central differences (FrictionLaw.derivative). An exception or a non-finite or
    negative value makes the run bail with LAW. Returns (law, the C callback to keep alive)."""
    def fn(u, _user):
        try:
            return float(smooth(u))
        except Exception:  # noqa: BLE001 - reported as a LAW bail
            return math.nan
    cb = LAW_FN(fn)
    return FsLaw(kind=LAW_CALLBACK, fn=cb), cb


class Model:
    """An FsModel and the Python objects it points into (kept alive with it).

    ``arrays``: lam, c, w_p, w_face, w_center (M), cR (K), A, L (K x K), fact (K),
    dense (S x (K+1)), samples (S); all C-contiguous float64. ``law``: an FsLaw, ``keep``: what
    the law needs alive (table arrays, callback)."""

    ARRAYS = ("lam", "c", "w_p", "w_face", "w_center", "cR", "A", "L", "fact", "dense", "samples")

    def __init__(self, scalars: dict, arrays: dict, law: FsLaw, keep=None):
        self.arrays = dict(arrays)
        self.keep = keep
        K, M, S = len(arrays["cR"]), len(arrays["lam"]), len(arrays["samples"])
        for k in ("lam", "c", "w_p", "w_face", "w_center"):
            if arrays[k].shape != (M,):
                raise ValueError(f"{k}: shape {arrays[k].shape} != ({M},)")
        for k, shape in (("A", (K, K)), ("L", (K, K)), ("fact", (K,)), ("dense", (S, K + 1))):
            if arrays[k].shape != shape:
                raise ValueError(f"{k}: shape {arrays[k].shape} != {shape}")
        if not 1 <= K <= KMAX:
            raise ValueError(f"K = {K}: 1..{KMAX} Radau stages")
        self.c = FsModel(K=K, M=M, S=S, law=law,
                         **{k: dptr(self.arrays[k]) for k in self.ARRAYS}, **scalars)


class Cache:
    """fs_cache (the step-coefficient cache + the work buffers of a run), freed with the object."""

    def __init__(self, K: int, M: int, C: int = 16, lib=None):
        self._lib = lib or load()
        self.K, self.M, self.C = K, M, C
        self.ptr = self._lib.fs_cache_new(K, M, C)
        if not self.ptr:
            raise MemoryError(f"fs_cache_new({K}, {M}, {C}) failed")
        self.vptr = c_void_p(self.ptr)  # the argument of run_intervals_raw

    def clear(self) -> None:
        self._lib.fs_cache_clear(self.ptr)

    def __del__(self):
        ptr, self.ptr = getattr(self, "ptr", None), None
        if ptr:
            self._lib.fs_cache_free(ptr)


# ------------------------------------------------------------------ the library
def library_names() -> list[str]:
    """Candidate file names, in the order load() tries them."""
    names = ["_fsstep" + s for s in importlib.machinery.EXTENSION_SUFFIXES]
    names.append("fsstep-win64.dll" if os.name == "nt" else "fsstep-linux64.so")
    return names


_lib = None


def load(path: str | os.PathLike | None = None):
    """The C stepper (ctypes.CDLL with its prototypes set). Without ``path``: the library next to
    this file (see ``library_names``), loaded once per process; with ``path``: that file."""
    global _lib
    if path is None and _lib is not None:
        return _lib
    if path is None:
        found = [HERE / n for n in library_names() if (HERE / n).is_file()]
        if not found:
            raise ImportError(f"frogslider C stepper not built: none of {', '.join(library_names())}"
                              f" in {HERE}: run `pip install -e .` (needs a C compiler) or `python build_fmu.py`")
        lib = _open(found[0])
        _lib = lib
        return lib
    return _open(Path(path))


def _open(path: Path):
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as e:
        raise ImportError(f"frogslider C stepper {path}: {e}") from None
    _prototypes(lib)
    if lib.fs_api_version() != API_VERSION:
        raise ImportError(f"frogslider C stepper {path}: API version {lib.fs_api_version()} "
                          f"!= {API_VERSION}")
    return lib


def unconverted(fn, restype):
    """``fn`` without its argtypes: a call converts nothing, each argument must already be a
    ctypes object of its parameter's type (byref(), a POINTER or c_void_p instance, c_int64...).
    ctypes' conversions cost ~0.1 us an argument: fs_run_intervals has 15, and an FMU calls it
    every doStep (stepper.FrogSlider._run and .outputs are the callers)."""
    return ctypes.CFUNCTYPE(restype)(ctypes.cast(fn, c_void_p).value)


def _prototypes(lib) -> None:
    lib.fs_api_version.argtypes = []
    lib.fs_api_version.restype = c_int
    lib.fs_cache_new.argtypes = [c_int, c_int, c_int]
    lib.fs_cache_new.restype = c_void_p
    lib.fs_cache_free.argtypes = [c_void_p]
    lib.fs_cache_free.restype = None
    lib.fs_cache_clear.argtypes = [c_void_p]
    lib.fs_cache_clear.restype = None
    lib.fs_run_intervals.argtypes = [
        POINTER(FsModel), c_void_p, POINTER(FsState), _PD, c_int64, _PD, _PD, _PD,
        POINTER(c_ubyte), _PD, _PD, POINTER(FsResume), POINTER(FsState), _PD, POINTER(FsReport)]
    lib.fs_run_intervals.restype = c_int64
    lib.run_intervals_raw = unconverted(lib.fs_run_intervals, c_int64)
    lib.fs_run_dense.argtypes = lib.fs_run_intervals.argtypes
    lib.fs_run_dense.restype = c_int64
    lib.run_dense_raw = unconverted(lib.fs_run_dense, c_int64)
    lib.fs_outputs.argtypes = [POINTER(FsModel), POINTER(FsState), _PD, c_double, _PD,
                               POINTER(FsReport)]
    lib.fs_outputs.restype = c_int
    lib.outputs_raw = unconverted(lib.fs_outputs, c_int)
    lib.fs_law_value.argtypes = [POINTER(FsLaw), c_double, _PD, _PD]
    lib.fs_law_value.restype = c_int
    lib.fs_fast_step.argtypes = [c_void_p, c_double]
    lib.fs_fast_step.restype = c_int
    lib.fs_fast_get.argtypes = [c_void_p, POINTER(ctypes.c_uint), ctypes.c_size_t, _PD,
                                POINTER(c_int)]
    lib.fs_fast_get.restype = c_int


# ------------------------------------------------------------------ building
COMPILERS = {"linux64": "gcc", "win64": "x86_64-w64-mingw32-gcc"}
FLAGS = {
    # C99 + libm; -ffp-contract=off: no fused multiply-add (the same products on every platform
    # and as the numpy reference)
    "linux64": ["-std=c99", "-O2", "-Wall", "-Wextra", "-shared", "-fPIC", "-fvisibility=hidden",
                "-ffp-contract=off"],
    "win64": ["-std=c99", "-O2", "-Wall", "-Wextra", "-shared", "-ffp-contract=off",
              "-static-libgcc"],
}


# The sanitizer switch, read here only: every C build of the project (this stepper via setup.py
# and build_fmu.py, the status shim and the tests' C hosts via fmu_src/native/build.py) adds
# sanitizer_flags(target). docs/sanitizers.md; frogslider_core/tools/sanitizers.py runs the tier.
SANITIZE_ENV = "FROGSLIDER_SANITIZE"
# -O1 after the -O2 of FLAGS (the last -O wins): ASan's reports stay readable
SANITIZER_FLAGS = ["-O1", "-g", "-fno-omit-frame-pointer",
                   "-fsanitize=address,undefined,float-cast-overflow", "-fno-sanitize-recover=all"]


def sanitized() -> bool:
    """Whether the sanitized build is selected (FROGSLIDER_SANITIZE=1)."""
    return os.environ.get(SANITIZE_ENV, "") not in ("", "0")


def sanitizer_flags(target: str) -> list[str]:
    """The flags the switch adds for ``target``: ASan + UBSan for linux64 when selected; none
    for win64 (MinGW-w64 has no sanitizer runtimes) or when not selected."""
    return list(SANITIZER_FLAGS) if sanitized() and target == "linux64" else []


def compiler_env() -> dict:
    """The environment the compilers run in: this one without LD_PRELOAD (under the sanitizer
    tier it holds the ASan runtime, which only slows gcc down)."""
    return {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}


def build_library(out_path, target: str = "linux64", cc: str | None = None) -> Path:
    """Compile csrc/*.c into the shared library ``out_path`` for ``target`` (linux64: gcc,
    win64: x86_64-w64-mingw32-gcc; ``cc`` overrides), sanitized where ``sanitized()``. Raises
    RuntimeError with the compiler's output on failure (warnings are printed to stderr)."""
    if target not in COMPILERS:
        raise ValueError(f"target {target!r}: one of {sorted(COMPILERS)}")
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [cc or COMPILERS[target], *FLAGS[target], *sanitizer_flags(target), "-o", str(out),
           *(str(CSRC / s) for s in SOURCES), "-lm"]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, env=compiler_env())
    except FileNotFoundError:
        raise RuntimeError(f"compiler {cmd[0]!r} not found (target {target})") from None
    if r.returncode != 0:
        raise RuntimeError(f"building {out} failed:\n{' '.join(cmd)}\n{r.stderr}")
    if r.stderr.strip():
        print(r.stderr, file=sys.stderr)
    return out
