/*
 * FMI 2.0 co-simulation status shim for pythonfmu FMUs (Linux).
 *
 * Why: pythonfmu 0.7's native wrapper turns a Python exception into fmi2Fatal and leaves the
 * interpreter's GIL state broken (later calls crash), and a do_step returning False only gives
 * fmi2Discard. So the Python slave never raises: it logs the problem with status fmi2Error and
 * returns normally. This shim sits in binaries/linux64/<id>.so, forwards every call to the
 * pythonfmu library renamed <id>_pythonfmu.so beside it, watches the log messages of each call,
 * and returns the worst status logged during that call (fmi2Error naming the variable and value).
 * Messages are passed to the master's logger as literal text ("%s"): a '%' in a message is safe.
 * Errors and warnings always reach the logger; other messages only with loggingOn.
 *
 * Exit order (evidence in tests/test_c_host.py): pythonfmu 0.7's library keeps its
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
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

#define EXPORT __attribute__((visibility("default")))

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions master;  /* the master's callbacks */
    fmi2CallbackFunctions cb;      /* ours, handed to the inner library */
    char* name;
    int loggingOn;
    fmi2Status worst;              /* worst status logged during the current call */
} Shim;

static void* lib = NULL;
static pthread_once_t once = PTHREAD_ONCE_INIT;
static char load_error[4096] = "";

typedef void (*finalize_t)(void);
static finalize_t inner_finalize = NULL;

/* Registered after the inner library's static constructors, so it runs before their destructors. */
static void finalize_inner_at_exit(void) {
    if (inner_finalize) inner_finalize();
}

static void load_inner(void) {
    Dl_info info;
    if (!dladdr((void*)&load_inner, &info) || !info.dli_fname) {
        snprintf(load_error, sizeof load_error, "status shim: cannot locate itself");
        return;
    }
    char path[4096];
    snprintf(path, sizeof path, "%s", info.dli_fname);
    char* dot = strrchr(path, '.');
    if (!dot) return;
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

static void* sym(const char* name) {
    pthread_once(&once, load_inner);
    return lib ? dlsym(lib, name) : NULL;
}

/* The instance whose FMI call is running on this thread. pythonfmu 0.7 keeps the callbacks of
 * the first instance it saw and logs every later instance's messages through them (a stale
 * componentEnvironment once that instance is freed), so messages are routed by the running
 * call, never by env; a message outside any call is dropped. */
static __thread Shim* current = NULL;

static void shim_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    Shim* s = current;
    (void)env;
    if (!s) return;
    instance = s->name;
    if (status > s->worst && status != fmi2Pending) s->worst = status;
    if (s->master.logger && (s->loggingOn || status == fmi2Warning || status >= fmi2Error))
        s->master.logger(s->master.componentEnvironment, instance, status, category, "%s", message);
}

#define INNER(name) ((name##_t)sym(#name))
#define WRAP(c, call)                                                     \
    do {                                                                  \
        Shim* s_ = (Shim*)(c);                                            \
        if (!s_) return fmi2Error;                                        \
        Shim* prev_ = current;                                            \
        current = s_;                                                     \
        s_->worst = fmi2OK;                                               \
        fmi2Status st_ = (call);                                          \
        current = prev_;                                                  \
        return st_ > s_->worst ? st_ : s_->worst;                         \
    } while (0)

typedef const char* (*fmi2GetTypesPlatform_t)(void);
typedef const char* (*fmi2GetVersion_t)(void);
typedef fmi2Status (*fmi2SetDebugLogging_t)(fmi2Component, fmi2Boolean, size_t, const fmi2String[]);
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
typedef fmi2Status (*fmi2GetStatus_t)(fmi2Component, const fmi2StatusKind, fmi2Status*);
typedef fmi2Status (*fmi2GetRealStatus_t)(fmi2Component, const fmi2StatusKind, fmi2Real*);
typedef fmi2Status (*fmi2GetIntegerStatus_t)(fmi2Component, const fmi2StatusKind, fmi2Integer*);
typedef fmi2Status (*fmi2GetBooleanStatus_t)(fmi2Component, const fmi2StatusKind, fmi2Boolean*);
typedef fmi2Status (*fmi2GetStringStatus_t)(fmi2Component, const fmi2StatusKind, fmi2String*);

EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions* functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    fmi2Instantiate_t f = INNER(fmi2Instantiate);
    if (!f) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Fatal, "logStatusFatal",
                              "%s", load_error[0] ? load_error : "status shim: inner library missing");
        return NULL;
    }
    Shim* s = (Shim*)calloc(1, sizeof(Shim));
    if (!s) return NULL;
    if (functions) s->master = *functions;
    s->cb = s->master;
    s->cb.logger = shim_logger;
    s->cb.componentEnvironment = s;
    s->loggingOn = loggingOn;
    s->name = strdup(name ? name : "");
    /* the inner library always logs to us; we filter by the master's wish */
    Shim* prev = current;
    current = s;
    s->inner = f(name, type, guid, resources, &s->cb, visible, 1);
    current = prev;
    if (!s->inner) {
        free(s->name);
        free(s);
        return NULL;
    }
    return s;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Shim* s = (Shim*)c;
    if (!s) return;
    Shim* prev = current;
    current = s;
    INNER(fmi2FreeInstance)(s->inner);
    current = prev == s ? NULL : prev;
    free(s->name);
    free(s);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    Shim* s = (Shim*)c;
    if (!s) return fmi2Error;
    s->loggingOn = on;
    (void)n; (void)cats;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                                      fmi2Real t0, fmi2Boolean stopDef, fmi2Real t1) {
    WRAP(c, INNER(fmi2SetupExperiment)(s_->inner, tolDef, tol, t0, stopDef, t1));
}

#define VOID_CALL(name) \
    EXPORT fmi2Status name(fmi2Component c) { WRAP(c, ((fmi2Void_t)sym(#name))(s_->inner)); }
VOID_CALL(fmi2EnterInitializationMode)
VOID_CALL(fmi2ExitInitializationMode)
VOID_CALL(fmi2Terminate)
VOID_CALL(fmi2Reset)
VOID_CALL(fmi2CancelStep)

#define ARRAY_CALL(name, T)                                                               \
    EXPORT fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[]) { \
        WRAP(c, INNER(name)(s_->inner, vr, n, v));                                        \
    }
ARRAY_CALL(fmi2GetReal, fmi2Real)
ARRAY_CALL(fmi2GetInteger, fmi2Integer)
ARRAY_CALL(fmi2GetBoolean, fmi2Boolean)
ARRAY_CALL(fmi2GetString, fmi2String)
ARRAY_CALL(fmi2SetReal, const fmi2Real)
ARRAY_CALL(fmi2SetInteger, const fmi2Integer)
ARRAY_CALL(fmi2SetBoolean, const fmi2Boolean)
ARRAY_CALL(fmi2SetString, const fmi2String)

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* st) {
    WRAP(c, INNER(fmi2GetFMUstate)(s_->inner, st));
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) {
    WRAP(c, INNER(fmi2SetFMUstate)(s_->inner, st));
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* st) {
    WRAP(c, INNER(fmi2FreeFMUstate)(s_->inner, st));
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t* n) {
    WRAP(c, INNER(fmi2SerializedFMUstateSize)(s_->inner, st, n));
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[], size_t n) {
    WRAP(c, INNER(fmi2SerializeFMUstate)(s_->inner, st, b, n));
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* st) {
    WRAP(c, INNER(fmi2DeSerializeFMUstate)(s_->inner, b, n, st));
}
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference z[], size_t nz,
                                               const fmi2Real dv[], fmi2Real dz[]) {
    WRAP(c, INNER(fmi2GetDirectionalDerivative)(s_->inner, u, nu, z, nz, dv, dz));
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer order[], const fmi2Real v[]) {
    WRAP(c, INNER(fmi2SetRealInputDerivatives)(s_->inner, vr, n, order, v));
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer order[], fmi2Real v[]) {
    WRAP(c, INNER(fmi2GetRealOutputDerivatives)(s_->inner, vr, n, order, v));
}
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    WRAP(c, INNER(fmi2DoStep)(s_->inner, t, h, noSetPrior));
}
#define STATUS_CALL(name, T)                                                       \
    EXPORT fmi2Status name(fmi2Component c, const fmi2StatusKind k, T* v) {         \
        WRAP(c, INNER(name)(s_->inner, k, v));                                     \
    }
STATUS_CALL(fmi2GetStatus, fmi2Status)
STATUS_CALL(fmi2GetRealStatus, fmi2Real)
STATUS_CALL(fmi2GetIntegerStatus, fmi2Integer)
STATUS_CALL(fmi2GetBooleanStatus, fmi2Boolean)
STATUS_CALL(fmi2GetStringStatus, fmi2String)
