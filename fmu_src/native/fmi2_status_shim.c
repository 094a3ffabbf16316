/*
 * FMI 2.0 co-simulation shim for pythonfmu FMUs (linux64 .so and win64 .dll, one source).
 *
 * Why: pythonfmu 0.7's native wrapper turns a Python exception into fmi2Fatal and leaves the
 * interpreter's GIL state broken (later calls crash), and a do_step returning False only gives
 * fmi2Discard. So the Python slave never raises: it logs the problem with status fmi2Error and
 * returns normally. This shim sits in binaries/<platform>/<id>.so|.dll, forwards calls to the
 * pythonfmu library renamed <id>_pythonfmu.so|.dll beside it, watches the log messages of each
 * call, and returns the worst status logged during that call (fmi2Error naming the variable and
 * value). Messages are passed to the master's logger as literal text ("%s"): a '%' in a message is
 * safe. Errors and warnings always reach the logger; other messages only with loggingOn.
 *
 * What the shim adds in front of pythonfmu (which checks none of it):
 * - status per call: a call frame on the C stack, found through a thread-local pointer, holds the
 *   running call's instance and worst logged status; a per-instance (recursive) mutex serialises
 *   the calls on one instance. pythonfmu 0.7 logs every instance's messages through the
 *   callbacks of the first instance it saw (a stale componentEnvironment once that one is freed),
 *   so messages are routed by the running call on this thread, never by env; a message outside
 *   any call is dropped.
 * - the FMI 2.0 co-simulation state machine (instantiated, initializationMode, stepComplete,
 *   terminated, error, fatal; the masks of the standard / modelica Reference-FMUs): an illegal
 *   call returns fmi2Error with a message naming the function and the state, and is not
 *   forwarded. Policy: an fmi2Error leaves the instance where it was (the Python slave changes
 *   nothing on error, so the master may retry or restore a state); only fmi2Fatal is final. The
 *   `error` state is kept in the tables for the standard's sake but never entered.
 * - argument checks (NULL pointers, non-finite times, a doStep not at the last successful
 *   communication point) and the status inquiries answered by the shim (never forwarded).
 * - FMU states owned by the shim: pythonfmu's fmi2FMUstate is a PyObject* (FreeFMUstate =
 *   Py_XDECREF, so a double free corrupts memory, a NULL state crashes). The master only ever
 *   sees shim handles, checked against a registry before anything reaches the inner library.
 *   A handle also carries the shim's bookkeeping (model state, start time, last successful
 *   time), and a serialized state starts with a 32-byte shim header carrying the same.
 * - doStep without Python: the Python instance may offer a function of the model's compiled
 *   stepper and its handle (fmi2_shim_offer_fast_step, from any call on the instance); fmi2DoStep
 *   calls it first and goes to pythonfmu only when it declines (not ready, or a step that fails,
 *   which it leaves undone: the Python path then repeats it, refines or reports), and
 *   fmi2GetReal / fmi2GetBoolean of outputs call the stepper's fs_fast_get the same way. A doStep
 *   is then ~0.2 us of C around the step instead of ~1.9 us of pythonfmu and Python.
 *
 * Exit order, Linux only (evidence in tests/test_c_host.py): pythonfmu 0.7's library keeps its
 * interpreter guard in a static std::shared_ptr<PyState> whose destructor runs from the exit
 * handlers (__cxa_atexit), and also has an __attribute__((destructor)) onLibraryUnload() that
 * assigns nullptr to that same shared_ptr. Its 26 STB_GNU_UNIQUE symbols make the library NODELETE, so
 * dlclose never unloads it and that destructor always runs from _dl_fini at process exit: after the
 * shared_ptr was destroyed, it releases the freed control block again (a 4-byte read-modify-write
 * into freed heap memory). Depending on the heap that corrupts malloc's lists and the process
 * aborts after a correct run ("free(): corrupted unsorted chunks"). This shim therefore calls the
 * library's exported finalizePythonInterpreter() from an exit handler registered right after the
 * library's static initialisation, i.e. run before the shared_ptr's destructor: the PyState is
 * released while alive (Python finalised by pythonfmu's own thread, as designed) and the late
 * destructor then finds an empty pointer. The shim pins itself (RTLD_NODELETE) so that handler is
 * not run early by a dlclose of the shim, which would finalise Python under a host that unloads and
 * reloads the FMU (a second Py_Initialize with numpy loaded does not work).
 */
#if defined(_WIN32) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1 /* %zu, %g as C99 says */
#endif
#ifndef _WIN32
#define _GNU_SOURCE
#endif
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_python.h"

/* ================================================================ platform section (only here)
 * EXPORT, a recursive mutex, run-once, and loading <self>_pythonfmu.<ext> beside this library. */
