/*
 * Finding and loading the Python that pythonfmu's library embeds (fmi2_python.c).
 *
 * pythonfmu's library links no libpython: its Py_* symbols must already be in the process when
 * it is loaded. A Python host has them; a C/C++ host does not. python_prepare() makes them
 * available before the shim loads that library, in the order documented in docs/fmu.md:
 *   0. a Python already in the process (used as it is; a libpython loaded locally by a plug-in
 *      is promoted to global so that C extensions resolve against it);
 *   1. FROGSLIDER_PYTHON, the path of a python executable named by the user;
 *   2. the Python that built the FMU (resources/frogslider_python.txt), if it is still there;
 *   3. python3, then python, on PATH (Windows: the PEP 514 registry, then PATH).
 * The first candidate with a shared libpython, its standard library and the FMU's requirements
 * (resources/requirements.txt) wins: its libpython is loaded globally (never unloaded) and the
 * interpreter's program name is set to its executable, so that pythonfmu's Py_Initialize sees
 * that Python's prefix, venv (pyvenv.cfg), site-packages and .pth files as if it had been
 * started. No environment variable is set.
 */
#ifndef FMI2_PYTHON_H
#define FMI2_PYTHON_H
#include <stddef.h>

/* Python is ready in this process (1), or no candidate was usable (0). `resources` is the FMU's
 * resources folder (a path, not a URI), or NULL to find it beside the shim. `report` receives
 * the steps taken, one per line: the choice and why, or each candidate, why it was refused and
 * what to do. Thread-safe; once Python is ready, later calls return 1 at once. */
int python_prepare(const char* resources, char* report, size_t report_size);

/* The same search as a C/C++ host's, without step 0 and without loading anything: which Python
 * such a host would get and why (`frogslider doctor`, through the shim's export
 * frogslider_python_plan). */
int python_plan(const char* resources, char* report, size_t report_size);

/* The path of fmuResourceLocation (a file: URI, percent-decoded), into out; 0 if not a file URI. */
int python_uri_to_path(const char* uri, char* out, size_t size);

#endif
