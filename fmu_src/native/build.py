"""Compile the FMI 2.0 shim (fmi2_status_shim.c beside this file) for one FMU platform.

``compile_shim("linux64")`` uses gcc (or cc), ``compile_shim("win64")`` the MinGW-w64 cross
compiler x86_64-w64-mingw32-gcc (Debian/Ubuntu package mingw-w64). Either returns the binary's
bytes, or None with a warning on stderr when the compiler is missing. With FROGSLIDER_SANITIZE=1
every linux64 compile here (the shim, the tests' stand-in and hosts) is sanitized
(cstepper.sanitizer_flags, docs/sanitizers.md).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from frogslider_core.solver.cstepper import compiler_env, sanitizer_flags

RECORD = "frogslider_python.txt"  # in resources/: read by fmi2_python.c (from_record)

HERE = Path(__file__).resolve().parent
# the shim and its Python finder (fmi2_python.c: which Python a C/C++ host embeds)
SOURCES = [HERE / "fmi2_status_shim.c", HERE / "fmi2_python.c"]

TARGETS = {
    # target: (compilers to try, output suffix, flags)
    "linux64": (["gcc", "cc"], ".so",
                ["-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall"], ["-ldl", "-lpthread"]),
    # -static-libgcc: the __thread emulation and the rest of libgcc inside the DLL, so it needs
    # nothing beyond Windows' own DLLs
    "win64": (["x86_64-w64-mingw32-gcc"], ".dll",
              ["-shared", "-O2", "-Wall", "-static-libgcc"], []),
}


def compiler(target: str) -> str | None:
    """The compiler found for target, or None."""
    if target not in TARGETS:
        raise ValueError(f"unknown target {target!r} (known: {', '.join(TARGETS)})")
    return next((p for p in map(shutil.which, TARGETS[target][0]) if p), None)


def compile_c(target: str, sources: list[Path], out: Path, shared: bool = True,
              extra: list[str] | None = None) -> Path:
    """Compile sources into out for target (the tests use it for their stand-in and host too)."""
    cc = compiler(target)
    if cc is None:
        raise FileNotFoundError(f"no C compiler for {target} ({' or '.join(TARGETS[target][0])})")
    _, _, flags, libs = TARGETS[target]
    if not shared:
        flags = [f for f in flags if f not in ("-shared", "-fPIC", "-fvisibility=hidden")]
    subprocess.run([cc, *flags, *sanitizer_flags(target), *(extra or []), "-o", str(out),
                    *map(str, sources), *libs],
                   check=True, capture_output=True, text=True, env=compiler_env())
    return out


def compile_shim(target: str = "linux64") -> bytes | None:
    """The shim as a shared library for target ("linux64" or "win64"), or None (with a warning
    on stderr) where that target's compiler is missing."""
    if compiler(target) is None:
        print(f"warning: no C compiler for {target} ({' or '.join(TARGETS[target][0])}): "
              f"the {target} status shim is not built", file=sys.stderr)
        return None
    with tempfile.TemporaryDirectory() as tmpd:
        out = Path(tmpd) / ("shim" + TARGETS[target][1])
        try:
            compile_c(target, SOURCES, out)
        except subprocess.CalledProcessError as e:
            raise RuntimeError(f"compiling the {target} shim failed:\n{e.stderr}") from e
        return out.read_bytes()


def python_record() -> str:
    """resources/frogslider_python.txt: the Python running this build, as the shim's second
    candidate in a C/C++ host (fmi2_python.c): its executable, version, shared libpython (empty
    without one), standard library and the folders of its sys.path (where the shim looks for the
    FMU's requirements without starting it). Only for the platform that built it."""
    import os
    import sysconfig

    from frogslider_core.tools.doctor import shared_libpython

    lib = shared_libpython()
    platform = {"linux": "linux64", "win32": "win64", "darwin": "darwin64"}.get(sys.platform, "")
    lines = ["# The Python that built this FMU: a C/C++ host's embedded interpreter when it is",
             "# still there (see the FMU's documentation, 'Hosts').",
             f"platform={platform}",
             f"executable={sys.executable}",
             f"version={sys.version_info[0]}.{sys.version_info[1]}",
             f"libpython={lib or ''}",
             f"stdlib={sysconfig.get_paths()['stdlib']}",
             f"prefix={sys.prefix}",
             f"base_prefix={sys.base_prefix}",
             f"venv={int(sys.prefix != sys.base_prefix)}"]
    # the build script's folder (sys.path[0], and build_fmu.py inserts it again) is not on the
    # embedded interpreter's path
    script = os.path.dirname(os.path.abspath(sys.argv[0])) if sys.argv and sys.argv[0] else ""
    lines += [f"site={p}" for p in dict.fromkeys(sys.path[1:])
              if p and p not in (sys.path[0], script) and os.path.isdir(p)]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    for t in sys.argv[1:] or list(TARGETS):
        blob = compile_shim(t)
        print(t, "missing compiler" if blob is None else f"{len(blob)} bytes")
