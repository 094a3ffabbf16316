/*
 * The embedded Python for C/C++ hosts: which one, and loading it (see fmi2_python.h).
 *
 * Why here and not in pythonfmu: pythonfmu 0.7's library calls Py_Initialize() (when no
 * interpreter runs yet) but links no libpython, so in a C host it fails to load ("undefined
 * symbol: _Py_NoneStruct"), and with a libpython loaded RTLD_LOCAL by a plug-in numpy's C
 * extensions cannot resolve the C API ("undefined symbol: PyObject_SelfIter"). The shim stands
 * in front of that library, so it loads a libpython globally first and leaves pythonfmu as it is.
 *
 * How the interpreter is pointed at the chosen Python: Py_SetProgramName(executable) before
 * pythonfmu's Py_Initialize, so that Python computes sys.prefix, the venv (pyvenv.cfg beside or
 * above the executable), site-packages and .pth files exactly as when that executable starts.
 * No PYTHONHOME/PYTHONPATH is set: the host's child processes see the environment it had.
 * Py_Initialize without a standard library calls exit(): each candidate's os.py is checked first.
 */
#if defined(_WIN32) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1
#endif
#ifndef _WIN32
#define _GNU_SOURCE
#endif
#include "fmi2_python.h"

#include <ctype.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <wchar.h>

#define PATHMAX 4096
#define MAXREQ 16

/* ------------------------------------------------------------------------- the report */
typedef struct {
    char* buf;
    size_t size, len;
} Report;

static void say(Report* r, const char* fmt, ...) {
    if (!r->buf || r->size == 0 || r->len + 1 >= r->size) return;
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(r->buf + r->len, r->size - r->len, fmt, ap);
    va_end(ap);
    if (n > 0) r->len += (size_t)n < r->size - r->len ? (size_t)n : r->size - r->len - 1;
}

/* ------------------------------------------------------------------------- small file tools */
static int is_file(const char* path);
static int is_executable(const char* path);

/* a/b into out; 0 (and out empty) when it does not fit: a cut path could name another file */
static int join(char* out, size_t size, const char* a, const char* b) {
    size_t n = strlen(a);
#ifdef _WIN32
    int sep = n > 0 && (a[n - 1] == '\\' || a[n - 1] == '/');
    int k = snprintf(out, size, "%s%s%s", a, sep ? "" : "\\", b);
#else
    int sep = n > 0 && a[n - 1] == '/';
    int k = snprintf(out, size, "%s%s%s", a, sep ? "" : "/", b);
#endif
    if (k >= 0 && (size_t)k < size) return 1;
    out[0] = '\0';
    return 0;
}

static void strip(char* s) {
    size_t n = strlen(s);
    while (n > 0 && isspace((unsigned char)s[n - 1])) s[--n] = '\0';
    size_t i = 0;
    while (s[i] && isspace((unsigned char)s[i])) i++;
    if (i) memmove(s, s + i, n - i + 1);
}

/* The module names of resources/requirements.txt ("numpy>=1.24" -> "numpy"), as Python would
 * import them ('-' -> '_', lower case). */
static int requirements(const char* resources, char names[MAXREQ][128]) {
    char path[PATHMAX];
    join(path, sizeof path, resources, "requirements.txt");
    FILE* f = fopen(path, "r");
    if (!f) return 0;
    int n = 0;
    char line[512];
    while (n < MAXREQ && fgets(line, sizeof line, f)) {
        char* hash = strchr(line, '#');
        if (hash) *hash = '\0';
        strip(line);
        size_t k = strcspn(line, "<>=!~;[ \t@");
        if (k == 0 || k >= 128) continue;
        for (size_t i = 0; i < k; i++)
            names[n][i] = line[i] == '-' || line[i] == '.' ? '_' : (char)tolower((unsigned char)line[i]);
        names[n][k] = '\0';
        n++;
    }
    fclose(f);
    return n;
}

/* "key=value" lines (the probe's answer, the build record); value of key into out. */
static int field(const char* text, const char* key, char* out, size_t size) {
    size_t k = strlen(key);
    for (const char* p = text; p && *p;) {
        const char* eol = strchr(p, '\n');
        size_t len = eol ? (size_t)(eol - p) : strlen(p);
        if (len > k && !strncmp(p, key, k) && p[k] == '=') {
            size_t v = len - k - 1;
            if (v > 0 && p[k + 1 + v - 1] == '\r') v--;
            if (v >= size) return 0;
            memcpy(out, p + k + 1, v);
            out[v] = '\0';
            return 1;
        }
        p = eol ? eol + 1 : NULL;
    }
    return 0;
}

