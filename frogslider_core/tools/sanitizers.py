"""The sanitizer tier: the project's C (the stepper, the status shim, the tests' C hosts) built
with ASan + UBSan and run under the solver and FMU tests. docs/sanitizers.md.

``python -m frogslider_core.tools.sanitizers [pytest arguments]`` (what .ci/run runs after the
normal suite):
1. copies the checkout (without .git, .venv and build products) into a temporary folder, so the
   working tree keeps its normal build;
2. rebuilds the copy's C stepper with the switch (FROGSLIDER_SANITIZE=1, read in
   ``cstepper.sanitizer_flags`` only); the FMUs the tests build (build_fmu.py) and the C hosts
   they compile (fmu_src/native/build.py) inherit the switch from the environment;
3. runs pytest on TESTS in the copy with the sanitizer runtime preloaded (``environment``),
   every report written to a log folder, not to stderr;
4. fails if pytest fails or if the log folder holds any report (printed), whichever process
   wrote it: a test that swallows a child's stderr or exit status cannot hide one.

The switch alone (``FROGSLIDER_SANITIZE=1 python build_fmu.py``) builds sanitized FMUs; loading
them needs the runtime first in the process (``environment`` / ``preload``).
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from ..solver import cstepper

ROOT = Path(__file__).resolve().parents[2]
# the solver and FMU tests (fuzz, C hosts and masters included) and the doctor's (its smoke
# test loads the FMU in a child process)
TESTS = ["tests/solver", "tests/fmu", "tests/tools/test_doctor.py"]
# the tests that run win64 binaries under wine: those are never sanitized (MinGW-w64 has no
# sanitizer runtimes), and wine does not start under the ASan preload
DESELECT = ["tests/solver/test_stepper_platforms.py::test_every_platform_steps_like_the_solver"
            "[win64]", "tests/fmu/test_native_shim.py::test_shim_contract_win64_under_wine",
            "tests/fmu/test_native_shim.py::test_python_finder_win64_under_wine"]
# fuzz sequences in the tier (FROGSLIDER_FUZZ_SEQUENCES overrides; the normal suite runs 300):
# a sanitized sequence costs ~1.7 times a normal one, and the tier has 6 minutes
FUZZ_SEQUENCES = 100
ASAN_OPTIONS = "detect_leaks=0:halt_on_error=1"
UBSAN_OPTIONS = "halt_on_error=1:print_stacktrace=1"
RUNTIME = ("libasan.so", "libubsan.so")
LOG_HELPER = Path(__file__).resolve().with_name("ubsan_log_path.c")
LOG_HELPER_SO = "frogslider_ubsan_log_path.so"
LSAN_SUPPRESSIONS = Path(__file__).resolve().with_name("lsan.supp")
# the leak check's stacks: Python is built without frame pointers, so ASan's fast unwinder stops
# at its first frame; the slow one reaches pythonfmu's constructor (what lsan.supp names) and the
# project's frames (within 16 of the allocation), and 16 frames keep it cheap
LSAN_ASAN_OPTIONS = "detect_leaks=1:halt_on_error=1:fast_unwind_on_malloc=0:malloc_context_size=16"
# a frame in the project's C: its sources (built with -g) or its libraries
PROJECT_C = ("fmi2_status_shim.c", "/csrc/fs_", "/FrogSlider.so+", "/FrogSliderSI.so+",
             "fsstep-linux64.so+", "/_fsstep.")
COPY_IGNORE = (".git", ".venv", "dist", "out", "build", "__pycache__", ".pytest_cache",
               ".hypothesis", "*.egg-info", "*.so", "*.dll", "*.pyd")


# the sanitized build runs the project's C 2-3 times slower (ASan's checks, -O1): a test that
# times a call as a hang detector allows SLOWDOWN times as long under the switch
SLOWDOWN = 3.0


def enabled() -> bool:
    """Whether the sanitized build is selected (the one switch, FROGSLIDER_SANITIZE=1)."""
    return cstepper.sanitized()


def time_scale() -> float:
    """SLOWDOWN under the switch, else 1: the factor for the tests' hang detectors."""
    return SLOWDOWN if enabled() else 1.0