#ifdef _WIN32
#include <windows.h>
#define EXPORT __declspec(dllexport)
typedef CRITICAL_SECTION Mutex;  /* recursive */
static void mutex_init(Mutex* m) { InitializeCriticalSection(m); }
static void mutex_destroy(Mutex* m) { DeleteCriticalSection(m); }
static void mutex_lock(Mutex* m) { EnterCriticalSection(m); }
static void mutex_unlock(Mutex* m) { LeaveCriticalSection(m); }
static HMODULE lib = NULL;
static char load_error[4096] = "";
static void load_inner(void);
static INIT_ONCE once = INIT_ONCE_STATIC_INIT;
static BOOL CALLBACK once_cb(PINIT_ONCE o, PVOID p, PVOID* ctx) {
    (void)o; (void)p; (void)ctx;
    load_inner();
    return TRUE;
}
static void run_once(void) { InitOnceExecuteOnce(&once, once_cb, NULL, NULL); }
static void* lib_sym(const char* name) { return lib ? (void*)GetProcAddress(lib, name) : NULL; }
static void open_inner_library(void) {
    HMODULE self = NULL;
    wchar_t path[32768];
    if (!GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS |
                                GET_MODULE_HANDLE_EX_FLAG_UNCHANGED_REFCOUNT,
                            (LPCWSTR)(void*)&load_inner, &self)) {
        snprintf(load_error, sizeof load_error, "fmi2 shim: cannot locate itself (error %lu)",
                 (unsigned long)GetLastError());
        return;
    }
    DWORD n = GetModuleFileNameW(self, path, 32768 - 16);
    if (n == 0 || n >= 32768 - 16) {
        snprintf(load_error, sizeof load_error, "fmi2 shim: GetModuleFileName failed");
        return;
    }
    wchar_t* dot = wcsrchr(path, L'.');
    wchar_t* sep = wcsrchr(path, L'\\');
    if (!dot || (sep && dot < sep)) dot = path + n;
    wcscpy(dot, L"_pythonfmu.dll");
    /* its dependencies (python3.dll, the MSVC runtime) as a Python master finds them: beside
     * it, the application's folder, System32 and the folders added with AddDllDirectory
     * (os.add_dll_directory); else the classic altered search path, which also searches PATH */
    lib = LoadLibraryExW(path, NULL, 0x00000100 /* LOAD_LIBRARY_SEARCH_DLL_LOAD_DIR */ |
                                         0x00001000 /* LOAD_LIBRARY_SEARCH_DEFAULT_DIRS */);
    DWORD err1 = lib ? 0 : GetLastError();
    if (!lib) lib = LoadLibraryExW(path, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
    if (!lib) {
        char p8[4096];
        WideCharToMultiByte(CP_UTF8, 0, path, -1, p8, sizeof p8, NULL, NULL);
        snprintf(load_error, sizeof load_error, "fmi2 shim: LoadLibrary(%s) failed (errors %lu, "
                 "%lu; 126: a DLL it needs, e.g. python3.dll, was not found)", p8,
                 (unsigned long)err1, (unsigned long)GetLastError());
    }
}
#else
#include <dlfcn.h>
#include <pthread.h>
#define EXPORT __attribute__((visibility("default")))
typedef pthread_mutex_t Mutex;
static void mutex_init(Mutex* m) {
    pthread_mutexattr_t a;
    pthread_mutexattr_init(&a);
    pthread_mutexattr_settype(&a, PTHREAD_MUTEX_RECURSIVE);
    pthread_mutex_init(m, &a);
    pthread_mutexattr_destroy(&a);
}
static void mutex_destroy(Mutex* m) { pthread_mutex_destroy(m); }
static void mutex_lock(Mutex* m) { pthread_mutex_lock(m); }
static void mutex_unlock(Mutex* m) { pthread_mutex_unlock(m); }
static void* lib = NULL;
static char load_error[4096] = "";
static void load_inner(void);
static pthread_once_t once = PTHREAD_ONCE_INIT;
static void run_once(void) { pthread_once(&once, load_inner); }
static void* lib_sym(const char* name) { return lib ? dlsym(lib, name) : NULL; }

typedef void (*finalize_t)(void);
static finalize_t inner_finalize = NULL;
/* Registered after the inner library's static constructors, so it runs before their destructors. */
static void finalize_inner_at_exit(void) {
    if (inner_finalize) inner_finalize();
}
static void open_inner_library(void) {
    Dl_info info;
    if (!dladdr((void*)&load_inner, &info) || !info.dli_fname) {
        snprintf(load_error, sizeof load_error, "status shim: cannot locate itself");
        return;
    }
    char path[4096];
    snprintf(path, sizeof path, "%s", info.dli_fname);
    char* dot = strrchr(path, '.');
    char* sep = strrchr(path, '/');
    if (!dot || (sep && dot < sep)) dot = path + strlen(path);
    char suffix[64];
    snprintf(suffix, sizeof suffix, "%s", dot);
    snprintf(dot, sizeof path - (size_t)(dot - path), "_pythonfmu%s", suffix);
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        snprintf(load_error, sizeof load_error, "status shim: %s", dlerror());
        return;
    }
    inner_finalize = (finalize_t)dlsym(lib, "finalizePythonInterpreter");
    if (inner_finalize) {
        /* stay mapped until exit so the handler below is run by exit(), not by a dlclose */
        dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
        atexit(finalize_inner_at_exit);
    }
}
#endif
/* thread-local storage: gcc and mingw-w64 both have __thread */
#define THREAD_LOCAL __thread
/* ========================================================================= end of platform */

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void* (*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void*);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;
#define fmi2True 1
#define fmi2False 0

/* ------------------------------------------------------------------------- model states */
enum {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    StepComplete = 1 << 2,
    Terminated = 1 << 3,
    ErrorState = 1 << 4, /* never entered (see the policy above) */
    FatalState = 1 << 5,
};
#define ANY_BUT_FATAL (Instantiated | InitializationMode | StepComplete | Terminated | ErrorState)

static const char* state_name(int st) {
    switch (st) {
    case Instantiated: return "instantiated";
    case InitializationMode: return "initializationMode";
    case StepComplete: return "stepComplete";
    case Terminated: return "terminated";
    case ErrorState: return "error";
    case FatalState: return "fatal";
    default: return "unknown";
    }
}