static char* slurp(const char* path, size_t max) {
    FILE* f = fopen(path, "rb");
    if (!f) return NULL;
    char* buf = (char*)malloc(max + 1);
    size_t n = buf ? fread(buf, 1, max, f) : 0;
    fclose(f);
    if (buf) buf[n] = '\0';
    return buf;
}

/* name appended to the list "a, b" in buf (cut at size) */
static void add_name(char* buf, size_t size, const char* name) {
    size_t n = strlen(buf);
    if (n + 1 < size) snprintf(buf + n, size - n, "%s%s", n ? ", " : "", name);
}

/* A requirement is present where <dir>/<name>/__init__.py or <dir>/<name>.py is. */
static int module_in(const char* dir, const char* name) {
    char a[PATHMAX], b[PATHMAX + 8];
    if (!join(a, sizeof a, dir, name)) return 0;
    if (join(b, sizeof b, a, "__init__.py") && is_file(b)) return 1;
    snprintf(b, sizeof b, "%s.py", a);
    return is_file(b);
}

int python_uri_to_path(const char* uri, char* out, size_t size) {
    if (!uri || strncmp(uri, "file:", 5) != 0 || size == 0) return 0;
    const char* p = uri + 5;
    if (!strncmp(p, "///", 3)) p += 2;                   /* file:///path */
    else if (!strncmp(p, "//localhost/", 12)) p += 11;   /* file://localhost/path */
    else if (!strncmp(p, "//", 2)) return 0;             /* another host */
    size_t n = 0;
    for (; *p && n + 1 < size; p++) {
        if (*p == '%' && isxdigit((unsigned char)p[1]) && isxdigit((unsigned char)p[2])) {
            char hex[3] = {p[1], p[2], 0};
            out[n++] = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            out[n++] = *p;
        }
    }
    out[n] = '\0';
#ifdef _WIN32
    /* file:///C:/dir -> C:/dir */
    if (out[0] == '/' && isalpha((unsigned char)out[1]) && out[2] == ':') memmove(out, out + 1, n);
#endif
    while (n > 1 && (out[n - 1] == '/' || out[n - 1] == '\\')) out[--n] = '\0';
    return n > 0;
}

/* ------------------------------------------------------------------------- a candidate */
typedef struct {
    char label[PATHMAX + 160]; /* "FROGSLIDER_PYTHON", "build Python", "python3 on PATH", ... */
    char exe[PATHMAX];      /* the program name the interpreter gets */
    char libpython[PATHMAX];
    char stdlib[PATHMAX];
    char version[32];
    char why[1024];         /* why it was refused, empty if usable */
} Candidate;

typedef struct {
    char names[MAXREQ][128];
    int n;
} Requirements;

static void refuse(Candidate* c, const char* fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(c->why, sizeof c->why, fmt, ap);
    va_end(ap);
}

/* The checks every candidate passes: the library, the standard library, the requirements found
 * in `dirs` (NULL: already checked by the probe). */
static int usable(Candidate* c, const char* missing) {
    if (!c->libpython[0]) {
        refuse(c, "no shared libpython (a Python built without --enable-shared cannot be embedded)");
        return 0;
    }
    if (!is_file(c->libpython)) {
        refuse(c, "its libpython %s is missing", c->libpython);
        return 0;
    }
    char os_py[PATHMAX];
    join(os_py, sizeof os_py, c->stdlib, "os.py");
    if (!c->stdlib[0] || !is_file(os_py)) {
        refuse(c, "no standard library (no os.py in %s)", c->stdlib[0] ? c->stdlib : "?");
        return 0;
    }
    if (missing && missing[0]) {
        refuse(c, "no %s", missing);
        return 0;
    }
    return 1;
}

/* The build record (resources/frogslider_python.txt, written by build_fmu.py): checked by its
 * files alone, without starting that Python. */
