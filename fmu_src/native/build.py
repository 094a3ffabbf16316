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

SOURCE = Path(__file__).resolve().parent / "fmi2_status_shim.c"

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
            compile_c(target, [SOURCE], out)
        except subprocess.CalledProcessError as e:
            raise RuntimeError(f"compiling the {target} shim failed:\n{e.stderr}") from e
        return out.read_bytes()


if __name__ == "__main__":
    for t in sys.argv[1:] or list(TARGETS):
        blob = compile_shim(t)
        print(t, "missing compiler" if blob is None else f"{len(blob)} bytes")