/* The masks: in which states each function may be called (FMI 2.0 co-simulation). */
#define MASK_fmi2SetDebugLogging          ANY_BUT_FATAL
#define MASK_fmi2FreeInstance             (ANY_BUT_FATAL | FatalState)
#define MASK_fmi2SetupExperiment          Instantiated
#define MASK_fmi2EnterInitializationMode  Instantiated
#define MASK_fmi2ExitInitializationMode   InitializationMode
#define MASK_fmi2Terminate                StepComplete
#define MASK_fmi2Reset                    ANY_BUT_FATAL
#define MASK_fmi2GetReal                  (InitializationMode | StepComplete | Terminated | ErrorState)
#define MASK_fmi2GetInteger               MASK_fmi2GetReal
#define MASK_fmi2GetBoolean               MASK_fmi2GetReal
#define MASK_fmi2GetString                MASK_fmi2GetReal
#define MASK_fmi2SetReal                  (Instantiated | InitializationMode | StepComplete)
#define MASK_fmi2SetInteger               MASK_fmi2SetReal
#define MASK_fmi2SetBoolean               MASK_fmi2SetReal
#define MASK_fmi2SetString                MASK_fmi2SetReal
#define MASK_fmi2GetFMUstate              ANY_BUT_FATAL
#define MASK_fmi2SetFMUstate              ANY_BUT_FATAL
#define MASK_fmi2FreeFMUstate             ANY_BUT_FATAL
#define MASK_fmi2SerializedFMUstateSize   ANY_BUT_FATAL
#define MASK_fmi2SerializeFMUstate        ANY_BUT_FATAL
#define MASK_fmi2DeSerializeFMUstate      ANY_BUT_FATAL
#define MASK_fmi2GetDirectionalDerivative (InitializationMode | StepComplete | Terminated | ErrorState)
#define MASK_fmi2SetRealInputDerivatives  (Instantiated | InitializationMode | StepComplete)
#define MASK_fmi2GetRealOutputDerivatives (StepComplete | Terminated | ErrorState)
#define MASK_fmi2DoStep                   StepComplete
#define MASK_fmi2CancelStep               0 /* stepInProgress never exists: doStep is synchronous */
#define MASK_fmi2GetStatus                (StepComplete | Terminated | ErrorState)
#define MASK_fmi2GetRealStatus            MASK_fmi2GetStatus
#define MASK_fmi2GetIntegerStatus         MASK_fmi2GetStatus
#define MASK_fmi2GetBooleanStatus         MASK_fmi2GetStatus
#define MASK_fmi2GetStringStatus          MASK_fmi2GetStatus

/* A model's doStep that needs no Python (fmi2_shim_offer_fast_step): 0 when the step is done,
 * anything else when the model's full path must take it (the state is then as it was). */
typedef int (*FastStep)(void* ctx, double h);
/* ... and its outputs: 0 when it filled reals (fmi2GetReal) or bools (fmi2GetBoolean, reals
 * NULL) for every value reference, anything else (nothing written) for the inner library. */
typedef int (*FastGet)(void* ctx, const fmi2ValueReference* vr, size_t n, fmi2Real* reals,
                       fmi2Boolean* bools);

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions master;  /* the master's callbacks */
    fmi2CallbackFunctions cb;      /* ours, handed to the inner library */
    char* name;
    int loggingOn;
    int state;                     /* one of the model states above */
    double startTime;              /* from fmi2SetupExperiment, 0 if never called */
    double time;                   /* the last successful communication point */
    fmi2Status lastDoStep;         /* the status of the last fmi2DoStep (fmi2OK before any) */
    Mutex lock;                    /* serialises the calls on this instance */
    FastStep fast;                 /* the model's doStep without Python (or NULL), ... */
    FastGet fast_get;              /* its outputs (or NULL) ... */
    void* fast_ctx;                /* ... and their handle, owned by the Python instance */
} Shim;

/* The running call on this thread: its instance and the worst status logged during it. */
typedef struct Frame {
    Shim* s;
    fmi2Status worst;
    struct Frame* prev;
} Frame;
static THREAD_LOCAL Frame* top = NULL;

static void shim_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    Frame* f = top;
    (void)env; (void)instance;
    if (!f) return;
    Shim* s = f->s;
    if (status > f->worst && status != fmi2Pending) f->worst = status;
    if (s->master.logger && (s->loggingOn || status == fmi2Warning || status >= fmi2Error))
        s->master.logger(s->master.componentEnvironment, s->name, status,
                         category ? category : "", "%s", message ? message : "");
}

/* A message of the shim itself, for the running call. */
static void shim_log(fmi2Status status, const char* fmt, ...) {
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    shim_logger(NULL, NULL, status,
                status >= fmi2Error ? "logStatusError" : status == fmi2Warning
                    ? "logStatusWarning" : "logAll", buf);  /* buf is the literal text */
}

static void frame_enter(Frame* f, Shim* s) {
    mutex_lock(&s->lock);
    f->s = s;
    f->worst = fmi2OK;
    f->prev = top;
    top = f;
}

static fmi2Status frame_leave(Frame* f, fmi2Status st) {
    Shim* s = f->s;
    if (f->worst > st && f->worst != fmi2Pending) st = f->worst;
    if (st == fmi2Fatal) s->state = FatalState;
    top = f->prev;
    mutex_unlock(&s->lock);
    return st;
}

static int allowed(Shim* s, int mask, const char* fn) {
    if (s->state & mask) return 1;
    shim_log(fmi2Error, "%s must not be called in state %s", fn, state_name(s->state));
    return 0;
}