static int from_record(Candidate* c, const char* resources, const Requirements* req,
                       const char* platform) {
    char path[PATHMAX];
    join(path, sizeof path, resources, "frogslider_python.txt");
    snprintf(c->label, sizeof c->label, "build Python");
    char* text = slurp(path, 1 << 16);
    if (!text) {
        refuse(c, "no record (%s)", path);
        return 0;
    }
    char plat[32] = "";
    field(text, "platform", plat, sizeof plat);
    field(text, "executable", c->exe, sizeof c->exe);
    field(text, "libpython", c->libpython, sizeof c->libpython);
    field(text, "stdlib", c->stdlib, sizeof c->stdlib);
    field(text, "version", c->version, sizeof c->version);
    snprintf(c->label, sizeof c->label, "build Python %s", c->exe[0] ? c->exe : "?");
    int ok = 0;
    if (strcmp(plat, platform) != 0) {
        refuse(c, "built on %s", plat[0] ? plat : "another platform");
    } else if (!is_executable(c->exe)) {
        refuse(c, "missing");
    } else {
        char missing[512] = "";
        for (int i = 0; i < req->n; i++) {
            int found = 0;
            /* site=DIR lines: the build Python's sys.path folders */
            for (const char* p = text; p && *p && !found;) {
                const char* eol = strchr(p, '\n');
                size_t len = eol ? (size_t)(eol - p) : strlen(p);
                if (len > 5 && !strncmp(p, "site=", 5) && len - 5 < PATHMAX) {
                    char dir[PATHMAX];
                    memcpy(dir, p + 5, len - 5);
                    dir[len - 5] = '\0';
                    strip(dir);
                    found = module_in(dir, req->names[i]);
                }
                p = eol ? eol + 1 : NULL;
            }
            if (!found) add_name(missing, sizeof missing, req->names[i]);
        }
        ok = usable(c, missing);
    }
    free(text);
    return ok;
}

/* ================================================================ POSIX */
#ifndef _WIN32
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <link.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

extern char** environ;

static int is_file(const char* path) {
    struct stat st;
    return path[0] && stat(path, &st) == 0 && S_ISREG(st.st_mode);
}
static int is_executable(const char* path) { return is_file(path) && access(path, X_OK) == 0; }

/* ---- 0: a Python already in the process */
static int py_symbols_global(void) { return dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL; }

static int find_libpython(struct dl_phdr_info* info, size_t size, void* data) {
    (void)size;
    const char* name = info->dlpi_name;
    const char* base = name ? strrchr(name, '/') : NULL;
    base = base ? base + 1 : name;
    if (base && !strncmp(base, "libpython3", 10) && strstr(base, ".so")) {
        snprintf((char*)data, PATHMAX, "%s", name);
        return 1;
    }
    return 0;
}

static int python_in_process(Report* r) {
    if (py_symbols_global()) {
        say(r, "a Python is already in the process: used as it is");
        return 1;
    }
    /* loaded, but RTLD_LOCAL (a plug-in's dependency): promote it, so numpy's C extensions and
     * pythonfmu's library resolve against that one instead of a second Python */
    char local[PATHMAX] = "";
    dl_iterate_phdr(find_libpython, local);
    if (local[0] && dlopen(local, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL) && py_symbols_global()) {
        say(r, "a Python is already in the process (%s, loaded locally): made global and used",
            local);
        return 1;
    }
    return 0;
}

/* ---- candidates found by name: python3, python on PATH */
static int on_path(const char* name, char* out, size_t size) {
    const char* path = getenv("PATH");
    if (!path) return 0;
    while (*path) {
        size_t n = strcspn(path, ":");
        char dir[PATHMAX];
        if (n == 0) snprintf(dir, sizeof dir, ".");
        else snprintf(dir, sizeof dir, "%.*s", (int)(n < PATHMAX - 1 ? n : PATHMAX - 1), path);
        join(out, size, dir, name);
        if (is_executable(out)) return 1;
        path += n;
        if (*path == ':') path++;
    }
    return 0;
}

/* What that Python says of itself. The same environment as the host's: what it finds is what
 * the embedded interpreter, given this program name, will find. sys.path[0] (the working folder
 * for -c) is dropped: the embedded interpreter has none. */
static const char* PROBE =
    "import sys,os,sysconfig\n"
    "del sys.path[0]\n"
    "import importlib.util as u\n"
    "c=sysconfig.get_config_var\n"
    "l=os.path.join(c('LIBDIR') or '',c('INSTSONAME') or '')\n"
    "def has(m):\n"
    "  try: return u.find_spec(m) is not None\n"
    "  except Exception: return False\n"
    "print('version=%d.%d'%sys.version_info[:2])\n"
    "print('executable='+sys.executable)\n"
    "print('libpython='+(l if c('Py_ENABLE_SHARED') and os.path.isfile(l) else ''))\n"
    "print('stdlib='+sysconfig.get_paths()['stdlib'])\n"
    "print('missing='+', '.join(m for m in sys.argv[1:] if not has(m)))\n";

#define PROBE_SECONDS 20

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Runs `exe -c PROBE reqs...`; its stdout into out. 0 with c->why set on failure. Bounded in
 * time (a Python that hangs is killed), and the child is always reaped. */
