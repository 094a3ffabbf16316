"""``frogslider doctor [FMU]``: what a host needs to run the FrogSlider FMU, as a checklist.

The FMU is pythonfmu-based: its native library runs Python code from the FMU's resources and
links no libpython. It uses the Python of the process that loads it: a Python host (fmpy,
libcosimpy, ecospy, cofmupy, ...) provides its own interpreter; in a non-Python host (a C/C++
master) the FMU's status shim finds one itself (fmu_src/native/fmi2_python.c) and loads its
libpython. When the imports fail, pythonfmu fails at fmi2Instantiate.

Checks, each [ok], [warn] or [FAIL]; exit status 0 when nothing failed, else 1:
  FMU                the file, FMI 2.0 co-simulation, pythonfmu resources
  native library     binaries/linux64/<id>.so (status shim) and pythonfmu's library: NEEDED
                     libraries (none is a libpython) and the Python C-API symbols expected from
                     the process; whether the shim has the exit fix
  Python             the interpreter whose environment the FMU will use (--python, default
                     $FROGSLIDER_DOCTOR_PYTHON or this one), its shared libpython
  C/C++ host         which Python the FMU's shim will embed there, and why (the shim's own
                     search, asked without loading anything); FAIL when none is usable
  by hand            the former LD_PRELOAD / PYTHONHOME / PYTHONPATH line (a fallback note)
  imports            numpy, frogslider_core (from the FMU's resources), pythonfmu and
                     the slave module, in that Python with the resources first on sys.path
  imports (C host)   the same in the Python a C/C++ host will embed
  requirements       resources/requirements.txt against that Python's installed packages
  smoke test         fmpy in that Python: instantiate, initialize, one doStep, read zdot
"""
from __future__ import annotations

import json
import os
import shlex
import struct
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

OK, WARN, FAIL = "ok", "warn", "FAIL"
from ..cli.doctor import PYTHON_ENV  # noqa: E402  (one name for the variable)
from . import sanitizers  # noqa: E402
SUBPROCESS_TIMEOUT = 120


@dataclass
class Check:
    status: str
    title: str
    details: list[str] = field(default_factory=list)