/* Inner library functions */
typedef fmi2Component (*fmi2Instantiate_t)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions*, fmi2Boolean, fmi2Boolean);
typedef void (*fmi2FreeInstance_t)(fmi2Component);
typedef fmi2Status (*fmi2SetupExperiment_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*fmi2Void_t)(fmi2Component);
typedef fmi2Status (*fmi2GetReal_t)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
typedef fmi2Status (*fmi2GetInteger_t)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
typedef fmi2Status (*fmi2GetBoolean_t)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Boolean[]);
typedef fmi2Status (*fmi2GetString_t)(fmi2Component, const fmi2ValueReference[], size_t, fmi2String[]);
typedef fmi2Status (*fmi2SetReal_t)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
typedef fmi2Status (*fmi2SetInteger_t)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[]);
typedef fmi2Status (*fmi2SetBoolean_t)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Boolean[]);
typedef fmi2Status (*fmi2SetString_t)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2String[]);
typedef fmi2Status (*fmi2GetFMUstate_t)(fmi2Component, fmi2FMUstate*);
typedef fmi2Status (*fmi2SetFMUstate_t)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*fmi2FreeFMUstate_t)(fmi2Component, fmi2FMUstate*);
typedef fmi2Status (*fmi2SerializedFMUstateSize_t)(fmi2Component, fmi2FMUstate, size_t*);
typedef fmi2Status (*fmi2SerializeFMUstate_t)(fmi2Component, fmi2FMUstate, fmi2Byte[], size_t);
typedef fmi2Status (*fmi2DeSerializeFMUstate_t)(fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate*);
typedef fmi2Status (*fmi2GetDirectionalDerivative_t)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2ValueReference[], size_t, const fmi2Real[], fmi2Real[]);
typedef fmi2Status (*fmi2SetRealInputDerivatives_t)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[], const fmi2Real[]);
typedef fmi2Status (*fmi2GetRealOutputDerivatives_t)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[], fmi2Real[]);
typedef fmi2Status (*fmi2DoStep_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);

/* the inner library's functions, resolved once */
#define INNER_FUNCTIONS(X) X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) X(fmi2SetReal) \
    X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) X(fmi2GetFMUstate) X(fmi2SetFMUstate) \
    X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate) \
    X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) X(fmi2SetRealInputDerivatives) \
    X(fmi2GetRealOutputDerivatives) X(fmi2DoStep)
#define DECLARE(f) static f##_t in_##f = NULL;
INNER_FUNCTIONS(DECLARE)
static fmi2Void_t in_fmi2EnterInitializationMode, in_fmi2ExitInitializationMode, in_fmi2Terminate,
    in_fmi2Reset;

/* the registry of FMU-state handles (see below) */
static Mutex registry_lock;

static void load_inner(void) {
    mutex_init(&registry_lock);
    open_inner_library();
    if (!lib) return;
#define RESOLVE(f) in_##f = (f##_t)lib_sym(#f);
    INNER_FUNCTIONS(RESOLVE)
    in_fmi2EnterInitializationMode = (fmi2Void_t)lib_sym("fmi2EnterInitializationMode");
    in_fmi2ExitInitializationMode = (fmi2Void_t)lib_sym("fmi2ExitInitializationMode");
    in_fmi2Terminate = (fmi2Void_t)lib_sym("fmi2Terminate");
    in_fmi2Reset = (fmi2Void_t)lib_sym("fmi2Reset");
    if (!in_fmi2Instantiate && !load_error[0])
        snprintf(load_error, sizeof load_error, "fmi2 shim: the inner library has no fmi2Instantiate");
}

/* A call: the component checked, the frame entered, the state checked. Every path leaves through
 * END, which returns the worst of the call's status and the statuses logged during it. */