static int run_probe(Candidate* c, const char* exe, const Requirements* req, char* out,
                     size_t size) {
    int fd[2];
    if (pipe(fd) != 0) {
        refuse(c, "cannot run it (pipe: %s)", strerror(errno));
        return 0;
    }
    fcntl(fd[0], F_SETFD, FD_CLOEXEC);
    const char* argv[4 + MAXREQ];
    int a = 0;
    argv[a++] = exe;
    argv[a++] = "-c";
    argv[a++] = PROBE;
    for (int i = 0; i < req->n; i++) argv[a++] = req->names[i];
    argv[a] = NULL;
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addclose(&fa, fd[1]);
    pid_t pid;
    int err = posix_spawn(&pid, exe, &fa, NULL, (char* const*)argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    close(fd[1]);
    if (err != 0) {
        close(fd[0]);
        refuse(c, "cannot run it (%s)", strerror(err));
        return 0;
    }
    size_t n = 0;
    int timed_out = 0;
    double end = now_s() + PROBE_SECONDS;
    for (;;) {
        double left = end - now_s();
        if (left <= 0) { timed_out = 1; break; }
        struct pollfd p = {fd[0], POLLIN, 0};
        int k = poll(&p, 1, (int)(left * 1000) + 1);
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) { timed_out = k == 0; break; }
        ssize_t m = read(fd[0], out + n, size - 1 - n);
        if (m < 0 && errno == EINTR) continue;
        if (m <= 0) break;
        n += (size_t)m;
        if (n >= size - 1) break;
    }
    out[n] = '\0';
    close(fd[0]);
    if (timed_out) kill(pid, SIGKILL);
    int status = 0;
    pid_t w;
    do w = waitpid(pid, &status, 0); while (w < 0 && errno == EINTR);
    if (timed_out) {
        refuse(c, "did not answer within %d s", PROBE_SECONDS);
        return 0;
    }
    /* w < 0 (ECHILD): the host reaps its children itself; the output decides */
    if (w == pid && !(WIFEXITED(status) && WEXITSTATUS(status) == 0)) {
        refuse(c, "its probe failed (%s %d): not a working Python 3",
               WIFEXITED(status) ? "exit status" : "signal",
               WIFEXITED(status) ? WEXITSTATUS(status) : WTERMSIG(status));
        return 0;
    }
    return 1;
}

static int from_executable(Candidate* c, const char* exe, const Requirements* req) {
    if (!is_executable(exe)) {
        refuse(c, is_file(exe) ? "not executable" : "missing");
        return 0;
    }
    char out[4 * PATHMAX];
    if (!run_probe(c, exe, req, out, sizeof out)) return 0;
    char missing[512] = "";
    if (!field(out, "version", c->version, sizeof c->version)) {
        refuse(c, "not a Python 3 (no answer to the probe)");
        return 0;
    }
    field(out, "executable", c->exe, sizeof c->exe);
    field(out, "libpython", c->libpython, sizeof c->libpython);
    field(out, "stdlib", c->stdlib, sizeof c->stdlib);
    field(out, "missing", missing, sizeof missing);
    if (!c->exe[0]) snprintf(c->exe, sizeof c->exe, "%s", exe);
    return usable(c, missing);
}

/* ---- loading the chosen one */
typedef int (*py_isinit_t)(void);
typedef void (*py_setname_t)(const wchar_t*);
typedef wchar_t* (*py_decode_t)(const char*, size_t*);

static int load(Candidate* c) {
    /* locally first: a library that is refused must not stay in the global scope, where it
     * would shadow the next candidate's symbols */
    void* h = dlopen(c->libpython, RTLD_NOW | RTLD_LOCAL);
    if (!h) {
        refuse(c, "cannot load %s: %s", c->libpython, dlerror());
        return 0;
    }
    py_isinit_t isinit = (py_isinit_t)dlsym(h, "Py_IsInitialized");
    py_setname_t setname = (py_setname_t)dlsym(h, "Py_SetProgramName");
    py_decode_t decode = (py_decode_t)dlsym(h, "Py_DecodeLocale");
    if (!isinit || !setname || !decode) {
        refuse(c, "%s lacks Py_IsInitialized, Py_SetProgramName or Py_DecodeLocale",
               c->libpython);
        dlclose(h);
        return 0;
    }
    if (!dlopen(c->libpython, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL)) {
        refuse(c, "cannot make %s global: %s", c->libpython, dlerror());
        dlclose(h);
        return 0;
    }
    /* never unloaded (h and the global reference are kept): the interpreter lives until exit */
    if (!isinit()) {
        static wchar_t* name = NULL;  /* kept for the process (Python may hold on to it) */
        name = decode(c->exe, NULL);
        if (name) setname(name);
    }
    return 1;
}

static const char* platform_name(void) { return "linux64"; }

/* the candidates of step 3, by name */
static const char* PATH_NAMES[] = {"python3", "python"};