def runtime() -> list[Path]:
    """libasan and libubsan as gcc reports them (``gcc -print-file-name``), resolved."""
    libs = []
    for name in RUNTIME:
        try:
            out = subprocess.run(["gcc", f"-print-file-name={name}"], capture_output=True,
                                 text=True, check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError) as e:
            raise RuntimeError(f"gcc -print-file-name={name} failed ({e})") from None
        path = Path(out).resolve()
        if not Path(out).is_absolute() or not path.is_file():
            raise RuntimeError(f"gcc has no {name} (got {out!r}): on Debian, install gcc's "
                               f"sanitizer runtimes (libasan8, libubsan1)")
        libs.append(path)
    return libs


def log_helper(folder: Path) -> Path:
    """ubsan_log_path.c compiled into ``folder`` (it makes UBSan honour log_path beside ASan)."""
    out = Path(folder) / LOG_HELPER_SO
    if not out.is_file():
        subprocess.run(["gcc", "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-o", str(out),
                        str(LOG_HELPER), "-ldl"], check=True, capture_output=True, text=True)
    return out


def preload(folder: Path) -> list[str]:
    """What LD_PRELOAD must start with for a process that loads sanitized code: the runtime
    (ASan first: it refuses to start otherwise), then the log helper (built into ``folder``)."""
    return [*map(str, runtime()), str(log_helper(folder))]


def preloaded(environ: dict | None = None) -> list[str]:
    """The sanitizer entries of LD_PRELOAD (this process's by default), in their order: what a
    child process that strips LD_PRELOAD must keep, first, to load sanitized code."""
    value = (os.environ if environ is None else environ).get("LD_PRELOAD", "")
    return [p for p in value.replace(":", " ").split()
            if Path(p).name.startswith(("libasan.", "libubsan.")) or Path(p).name == LOG_HELPER_SO]


def kept(environ: dict | None = None) -> dict:
    """What a child started with an environment of its own (``env -i``, a C host from an empty
    environment) must still get to load sanitized code and report to the tier: the preload and
    the sanitizers' options. Empty when the switch is off."""
    env = os.environ if environ is None else environ
    if env.get(cstepper.SANITIZE_ENV) != "1":
        return {}
    out = {k: env[k] for k in (cstepper.SANITIZE_ENV, "ASAN_OPTIONS", "UBSAN_OPTIONS",
                               "LSAN_OPTIONS") if k in env}
    if preloaded(env):
        out["LD_PRELOAD"] = " ".join(preloaded(env))
    return out


def environment(log_dir: Path, base: dict | None = None, leaks: bool = False) -> dict:
    """``base`` (default os.environ) with the switch on, the runtime preloaded and every ASan,
    UBSan (and, with ``leaks``, LeakSanitizer) report written to ``log_dir``/asan.PID or
    ubsan.PID instead of stderr."""
    log_dir = Path(log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ if base is None else base)
    rest = [p for p in env.get("LD_PRELOAD", "").replace(":", " ").split()
            if p not in preloaded(env)]
    env.update({cstepper.SANITIZE_ENV: "1",
                "LD_PRELOAD": " ".join(preload(log_dir) + rest),
                "ASAN_OPTIONS": f"{LSAN_ASAN_OPTIONS if leaks else ASAN_OPTIONS}"
                                f":log_path={log_dir / 'asan'}",
                "UBSAN_OPTIONS": f"{UBSAN_OPTIONS}:log_path={log_dir / 'ubsan'}"})
    if leaks:
        env["LSAN_OPTIONS"] = f"suppressions={LSAN_SUPPRESSIONS}:print_suppressions=1"
    return env


def reports(log_dir: Path) -> list[Path]:
    """The sanitizer reports in ``log_dir`` (asan.PID, ubsan.PID), oldest first."""
    found = [p for p in Path(log_dir).iterdir() if re.fullmatch(r"(asan|ubsan)\.\d+", p.name)]
    return sorted(found, key=lambda p: p.stat().st_mtime)