#define BEGIN(c, F)                                                 \
    Shim* s = (Shim*)(c);                                           \
    if (!s) return fmi2Error;                                       \
    Frame frame_;                                                   \
    fmi2Status st = fmi2OK;                                         \
    frame_enter(&frame_, s);                                        \
    if (!allowed(s, MASK_##F, #F)) { st = fmi2Error; goto done; }
#define END done: return frame_leave(&frame_, st);
#define FAIL(...) do { shim_log(fmi2Error, __VA_ARGS__); st = fmi2Error; goto done; } while (0)
#define NOT_NULL(F, p) do { if (!(p)) FAIL("%s: argument %s must not be NULL", F, #p); } while (0)
#define ARRAY_OK(F, p, n) do { if ((n) > 0 && !(p)) \
    FAIL("%s: argument %s must not be NULL (%s = %zu)", F, #p, #n, (size_t)(n)); } while (0)
#define OKISH(x) ((x) == fmi2OK || (x) == fmi2Warning)
/* the call's status so far, the messages logged during it included */
#define SO_FAR(x) ((x) > frame_.worst ? (x) : frame_.worst)

/* ------------------------------------------------------------------------- the FMI functions */
EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

/* The master's logger outside any instance (fmi2Instantiate before the instance exists). */
static void log_to_master(const fmi2CallbackFunctions* functions, fmi2String name,
                          fmi2Status status, const char* message) {
    if (functions && functions->logger)
        functions->logger(functions->componentEnvironment, name ? name : "", status,
                          status >= fmi2Error ? "logStatusError" : "logAll", "%s", message);
}

/* The embedded Python first (fmi2_python.c): pythonfmu's library cannot even be loaded before
 * a libpython is in the process. */
static int prepare_python(fmi2String name, fmi2String resources,
                          const fmi2CallbackFunctions* functions, fmi2Boolean loggingOn) {
    char res[4096], report[16384];  /* one line */
    int ok = python_prepare(python_uri_to_path(resources, res, sizeof res) ? res : NULL, report,
                            sizeof report);
    if (!ok) {
        log_to_master(functions, name, fmi2Error, report);
    } else if (loggingOn && report[0]) {
        log_to_master(functions, name, fmi2OK, report);
    }
    return ok;
}

/* Not FMI: which Python a C/C++ host would embed, and why (for `frogslider doctor`, which
 * cannot ask from its own process: it already holds a Python). Returns 1 if one is usable. */
EXPORT int frogslider_python_plan(const char* resources, char* report, size_t size) {
    return python_plan(resources, report, size);
}

/* The Python instance of the running call offers its doStep and outputs without Python (step,
 * get on the handle ctx), or withdraws them (NULL): fmi2DoStep, fmi2GetReal and fmi2GetBoolean
 * then call them first and the inner library only when they decline. ctx stays the instance's:
 * the shim drops it before the instance can go (fmi2Reset, fmi2FreeInstance). Returns 1 when
 * taken, 0 outside a call on an instance. */
EXPORT int fmi2_shim_offer_fast_step(FastStep step, FastGet get, void* ctx) {
    Frame* f = top;
    if (!f) return 0;
    f->s->fast = ctx ? step : NULL;
    f->s->fast_get = ctx ? get : NULL;
    f->s->fast_ctx = ctx;
    return 1;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions* functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    if (type == fmi2CoSimulation && !prepare_python(name, resources, functions, loggingOn))
        return NULL;
    run_once();
    const char* why = !in_fmi2Instantiate ? (load_error[0] ? load_error : "fmi2 shim: inner library missing")
                      : type != fmi2CoSimulation ? "fmi2Instantiate: this FMU supports co-simulation only"
                      : NULL;
    if (why) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name ? name : "", fmi2Fatal,
                              "logStatusFatal", "%s", why);
        return NULL;
    }
    Shim* s = (Shim*)calloc(1, sizeof(Shim));
    if (!s) return NULL;
    if (functions) s->master = *functions;
    s->cb = s->master;
    s->cb.logger = shim_logger;
    s->cb.componentEnvironment = s;
    s->loggingOn = loggingOn;
    s->name = (char*)malloc(strlen(name ? name : "") + 1);
    if (!s->name) { free(s); return NULL; }
    strcpy(s->name, name ? name : "");
    s->state = Instantiated;
    s->lastDoStep = fmi2OK;
    mutex_init(&s->lock);
    Frame f;
    frame_enter(&f, s);
    /* the inner library always logs to us; we filter by the master's wish */
    s->inner = in_fmi2Instantiate(name, type, guid, resources, &s->cb, visible, 1);
    frame_leave(&f, fmi2OK);
    if (!s->inner) {
        mutex_destroy(&s->lock);
        free(s->name);
        free(s);
        return NULL;
    }
    return s;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Shim* s = (Shim*)c;
    if (!s) return;
    Frame f;
    frame_enter(&f, s);
    s->fast = NULL;  /* its handle goes with the Python instance */
    s->fast_get = NULL;
    /* after fmi2Fatal pythonfmu's interpreter state is broken: the inner instance is leaked */
    if (s->state != FatalState) in_fmi2FreeInstance(s->inner);
    frame_leave(&f, fmi2OK);
    mutex_destroy(&s->lock);
    free(s->name);
    free(s);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    BEGIN(c, fmi2SetDebugLogging)
    ARRAY_OK("fmi2SetDebugLogging", cats, n);
    s->loggingOn = on;  /* the inner library always logs; the shim filters */
    END
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                                      fmi2Real t0, fmi2Boolean stopDef, fmi2Real t1) {
    BEGIN(c, fmi2SetupExperiment)
    if (!isfinite(t0)) FAIL("fmi2SetupExperiment: startTime must be finite, got %.17g", t0);
    if (tolDef && !isfinite(tol)) FAIL("fmi2SetupExperiment: tolerance must be finite, got %.17g", tol);
    if (stopDef && !isfinite(t1)) FAIL("fmi2SetupExperiment: stopTime must be finite, got %.17g", t1);
    if (stopDef && t1 < t0)
        FAIL("fmi2SetupExperiment: stopTime = %.17g is before startTime = %.17g", t1, t0);
    st = in_fmi2SetupExperiment(s->inner, tolDef, tol, t0, stopDef, t1);
    if (OKISH(SO_FAR(st))) s->startTime = s->time = t0;
    END
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    BEGIN(c, fmi2EnterInitializationMode)
    st = in_fmi2EnterInitializationMode(s->inner);
    if (OKISH(SO_FAR(st))) s->state = InitializationMode;
    END
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    BEGIN(c, fmi2ExitInitializationMode)
    st = in_fmi2ExitInitializationMode(s->inner);
    if (OKISH(SO_FAR(st))) {
        s->state = StepComplete;
        s->time = s->startTime;
    }
    END
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    BEGIN(c, fmi2Terminate)
    st = in_fmi2Terminate(s->inner);
    if (OKISH(SO_FAR(st))) s->state = Terminated;
    END
}

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    BEGIN(c, fmi2Reset)
    s->fast = NULL;  /* the handle goes with the old Python instance; the new one offers its own */
    s->fast_get = NULL;
    st = in_fmi2Reset(s->inner);  /* pythonfmu re-creates the Python instance */
    if (!OKISH(SO_FAR(st))) {  /* the instance that offered may be gone again */
        s->fast = NULL;
        s->fast_get = NULL;
    }
    if (OKISH(SO_FAR(st))) {
        s->state = Instantiated;
        s->startTime = s->time = 0.0;
        s->lastDoStep = fmi2OK;
    }
    END
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
    BEGIN(c, fmi2CancelStep)
    END
}

/* an array call forwarded to the inner library after its checks; FIRST may answer it before
 * (goto done) */