static int path_candidate(int i, Candidate* c, const Requirements* req) {
    char exe[PATHMAX];
    snprintf(c->label, sizeof c->label, "%s on PATH", PATH_NAMES[i]);
    if (!on_path(PATH_NAMES[i], exe, sizeof exe)) {
        refuse(c, "not found");
        return 0;
    }
    snprintf(c->label, sizeof c->label, "%s on PATH = %s", PATH_NAMES[i], exe);
    return from_executable(c, exe, req);
}
#define N_PATH_CANDIDATES 2

static void shim_path(char* out, size_t size) {
    Dl_info info;
    out[0] = '\0';
    if (dladdr((void*)&python_prepare, &info) && info.dli_fname)
        snprintf(out, size, "%s", info.dli_fname);
}

static pthread_mutex_t prepare_lock = PTHREAD_MUTEX_INITIALIZER;
#define LOCK() pthread_mutex_lock(&prepare_lock)
#define UNLOCK() pthread_mutex_unlock(&prepare_lock)
#define ENV_PYTHON_HINT "python3 -m pip install numpy"

/* ================================================================ Windows */
#else
#include <windows.h>

static int is_file(const char* path) {
    DWORD a = GetFileAttributesA(path);
    return path[0] && a != INVALID_FILE_ATTRIBUTES && !(a & FILE_ATTRIBUTE_DIRECTORY);
}
static int is_executable(const char* path) { return is_file(path); }

/* ---- 0: a Python already in the process (a module exporting Py_IsInitialized) */
static int python_in_process(Report* r) {
    HMODULE mods[1024];
    DWORD need = 0;
    HANDLE self = GetCurrentProcess();
    typedef BOOL(WINAPI * enum_t)(HANDLE, HMODULE*, DWORD, LPDWORD);
    HMODULE k32 = GetModuleHandleA("kernel32.dll");
    enum_t enum_modules = k32 ? (enum_t)(void*)GetProcAddress(k32, "K32EnumProcessModules") : NULL;
    if (!enum_modules || !enum_modules(self, mods, sizeof mods, &need)) return 0;
    for (DWORD i = 0; i < need / sizeof(HMODULE) && i < 1024; i++) {
        char name[MAX_PATH];
        if (!GetModuleFileNameA(mods[i], name, sizeof name)) continue;
        const char* base = strrchr(name, '\\');
        base = base ? base + 1 : name;
        if (_strnicmp(base, "python3", 7) == 0 && GetProcAddress(mods[i], "Py_IsInitialized")) {
            say(r, "a Python is already in the process (%s): used as it is", name);
            return 1;
        }
    }
    return 0;
}

static int dir_of(const char* path, char* out, size_t size) {
    snprintf(out, size, "%s", path);
    char* a = strrchr(out, '\\');
    char* b = strrchr(out, '/');
    char* sep = a > b ? a : b;
    if (!sep) return 0;
    *sep = '\0';
    return 1;
}

/* The base installation of python.exe: its folder, or for a venv the `home` of pyvenv.cfg
 * (beside it or one folder up, as Python's getpath looks). venv: the venv's folder, or "". */
static int base_of(const char* exe, char* base, size_t size, char* venv, size_t vsize) {
    char dir[PATHMAX], cfg[PATHMAX];
    venv[0] = '\0';
    if (!dir_of(exe, dir, sizeof dir)) return 0;
    for (int up = 0; up < 2; up++) {
        join(cfg, sizeof cfg, dir, "pyvenv.cfg");
        char* text = slurp(cfg, 1 << 16);
        if (text) {
            char home[PATHMAX] = "";
            for (char* p = text; p && *p;) {
                char* eol = strchr(p, '\n');
                if (eol) *eol = '\0';
                char* eq = strchr(p, '=');
                if (eq) {
                    *eq = '\0';
                    char key[64];
                    snprintf(key, sizeof key, "%s", p);
                    strip(key);
                    if (!_stricmp(key, "home")) {
                        snprintf(home, sizeof home, "%s", eq + 1);
                        strip(home);
                    }
                }
                p = eol ? eol + 1 : NULL;
            }
            free(text);
            if (home[0]) {
                snprintf(base, size, "%s", home);
                snprintf(venv, vsize, "%s", dir);
                return 1;
            }
        }
        if (!dir_of(dir, dir, sizeof dir)) break;
    }
    return dir_of(exe, base, size);
}