# ------------------------------------------------------------------ ELF (pure Python, Linux)
def elf_dynamic(path: Path) -> tuple[list[str], list[str]]:
    """(DT_NEEDED entries, undefined dynamic symbols) of a 64-bit little-endian ELF file."""
    data = path.read_bytes()
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise ValueError(f"{path.name}: not a 64-bit little-endian ELF file")
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize)
                for i in range(shnum)]

    def string(link, off):
        base = sections[link][4]
        end = data.index(b"\0", base + off)
        return data[base + off:end].decode("utf-8", "replace")

    needed, undefined = [], []
    for _name, typ, _flags, _addr, off, size, link, _info, _align, entsize in sections:
        if typ == 6:  # SHT_DYNAMIC
            for k in range(size // 16):
                tag, val = struct.unpack_from("<qQ", data, off + 16 * k)
                if tag == 1:  # DT_NEEDED
                    needed.append(string(link, val))
        elif typ == 11:  # SHT_DYNSYM
            for k in range(1, size // (entsize or 24)):
                st_name, _st_info, _st_other, st_shndx = struct.unpack_from(
                    "<IBBH", data, off + k * (entsize or 24))
                if st_shndx == 0 and st_name:
                    undefined.append(string(link, st_name))
    return needed, undefined


# ------------------------------------------------------------------ probes run in "that Python"
PROBE = r"""
import json, sys, sysconfig
c = sysconfig.get_config_var
print(json.dumps({
    "version": sys.version.split()[0], "executable": sys.executable,
    "prefix": sys.prefix, "base_prefix": sys.base_prefix,
    "base_exec_prefix": sys.base_exec_prefix,
    "base_executable": getattr(sys, "_base_executable", sys.executable),
    "shared": bool(c("Py_ENABLE_SHARED")), "libdir": c("LIBDIR"), "instsoname": c("INSTSONAME"),
    "ldlibrary": c("LDLIBRARY"), "purelib": sysconfig.get_paths()["purelib"],
    "platlib": sysconfig.get_paths()["platlib"],
}))
"""

IMPORTS = r"""
import importlib, json, sys, traceback
resources, slave, reqs = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
sys.path.insert(0, resources)  # what pythonfmu does at fmi2Instantiate
out = {"modules": {}, "requirements": []}
def load(name):
    if name != "frogslider_core":
        return importlib.import_module(name)
    # the FMU's own core, loaded as the entry module does at fmi2Instantiate
    cls = importlib.import_module(slave)._implementation({"resources": resources,
                                                          "instance_name": "doctor"})
    return sys.modules[cls.__module__.rsplit(".", 2)[0] + ".frogslider_core"]
for name in ["numpy", "pythonfmu", slave, "frogslider_core"]:
    try:
        m = load(name)
        out["modules"][name] = {"ok": True, "version": getattr(m, "__version__", None),
                                "file": getattr(m, "__file__", None)}
    except BaseException as e:
        out["modules"][name] = {"ok": False, "error": f"{type(e).__name__}: {e}",
                                "trace": traceback.format_exc(limit=3)[-600:]}
try:
    from importlib.metadata import version, PackageNotFoundError
except ImportError:
    version = None
try:
    from packaging.requirements import Requirement
except ImportError:
    Requirement = None
for line in reqs:
    r = {"line": line}
    try:
        if Requirement is not None:
            req = Requirement(line)
            name, spec = req.name, req.specifier
        else:
            import re
            name = re.match(r"[A-Za-z0-9._-]+", line).group(0)
            spec = None
        r["name"] = name
        try:
            r["installed"] = version(name)
        except PackageNotFoundError:
            r["installed"] = None
        if r["installed"] is None:
            r["ok"] = False
        elif spec is not None:
            r["ok"] = spec.contains(r["installed"], prereleases=True)
        else:
            r["ok"] = None  # no packaging module: presence checked only
    except Exception as e:
        r.update(ok=False, error=f"{type(e).__name__}: {e}")
    out["requirements"].append(r)
print(json.dumps(out))
"""

SMOKE = r"""
import json, math, sys
from ctypes import byref
unzipdir, = sys.argv[1:]
log = []
out = {"ok": False, "log": log}
try:
    from fmpy import calloc, free, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, \
        fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
except ImportError as e:
    out["error"] = f"fmpy is not importable in this Python ({e}): pip install fmpy"
    print(json.dumps(out))
    sys.exit(0)

def logger(env, name, status, category, message):
    log.append(f"status {status}: {(message or b'').decode('utf-8', 'replace')}")

cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(logger)
cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
try:  # fmpy's native proxy formats the logger's variadic arguments
    from fmpy.logging import addLoggerProxy
    addLoggerProxy(byref(cb))
except Exception:
    pass
md = read_model_description(unzipdir)
vr = {v.name: v.valueReference for v in md.modelVariables}
de = md.defaultExperiment
step = float(de.stepSize) if de is not None and de.stepSize else 0.05
s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="doctor")
try:
    try:
        s.instantiate(callbacks=cb)
    except Exception as e:
        raise RuntimeError(f"fmi2Instantiate failed ({e})")
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(currentCommunicationPoint=0.0, communicationStepSize=step)
    z = s.getReal([vr["zdot"]])[0]
    s.terminate()
    s.freeInstance()
    out.update(ok=math.isfinite(z), zdot=z, step=step)
    if not math.isfinite(z):
        out["error"] = f"zdot = {z!r} after one step"
except Exception as e:
    out["error"] = f"{type(e).__name__}: {e}"
print(json.dumps(out), flush=True)
import os
os._exit(0)  # skip exit handlers: pythonfmu 0.7's exit bug must not turn a good smoke test bad
"""


def _run_json(cmd, env=None, timeout=SUBPROCESS_TIMEOUT):
    """Run a probe; (parsed JSON or None, error text)."""
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as e:
        return None, f"{type(e).__name__}: {e}"
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        tail = (p.stderr or p.stdout).strip().splitlines()[-3:]
        return None, f"exit status {p.returncode}: " + " | ".join(tail)
    return json.loads(lines[-1]), ""


def _clean_env(extra: dict | None = None) -> dict:
    """This environment without the Python and preload settings, plus ``extra``. The sanitizer
    runtime stays first in LD_PRELOAD where this process has it (the sanitizer tier): a
    sanitized FMU does not load without it."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "LD_PRELOAD", "PYTHONSTARTUP")}
    env.update(extra or {})
    preload = dict.fromkeys([*sanitizers.preloaded(), *env.get("LD_PRELOAD", "").split()])
    if preload:
        env["LD_PRELOAD"] = " ".join(preload)
    return env


# ------------------------------------------------------------------ the checks
def _check_fmu(fmu: Path, workdir: Path):
    """(Check, info dict or None); info holds the extracted directory and model data."""
    if not fmu.is_file():
        return Check(FAIL, f"FMU: {fmu} not found", ["build it with `python build_fmu.py`"]), None
    try:
        with zipfile.ZipFile(fmu) as z:
            z.extractall(workdir)
    except zipfile.BadZipFile as e:
        return Check(FAIL, f"FMU: {fmu} is not a zip file ({e})"), None
    try:
        root = ET.parse(workdir / "modelDescription.xml").getroot()
    except (OSError, ET.ParseError) as e:
        return Check(FAIL, f"FMU: modelDescription.xml unreadable ({e})"), None
    cs = root.find("CoSimulation")
    slavemodule = workdir / "resources" / "slavemodule.txt"
    problems = []
    if root.get("fmiVersion") != "2.0":
        problems.append(f"fmiVersion is {root.get('fmiVersion')!r}, not 2.0")
    if cs is None:
        problems.append("no CoSimulation element")
    if not slavemodule.is_file():
        problems.append("no resources/slavemodule.txt: not a pythonfmu FMU")
    if problems:
        return Check(FAIL, f"FMU: {fmu}", problems), None
    info = {"dir": workdir, "id": cs.get("modelIdentifier"), "guid": root.get("guid"),
            "slave": slavemodule.read_text().strip().splitlines()[0].strip(),
            "resources": workdir / "resources"}
    return Check(OK, f"FMU: {fmu}", [
        f"FMI {root.get('fmiVersion')} co-simulation, model identifier {info['id']}, "
        f"generated by {root.get('generationTool')}",
        f"pythonfmu slave module {info['slave']!r} in resources/"]), info


def _check_native(info) -> list[Check]:
    if not sys.platform.startswith("linux"):
        return [Check(WARN, "native library: checked on Linux only",
                      [f"this is {sys.platform}"])]
    bindir = info["dir"] / "binaries" / "linux64"
    main = bindir / f"{info['id']}.so"
    if not main.is_file():
        return [Check(FAIL, f"native library: binaries/linux64/{main.name} missing",
                      ["the FMU cannot run on Linux x86_64"])]
    inner = bindir / f"{info['id']}_pythonfmu.so"
    libs = [(main, "status shim" if inner.is_file() else "pythonfmu wrapper")]
    if inner.is_file():
        libs.append((inner, "pythonfmu wrapper"))
    details, status = [], OK
    py_symbols = []
    for lib, role in libs:
        try:
            needed, undefined = elf_dynamic(lib)
        except (OSError, ValueError, struct.error) as e:
            details.append(f"{lib.name} ({role}): unreadable ({e})")
            status = WARN
            continue
        pylibs = [n for n in needed if n.startswith("libpython")]
        py = sorted(s for s in undefined if s.startswith(("Py", "_Py")))
        py_symbols += py
        details.append(f"{lib.name} ({role}): NEEDED {', '.join(needed) or '-'}")
        if pylibs:
            details.append(f"  links {', '.join(pylibs)}: that exact libpython must be found")
        elif py:
            details.append(f"  links no libpython; expects {len(py)} Python C-API symbols "
                           f"from the process ({', '.join(py[:3])}, ...)")
    checks = [Check(status, "native library: binaries/linux64/" + main.name, details)]
    if py_symbols:
        checks[0].details.append("so the host process must already hold a libpython: a Python "
                                 "host does; in a C/C++ host the status shim loads one (below)")
    if inner.is_file():
        shim = main.read_bytes()
        inner_bytes = inner.read_bytes()
        if b"finalizePythonInterpreter" in inner_bytes and b"finalizePythonInterpreter" not in shim:
            checks.append(Check(WARN, "exit: processes that load this FMU may abort at exit", [
                "pythonfmu 0.7 writes to a destroyed static shared_ptr from its library "
                "destructor (use-after-free in finalizePythonInterpreter at process exit);",
                "depending on the heap this ends a correct run with 'free(): corrupted unsorted "
                "chunks' (SIGABRT): a status shim with the exit fix avoids it"]))
    return checks


def _check_python(exe: str):
    info, err = _run_json([exe, "-c", PROBE], env=_clean_env())
    if info is None:
        return Check(FAIL, f"Python: {exe} does not run", [err]), None
    venv = info["prefix"] != info["base_prefix"]
    lib = Path(info["libdir"] or "", info["instsoname"] or "")
    details = [f"Python {info['version']}, prefix {info['prefix']}"
               + (f" (a venv of {info['base_prefix']})" if venv else "")]
    status = OK
    if info["shared"] and lib.is_file():
        details.append(f"libpython: {lib}")
        info["libpython"] = str(lib)
    else:
        status = WARN
        details.append(f"no shared libpython ({info['ldlibrary']}): Python hosts built on it work, "
                       "non-Python hosts cannot embed it")
        info["libpython"] = None
    return Check(status, f"Python the FMU will use: {info['executable']}", details), info


def _embedded_env(py) -> dict:
    """LD_PRELOAD, PYTHONHOME and PYTHONPATH for a non-Python host, from a PROBE result."""
    paths = list(dict.fromkeys([py["purelib"], py["platlib"]]))
    home = py["base_prefix"] if py["base_prefix"] == py["base_exec_prefix"] else \
        f"{py['base_prefix']}{os.pathsep}{py['base_exec_prefix']}"
    return {"LD_PRELOAD": py["libpython"], "PYTHONHOME": home,
            "PYTHONPATH": os.pathsep.join(paths)}


def shared_libpython() -> Path | None:
    """This interpreter's shared libpython, or None (a Python built without --enable-shared)."""
    import sysconfig

    c = sysconfig.get_config_var
    lib = Path(c("LIBDIR") or "", c("INSTSONAME") or "")
    return lib if c("Py_ENABLE_SHARED") and lib.is_file() else None


def desktop_environment(home, path: str = "/usr/bin:/bin", **extra) -> dict:
    """The environment of a C/C++ master started from a desktop: no LD_PRELOAD, PYTHONHOME or
    PYTHONPATH, only the system's folders on PATH. Kept from this process: the machine's
    OpenBLAS settings (set for every process here, since older OpenBLAS builds crash or compute
    wrongly on some processors without them; they choose numpy's BLAS kernel, so without them
    the last bits differ from a run in this process) and, under the sanitizer tier, its preload
    and report options. Neither is a Python set-up."""
    blas = {k: v for k, v in os.environ.items() if k.startswith("OPENBLAS_")}
    return {"PATH": path, "HOME": str(home), **blas, **sanitizers.kept(), **extra}


def embedded_environment() -> dict | None:
    """The environment a non-Python host needs to run the FMU with this interpreter's
    packages (LD_PRELOAD, PYTHONHOME, PYTHONPATH), or None without a shared libpython."""
    import sysconfig

    lib = shared_libpython()
    if lib is None:
        return None
    env = _embedded_env({"purelib": sysconfig.get_paths()["purelib"],
                         "platlib": sysconfig.get_paths()["platlib"],
                         "base_prefix": sys.base_prefix, "base_exec_prefix": sys.base_exec_prefix,
                         "libpython": str(lib)})
    # under the sanitizers the runtime comes first (a sanitized host refuses to start otherwise)
    env["LD_PRELOAD"] = " ".join([*sanitizers.preloaded(), env["LD_PRELOAD"]])
    return env


def _check_recipe(py) -> Check:
    """The former set-up by hand (fallback note): a Python preloaded by the host is used as is."""
    if not py.get("libpython"):
        return Check(WARN, "C/C++ host, by hand: not possible with this Python (no shared "
                     "libpython)")
    env = _embedded_env(py)
    line = " ".join(f"{k}={shlex.quote(v)}" for k, v in env.items()) + " <your-host> ..."
    return Check(OK, "C/C++ host, by hand (fallback, not needed): this Python preloaded", [
        line, "(a Python already in the process is used as it is; the status shim's own "
              "choice above needs none of these variables)"])


def plan_c_host(info) -> tuple[bool, str]:
    """Which Python the FMU's status shim would embed in a C/C++ host started with this
    environment, and why: the shim's own search (fmi2_python.c), asked through its export
    frogslider_python_plan without loading anything (this process already holds a Python)."""
    import ctypes

    shim = info["dir"] / "binaries" / "linux64" / f"{info['id']}.so"
    lib = ctypes.CDLL(str(shim))
    fn = getattr(lib, "frogslider_python_plan", None)
    if fn is None:
        return False, "this FMU's status shim does not look for a Python itself (built before it did)"
    fn.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_size_t]
    fn.restype = ctypes.c_int
    buf = ctypes.create_string_buffer(16384)
    ok = fn(str(info["resources"]).encode(), buf, len(buf))
    return bool(ok), buf.value.decode(errors="replace")


def _check_c_host(info) -> tuple[Check, str | None]:
    """(Check, the chosen python executable or None)."""
    title = "C/C++ host (no set-up): the Python the FMU's shim will embed"
    if not sys.platform.startswith("linux"):
        return Check(WARN, title + ": asked on Linux only"), None
    ok, report = plan_c_host(info)
    steps = report.split(": ", 2)[-1].split("; ") if ": " in report else [report]
    if not ok:
        return Check(FAIL, title + ": none usable", steps), None  # the last says what to do
    chosen = next(s for s in steps if "would be chosen" in s)
    exe = chosen.split("would be chosen (Python ", 1)[1].split(": ", 1)[1].rsplit(", ", 1)[0]
    return Check(OK, f"{title}: {exe}", steps + [
        "order: a Python already in the process; FROGSLIDER_PYTHON; the Python that built the "
        "FMU; python3, then python, on PATH"]), exe


def _requirements(info) -> list[str]:
    p = info["resources"] / "requirements.txt"
    if not p.is_file():
        return []
    return [ln.split("#")[0].strip() for ln in p.read_text().splitlines()
            if ln.split("#")[0].strip()]


def _import_check(cmd, env, info, title) -> tuple[Check, dict | None]:
    res, err = _run_json([*cmd, "-c", IMPORTS, str(info["resources"]), info["slave"],
                          json.dumps(_requirements(info))], env=env)
    if res is None:
        return Check(FAIL, title, [f"the import probe did not run: {err}"]), None
    details, status = [], OK
    resources = str(Path(info["resources"]).resolve())
    for name, m in res["modules"].items():
        if not m["ok"]:
            status = FAIL
            details.append(f"{name}: MISSING - {m['error']}")
            if name in (info["slave"], "frogslider_core"):
                details.append("  pythonfmu would fail at fmi2Instantiate (some masters do not "
                               "report it)")
            continue
        where = m.get("file") or "?"
        note = ""
        if name in ("frogslider_core", "pythonfmu", info["slave"]):
            inside = where != "?" and str(Path(where).resolve()).startswith(resources)
            note = " (from the FMU's resources)" if inside else " (NOT from the FMU's resources)"
            if not inside:
                status = WARN if status == OK else status
        details.append(f"{name} {m.get('version') or ''}".rstrip() + f": {where}{note}")
    return Check(status, title, details), res


def _check_requirements(res, info) -> Check:
    if not _requirements(info):
        return Check(OK, "resources/requirements.txt: none")
    if res is None:
        return Check(FAIL, "resources/requirements.txt: not checked (the probe did not run)")
    details, status = [], OK
    for r in res["requirements"]:
        if r.get("error"):
            status = FAIL
            details.append(f"{r['line']}: {r['error']}")
        elif r["installed"] is None:
            status = FAIL
            details.append(f"{r['line']}: not installed")
        elif r["ok"] is False:
            status = FAIL
            details.append(f"{r['line']}: installed {r['installed']} does not satisfy it")
        else:
            details.append(f"{r['line']}: {r['installed']}"
                           + ("" if r["ok"] else " (version not compared: no 'packaging')"))
    return Check(status, "resources/requirements.txt satisfied in that Python", details)


def _check_smoke(exe, info) -> Check:
    res, err = _run_json([exe, "-c", SMOKE, str(info["dir"])], env=_clean_env())
    title = "smoke test (fmpy): instantiate, initialize, one doStep, read zdot"
    if res is None:
        return Check(FAIL, title, [f"the smoke test crashed: {err}"])
    details = [f"FMU log: {m}" for m in res.get("log", [])[-5:]]
    if not res.get("ok"):
        return Check(FAIL, title, [res.get("error", "failed")] + details)
    return Check(OK, title, [f"zdot = {res['zdot']:.10g} at tau = {res['step']:g}"] + details)


def run_doctor(fmu: Path, python: str | None = None, smoke: bool = True) -> list[Check]:
    exe = python or os.environ.get(PYTHON_ENV) or sys.executable
    checks = []
    with tempfile.TemporaryDirectory(prefix="frogslider_doctor_") as tmp:
        fcheck, info = _check_fmu(Path(fmu), Path(tmp))
        checks.append(fcheck)
        if info is None:
            return checks
        checks += _check_native(info)
        pcheck, py = _check_python(exe)
        checks.append(pcheck)
        if py is None:
            return checks
        ccheck, c_python = _check_c_host(info)
        checks.append(ccheck)
        checks.append(_check_recipe(py))
        icheck, res = _import_check([exe], _clean_env(), info,
                                    "imports in that Python (resources/ first on sys.path)")
        checks.append(icheck)
        if c_python:
            # the embedded interpreter starts as that executable does (its venv, site, .pth)
            echeck, _ = _import_check([c_python], _clean_env(), info,
                                      f"imports as a C/C++ host sees them ({c_python})")
            checks.append(echeck)
        checks.append(_check_requirements(res, info))
        if smoke:
            checks.append(_check_smoke(exe, info))
    return checks


def format_checks(fmu, checks: list[Check]) -> str:
    lines = [f"frogslider doctor: {fmu}"]
    for c in checks:
        lines.append(f"  [{c.status}]".ljust(9) + c.title)
        lines += [" " * 9 + d for d in c.details]
    failed = [c for c in checks if c.status == FAIL]
    warned = [c for c in checks if c.status == WARN]
    lines.append(f"{len(failed)} check(s) failed" if failed else
                 "all checks passed" + (f" ({len(warned)} warning(s))" if warned else ""))
    return "\n".join(lines)


def cmd_doctor(args) -> int:
    from .fmu_run import default_fmu_path

    fmu = Path(args.fmu) if args.fmu else default_fmu_path()
    checks = run_doctor(fmu, python=args.python, smoke=not args.no_smoke)
    print(format_checks(fmu, checks))
    return 1 if any(c.status == FAIL for c in checks) else 0