#define ARRAY_CALL_FIRST(name, T, FIRST)                                                      \
    EXPORT fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, T value[]) { \
        BEGIN(c, name)                                                                        \
        ARRAY_OK(#name, vr, n);                                                               \
        ARRAY_OK(#name, value, n);                                                            \
        FIRST                                                                                 \
        st = in_##name(s->inner, vr, n, value);                                               \
        END                                                                                   \
    }
#define ARRAY_CALL(name, T) ARRAY_CALL_FIRST(name, T, )
/* the outputs without Python where the model offers them (the same values: the same C) */
#define NATIVE_GET(REALS, BOOLS)                                                              \
    if (s->fast_get && value && s->fast_get(s->fast_ctx, vr, n, REALS, BOOLS) == 0) goto done;
ARRAY_CALL_FIRST(fmi2GetReal, fmi2Real, NATIVE_GET(value, NULL))
ARRAY_CALL_FIRST(fmi2GetBoolean, fmi2Boolean, NATIVE_GET(NULL, value))
ARRAY_CALL(fmi2GetInteger, fmi2Integer)
ARRAY_CALL(fmi2GetString, fmi2String)
ARRAY_CALL(fmi2SetReal, const fmi2Real)
ARRAY_CALL(fmi2SetInteger, const fmi2Integer)
ARRAY_CALL(fmi2SetBoolean, const fmi2Boolean)
ARRAY_CALL(fmi2SetString, const fmi2String)

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference z[], size_t nz,
                                               const fmi2Real dv[], fmi2Real dz[]) {
    BEGIN(c, fmi2GetDirectionalDerivative)
    ARRAY_OK("fmi2GetDirectionalDerivative", u, nu);
    ARRAY_OK("fmi2GetDirectionalDerivative", dv, nu);
    ARRAY_OK("fmi2GetDirectionalDerivative", z, nz);
    ARRAY_OK("fmi2GetDirectionalDerivative", dz, nz);
    st = in_fmi2GetDirectionalDerivative(s->inner, u, nu, z, nz, dv, dz);
    END
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer order[], const fmi2Real v[]) {
    BEGIN(c, fmi2SetRealInputDerivatives)
    ARRAY_OK("fmi2SetRealInputDerivatives", vr, n);
    ARRAY_OK("fmi2SetRealInputDerivatives", order, n);
    ARRAY_OK("fmi2SetRealInputDerivatives", v, n);
    st = in_fmi2SetRealInputDerivatives(s->inner, vr, n, order, v);
    END
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer order[], fmi2Real v[]) {
    BEGIN(c, fmi2GetRealOutputDerivatives)
    ARRAY_OK("fmi2GetRealOutputDerivatives", vr, n);
    ARRAY_OK("fmi2GetRealOutputDerivatives", order, n);
    ARRAY_OK("fmi2GetRealOutputDerivatives", v, n);
    st = in_fmi2GetRealOutputDerivatives(s->inner, vr, n, order, v);
    END
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    BEGIN(c, fmi2DoStep)
    if (!isfinite(t)) FAIL("fmi2DoStep: currentCommunicationPoint must be finite, got %.17g", t);
    if (!isfinite(h) || h < 0.0)
        FAIL("fmi2DoStep: communicationStepSize must be finite and >= 0, got %.17g", h);
    if (fabs(t - s->time) > 1e-9 * (fabs(s->time) > 1.0 ? fabs(s->time) : 1.0))
        FAIL("fmi2DoStep: currentCommunicationPoint = %.17g, but the last successful "
             "communication point is %.17g", t, s->time);
    if (s->fast && s->fast(s->fast_ctx, h) == 0)
        st = fmi2OK;  /* the model's step without Python (the same result) */
    else
        st = in_fmi2DoStep(s->inner, t, h, noSetPrior);
    st = SO_FAR(st);
    s->lastDoStep = st;
    if (OKISH(st)) s->time = t + h;
    END
}

/* Status inquiries: answered by the shim, never forwarded. */
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status* value) {
    BEGIN(c, fmi2GetStatus)
    NOT_NULL("fmi2GetStatus", value);
    if (k != fmi2DoStepStatus) { st = fmi2Discard; goto done; }
    *value = s->lastDoStep;
    END
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real* value) {
    BEGIN(c, fmi2GetRealStatus)
    NOT_NULL("fmi2GetRealStatus", value);
    if (k != fmi2LastSuccessfulTime) { st = fmi2Discard; goto done; }
    *value = s->time;
    END
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer* value) {
    BEGIN(c, fmi2GetIntegerStatus)
    NOT_NULL("fmi2GetIntegerStatus", value);
    (void)k;
    st = fmi2Discard;
    END
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean* value) {
    BEGIN(c, fmi2GetBooleanStatus)
    NOT_NULL("fmi2GetBooleanStatus", value);
    if (k != fmi2Terminated) { st = fmi2Discard; goto done; }
    *value = fmi2False;
    END
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String* value) {
    BEGIN(c, fmi2GetStringStatus)
    NOT_NULL("fmi2GetStringStatus", value);
    (void)k;
    st = fmi2Discard;
    END
}

/* ------------------------------------------------------------------------------- FMU states
 * The master sees only shim handles. The registry (a list under registry_lock, held during every
 * inner state call, so no handle is freed while in use) is compared by pointer value: a pointer
 * that is not in it is never dereferenced. A freed handle's memory waits in a quarantine ring
 * before free(), so a stale pointer is not soon recycled into a live handle's address. */
#define HANDLE_MAGIC 0x46534831u /* "FSH1" */
typedef struct Handle {
    uint32_t magic;
    fmi2FMUstate inner;
    int state;           /* the shim's bookkeeping when the state was taken */
    double startTime, time;
    fmi2Status lastDoStep;
    struct Handle* next;
} Handle;
static Handle* registry = NULL;
#define QUARANTINE 256
static Handle* quarantine[QUARANTINE];
static size_t quarantine_next = 0;