/* python3XY.dll in base (not python3.dll, the stable-ABI forwarder) */
static int version_dll(const char* base, char* out, size_t size, char* version, size_t vsize) {
    char pattern[PATHMAX];
    join(pattern, sizeof pattern, base, "python3*.dll");
    WIN32_FIND_DATAA fd;
    HANDLE h = FindFirstFileA(pattern, &fd);
    if (h == INVALID_HANDLE_VALUE) return 0;
    int found = 0;
    do {
        const char* n = fd.cFileName;
        if (_stricmp(n, "python3.dll") != 0 && strlen(n) > 11 && isdigit((unsigned char)n[7])) {
            join(out, size, base, n);
            snprintf(version, vsize, "3.%.*s", (int)(strlen(n) - 11), n + 7);
            found = 1;
        }
    } while (!found && FindNextFileA(h, &fd));
    FindClose(h);
    return found;
}

static int from_executable(Candidate* c, const char* exe, const Requirements* req) {
    if (!is_file(exe)) {
        refuse(c, "missing");
        return 0;
    }
    snprintf(c->exe, sizeof c->exe, "%s", exe);
    char base[PATHMAX], venv[PATHMAX];
    if (!base_of(exe, base, sizeof base, venv, sizeof venv)) {
        refuse(c, "no folder");
        return 0;
    }
    if (!version_dll(base, c->libpython, sizeof c->libpython, c->version, sizeof c->version)) {
        refuse(c, "no python3X.dll in %s", base);
        return 0;
    }
    char lib[PATHMAX];
    join(lib, sizeof lib, base, "Lib");
    snprintf(c->stdlib, sizeof c->stdlib, "%s", lib);
    char site[PATHMAX], vsite[PATHMAX] = "";
    join(site, sizeof site, lib, "site-packages");
    if (venv[0]) {
        char vlib[PATHMAX];
        join(vlib, sizeof vlib, venv, "Lib");
        join(vsite, sizeof vsite, vlib, "site-packages");
    }
    char missing[512] = "";
    for (int i = 0; i < req->n; i++)
        if (!(vsite[0] && module_in(vsite, req->names[i])) && !module_in(site, req->names[i]))
            add_name(missing, sizeof missing, req->names[i]);
    return usable(c, missing);
}

typedef int(__cdecl* py_isinit_t)(void);
typedef void(__cdecl* py_setname_t)(const wchar_t*);