@dataclass(frozen=True)
class Leak:
    """One entry of a LeakSanitizer report: its bytes and objects and the allocation's stack."""
    kind: str  # "Direct" or "Indirect"
    bytes: int
    objects: int
    frames: tuple[str, ...]

    @property
    def in_project_c(self) -> bool:
        return any(m in f for f in self.frames for m in PROJECT_C)


def leaks(report: str) -> list[Leak]:
    """The leaks a LeakSanitizer report lists (those its suppressions let through)."""
    found = []
    for block in re.split(r"\n(?=(?:Direct|Indirect) leak of )", report)[1:]:
        m = re.match(r"(Direct|Indirect) leak of (\d+) byte\(s\) in (\d+) object", block)
        frames = tuple(ln.strip() for ln in block.splitlines()[1:]
                       if re.match(r"\s*#\d+ ", ln))
        found.append(Leak(m.group(1), int(m.group(2)), int(m.group(3)), frames))
    return found


def suppressed(report: str) -> dict[str, tuple[int, int]]:
    """What the suppressions held back (print_suppressions=1): {pattern: (objects, bytes)}, the
    pattern without its "leak:"."""
    out = {}
    table = report.partition("Suppressions used:")[2].split("-----")[0]
    for m in re.finditer(r"^\s*(\d+)\s+(\d+)\s+(\S.*?)\s*$", table, re.M):
        out[m.group(3)] = (int(m.group(1)), int(m.group(2)))
    return out


def copy_checkout(dest: Path) -> Path:
    """The working tree without .git, the venv and build products, into ``dest``."""
    shutil.copytree(ROOT, dest, ignore=shutil.ignore_patterns(*COPY_IGNORE))
    return dest


def run_tier(pytest_args: list[str], keep: bool = False) -> int:
    """The tier (see the module's docstring); 0 when pytest passed and nothing was reported."""
    t0 = time.monotonic()
    tmp = Path(tempfile.mkdtemp(prefix="frogslider_sanitize_"))
    logs = tmp / "logs"
    try:
        repo = copy_checkout(tmp / "repo")
        env = environment(logs)
        env.setdefault("FROGSLIDER_FUZZ_SEQUENCES", str(FUZZ_SEQUENCES))
        env["PYTHONPATH"] = os.pathsep.join(  # children import the copy's (sanitized) core
            [str(repo), *filter(None, [os.environ.get("PYTHONPATH")])])
        subprocess.run([sys.executable, "-c", "import sys; from frogslider_core.solver import "
                        "cstepper as c; c.build_library(sys.argv[1])",
                        str(repo / "frogslider_core" / "solver" / cstepper.library_names()[0])],
                       env=env, cwd=repo, check=True)
        t_build = time.monotonic() - t0
        args = pytest_args if any(not a.startswith("-") and (ROOT / a.split("::")[0]).exists()
                                  for a in pytest_args) else \
            [*TESTS, *(f"--deselect={t}" for t in DESELECT), *pytest_args]
        print(f"sanitizer tier: {' '.join(cstepper.SANITIZER_FLAGS)}\n  copy {repo}, "
              f"reports to {logs}\n  pytest {' '.join(args)}", flush=True)
        rc = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *args],
                            env=env, cwd=repo).returncode
        found = reports(logs)
        for p in found:
            print(f"\n===== sanitizer report {p.name} =====\n{p.read_text(errors='replace')}")
        print(f"\nsanitizer tier: pytest exit status {rc}, {len(found)} sanitizer report(s), "
              f"{time.monotonic() - t0:.0f} s (copy and stepper build {t_build:.0f} s)")
        return rc or (1 if found else 0)
    finally:
        if keep:
            print(f"sanitizer tier: kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], epilog=f"Any other argument goes to pytest, after "
        f"the tier's tests ({' '.join(TESTS)}, without the tests under wine) unless it names "
        f"tests itself.")
    ap.add_argument("--keep", action="store_true", help="keep the copy and the log folder")
    args, pytest_args = ap.parse_known_args(argv)
    # a CI timeout's SIGTERM: stop pytest and remove the copy (the finally clauses run)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))
    return run_tier(pytest_args, keep=args.keep)


if __name__ == "__main__":
    sys.exit(main())