static Handle* find_handle(fmi2FMUstate p) {  /* under registry_lock */
    for (Handle* h = registry; h; h = h->next)
        if ((void*)h == p) return h;
    return NULL;
}
static void unregister(Handle* h) {  /* under registry_lock */
    for (Handle** pp = &registry; *pp; pp = &(*pp)->next)
        if (*pp == h) { *pp = h->next; break; }
    h->magic = 0;
    h->inner = NULL;
    free(quarantine[quarantine_next]);
    quarantine[quarantine_next] = h;
    quarantine_next = (quarantine_next + 1) % QUARANTINE;
}
static Handle* new_handle(fmi2FMUstate inner) {  /* under registry_lock */
    Handle* h = (Handle*)calloc(1, sizeof(Handle));
    if (!h) return NULL;
    h->magic = HANDLE_MAGIC;
    h->inner = inner;
    h->next = registry;
    registry = h;
    return h;
}
static void bookkeeping_to(Handle* h, const Shim* s) {
    h->state = s->state;
    h->startTime = s->startTime;
    h->time = s->time;
    h->lastDoStep = s->lastDoStep;
}

/* Serialized: a 32-byte header (magic, model state, start time, last successful time, last
 * doStep status, a checksum; native byte order) followed by the inner library's bytes. The
 * checksum (32-bit FNV-1a over the header's first 28 bytes and the inner bytes) turns a flipped
 * bit or a truncation anywhere into an fmi2Error at fmi2DeSerializeFMUstate. */
#define HEADER_SIZE 32
static const char header_magic[4] = {'F', 'S', 'H', '1'};
static void header_write(fmi2Byte* b, const Handle* h) {
    int32_t st = h->state, last = h->lastDoStep, zero = 0;
    memcpy(b, header_magic, 4);
    memcpy(b + 4, &st, 4);
    memcpy(b + 8, &h->startTime, 8);
    memcpy(b + 16, &h->time, 8);
    memcpy(b + 24, &last, 4);
    memcpy(b + 28, &zero, 4);
}
static uint32_t state_checksum(const fmi2Byte* b, size_t n) {
    uint32_t x = 2166136261u;
    for (size_t i = 0; i < n; i++) {
        if (i == 28) i = HEADER_SIZE;  /* skip the checksum itself */
        if (i >= n) break;
        x = (x ^ (unsigned char)b[i]) * 16777619u;
    }
    return x;
}
static int header_read(const fmi2Byte* b, size_t n, Handle* h) {
    int32_t st, last;
    if (n < HEADER_SIZE || memcmp(b, header_magic, 4) != 0) return 0;
    memcpy(&st, b + 4, 4);
    memcpy(&h->startTime, b + 8, 8);
    memcpy(&h->time, b + 16, 8);
    memcpy(&last, b + 24, 4);
    if (!(st & ANY_BUT_FATAL) || (st & (st - 1)) || last < fmi2OK || last > fmi2Fatal ||
        !isfinite(h->startTime) || !isfinite(h->time))
        return 0;
    h->state = st;
    h->lastDoStep = (fmi2Status)last;
    return 1;
}

#define NO_HANDLE(F, p) FAIL("%s: FMU state %p is not a live state of this FMU (NULL, unknown or " \
                             "already freed)", F, (void*)(p))

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state) {
    BEGIN(c, fmi2GetFMUstate)
    NOT_NULL("fmi2GetFMUstate", state);
    mutex_lock(&registry_lock);
    fmi2FMUstate in = NULL;
    st = in_fmi2GetFMUstate(s->inner, &in);
    if (OKISH(SO_FAR(st)) && !in) {
        shim_log(fmi2Error, "fmi2GetFMUstate: the inner library returned no state");
        st = fmi2Error;
    } else if (OKISH(SO_FAR(st))) {
        Handle* h = find_handle(*state);
        if (h) {  /* reuse the master's handle: free its old inner state (pythonfmu would leak it) */
            in_fmi2FreeFMUstate(s->inner, &h->inner);
            h->inner = in;
        } else if ((h = new_handle(in)) != NULL) {
            *state = h;
        } else {
            in_fmi2FreeFMUstate(s->inner, &in);
            shim_log(fmi2Error, "fmi2GetFMUstate: out of memory");
            st = fmi2Error;
        }
        if (h) bookkeeping_to(h, s);
    } else if (in) {
        in_fmi2FreeFMUstate(s->inner, &in);
    }
    mutex_unlock(&registry_lock);
    END
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    BEGIN(c, fmi2SetFMUstate)
    mutex_lock(&registry_lock);
    Handle* h = find_handle(state);
    if (!h) { mutex_unlock(&registry_lock); NO_HANDLE("fmi2SetFMUstate", state); }
    st = in_fmi2SetFMUstate(s->inner, h->inner);
    if (OKISH(SO_FAR(st))) {
        s->state = h->state;
        s->startTime = h->startTime;
        s->time = h->time;
        s->lastDoStep = h->lastDoStep;
    }
    mutex_unlock(&registry_lock);
    END
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state) {
    BEGIN(c, fmi2FreeFMUstate)
    NOT_NULL("fmi2FreeFMUstate", state);
    if (*state == NULL) goto done;  /* nothing to free: ignored, as the standard says */
    mutex_lock(&registry_lock);
    Handle* h = find_handle(*state);
    if (!h) { mutex_unlock(&registry_lock); NO_HANDLE("fmi2FreeFMUstate", *state); }
    st = in_fmi2FreeFMUstate(s->inner, &h->inner);
    unregister(h);  /* whatever the inner library said: a second free must not reach it */
    *state = NULL;
    mutex_unlock(&registry_lock);
    END
}