static int load(Candidate* c) {
    /* python3XY.dll by full path, then python3.dll beside it: pythonfmu's DLL imports
     * python3.dll, which the loader then finds already loaded */
    HMODULE h = LoadLibraryExA(c->libpython, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
    if (!h) {
        refuse(c, "cannot load %s (error %lu)", c->libpython, (unsigned long)GetLastError());
        return 0;
    }
    py_isinit_t isinit = (py_isinit_t)(void*)GetProcAddress(h, "Py_IsInitialized");
    py_setname_t setname = (py_setname_t)(void*)GetProcAddress(h, "Py_SetProgramName");
    if (!isinit || !setname) {
        refuse(c, "%s lacks Py_IsInitialized or Py_SetProgramName", c->libpython);
        FreeLibrary(h);
        return 0;
    }
    char base[PATHMAX], stable[PATHMAX];
    dir_of(c->libpython, base, sizeof base);
    join(stable, sizeof stable, base, "python3.dll");
    if (is_file(stable) && !LoadLibraryExA(stable, NULL, LOAD_WITH_ALTERED_SEARCH_PATH)) {
        refuse(c, "cannot load %s (error %lu)", stable, (unsigned long)GetLastError());
        FreeLibrary(h);
        return 0;
    }
    if (!isinit()) {
        static wchar_t name[PATHMAX];  /* kept: Python holds on to it */
        if (MultiByteToWideChar(CP_ACP, 0, c->exe, -1, name, PATHMAX) > 0) setname(name);
    }
    return 1;
}

static const char* platform_name(void) { return "win64"; }

/* PEP 514: Software\Python\PythonCore\<version>\InstallPath (default value), HKCU then HKLM,
 * the newest version first; then python.exe / python3.exe on PATH. */
#define N_REG 16
static int registry_paths(char out[N_REG][PATHMAX], char tags[N_REG][32]) {
    int n = 0;
    HKEY roots[2] = {HKEY_CURRENT_USER, HKEY_LOCAL_MACHINE};
    for (int r = 0; r < 2 && n < N_REG; r++) {
        HKEY core;
        if (RegOpenKeyExA(roots[r], "Software\\Python\\PythonCore", 0, KEY_READ, &core) != 0)
            continue;
        char tag[N_REG][32];
        int k = 0;
        for (DWORD i = 0; k < N_REG; i++) {
            DWORD len = sizeof tag[k];
            if (RegEnumKeyExA(core, i, tag[k], &len, NULL, NULL, NULL, NULL) != 0) break;
            k++;
        }
        /* newest first: 3.12 before 3.9 (compare the minor numbers) */
        for (int i = 0; i < k; i++)
            for (int j = i + 1; j < k; j++)
                if (atoi(strchr(tag[j], '.') ? strchr(tag[j], '.') + 1 : "0") >
                    atoi(strchr(tag[i], '.') ? strchr(tag[i], '.') + 1 : "0")) {
                    char t[32];
                    memcpy(t, tag[i], 32);
                    memcpy(tag[i], tag[j], 32);
                    memcpy(tag[j], t, 32);
                }
        for (int i = 0; i < k && n < N_REG; i++) {
            char sub[128];
            snprintf(sub, sizeof sub, "%s\\InstallPath", tag[i]);
            HKEY ip;
            if (RegOpenKeyExA(core, sub, 0, KEY_READ, &ip) != 0) continue;
            char val[PATHMAX];
            DWORD len = sizeof val, type = 0;
            if (RegQueryValueExA(ip, NULL, NULL, &type, (BYTE*)val, &len) == 0 && type == REG_SZ &&
                len < sizeof val) {
                val[len] = '\0';
                join(out[n], PATHMAX, val, "python.exe");
                snprintf(tags[n], 32, "%s\\%s", r == 0 ? "HKCU" : "HKLM", tag[i]);
                n++;
            }
            RegCloseKey(ip);
        }
        RegCloseKey(core);
    }
    return n;
}

static char reg_exe[N_REG][PATHMAX];
static char reg_tag[N_REG][32];
static int n_reg = 0;
static const char* PATH_NAMES[] = {"python3.exe", "python.exe"};
#define N_PATH_CANDIDATES (N_REG + 2)

static int path_candidate(int i, Candidate* c, const Requirements* req) {
    if (i == 0) n_reg = registry_paths(reg_exe, reg_tag);
    if (i < N_REG) {
        if (i >= n_reg) {
            if (i == 0) {
                snprintf(c->label, sizeof c->label, "registry (PEP 514)");
                refuse(c, "no Python registered");
                return 0;
            }
            c->label[0] = '\0';  /* nothing to say */
            return 0;
        }
        snprintf(c->label, sizeof c->label, "registry %s = %s", reg_tag[i], reg_exe[i]);
        return from_executable(c, reg_exe[i], req);
    }
    const char* name = PATH_NAMES[i - N_REG];
    char exe[PATHMAX];
    snprintf(c->label, sizeof c->label, "%s on PATH", name);
    DWORD n = SearchPathA(NULL, name, NULL, sizeof exe, exe, NULL);
    if (n == 0 || n >= sizeof exe) {
        refuse(c, "not found");
        return 0;
    }
    snprintf(c->label, sizeof c->label, "%s on PATH = %s", name, exe);
    if (strstr(exe, "\\WindowsApps\\")) {  /* the Store's installer stub, not a Python */
        refuse(c, "the Microsoft Store's stub, not a Python");
        return 0;
    }
    return from_executable(c, exe, req);
}

static void shim_path(char* out, size_t size) {
    HMODULE self = NULL;
    out[0] = '\0';
    if (!GetModuleHandleExA(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS |
                                GET_MODULE_HANDLE_EX_FLAG_UNCHANGED_REFCOUNT,
                            (LPCSTR)(void*)&python_prepare, &self) ||
        !GetModuleFileNameA(self, out, (DWORD)size))
        out[0] = '\0';
}

static CRITICAL_SECTION prepare_cs;
static INIT_ONCE prepare_once = INIT_ONCE_STATIC_INIT;
static BOOL CALLBACK prepare_init(PINIT_ONCE o, PVOID p, PVOID* ctx) {
    (void)o; (void)p; (void)ctx;
    InitializeCriticalSection(&prepare_cs);
    return TRUE;
}
#define LOCK() (InitOnceExecuteOnce(&prepare_once, prepare_init, NULL, NULL), \
                EnterCriticalSection(&prepare_cs))
#define UNLOCK() LeaveCriticalSection(&prepare_cs)
#define ENV_PYTHON_HINT "py -m pip install numpy"
#endif
/* ========================================================================= end of platform */

static int ready = 0;
static char chosen[12288 + 64] = "";  /* what the first successful search said, for later instances */

/* The shim's folder and model identifier (its file name: binaries/<platform>/<model>.so). */
static void shim_identity(char* folder, size_t fsize, char* model, size_t msize) {
    char path[PATHMAX];
    shim_path(path, sizeof path);
    char* a = strrchr(path, '/');
    char* b = strrchr(path, '\\');
    char* sep = a > b ? a : b;
    const char* base = sep ? sep + 1 : path;
    snprintf(model, msize, "%s", base[0] ? base : "FMU");
    char* dot = strrchr(model, '.');
    if (dot && dot != model) *dot = '\0';
    if (sep) *sep = '\0';
    snprintf(folder, fsize, "%s", sep ? path : ".");
}

/* One candidate: "label: usable (...)" or "label: why". Returns 1 when it is loaded. */
static int try_candidate(Report* r, Candidate* c, int ok, int dry) {
    if (!c->label[0]) return 0;
    if (ok && dry) {
        say(r, "%s%s: would be chosen (Python %s: %s, %s)", r->len ? "; " : "", c->label,
            c->version, c->exe, c->libpython);
        return 1;
    }
    if (ok && load(c)) {
        say(r, "%s%s: chosen (Python %s: %s, %s)", r->len ? "; " : "", c->label, c->version,
            c->exe, c->libpython);
        return 1;
    }
    say(r, "%s%s: %s", r->len ? "; " : "", c->label, c->why);
    return 0;
}

static int prepare(const char* resources, char* report, size_t report_size, int dry) {
    char folder[PATHMAX], model[PATHMAX];
    shim_identity(folder, sizeof folder, model, sizeof model);
    if (report && report_size) report[0] = '\0';
    Report out = {report, report_size, 0};
    char steps_buf[12288] = "";
    Report r = {steps_buf, sizeof steps_buf, 0};
    LOCK();
    if (!dry && ready) {
        UNLOCK();
        say(&out, "%s: %s", model, chosen);
        return 1;
    }
    if (!dry && python_in_process(&r)) {
        ready = 1;
        snprintf(chosen, sizeof chosen, "%s", steps_buf);
        UNLOCK();
        say(&out, "%s: %s", model, chosen);
        return 1;
    }
    char res[PATHMAX];
    if (resources && resources[0]) snprintf(res, sizeof res, "%s", resources);
    else if (!join(res, sizeof res, folder, "../../resources")) res[0] = '\0';
    Requirements req;
    req.n = requirements(res, req.names);
    char wanted[600] = "";
    for (int i = 0; i < req.n; i++) add_name(wanted, sizeof wanted, req.names[i]);
    Candidate* c = (Candidate*)calloc(1, sizeof(Candidate));
    if (!c) {
        UNLOCK();
        say(&out, "%s: out of memory looking for a Python", model);
        return 0;
    }
    /* 1: the user's choice; when it is set it decides: an unusable one is an error, not a
     * reason to take another Python than the one asked for */
    const char* user = getenv("FROGSLIDER_PYTHON");
    int user_set = user && user[0], found = 0;
    if (!user_set) {
        say(&r, "FROGSLIDER_PYTHON unset");
    } else {
        snprintf(c->label, sizeof c->label, "FROGSLIDER_PYTHON = %s", user);
        found = try_candidate(&r, c, from_executable(c, user, &req), dry);
    }
    /* 2: the Python that built the FMU */
    if (!found && !user_set) {
        memset(c, 0, sizeof *c);
        found = try_candidate(&r, c, from_record(c, res, &req, platform_name()), dry);
    }
    /* 3: by name (Windows: the registry first) */
    for (int i = 0; !found && !user_set && i < N_PATH_CANDIDATES; i++) {
        memset(c, 0, sizeof *c);
        found = try_candidate(&r, c, path_candidate(i, c, &req), dry);
    }
    free(c);
    if (!dry && found) {
        ready = 1;
        snprintf(chosen, sizeof chosen, "Python for the embedded interpreter: %s", steps_buf);
    }
    UNLOCK();
    int ok = found;
    if (ok && dry)
        say(&out, "%s: a C/C++ host would embed: %s", model, steps_buf);
    else if (ok)
        say(&out, "%s: %s", model, chosen);
    else if (user_set)
        say(&out, "%s: the Python named by FROGSLIDER_PYTHON is not usable: %s. Point "
                  "FROGSLIDER_PYTHON at a python executable with a shared libpython and %s, or "
                  "unset it to let the FMU look for one.", model, steps_buf,
            req.n ? wanted : "the FMU's requirements");
    else
        say(&out, "%s: no Python with %s found: %s. Install %s into a Python 3 with a shared "
                  "libpython (e.g. " ENV_PYTHON_HINT ") or set FROGSLIDER_PYTHON to the path of "
                  "such a python executable.", model, req.n ? wanted : "the FMU's requirements",
            steps_buf, req.n ? wanted : "them");
    return ok;
}

int python_prepare(const char* resources, char* report, size_t report_size) {
    return prepare(resources, report, report_size, 0);
}

int python_plan(const char* resources, char* report, size_t report_size) {
    return prepare(resources, report, report_size, 1);
}