/* the inner state's serialized size (under registry_lock) */
static fmi2Status inner_size(Shim* s, fmi2FMUstate in, size_t* n, const char* fn) {
    *n = 0;
    fmi2Status st = in_fmi2SerializedFMUstateSize(s->inner, in, n);
    if (OKISH(st) && *n > ((size_t)-1) / 2) {
        shim_log(fmi2Error, "%s: the inner library gave an absurd state size %zu", fn, *n);
        st = fmi2Error;
    }
    return st;
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t* size) {
    BEGIN(c, fmi2SerializedFMUstateSize)
    NOT_NULL("fmi2SerializedFMUstateSize", size);
    mutex_lock(&registry_lock);
    Handle* h = find_handle(state);
    if (!h) { mutex_unlock(&registry_lock); NO_HANDLE("fmi2SerializedFMUstateSize", state); }
    size_t n;
    st = inner_size(s, h->inner, &n, "fmi2SerializedFMUstateSize");
    if (OKISH(SO_FAR(st))) *size = HEADER_SIZE + n;
    mutex_unlock(&registry_lock);
    END
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    BEGIN(c, fmi2SerializeFMUstate)
    NOT_NULL("fmi2SerializeFMUstate", bytes);
    mutex_lock(&registry_lock);
    Handle* h = find_handle(state);
    if (!h) { mutex_unlock(&registry_lock); NO_HANDLE("fmi2SerializeFMUstate", state); }
    size_t n;
    st = inner_size(s, h->inner, &n, "fmi2SerializeFMUstate");
    if (OKISH(SO_FAR(st)) && size < HEADER_SIZE + n) {
        shim_log(fmi2Error, "fmi2SerializeFMUstate: the buffer has %zu bytes, the state needs %zu",
                 size, HEADER_SIZE + n);
        st = fmi2Error;
    } else if (OKISH(SO_FAR(st))) {
        header_write(bytes, h);
        /* exactly n: pythonfmu copies as many bytes as it is told, beyond its own if need be */
        st = in_fmi2SerializeFMUstate(s->inner, h->inner, bytes + HEADER_SIZE, n);
        uint32_t sum = state_checksum(bytes, HEADER_SIZE + n);
        memcpy(bytes + 28, &sum, 4);
    }
    mutex_unlock(&registry_lock);
    END
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                          fmi2FMUstate* state) {
    BEGIN(c, fmi2DeSerializeFMUstate)
    NOT_NULL("fmi2DeSerializeFMUstate", bytes);
    NOT_NULL("fmi2DeSerializeFMUstate", state);
    if (size == 0) FAIL("fmi2DeSerializeFMUstate: size must be > 0");
    Handle hdr;
    memset(&hdr, 0, sizeof hdr);
    if (!header_read(bytes, size, &hdr))
        FAIL("fmi2DeSerializeFMUstate: %zu bytes that are not a state serialized by this FMU "
             "(no valid shim header)", size);
    {
        uint32_t sum;
        memcpy(&sum, bytes + 28, 4);
        if (sum != state_checksum(bytes, size))
            FAIL("fmi2DeSerializeFMUstate: the %zu bytes are damaged (checksum mismatch)", size);
    }
    mutex_lock(&registry_lock);
    fmi2FMUstate in = NULL;
    st = in_fmi2DeSerializeFMUstate(s->inner, bytes + HEADER_SIZE, size - HEADER_SIZE, &in);
    if (OKISH(SO_FAR(st)) && !in) {
        shim_log(fmi2Error, "fmi2DeSerializeFMUstate: the inner library returned no state");
        st = fmi2Error;
    } else if (OKISH(SO_FAR(st))) {
        /* the Python side never raises: a state it rejects serializes to b"\0" + the reason */
        size_t n = 0;
        fmi2Byte* check = NULL;
        st = inner_size(s, in, &n, "fmi2DeSerializeFMUstate");
        if (OKISH(SO_FAR(st)) && n > 0) {
            check = (fmi2Byte*)malloc(n);
            if (!check) {
                shim_log(fmi2Error, "fmi2DeSerializeFMUstate: out of memory");
                st = fmi2Error;
            } else {
                st = in_fmi2SerializeFMUstate(s->inner, in, check, n);
            }
        }
        if (OKISH(SO_FAR(st)) && n > 0 && check[0] == '\0') {
            shim_log(fmi2Error, "fmi2DeSerializeFMUstate: %.*s", (int)(n - 1 > 1500 ? 1500 : n - 1),
                     check + 1);
            st = fmi2Error;
        } else if (OKISH(SO_FAR(st)) && n == 0) {
            shim_log(fmi2Error, "fmi2DeSerializeFMUstate: the inner state serializes to nothing");
            st = fmi2Error;
        }
        free(check);
        Handle* h = NULL;
        if (OKISH(SO_FAR(st)) && (h = find_handle(*state)) != NULL) {
            /* a live handle given for re-use (fmpy does): its old inner state is freed */
            in_fmi2FreeFMUstate(s->inner, &h->inner);
            h->inner = in;
        } else if (OKISH(SO_FAR(st))) {
            h = new_handle(in);
        }
        if (h) {
            h->state = hdr.state;
            h->startTime = hdr.startTime;
            h->time = hdr.time;
            h->lastDoStep = hdr.lastDoStep;
            *state = h;
        } else {
            if (OKISH(SO_FAR(st))) {
                shim_log(fmi2Error, "fmi2DeSerializeFMUstate: out of memory");
                st = fmi2Error;
            }
            in_fmi2FreeFMUstate(s->inner, &in);
        }
    } else if (in) {
        in_fmi2FreeFMUstate(s->inner, &in);
    }
    mutex_unlock(&registry_lock);
    END
}
